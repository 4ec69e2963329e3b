"""``gplvm-ik train``: fit a model of any kind on BVH files or synthetic
catches; save it and its skeleton."""

from __future__ import annotations

import pathlib

from gplvm_ik import datasets
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.cli.files import concatenate, load_specs, parse_spec
from gplvm_ik.cli.options import hierarchical_kind, parse_joints, sparse_kind
from gplvm_ik.goals import Goals
from gplvm_ik.hierarchical import HierarchicalGPLVM
from gplvm_ik.methods import METHODS, TRAIN_KINDS, fit_model, lookup
from gplvm_ik.mocap import format_rate, subsample


def cmd_train(args) -> int:
    """``gplvm-ik train``: fit a model on BVH files or synthetic catches (any --kind); save it and its skeleton."""
    if args.kind not in TRAIN_KINDS:
        why = " (a method of evaluate that trains no model of its own)" if args.kind in METHODS else ""
        raise CommandError(f"--kind {args.kind} makes no model{why}; choose one of: {', '.join(TRAIN_KINDS)}")
    kind = dict(lookup(args.kind).model_options or {})
    kind.update(sparse_kind(args, kind))
    kind.update(hierarchical_kind(args, kind, "--kind"))
    if args.bvh:
        effectors = Goals.parse(args.effectors).effectors if args.effectors else None
        specs = [parse_spec(s) for s in args.bvh]
        data = concatenate(load_specs(specs, "train", args.fps, joints=parse_joints(args.joints),
                                      effectors=effectors, velocities=args.velocities), specs)
    else:
        if args.joints or args.effectors or args.velocities or args.fps is not None:
            raise CommandError("--joints, --effectors, --velocities and --fps apply to BVH files: give --bvh FILE ...")
        data = datasets.synthetic_catches(n_trials=args.synthetic, seed=args.seed).poses
    data = subsample(data, args.max_train_frames)
    model, seconds = fit_model(data, args.latent_dim, args.max_iters, args.seed, progress=not args.quiet, **kind)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    skel = out.with_suffix(".skel")
    data.skeleton.save(skel)
    print(f"trained a {args.kind} model (q = {args.latent_dim}) on {len(data.Y)} frames at {format_rate(data.fps)} "
          f"in {seconds:.1f} s "
          f"({model.fit_status}); {'L' if isinstance(model, HierarchicalGPLVM) else 'L_GP'} = {model.objective():.6g}")
    print(f"model: {out}  skeleton: {skel}")
    return 0
