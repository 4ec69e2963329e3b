"""``gplvm-ik evaluate``: train on some files (or choose a model by
cross-validation, ``--method auto``), solve the goal paths of others with a
method, write JSON metrics (and figures)."""

from __future__ import annotations

import pathlib
import re
import sys

from gplvm_ik import methods
from gplvm_ik._extras import require
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.cli.files import concatenate, load_specs, parse_spec, rate_warning, write_json
from gplvm_ik.cli.options import bound_options, hierarchical_kind, length_unit, parse_joints, sparse_kind
from gplvm_ik.cli.select import SELECTION_OPTIONS, run_selection, selection_grid
from gplvm_ik.evaluation import test_metrics
from gplvm_ik.frame_status import FrameStatus
from gplvm_ik.goals import Goals
from gplvm_ik.methods import fit_model, solve_test
from gplvm_ik.missing import MISSING_PRESETS, MissingJoints, solve_missing
from gplvm_ik.mocap import check_same_layout, subsample

AUTO_SUMMARY = "the model gplvm-ik select would choose, by cross-validation on the training files only"
EVALUATE_METHODS = tuple(methods.REGISTRY) + ("auto",)  # auto: the model chosen by cross-validation


def method_help() -> str:
    """``--method``'s help: every registered method with its summary, then auto."""
    named = [m.name + (f" ({m.summary})" if m.summary else "") for m in methods.REGISTRY.values()]
    return ", ".join(named) + f", or auto ({AUTO_SUMMARY})"


def cmd_evaluate(args) -> int:
    """``gplvm-ik evaluate``: train on some files, solve the hand paths of others, write JSON metrics."""
    if args.method not in EVALUATE_METHODS:
        raise CommandError(f"unknown method '{args.method}'; choose one of: {', '.join(EVALUATE_METHODS)}")
    auto = args.method == "auto"
    given = [SELECTION_OPTIONS[n] for n in SELECTION_OPTIONS if getattr(args, n) is not None]
    if given and not auto:
        raise CommandError(f"{', '.join(given)} choose among models for --method auto only")
    if auto and args.inducing is not None:
        raise CommandError("--method auto selects among dense models: --inducing does not apply")
    grid = selection_grid(args) if auto else None  # bad grids fail before any work
    missing = args.missing
    if missing is not None:
        if args.effectors is not None or args.orientation is not None:
            raise CommandError("--missing sets the goals (every observed joint's rotation and the root height): "
                               "drop --effectors and --orientation")
        if auto:
            raise CommandError("--missing scores one method at a time: --method auto chooses its model on "
                               "hand goals, give a method by name")
        if args.plant:
            raise CommandError("--missing sets the goals (every observed joint's rotation and the root height): "
                               "drop --plant")
        if not missing.strip():
            raise CommandError("--missing needs a preset (" + ", ".join(MISSING_PRESETS) + ") or joint names")
    goals = Goals.parse(args.effectors, args.orientation, args.plant, args.plant_from)
    joints = parse_joints(args.joints)
    train_specs = [parse_spec(s) for s in args.train]
    test_specs = [parse_spec(s) for s in args.test]
    if args.plot:
        require("matplotlib", "plots", "--plot")  # before training, not after
    vel = args.velocities is not None
    effectors = None if missing is not None else goals.solved_effectors  # a missing-marker task adds its own
    loaded = load_specs(train_specs + test_specs, "evaluate", args.fps, joints=joints, effectors=effectors,
                        velocities=vel)
    train = concatenate(loaded[:len(train_specs)], train_specs)
    train = subsample(train, args.max_train_frames)
    tests = list(zip(test_specs, loaded[len(train_specs):]))
    for s, data in tests:
        check_same_layout(train, data, s.label)
    task = None
    if missing is not None:  # before training: a bad preset or joint fails first
        task = MissingJoints.of(train.skeleton, missing)
        goals = task.goals
    mm, how = length_unit(args, train.skeleton)
    bounds = bound_options(args)
    if how != "given":
        print(f"gplvm-ik evaluate: assuming {mm:.6g} mm per file unit ({how[len('inferred: '):]}); pass "
              "--mm-per-unit to set it", file=sys.stderr)
    model, seconds, chosen, restarts = None, 0.0, None, None
    method, latent_dim = args.method, args.latent_dim
    if grid is not None:  # auto
        # Only the training poses go in: the choice cannot see the test files.
        chosen = run_selection(args, train, goals, grid)
        model, seconds = chosen.model, chosen.seconds["selection_wall"] + chosen.seconds["refit"]
        method, latent_dim, restarts = "sgplvm", chosen.chosen.latent_dim, chosen.chosen.restarts
        print(f"gplvm-ik evaluate: auto chose {chosen.chosen.label} (mean pose error "
              f"{chosen.score(chosen.chosen).mean:.3g} deg over {len(chosen.folds)} folds)", file=sys.stderr)
    elif methods.lookup(args.method).needs_model:
        kind = dict(methods.lookup(args.method).model_options or {})
        kind.update(sparse_kind(args, kind))
        kind.update(hierarchical_kind(args, kind, "--method"))
        model, seconds = fit_model(train, args.latent_dim, args.max_iters, args.seed, progress=not args.quiet, **kind)
    if model is not None:
        rate_warning("evaluate", model, [data.fps for _, data in tests])
    out = {"method": args.method, "latent_dim": latent_dim, "train_frames": int(len(train.Y)),
           "effectors": list(goals.effectors), "orientation_goals": list(goals.oriented),
           "planted": list(goals.planted), "plant_from": goals.plant_from if goals.planted else None,
           "joints": train.modelled_joints, "velocities": args.velocities, "root": args.root, "limits": args.limits,
           "inducing": args.inducing, "approximation": args.approximation if args.inducing else None,
           "train_seconds": float(seconds), "mm_per_unit": float(mm),
           "selection": None if chosen is None else chosen.to_dict(),
           "missing": None if task is None else {"label": task.label, "joints": list(task.missing)}, "tests": []}
    summaries = []  # per test path: which frames missed a hard goal
    for k, (spec, data) in enumerate(tests):
        if task is None:
            result, targets = solve_test(method, model, train, data, progress=not args.quiet, goals=goals,
                                         restarts=restarts, velocity_from_previous=args.velocities == "fixed",
                                         bounds=bounds)
            missing_err = None
        else:
            solved = solve_missing(method, model, train, data, task, restarts=restarts, progress=not args.quiet)
            result, targets, data, missing_err = solved.result, solved.positions, solved.test, solved.errors_deg
        metrics = test_metrics(method, result, data, spec.label, mm, model, train, goals, missing_err)
        status = FrameStatus.of(result, data.skeleton, goals.solved_effectors, targets, mm, goals.orientations(data))
        metrics["goal_status"] = status.to_dict()
        summaries.append(status.summary())
        out["tests"].append(metrics)
        if args.plot:
            path = _plot_poses(args.plot, args.method, result, train, data, targets, spec.label,
                               None if len(tests) == 1 else k, goals)
            print(f"wrote {path}")
    write_json(args.json, out)
    for t, summary in zip(out["tests"], summaries):
        shown = t["effectors"].items()
        if task is not None:  # a goal per observed joint: the worst position and the worst rotation
            shown = [max(shown, key=lambda item: item[1]["err_mm"]["max"]),
                     max(shown, key=lambda item: item[1]["orientation_err_deg"]["max"])]
        goal_errors = ", ".join(f"{n} {e['err_mm']['max']:.3g} mm" + (
            f" {e['orientation_err_deg']['max']:.3g} deg" if "orientation_err_deg" in e else "")
            for n, e in dict(shown).items())
        sliding = "".join(f", {n} sliding {e['sliding_mm']['mean']:.3g} mm/frame mean, {e['sliding_mm']['max']:.3g} "
                          "max" for n, e in t["effectors"].items() if "sliding_mm" in e)
        missed = "" if task is None else \
            f"missing joints ({task.label}) error {t['missing_err_deg']['mean']:.3g} deg mean, "
        print(f"{t['file']}: largest goal errors {goal_errors}{sliding}, {missed}pose error "
              f"{t['pose_err_deg']['mean']:.3g} "
              f"deg mean, {_latency(t['ms_per_frame'])} ({how} units); {summary}")
    return 0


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


def _latency(ms: dict) -> str:
    """A frame's time by its tail: the median, p99 and max, and the tail over the median."""
    m = ms["median"]
    ratios = f" ({ms['p99'] / m:.1f}x, {ms['max'] / m:.1f}x the median)" if m > 0 else ""
    return f"ms/frame median {m:.3g}, p99 {ms['p99']:.3g}, max {ms['max']:.3g}{ratios}"
