"""``gplvm-ik solve`` and ``gplvm-ik batch``: IK with a saved model, for one
path (a CSV of targets or a BVH file's) or many clips (here or on a Dask
cluster), written as CSV, BVH (and glTF) and metrics."""

from __future__ import annotations

import os
import pathlib
import sys

import numpy as np

from gplvm_ik import selection
from gplvm_ik.batch import solve_clips
from gplvm_ik.bvh import write_bvh
from gplvm_ik.cli.errors import EXIT_MISSED, CommandError
from gplvm_ik.cli.files import (blended, check_fps, load_model, load_spec, load_specs, parse_spec, rate_warning,
                                status_path, write_csv, write_status)
from gplvm_ik.cli.options import bound_options, dask_client, gltf_wanted, length_unit, parse_joints
from gplvm_ik.cli.targets import read_targets
from gplvm_ik.evaluation import effector_steps, test_metrics
from gplvm_ik.frame_status import FrameStatus
from gplvm_ik.gltf import write_gltf
from gplvm_ik.goals import Goals
from gplvm_ik.ik import IKSolver
from gplvm_ik.mocap import format_rate
from gplvm_ik.skeleton import Skeleton


_LISTED = 10  # the clips that missed a hard goal batch names on stdout; metrics.csv has every one


def _ik_restarts(args) -> int:
    """--restarts, else the restarts a selection chose for the model (its .selection.json), else 2."""
    if args.restarts is not None:
        if args.restarts < 0:
            raise CommandError(f"--restarts must be >= 0; got {args.restarts}")
        return args.restarts
    try:
        saved = selection.saved_restarts(args.model)
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    return 2 if saved is None else saved


def _velocity_rule(args) -> bool:
    """--velocity-rule, else the rule a selection scored the model with (its
    .selection.json), else free; True: fixed from the previous frame."""
    rule = args.velocity_rule
    if rule is None:
        try:
            rule = selection.saved_velocity_rule(args.model)
        except ValueError as exc:
            raise CommandError(str(exc)) from None
    return rule == "fixed"


def cmd_solve(args) -> int:
    """``gplvm-ik solve``: IK for a CSV of hand targets or a BVH file's hand path; write CSV and BVH (and glTF)."""
    gltf_wanted(args)
    goals = Goals.parse(args.effectors, args.orientation, args.plant, args.plant_from)
    model = load_model(args.model, "solve")
    skel_path = args.skeleton or str(pathlib.Path(args.model).with_suffix(".skel"))
    if not os.path.isfile(skel_path):
        raise CommandError(f"no such file: {skel_path} (pass --skeleton)")
    skeleton = Skeleton.load(skel_path)
    joints = parse_joints(args.joints)
    if joints is not None and model.rig is not None:
        model.rig.check_joints(joints)
    orientations = None
    if args.targets:
        if not os.path.isfile(args.targets):
            raise CommandError(f"no such file: {args.targets}")
        if goals.planted and goals.plant_from == "source":
            raise CommandError("--plant-from source needs the source motion: give --bvh, or plant where the first "
                               "frame stands (--plant-from first) with --targets")
        missing = [e for e in goals.solved_effectors if e not in skeleton.effectors]
        if missing:
            raise CommandError(f"the skeleton {skel_path} has no effector {', '.join(missing)}; its effectors are: "
                               f"{', '.join(skeleton.effectors)}")
        check_fps(args.fps)
        # The rows' rate: --fps, else the rate the model was trained at.
        fps = args.fps or (model.rig.fps if model.rig is not None and model.rig.fps else 25.0)
        targets, orientations = read_targets(args.targets, goals)
    elif args.bvh:
        # The model's rig, when it has one, gives the joints and velocities
        # (and refuses a file of another rig); else the .skel's velocities.
        truth = load_specs([parse_spec(args.bvh)], "solve", args.fps, joints=joints, effectors=goals.solved_effectors,
                           velocities=None if model.rig else skeleton.has_velocities, rig=model.rig)[0]
        skeleton, fps = truth.skeleton, truth.fps
        targets = goals.targets(truth)
        orientations = goals.orientations(truth)
    else:
        raise CommandError("give --targets CSV or --bvh FILE")  # argparse asks for one; "" gets here
    if model.rig is None and skeleton.feature_dim != model.Y.shape[1]:  # (with a rig, IKSolver says more)
        raise CommandError(f"the poses have D = {skeleton.feature_dim} entries but the model has {model.Y.shape[1]}: "
                           "it was trained on another rig or joint set (see --joints)")
    if model.rig is not None:
        model.rig.check(skeleton, skel_path if args.targets else os.path.basename(args.bvh))
    rate_warning("solve", model, [fps])
    mm, unit = length_unit(args, skeleton)
    restarts, fixed, bounds = _ik_restarts(args), _velocity_rule(args), bound_options(args)
    models, blend = blended(args, model, skeleton, skel_path if args.targets else os.path.basename(args.bvh), "solve")
    if goals.planted and args.targets:  # no source: plant where the first frame, solved without the plant, stands
        first = IKSolver(models, skeleton, goals.effectors, blend=blend, restarts=restarts,
                         velocity_from_previous=fixed, **bounds).solve_trajectory(
            targets[:1], orientations=None if orientations is None else {e: q[:1] for e, q in orientations.items()})
        targets = goals.with_plant(targets, goals.plant_at(skeleton, first.Y[0]))
    result = IKSolver(models, skeleton, goals.solved_effectors, blend=blend, restarts=restarts,
                      velocity_from_previous=fixed, **bounds).solve_trajectory(targets, progress=not args.quiet,
                                                                               orientations=orientations)
    status = FrameStatus.of(result, skeleton, goals.solved_effectors, targets, mm, orientations)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    csv_path, bvh_path = out.with_suffix(".csv"), out.with_suffix(".bvh")
    write_csv(csv_path, [f"x{i}" for i in range(result.X.shape[1])] + skeleton.feature_names() + status.columns,
              (list(x) + list(y) + row for x, y, row in zip(result.X.tolist(), result.Y.tolist(), status.rows())))
    write_bvh(bvh_path, skeleton, result.Y, 1.0 / fps)
    written = [csv_path, bvh_path, write_status(bvh_path, status)]
    if args.gltf:
        write_gltf(out.with_suffix(".glb"), skeleton, result.Y, 1.0 / fps, mm / 1000)
        written.append(out.with_suffix(".glb"))
    print(f"solved {len(targets)} frames at {format_rate(fps)}: largest goal error {result.errors.max() * mm:.4g} mm "
          f"(file units {unit}), {np.median(result.ms_per_frame):.3g} ms/frame median; wrote "
          f"{', '.join(map(str, written))}")
    if goals.planted:
        print(_plant_summary(goals, skeleton, result.Y, mm))
    print(status.summary())
    return _missed_exit(args, "solve", len(status.missed_frames), f"the status column of {csv_path}")


def _plant_summary(goals: Goals, skeleton: Skeleton, Y, mm: float) -> str:
    """One line: where the planted effectors stayed and how far they slid per frame at most (mm)."""
    where = "where the first frame has them" if goals.plant_from == "first" else "where the source has them"
    slid = ", ".join(f"{e} {np.max(effector_steps(skeleton, Y, e), initial=0.0) * mm:.3g}" for e in goals.planted)
    return f"planted {', '.join(goals.planted)} {where}; the largest slide per frame: {slid} mm"


def _missed_exit(args, command: str, missed: int, where: str) -> int:
    """The exit status: 0, or EXIT_MISSED (said on stderr) when ``missed``
    frames missed a hard goal and --allow-missed was not given."""
    if not missed or args.allow_missed:
        return 0
    print(f"gplvm-ik {command}: {missed} frame{'s' if missed != 1 else ''} missed a hard goal (see {where}): exit "
          f"{EXIT_MISSED}; --allow-missed exits 0", file=sys.stderr)
    return EXIT_MISSED


def cmd_batch(args) -> int:
    """``gplvm-ik batch``: many clips' hand paths, here or on a Dask cluster; a BVH (and glTF) and metrics each."""
    gltf_wanted(args)
    goals = Goals.parse(args.effectors, args.orientation, args.plant, args.plant_from)
    joints = parse_joints(args.joints)
    model = load_model(args.model, "batch")
    specs = [parse_spec(s) for s in args.bvh]
    D = model.Y.shape[1]
    if model.rig is not None:  # its joints and velocities; a clip of another rig is refused
        if joints is not None:
            model.rig.check_joints(joints)
        clips = load_specs(specs, "batch", args.fps, joints=joints, effectors=goals.solved_effectors, rig=model.rig)
    else:
        # A model of poses with velocity columns has twice the poses' entries
        # (the first clip tells).
        first = load_spec(specs[0], args.fps, joints=joints, effectors=goals.solved_effectors)
        velocities = D == 2 * first.skeleton.feature_dim
        clips = load_specs(specs, "batch", args.fps, joints=joints, effectors=goals.solved_effectors,
                           velocities=velocities)
    for spec, clip in zip(specs, clips):
        if clip.skeleton.feature_dim != D:
            raise CommandError(f"{spec.label} has D = {clip.skeleton.feature_dim} pose entries; the model has {D}: "
                               "it was trained on another rig or joint set (see --joints)")
    rate_warning("batch", model, [c.fps for c in clips])
    mms = [length_unit(args, c.skeleton)[0] for c in clips]  # a bad --mm-per-unit fails before any work
    client = dask_client(args.scheduler)
    targets = [goals.targets(c) for c in clips]
    orientations = [goals.orientations(c) for c in clips] if goals.oriented else None
    try:
        results = solve_clips(model, [c.skeleton for c in clips], targets, client=client, progress=not args.quiet,
                              orientations=orientations, effectors=list(goals.solved_effectors),
                              restarts=_ik_restarts(args), velocity_from_previous=_velocity_rule(args),
                              **bound_options(args))
    finally:
        if client is not None:
            client.close()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stems = [pathlib.Path(s.path).stem + (f"_{s.range_text}" if s.start is not None else "") for s in specs]
    if len(set(stems)) < len(stems):  # the same file twice: number them
        stems = [f"{i:03d}_{stem}" for i, stem in enumerate(stems)]
    rows, missed = [], []
    for spec, clip, r, stem, mm, t, o in zip(specs, clips, results, stems, mms, targets, orientations or
                                            [None] * len(clips)):
        clip.to_bvh(out / f"{stem}_ik.bvh", r.Y)
        status = FrameStatus.of(r, clip.skeleton, goals.solved_effectors, t, mm, o)
        write_status(out / f"{stem}_ik.bvh", status)
        if args.gltf:
            clip.to_gltf(out / f"{stem}_ik.glb", r.Y, mm / 1000)
        m = test_metrics("sgplvm", r, clip, spec.label, mm, model, None, goals)
        worst = status.worst_miss()
        if worst is not None:
            missed.append((spec.label, status))
        rows.append([spec.label, m["frames"], m["hand_err_mm"]["max"], m["pose_err_deg"]["mean"],
                     m["pose_step_err_deg"]["mean"], m["ms_per_frame"]["median"], m["ms_per_frame"]["p99"],
                     m["converged_fraction"], f"{stem}_ik.bvh", len(status.missed_frames),
                     "" if worst is None else worst["err_mm"], "" if worst is None else worst["effector"],
                     status_path(f"{stem}_ik.bvh").name]
                    + [m["effectors"][e]["err_mm"]["max"] for e in goals.solved_effectors]
                    + [m["effectors"][e]["orientation_err_deg"]["max"] for e in goals.oriented]
                    + [m["effectors"][e]["sliding_mm"][s] for e in goals.planted for s in ("mean", "max")])
    header = ["file", "frames", "hand_err_mm_max", "pose_err_deg_mean", "pose_step_err_deg_mean", "ms_median",
              "ms_p99", "converged_fraction", "solved_bvh", "missed_frames", "worst_miss_mm", "worst_miss_effector",
              "status_csv"] + [f"{e}_err_mm_max" for e in goals.solved_effectors] + \
        [f"{e}_orientation_err_deg_max" for e in goals.oriented] + \
        [f"{e}_sliding_mm_{s}" for e in goals.planted for s in ("mean", "max")]
    write_csv(out / "metrics.csv", header, rows, ".6g")
    print(f"solved {len(clips)} clips ({sum(len(c.Y) for c in clips)} frames) "
          f"{'on ' + args.scheduler if args.scheduler else 'on this machine'}; wrote {out}/metrics.csv and "
          f"{len(clips)} *_ik.bvh (each with its .status.csv){' and *_ik.glb' if args.gltf else ''}")
    for label, status in missed[:_LISTED]:
        print(f"{label}: {status.summary()}")
    frames = sum(len(s.missed_frames) for _, s in missed)
    if missed:
        more = f"; {len(missed) - _LISTED} more clips in metrics.csv" if len(missed) > _LISTED else ""
        print(f"{len(missed)} of {len(clips)} clips missed a hard goal ({frames} frame{'s' if frames != 1 else ''}"
              f"{more})")
    else:
        print(f"all {len(clips)} clips met their hard goals")
    return _missed_exit(args, "batch", frames, f"{out}/metrics.csv and the *_ik.bvh.status.csv files")
