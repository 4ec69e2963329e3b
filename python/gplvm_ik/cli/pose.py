"""``gplvm-ik pose``: serve the posing page for a model (or one trained
here, or two to blend) on localhost."""

from __future__ import annotations

import os
import pathlib
import sys

from gplvm_ik.cli.errors import CommandError
from gplvm_ik.cli.files import blended, concatenate, load_model, load_specs, parse_spec
from gplvm_ik.cli.options import bound_options, parse_joints
from gplvm_ik.methods import fit_model
from gplvm_ik.mocap import subsample
from gplvm_ik.skeleton import Skeleton


def cmd_pose(args) -> int:
    """``gplvm-ik pose``: serve the posing page for a model (or one trained here, or two to blend) on localhost."""
    try:
        from gplvm_ik.pose import server
    except ImportError as exc:
        raise CommandError(f"the posing server needs the optional extra: pip install 'gplvm_ik[pose]' "
                           f"({exc.name or exc} is missing)") from None
    from gplvm_ik.pose import PoseModel
    if args.model and args.train:
        raise CommandError("give --model (with --skeleton) or --train, not both")
    if args.train and (args.blend_model or args.blend is not None):
        raise CommandError("--blend-model and --blend blend two saved models: give them with --model A.gplvm, not "
                           "--train")
    bounds = bound_options(args)
    if args.train:
        joints = parse_joints(args.joints)
        specs = [parse_spec(s) for s in args.train]
        data = subsample(concatenate(load_specs(specs, "pose", joints=joints), specs), args.max_train_frames)
        print(f"gplvm-ik pose: training on {len(data.Y)} frames of {len(args.train)} file(s), D = {data.Y.shape[1]}, "
              f"effectors {', '.join(data.skeleton.effectors)}", file=sys.stderr)
        model, seconds = fit_model(data, args.latent_dim, args.max_iters, args.seed, progress=True)
        print(f"gplvm-ik pose: trained in {seconds:.1f} s ({model.fit_status})", file=sys.stderr)
        skeleton, fps = data.skeleton, data.fps
        models, blend = model, None
    elif args.model:
        model = load_model(args.model, "pose")
        skel_path = args.skeleton or str(pathlib.Path(args.model).with_suffix(".skel"))
        if not os.path.isfile(skel_path):
            raise CommandError(f"no such file: {skel_path} (pass --skeleton)")
        skeleton = Skeleton.load(skel_path)
        if model.rig is not None:
            model.rig.check(skeleton, skel_path)
        fps = model.rig.fps if model.rig is not None and model.rig.fps else 25.0  # a keyframed path's rate
        models, blend = blended(args, model, skeleton, skel_path, "pose")
    else:
        raise CommandError("give --model M.gplvm [--skeleton S.skel], or --train A.bvh ...")
    if args.max_ms is not None and not args.max_ms >= 0:
        raise CommandError("--max-ms must be >= 0 (milliseconds per answer)")
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"gplvm-ik pose: warning: serving on {args.host}, not only this machine: anyone who can reach "
              f"{args.host}:{args.port} can drive the solver", file=sys.stderr)
    planted = tuple(n.strip() for n in args.plant.split(",")) if args.plant else ()
    if any(not n for n in planted):
        raise CommandError(f"--plant: empty effector name in '{args.plant}'")
    names = None
    if blend is not None:  # the slider's labels: the files' names (their paths, if the names are the same)
        names = [os.path.basename(p) for p in (args.model, args.blend_model)]
        names = [args.model, args.blend_model] if names[0] == names[1] else names
    try:
        shared = PoseModel(models, skeleton, blend=blend, names=names, max_ms=None if args.no_budget else args.max_ms,
                           fps=fps, planted=planted, bounds=bounds)
    except ValueError as exc:
        raise CommandError(f"--plant: {exc}" if str(exc).startswith("cannot plant") else str(exc)) from None
    server.serve(shared, args.host, args.port)
    return 0
