"""``gplvm-ik select``: choose a model by cross-validation on the training
files, refit and save it; its options and the selection run, which
``evaluate --method auto`` shares."""

from __future__ import annotations

import pathlib
from typing import Optional

from gplvm_ik import selection
from gplvm_ik.cli.errors import CommandError
from gplvm_ik.cli.files import concatenate, load_specs, parse_spec
from gplvm_ik.cli.options import dask_client, parse_joints
from gplvm_ik.goals import Goals
from gplvm_ik.mocap import PoseData, subsample

# The selection's options (argparse dest -> flag), which only --method auto takes in evaluate.
SELECTION_OPTIONS = {"kinds": "--kinds", "latent_dims": "--latent-dims", "restarts_grid": "--restarts",
                      "folds": "--folds", "workers": "--workers", "scheduler": "--scheduler",
                      "select_iters": "--select-iters"}


def _int_list(text: Optional[str], option: str):
    """A comma list of whole numbers (None for None); CommandError naming ``option`` otherwise."""
    if text is None:
        return None
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise CommandError(f"{option} needs comma-separated whole numbers; got '{text}'") from None
    return values


def selection_grid(args) -> selection.Grid:
    """The grid of --kinds, --latent-dims and --restarts R,... (and --workers checked): CommandError for a
    bad one, before any work."""
    if args.workers is not None and args.workers < 1:
        raise CommandError(f"--workers must be >= 1; got {args.workers}")
    default = selection.Grid()
    kinds = tuple(k.strip() for k in args.kinds.split(",")) if args.kinds else default.kinds
    try:
        return selection.Grid(kinds, _int_list(args.latent_dims, "--latent-dims") or default.latent_dims,
                              _int_list(args.restarts_grid, "--restarts") or default.restarts)
    except ValueError as exc:
        raise CommandError(str(exc)) from None


def run_selection(args, train: PoseData, goals: Goals, grid: selection.Grid) -> selection.Selection:
    """The cross-validated choice on ``train`` alone (select and evaluate --method auto)."""
    client = dask_client(args.scheduler)
    try:
        return selection.select(train, grid, goals.effectors, goals.oriented, folds=args.folds,
                                max_iters=args.max_iters if args.select_iters is None else args.select_iters,
                                refit_iters=args.max_iters,
                                seed=args.seed, workers=args.workers, client=client, progress=not args.quiet,
                                velocity_from_previous=args.velocities == "fixed")
    finally:
        if client is not None:
            client.close()


def cmd_select(args) -> int:
    """``gplvm-ik select``: choose a model by cross-validation on the training files, refit and save it."""
    grid = selection_grid(args)
    goals = Goals.parse(args.effectors, args.orientation)
    joints = parse_joints(args.joints)
    specs = [parse_spec(s) for s in args.train]
    train = concatenate(load_specs(specs, "select", args.fps, joints=joints, effectors=goals.effectors,
                                   velocities=args.velocities is not None), specs)
    train = subsample(train, args.max_train_frames)
    sel = run_selection(args, train, goals, grid)
    json_path = sel.save(args.out)
    print(sel.format_table())
    sec = sel.seconds
    print(f"chose {sel.chosen.label} ({len(sel.folds)} folds: {', '.join(f.label for f in sel.folds)}; "
          f"selection {sec['selection_wall']:.1f} s, refit {sec['refit']:.1f} s)")
    print(f"model: {args.out}  skeleton: {pathlib.Path(args.out).with_suffix('.skel')}  selection: {json_path}")
    return 0


def add_selection_arguments(p) -> None:
    """The grid, the folds and where they run: --kinds, --latent-dims,
    --restarts R,..., --folds, --select-iters, --workers, --scheduler."""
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
                   help="run the folds on a dask.distributed scheduler (tcp://host:8786) instead (default: none, "
                        "this machine)")
