"""The ``gplvm-ik`` command (also ``python -m gplvm_ik``): the paper's
experiment end to end. ``gplvm-ik SUBCOMMAND --help`` describes each."""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import sys
from typing import Optional

import numpy as np

from gplvm_ik import datasets, evaluation, report, selection
from gplvm_ik._extras import MissingExtraError, require
from gplvm_ik.batch import solve_clips
from gplvm_ik.experiment import (METHODS, MODEL_KINDS, TRAIN_KINDS, CommandError, Goals, check_same_layout,
                                 fit_model, infer_mm_per_unit, load_spec, parse_joints, parse_spec, solve_test,
                                 subsample, test_metrics)
from gplvm_ik.ik import IKSolver
from gplvm_ik.gltf import write_gltf
from gplvm_ik.mocap import PoseData, write_bvh
from gplvm_ik.model import ScaledGPLVM
from gplvm_ik.skeleton import Skeleton

EVALUATE_METHODS = METHODS + ("auto",)  # auto: the model chosen by cross-validation on the training files

# -- subcommands ----------------------------------------------------------------

def cmd_evaluate(args) -> int:
    """``gplvm-ik evaluate``: train on some files, solve the hand paths of others, write JSON metrics."""
    if args.method not in EVALUATE_METHODS:
        raise CommandError(f"unknown method '{args.method}'; choose one of: {', '.join(EVALUATE_METHODS)}")
    auto = args.method == "auto"
    given = [_SELECTION_OPTIONS[n] for n in _SELECTION_OPTIONS if getattr(args, n) is not None]
    if given and not auto:
        raise CommandError(f"{', '.join(given)} choose among models for --method auto only")
    if auto and args.inducing is not None:
        raise CommandError("--method auto selects among dense models: --inducing does not apply")
    grid = _selection_grid(args) if auto else None  # bad grids fail before any work
    goals = Goals.parse(args.effectors, args.orientation)
    joints = parse_joints(args.joints)
    train_specs = [parse_spec(s) for s in args.train]
    test_specs = [parse_spec(s) for s in args.test]
    if args.plot:
        require("matplotlib", "plots", "--plot")  # before training, not after
    vel = args.velocities is not None
    train = PoseData.concatenate([load_spec(s, joints=joints, effectors=goals.effectors, velocities=vel)
                                  for s in train_specs])
    train = subsample(train, args.max_train_frames)
    tests = [(s, load_spec(s, joints=joints, effectors=goals.effectors, velocities=vel)) for s in test_specs]
    for s, data in tests:
        check_same_layout(train, data, s.label)
    if args.mm_per_unit is not None:
        if not args.mm_per_unit > 0:
            raise CommandError("--mm-per-unit must be > 0")
        mm, how = args.mm_per_unit, "given"
    else:
        mm, unit = infer_mm_per_unit(train.skeleton)
        how = f"inferred: {unit}"
        print(f"gplvm-ik evaluate: assuming {mm:.6g} mm per file unit ({unit}); pass --mm-per-unit to set it",
              file=sys.stderr)
    model, seconds, chosen, restarts = None, 0.0, None, None
    method, latent_dim = args.method, args.latent_dim
    if grid is not None:  # auto
        # Only the training poses go in: the choice cannot see the test files.
        chosen = _run_selection(args, train, goals, grid)
        model, seconds = chosen.model, chosen.seconds["selection_wall"] + chosen.seconds["refit"]
        method, latent_dim, restarts = "sgplvm", chosen.chosen.latent_dim, chosen.chosen.restarts
        print(f"gplvm-ik evaluate: auto chose {chosen.chosen.label} (mean pose error "
              f"{chosen.score(chosen.chosen).mean:.3g} deg over {len(chosen.folds)} folds)", file=sys.stderr)
    elif MODEL_KINDS[args.method] is not None:
        kind = dict(MODEL_KINDS[args.method] or {})
        kind.update(_sparse_kind(args, kind))
        model, seconds = fit_model(train, args.latent_dim, args.max_iters, args.seed, progress=not args.quiet, **kind)
    out = {"method": args.method, "latent_dim": latent_dim, "train_frames": int(len(train.Y)),
           "effectors": list(goals.effectors), "orientation_goals": list(goals.oriented),
           "joints": train.modelled_joints, "velocities": args.velocities,
           "inducing": args.inducing, "approximation": args.approximation if args.inducing else None,
           "train_seconds": float(seconds), "mm_per_unit": float(mm),
           "selection": None if chosen is None else chosen.to_dict(), "tests": []}
    for k, (spec, data) in enumerate(tests):
        result, targets = solve_test(method, model, train, data, progress=not args.quiet, goals=goals,
                                     restarts=restarts, velocity_from_previous=args.velocities == "fixed")
        out["tests"].append(test_metrics(method, result, data, spec.label, mm, model, train, goals))
        if args.plot:
            path = _plot_poses(args.plot, args.method, result, train, data, targets, spec.label,
                               None if len(tests) == 1 else k, goals)
            print(f"wrote {path}")
    _write_json(args.json, out)
    for t in out["tests"]:
        goal_errors = ", ".join(f"{n} {e['err_mm']['max']:.3g} mm" + (
            f" {e['orientation_err_deg']['max']:.3g} deg" if "orientation_err_deg" in e else "")
            for n, e in t["effectors"].items())
        print(f"{t['file']}: largest goal errors {goal_errors}, pose error {t['pose_err_deg']['mean']:.3g} deg "
              f"mean, {t['ms_per_frame']['median']:.3g} ms/frame ({how} units)")
    return 0


def _sparse_kind(args, kind: dict) -> dict:
    """ScaledGPLVM keywords for --inducing M / --approximation (none without --inducing)."""
    if args.inducing is None:
        return {}
    if args.inducing < 1:
        raise CommandError(f"--inducing must be a positive number of inducing points; got {args.inducing}")
    if kind.get("back_constraints") or kind.get("dynamics"):
        raise CommandError("--inducing works with the plain model (sgplvm, paper, oracle) and lle, not with back "
                           "constraints or dynamics")
    return {"inducing": args.inducing, "approximation": args.approximation}


# The selection's options (argparse dest -> flag), which only --method auto takes in evaluate.
_SELECTION_OPTIONS = {"kinds": "--kinds", "latent_dims": "--latent-dims", "restarts_grid": "--restarts",
                      "folds": "--folds", "workers": "--workers", "scheduler": "--scheduler",
                      "select_iters": "--select-iters"}


def _int_list(text: Optional[str], option: str):
    if text is None:
        return None
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise CommandError(f"{option} needs comma-separated whole numbers; got '{text}'") from None
    return values


def _selection_grid(args) -> selection.Grid:
    if args.workers is not None and args.workers < 1:
        raise CommandError(f"--workers must be >= 1; got {args.workers}")
    default = selection.Grid()
    kinds = tuple(k.strip() for k in args.kinds.split(",")) if args.kinds else default.kinds
    try:
        return selection.Grid(kinds, _int_list(args.latent_dims, "--latent-dims") or default.latent_dims,
                              _int_list(args.restarts_grid, "--restarts") or default.restarts)
    except ValueError as exc:
        raise CommandError(str(exc)) from None


def _run_selection(args, train: PoseData, goals: Goals, grid: selection.Grid) -> selection.Selection:
    """The cross-validated choice on ``train`` alone (select and evaluate --method auto)."""
    client = _dask_client(args.scheduler)
    try:
        return selection.select(train, grid, goals.effectors, goals.oriented, folds=args.folds,
                                max_iters=args.max_iters if args.select_iters is None else args.select_iters,
                                refit_iters=args.max_iters,
                                seed=args.seed, workers=args.workers, client=client, progress=not args.quiet,
                                velocity_from_previous=args.velocities == "fixed")
    finally:
        if client is not None:
            client.close()


def _dask_client(address: Optional[str]):
    """A dask.distributed Client of --scheduler ADDRESS (None without one)."""
    if not address:
        return None
    return require("distributed", "distributed", "--scheduler").Client(address)


def cmd_select(args) -> int:
    """``gplvm-ik select``: choose a model by cross-validation on the training files, refit and save it."""
    grid = _selection_grid(args)
    goals = Goals.parse(args.effectors, args.orientation)
    joints = parse_joints(args.joints)
    train = PoseData.concatenate([load_spec(parse_spec(s), joints=joints, effectors=goals.effectors,
                                            velocities=args.velocities is not None) for s in args.train])
    train = subsample(train, args.max_train_frames)
    sel = _run_selection(args, train, goals, grid)
    json_path = sel.save(args.out)
    print(sel.format_table())
    sec = sel.seconds
    print(f"chose {sel.chosen.label} ({len(sel.folds)} folds: {', '.join(f.label for f in sel.folds)}; "
          f"selection {sec['selection_wall']:.1f} s, refit {sec['refit']:.1f} s)")
    print(f"model: {args.out}  skeleton: {pathlib.Path(args.out).with_suffix('.skel')}  selection: {json_path}")
    return 0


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


def _plot_poses(folder, method, result, train, test, targets, label, index=None, goals=Goals()) -> pathlib.Path:
    """fig4_poses.png in ``folder`` (fig4_poses_K_LABEL.png for the K-th of several
    test files): the truth, ``method``'s poses and DLS's at evenly spaced frames."""
    from gplvm_ik import plots
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figures = {"truth": test.Y, method: result.Y}
    if method != "dls":
        figures["DLS"] = solve_test("dls", None, train, test, goals=goals)[0].Y
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", label)
    name = "fig4_poses.png" if index is None else f"fig4_poses_{index + 1}_{safe}.png"
    plots.pose_strip(folder / name, test.skeleton, figures, targets, title=f"Poses on {label} ({method})")
    return folder / name


def cmd_train(args) -> int:
    """``gplvm-ik train``: fit a model on BVH files or synthetic catches (any --kind); save it and its skeleton."""
    if args.kind not in TRAIN_KINDS:
        why = " (a method of evaluate that trains no model of its own)" if args.kind in METHODS else ""
        raise CommandError(f"--kind {args.kind} makes no model{why}; choose one of: {', '.join(TRAIN_KINDS)}")
    kind = dict(MODEL_KINDS[args.kind] or {})
    kind.update(_sparse_kind(args, kind))
    if args.bvh:
        effectors = Goals.parse(args.effectors).effectors if args.effectors else None
        data = PoseData.concatenate([load_spec(parse_spec(s), joints=parse_joints(args.joints), effectors=effectors,
                                               velocities=args.velocities) for s in args.bvh])
    else:
        if args.joints or args.effectors or args.velocities:
            raise CommandError("--joints, --effectors and --velocities apply to BVH files: give --bvh FILE ...")
        data = datasets.synthetic_catches(n_trials=args.synthetic, seed=args.seed).poses
    data = subsample(data, args.max_train_frames)
    model, seconds = fit_model(data, args.latent_dim, args.max_iters, args.seed, progress=not args.quiet, **kind)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    skel = out.with_suffix(".skel")
    data.skeleton.save(skel)
    print(f"trained a {args.kind} model (q = {args.latent_dim}) on {len(data.Y)} frames in {seconds:.1f} s "
          f"({model.fit_status}); L_GP = {model.objective():.6g}")
    print(f"model: {out}  skeleton: {skel}")
    return 0


def _gltf_wanted(args) -> bool:
    """--gltf, checked before any work: glTF export needs the gltf extra."""
    if args.gltf:
        require("pygltflib", "gltf", "--gltf")
    return bool(args.gltf)


def cmd_solve(args) -> int:
    """``gplvm-ik solve``: IK for a CSV of hand targets or a BVH file's hand path; write CSV and BVH (and glTF)."""
    _gltf_wanted(args)
    goals = Goals.parse(args.effectors, args.orientation)
    model = ScaledGPLVM.load(args.model)
    skel_path = args.skeleton or str(pathlib.Path(args.model).with_suffix(".skel"))
    if not os.path.isfile(skel_path):
        raise CommandError(f"no such file: {skel_path} (pass --skeleton)")
    skeleton = Skeleton.load(skel_path)
    n_pos, n_rot = len(goals.effectors), len(goals.oriented)
    orientations = None
    if args.targets:
        if not os.path.isfile(args.targets):
            raise CommandError(f"no such file: {args.targets}")
        table = np.loadtxt(args.targets, delimiter=",", ndmin=2)
        if table.shape[1] != 3 * n_pos + 4 * n_rot:
            raise CommandError(f"{args.targets} must have {3 * n_pos + 4 * n_rot} columns (x, y, z per effector: "
                               f"{', '.join(goals.effectors)}" + (f"; then w, x, y, z per orientation goal: "
                                                                  f"{', '.join(goals.oriented)}" if n_rot else "")
                               + f"); it has {table.shape[1]}")
        missing = [e for e in goals.effectors if e not in skeleton.effectors]
        if missing:
            raise CommandError(f"the skeleton {skel_path} has no effector {', '.join(missing)}; its effectors are: "
                               f"{', '.join(skeleton.effectors)}")
        targets = table[:, :3 * n_pos].reshape(len(table), n_pos, 3)
        if n_rot:
            q = table[:, 3 * n_pos:].reshape(len(table), n_rot, 4)
            orientations = {name: q[:, k] for k, name in enumerate(goals.oriented)}
    elif args.bvh:
        truth = load_spec(parse_spec(args.bvh), joints=parse_joints(args.joints), effectors=goals.effectors,
                          velocities=skeleton.has_velocities)
        skeleton = truth.skeleton
        targets = goals.targets(truth)
        orientations = goals.orientations(truth)
    else:
        raise CommandError("give --targets CSV or --bvh FILE")
    if skeleton.feature_dim != model.Y.shape[1]:
        raise CommandError(f"the poses have D = {skeleton.feature_dim} entries but the model has {model.Y.shape[1]}: "
                           "it was trained on another rig or joint set (see --joints)")
    result = IKSolver(model, skeleton, goals.effectors, restarts=_ik_restarts(args),
                      velocity_from_previous=_velocity_rule(args)).solve_trajectory(
        targets, progress=not args.quiet, orientations=orientations)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(out.with_suffix(".csv"), np.hstack([result.X, result.Y]), delimiter=",", fmt="%.17g",
               header=",".join([f"x{i}" for i in range(result.X.shape[1])] + skeleton.feature_names()),
               comments="")
    write_bvh(out.with_suffix(".bvh"), skeleton, result.Y, 1.0 / 25.0)
    written = [out.with_suffix(".csv"), out.with_suffix(".bvh")]
    if args.gltf:
        write_gltf(out.with_suffix(".glb"), skeleton, result.Y, 1.0 / 25.0, infer_mm_per_unit(skeleton)[0] / 1000)
        written.append(out.with_suffix(".glb"))
    print(f"solved {len(targets)} frames: largest goal error {result.errors.max():.3g} (file units), "
          f"{np.median(result.ms_per_frame):.3g} ms/frame median; wrote {', '.join(map(str, written))}")
    return 0


def cmd_batch(args) -> int:
    """``gplvm-ik batch``: many clips' hand paths, here or on a Dask cluster; a BVH (and glTF) and metrics each."""
    _gltf_wanted(args)
    goals = Goals.parse(args.effectors, args.orientation)
    joints = parse_joints(args.joints)
    model = ScaledGPLVM.load(args.model)
    specs = [parse_spec(s) for s in args.bvh]
    D = model.Y.shape[1]
    # A model of poses with velocity columns has twice the poses' entries
    # (the first clip tells; every clip is read once).
    first = load_spec(specs[0], joints=joints, effectors=goals.effectors)
    velocities = D == 2 * first.skeleton.feature_dim
    clips = [load_spec(s, joints=joints, effectors=goals.effectors, velocities=True) for s in specs] if velocities \
        else [first] + [load_spec(s, joints=joints, effectors=goals.effectors) for s in specs[1:]]
    for spec, clip in zip(specs, clips):
        if clip.skeleton.feature_dim != D:
            raise CommandError(f"{spec.label} has D = {clip.skeleton.feature_dim} pose entries; the model has {D}: "
                               "it was trained on another rig or joint set (see --joints)")
    client = _dask_client(args.scheduler)
    targets = [goals.targets(c) for c in clips]
    orientations = [goals.orientations(c) for c in clips] if goals.oriented else None
    try:
        results = solve_clips(model, [c.skeleton for c in clips], targets, client=client, progress=not args.quiet,
                              orientations=orientations, effectors=list(goals.effectors),
                              restarts=_ik_restarts(args), velocity_from_previous=_velocity_rule(args))
    finally:
        if client is not None:
            client.close()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stems = [pathlib.Path(s.path).stem + (f"_{s.start}-{s.stop}" if s.start is not None else "") for s in specs]
    if len(set(stems)) < len(stems):  # the same file twice: number them
        stems = [f"{i:03d}_{stem}" for i, stem in enumerate(stems)]
    rows = []
    for spec, clip, r, stem in zip(specs, clips, results, stems):
        mm = args.mm_per_unit if args.mm_per_unit is not None else infer_mm_per_unit(clip.skeleton)[0]
        clip.to_bvh(out / f"{stem}_ik.bvh", r.Y)
        if args.gltf:
            clip.to_gltf(out / f"{stem}_ik.glb", r.Y, mm / 1000)
        m = test_metrics("sgplvm", r, clip, spec.label, mm, model, None, goals)
        rows.append([spec.label, m["frames"], m["hand_err_mm"]["max"], m["pose_err_deg"]["mean"],
                     m["pose_step_err_deg"]["mean"], m["ms_per_frame"]["median"], m["ms_per_frame"]["p99"],
                     m["converged_fraction"], f"{stem}_ik.bvh"]
                    + [m["effectors"][e]["err_mm"]["max"] for e in goals.effectors]
                    + [m["effectors"][e]["orientation_err_deg"]["max"] for e in goals.oriented])
    header = ["file", "frames", "hand_err_mm_max", "pose_err_deg_mean", "pose_step_err_deg_mean", "ms_median",
              "ms_p99", "converged_fraction", "solved_bvh"] + [f"{e}_err_mm_max" for e in goals.effectors] + \
        [f"{e}_orientation_err_deg_max" for e in goals.oriented]
    tmp = out / "metrics.csv.tmp"
    tmp.write_text("\n".join(",".join(str(v) if not isinstance(v, float) else f"{v:.6g}" for v in row)
                             for row in [header] + rows) + "\n")
    os.replace(tmp, out / "metrics.csv")
    print(f"solved {len(clips)} clips ({sum(len(c.Y) for c in clips)} frames) "
          f"{'on ' + args.scheduler if args.scheduler else 'on this machine'}; wrote {out}/metrics.csv and "
          f"{len(clips)} *_ik.bvh{' and *_ik.glb' if args.gltf else ''}")
    return 0


def cmd_pose(args) -> int:
    """``gplvm-ik pose``: serve the posing page for a model (or one trained here) on localhost."""
    try:
        from gplvm_ik.pose import server
    except ImportError as exc:
        raise CommandError(f"the posing server needs the optional extra: pip install 'gplvm_ik[pose]' "
                           f"({exc.name or exc} is missing)") from None
    from gplvm_ik.pose import PoseModel
    if args.model and args.train:
        raise CommandError("give --model (with --skeleton) or --train, not both")
    if args.train:
        joints = parse_joints(args.joints)
        data = subsample(PoseData.concatenate([load_spec(parse_spec(s), joints=joints) for s in args.train]),
                         args.max_train_frames)
        print(f"gplvm-ik pose: training on {len(data.Y)} frames of {len(args.train)} file(s), D = {data.Y.shape[1]}, "
              f"effectors {', '.join(data.skeleton.effectors)}", file=sys.stderr)
        model, seconds = fit_model(data, args.latent_dim, args.max_iters, args.seed, progress=True)
        print(f"gplvm-ik pose: trained in {seconds:.1f} s ({model.fit_status})", file=sys.stderr)
        skeleton, fps = data.skeleton, data.fps
    elif args.model:
        model = ScaledGPLVM.load(args.model)
        skel_path = args.skeleton or str(pathlib.Path(args.model).with_suffix(".skel"))
        if not os.path.isfile(skel_path):
            raise CommandError(f"no such file: {skel_path} (pass --skeleton)")
        skeleton, fps = Skeleton.load(skel_path), 25.0
    else:
        raise CommandError("give --model M.gplvm [--skeleton S.skel], or --train A.bvh ...")
    if args.max_ms is not None and not args.max_ms >= 0:
        raise CommandError("--max-ms must be >= 0 (milliseconds per answer)")
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"gplvm-ik pose: warning: serving on {args.host}, not only this machine: anyone who can reach "
              f"{args.host}:{args.port} can drive the solver", file=sys.stderr)
    shared = PoseModel(model, skeleton, max_ms=None if args.no_budget else args.max_ms, fps=fps)
    server.serve(shared, args.host, args.port)
    return 0


def _demo_data(args):
    if args.bvh:
        specs = [parse_spec(s) for s in args.bvh]
        loaded = [load_spec(s) for s in specs]
        if len(loaded) >= 2:
            return (PoseData.concatenate(loaded[:-1]), loaded[-1], specs[-1].label, "real motion capture",
                {"train": None, "test": None})
        data = loaded[0]
        cut = int(0.7 * len(data.Y))
        train = PoseData(Y=data.Y[:cut], skeleton=data.skeleton, fps=data.fps, trials=[(0, cut)],
                         rig=data.rig, sources=data.sources)
        test = PoseData(Y=data.Y[cut:], skeleton=data.skeleton, fps=data.fps, trials=[(0, len(data.Y) - cut)],
                        rig=data.rig, sources=data.sources)
        return train, test, f"{specs[0].label} (last 30%)", "real motion capture", {"train": None, "test": None}
    d = datasets.synthetic_catches(n_trials=args.trials + 1, seed=args.seed)
    train = PoseData(Y=d.poses.Y[: d.trials[-1][0]], skeleton=d.skeleton, fps=d.poses.fps,
                     trials=d.trials[:-1], rig=d.poses.rig, sources=d.poses.sources[:-1])
    balls = {"train": d.ball[slice(*d.trials[0])], "test": d.ball[slice(*d.trials[-1])]}
    return (train, d.poses.trial(len(d.trials) - 1), "held-out synthetic catch", "the built-in synthetic catches",
            balls)


def cmd_demo(args) -> int:
    """``gplvm-ik demo``: the paper's experiment end to end: train, solve, figures, metrics, motions, report."""
    require("matplotlib", "plots", "the demo (its figures)")  # before training, not after
    _gltf_wanted(args)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    train, test, test_label, what, balls = _demo_data(args)
    print(f"gplvm-ik demo on {what}: {len(train.trials)} training trial(s), {len(train.Y)} frames, "
          f"D = {train.Y.shape[1]}; held out: {test_label} ({len(test.Y)} frames)")
    if args.bvh:
        check_same_layout(train, test, test_label)
    mm, unit = infer_mm_per_unit(train.skeleton)
    model, seconds = fit_model(train, args.latent_dim, args.max_iters, args.seed, progress=True,
                               **_sparse_kind(args, {}))
    print(f"trained in {seconds:.1f} s: {model.fit_iterations} SCG iterations ({model.fit_status}), "
          f"L_GP = {model.objective():.6g}, alpha = {model.alpha:.4g}, beta = {model.beta:.4g}, "
          f"gamma = {model.gamma:.4g}")
    model.save(out / "model.gplvm")
    train.skeleton.save(out / "model.skel")

    train_trial = train.trial(0)
    runs = {}
    for name, data, label in [("train", train_trial, "training trial 0"), ("test", test, test_label)]:
        ours, targets = solve_test("sgplvm", model, train, data, progress=True)
        dls, _ = solve_test("dls", model, train, data)
        runs[name] = (data, label, targets[:, 0], ours, dls)  # the right hand's path [T, 3]
        for kind, Y in (("truth", data.Y), ("ik", ours.Y), ("dls", dls.Y)):
            data.to_bvh(out / f"{name}_{kind}.bvh", Y)
            if args.gltf:
                data.to_gltf(out / f"{name}_{kind}.glb", Y, mm / 1000)

    from gplvm_ik import plots
    plots.latent_space(out / "fig1_latent.png", model, train.trials,
                       solved={"IK, training trial": runs["train"][3].X, "IK, held-out test": runs["test"][3].X})
    metrics = {"data": what, "mm_per_unit": mm, "unit": unit, "train_frames": int(len(train.Y)),
               "train_seconds": seconds, "latent_dim": args.latent_dim, "results": {}}
    units = "m" if unit == "metres" else "file units"
    for fig, name in [("fig2_train_ik.png", "train"), ("fig3_test_ik.png", "test")]:
        data, label, targets, ours, dls = runs[name]
        e_ours = evaluation.pose_errors_deg(data.skeleton, ours.Y, data.Y)
        e_dls = evaluation.pose_errors_deg(data.skeleton, dls.Y, data.Y)
        plots.ik_result(out / fig, data.fps, targets, data.skeleton.effector_positions(ours.Y), e_ours,
                        f"IK on {label}", data.skeleton.effector_positions(dls.Y), e_dls, units=units)
        metrics["results"][name] = {
            "label": label,
            "sgplvm": test_metrics("sgplvm", ours, data, label, mm, model, train),
            "dls": test_metrics("dls", dls, data, label, mm),
        }
    test_data, test_label, test_targets, test_ours, test_dls = runs["test"]
    plots.pose_strip(out / "fig4_poses.png", test_data.skeleton,
                     {"truth": test_data.Y, "scaled GPLVM IK": test_ours.Y, "DLS": test_dls.Y}, test_targets,
                     title=f"Poses on {test_label}")
    _write_json(out / "metrics.json", metrics)
    views = [report.trajectory_view(label, data.skeleton, data.fps, targets,
                                    {"truth": data.Y, "scaled GPLVM IK": ours.Y, "DLS": dls.Y}, ball=balls[name])
             for name, (data, label, targets, ours, dls) in reversed(runs.items())]  # the held-out path first
    figures = [(out / "fig1_latent.png", "the learned latent space",
                "Background: the model's predictive precision (lighter = more certain). Coloured lines: the "
                "training trials; red crosses: training points; cyan and yellow: the latent paths IK chose for "
                "the training and held-out trajectories."),
               (out / "fig2_train_ik.png", "IK on a training trajectory", ""),
               (out / "fig3_test_ik.png", "IK on a held-out trajectory", ""),
               (out / "fig4_poses.png", "poses on the held-out trajectory",
                "Stick figures at evenly spaced frames: the truth, our IK and DLS, the true pose in grey behind.")]
    report.write_report(out / "report.html", metrics, what, views, figures)
    for name in ("train", "test"):
        r = metrics["results"][name]
        s, d = r["sgplvm"], r["dls"]
        print(f"{r['label']}: scaled GPLVM IK hand error max {s['hand_err_mm']['max']:.3g} mm, pose error "
              f"{s['pose_err_deg']['mean']:.3g} deg mean, latent jump ratio {s['latent_jump_ratio']:.3g}, "
              f"{s['ms_per_frame']['median']:.3g} ms/frame; DLS pose error {d['pose_err_deg']['mean']:.3g} deg")
    print(f"wrote {out}/: fig1_latent.png fig2_train_ik.png fig3_test_ik.png fig4_poses.png metrics.json model.gplvm "
          f"model.skel *_ik.bvh *_dls.bvh *_truth.bvh{' (and .glb)' if args.gltf else ''} report.html")
    return 0


def _write_json(path, obj):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


# -- the parser -----------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def _sparse_arguments(p) -> None:
    p.add_argument("--inducing", type=int, default=None, metavar="M",
                   help="a sparse model with M inducing points (for tens of thousands of frames)")
    p.add_argument("--approximation", default="vfe", choices=["vfe", "dtc", "fitc"],
                   help="the sparse likelihood with --inducing (default vfe)")


def _goal_arguments(p, orientation: bool = True) -> None:
    p.add_argument("--effectors", metavar="A,B,...", default=None,
                   help="the goals' effectors, comma-separated (default right_hand; for train: the skeleton's "
                        "effectors, default every common one it models): right_hand, left_hand, head, right_foot, "
                        "left_foot, pelvis, or a joint's name")
    p.add_argument("--joints", metavar="PRESET", default=None,
                   help="the modelled joints: upper (default: torso, head, right arm), arms (both arms), full "
                        "(arms and legs), or comma-separated joint names")
    if orientation:
        p.add_argument("--orientation", metavar="A,...", default=None,
                       help="effectors whose world orientation is a goal too (e.g. head: a headset's rotation)")


def _gltf_argument(p, what: str) -> None:
    p.add_argument("--gltf", action="store_true",
                   help=f"{what}, in metres (needs the gltf extra: pip install 'gplvm_ik[gltf]')")


def _velocity_argument(p, rule: bool = True) -> None:
    if rule:
        p.add_argument("--velocities", nargs="?", const="free", default=None, choices=["free", "fixed"],
                       help="append each pose entry's velocity (its rate at 25 Hz) to the features; IK leaves them to "
                            "the model (free, the default) or fixes them from the previous frame along a path (fixed)")
    else:
        p.add_argument("--velocities", action="store_true",
                       help="append each pose entry's velocity (its rate at 25 Hz) to the features")


def _velocity_rule_argument(p) -> None:
    p.add_argument("--velocity-rule", default=None, choices=["free", "fixed"],
                   help="for a model with velocity columns: leave them to the model or fix them from the previous "
                        "frame along a path (default: the rule gplvm-ik select scored the model with, in its "
                        ".selection.json, else free)")


def _restarts_argument(p) -> None:
    p.add_argument("--restarts", type=int, default=None, metavar="N",
                   help="IK restarts per frame (default: what gplvm-ik select chose for the model, in its "
                        ".selection.json, else 2; 0 is the paper's method)")


def _selection_arguments(p) -> None:
    p.add_argument("--kinds", metavar="A,B,...", default=None,
                   help="the model kinds to choose among (default " + ",".join(selection.KINDS) + ")")
    p.add_argument("--latent-dims", metavar="Q,...", default=None,
                   help="latent dimensions to choose among (default "
                        + ",".join(map(str, selection.LATENT_DIMS)) + ")")
    p.add_argument("--restarts", dest="restarts_grid", metavar="R,...", default=None,
                   help="IK restarts to choose among (default " + ",".join(map(str, selection.RESTARTS)) + ")")
    p.add_argument("--folds", type=int, default=None, metavar="K",
                   help="folds: by default one per training trial left out (at most "
                        f"{selection.MAX_TRIAL_FOLDS}), or {selection.BLOCK_FOLDS} contiguous blocks of frames "
                        "with fewer than three trials")
    p.add_argument("--select-iters", type=int, default=None, metavar="N",
                   help="SCG iterations of the selection's fits (default --max-iters; the winner's refit always "
                        "takes --max-iters)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local threads for the folds (default: the machine's cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run the folds on a dask.distributed scheduler (tcp://host:8786) instead")


def build_parser() -> argparse.ArgumentParser:
    """The ``gplvm-ik`` argument parser with its subcommands (the docs' command-line page is made from it)."""
    p = _Parser(prog="gplvm-ik", description="Scaled GPLVM inverse kinematics: the paper's experiment.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    demo = sub.add_parser("demo", help="train, solve a training and a held-out trajectory, write figures and a report")
    demo.add_argument("--out", default="out", help="output directory (default: out/)")
    demo.add_argument("--bvh", nargs="+", metavar="FILE", help="real mocap files (the last one is held out)")
    demo.add_argument("--trials", type=int, default=11, help="synthetic training trials (default 11)")
    demo.add_argument("--latent-dim", type=int, default=2)
    demo.add_argument("--max-iters", type=int, default=300, help="SCG iterations (default 300)")
    demo.add_argument("--seed", type=int, default=0)
    _sparse_arguments(demo)
    _gltf_argument(demo, "also write every motion as glTF 2.0 (.glb) beside its BVH")
    demo.set_defaults(func=cmd_demo)

    train = sub.add_parser("train", help="fit a model on BVH files or the synthetic catches")
    train.add_argument("--bvh", nargs="+", metavar="FILE", help="BVH files (path.bvh or path.bvh:START-END)")
    train.add_argument("--synthetic", type=int, default=11, metavar="N",
                       help="else: N synthetic catch trials (500 give about 22,000 frames)")
    train.add_argument("--out", default="model.gplvm", help="model file (the skeleton goes beside it, .skel)")
    train.add_argument("--kind", default="sgplvm", metavar="KIND",
                       help=f"the model to make, as evaluate --method names it: {', '.join(TRAIN_KINDS)} "
                            "(default sgplvm, the plain model; paper makes the same model)")
    train.add_argument("--latent-dim", type=int, default=2)
    train.add_argument("--max-iters", type=int, default=300)
    train.add_argument("--max-train-frames", type=int, default=None)
    train.add_argument("--seed", type=int, default=0)
    _goal_arguments(train, orientation=False)
    _velocity_argument(train, rule=False)
    _sparse_arguments(train)
    train.add_argument("--quiet", action="store_true")
    train.set_defaults(func=cmd_train)

    sel = sub.add_parser("select", help="choose a model by cross-validation on the training files (leave one "
                                        "trial out), refit the winner on all of them and save it")
    sel.add_argument("--train", nargs="+", required=True, metavar="FILE", help="path.bvh or path.bvh:START-END")
    sel.add_argument("--out", default="model.gplvm",
                     help="model file (the skeleton goes beside it, .skel, and the choice and table, .selection.json)")
    sel.add_argument("--max-iters", type=int, default=300, help="SCG iterations (default 300)")
    sel.add_argument("--max-train-frames", type=int, default=None, metavar="M")
    sel.add_argument("--seed", type=int, default=0)
    _goal_arguments(sel)
    _velocity_argument(sel)
    _selection_arguments(sel)
    sel.add_argument("--quiet", action="store_true")
    sel.set_defaults(func=cmd_select)

    solve = sub.add_parser("solve", help="solve IK for hand targets (CSV) or a BVH's hand path")
    solve.add_argument("--model", required=True)
    solve.add_argument("--skeleton", help="skeleton file (default: the model's .skel)")
    solve.add_argument("--targets", help="CSV, one frame per row: x, y, z per effector, then w, x, y, z per "
                                         "orientation goal")
    solve.add_argument("--bvh", help="take the goals' path (and skeleton) of this BVH file")
    _goal_arguments(solve)
    _restarts_argument(solve)
    _velocity_rule_argument(solve)
    solve.add_argument("--out", default="solved", help="output stem: writes STEM.csv and STEM.bvh")
    _gltf_argument(solve, "also write STEM.glb (glTF 2.0)")
    solve.add_argument("--quiet", action="store_true")
    solve.set_defaults(func=cmd_solve)

    batch = sub.add_parser("batch", help="solve many clips' hand paths with a model, locally or on a Dask cluster")
    batch.add_argument("--model", required=True)
    batch.add_argument("--bvh", nargs="+", required=True, metavar="FILE",
                       help="clips (path.bvh or path.bvh:START-END), each solved with its own skeleton")
    batch.add_argument("--out", required=True, metavar="DIR",
                       help="writes DIR/STEM_ik.bvh per clip and DIR/metrics.csv")
    batch.add_argument("--scheduler", metavar="ADDRESS",
                       help="a dask.distributed scheduler (tcp://host:8786); default: this machine's cores")
    batch.add_argument("--mm-per-unit", type=float, default=None, metavar="F")
    _goal_arguments(batch)
    _gltf_argument(batch, "also write DIR/STEM_ik.glb (glTF 2.0) per clip")
    _restarts_argument(batch)
    _velocity_rule_argument(batch)
    batch.add_argument("--quiet", action="store_true")
    batch.set_defaults(func=cmd_batch)

    pose = sub.add_parser("pose", help="a local page to pose a character by dragging its hands and head "
                                       "(needs gplvm_ik[pose])")
    pose.add_argument("--model", help="model file (with --skeleton, default: the model's .skel)")
    pose.add_argument("--skeleton", help="skeleton file")
    pose.add_argument("--train", nargs="+", metavar="FILE", help="instead: fit a model on these BVH files first")
    pose.add_argument("--joints", default="arms", help="with --train: upper, arms (default: both hands and the "
                                                      "head) or full (also the feet)")
    pose.add_argument("--max-train-frames", type=int, default=500, metavar="M")
    pose.add_argument("--latent-dim", type=int, default=2)
    pose.add_argument("--max-iters", type=int, default=300)
    pose.add_argument("--seed", type=int, default=0)
    pose.add_argument("--host", default="127.0.0.1",
                      help="address to bind (default 127.0.0.1: this machine only; others print a warning)")
    pose.add_argument("--port", type=int, default=8765, help="port (default 8765; 0: any free one)")
    pose.add_argument("--max-ms", type=float, default=8.0, metavar="MS",
                      help="time budget per answer (default 8 ms, within one 60 Hz display frame)")
    pose.add_argument("--no-budget", action="store_true", help="no time budget: every answer fully converged")
    pose.set_defaults(func=cmd_pose)

    ev = sub.add_parser("evaluate", help="train on some files, solve the goal paths of others (the right hand by "
                                         "default), write JSON metrics")
    ev.add_argument("--train", nargs="+", required=True, metavar="FILE", help="path.bvh or path.bvh:START-END")
    ev.add_argument("--test", nargs="+", required=True, metavar="FILE", help="path.bvh or path.bvh:START-END")
    ev.add_argument("--method", required=True,
                    help="sgplvm (the default IK), paper (restarts=0), dls (classical IK), nn (nearest training "
                         "pose then DLS), bc (back constraints), gpdm, bgpdm (balanced GPDM), bc+gpdm, lle (the "
                         "LLE topology prior), bc+lle, oracle (diagnostic: the model's best pose, found knowing "
                         "the truth), or auto (the model gplvm-ik select would choose, by cross-validation on the "
                         "training files only)")
    ev.add_argument("--latent-dim", type=int, default=2)
    ev.add_argument("--max-train-frames", type=int, default=None, metavar="M")
    ev.add_argument("--max-iters", type=int, default=300)
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--mm-per-unit", type=float, default=None, metavar="F")
    _goal_arguments(ev)
    _velocity_argument(ev)
    _sparse_arguments(ev)
    _selection_arguments(ev)
    ev.add_argument("--json", required=True, metavar="OUT")
    ev.add_argument("--plot", metavar="DIR", help="also write fig4_poses.png there: the truth, this method and DLS "
                                                 "as stick figures at evenly spaced frames of each test path")
    ev.add_argument("--quiet", action="store_true")
    ev.set_defaults(func=cmd_evaluate)
    return p


def main(argv=None) -> int:
    """Run ``gplvm-ik`` with ``argv`` (default: sys.argv[1:]); returns the exit status (2: a one-line error)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (CommandError, MissingExtraError, ValueError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"gplvm-ik {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"gplvm-ik {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
