"""The ``gplvm-ik`` argument parser: its subcommands and their options
(the docs' command-line page is made from it)."""

from __future__ import annotations

import argparse
import sys

from gplvm_ik.cli.demo import cmd_demo
from gplvm_ik.cli.evaluate import cmd_evaluate, method_help
from gplvm_ik.cli.options import (add_allow_missed_argument, add_blend_arguments, add_bound_arguments,
                                  add_fps_argument,
                                  add_gltf_argument, add_goal_arguments, add_mm_per_unit_argument,
                                  add_model_argument, add_part_latent_argument, add_plant_arguments,
                                  add_quiet_argument,
                                  add_restarts_argument, add_sparse_arguments, add_training_arguments,
                                  add_velocity_argument, add_velocity_rule_argument)
from gplvm_ik.cli.pose import cmd_pose
from gplvm_ik.cli.select import add_selection_arguments, cmd_select
from gplvm_ik.cli.solve import cmd_batch, cmd_solve
from gplvm_ik.cli.train import cmd_train
from gplvm_ik.methods import TRAIN_KINDS
from gplvm_ik.missing import MISSING_PRESETS


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    """The ``gplvm-ik`` argument parser with its subcommands (the docs' command-line page is made from it)."""
    p = _Parser(prog="gplvm-ik", description="Scaled GPLVM inverse kinematics: the paper's experiment.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    demo = sub.add_parser("demo", help="train, solve a training and a held-out trajectory, write figures and a report")
    demo.add_argument("--out", default="out", metavar="DIR", help="output directory (default %(default)s)")
    demo.add_argument("--bvh", nargs="+", metavar="FILE",
                      help="real mocap files, the last one held out (default: none, the built-in synthetic catches)")
    demo.add_argument("--trials", type=int, default=11, metavar="N",
                      help="synthetic training trials (default %(default)s)")
    add_training_arguments(demo, frames=False)
    add_sparse_arguments(demo)
    add_gltf_argument(demo, "also write every motion as glTF 2.0 (.glb) beside its BVH")
    demo.set_defaults(func=cmd_demo)

    train = sub.add_parser("train", help="fit a model on BVH files or the synthetic catches")
    train.add_argument("--bvh", nargs="+", metavar="FILE",
                       help="BVH files, path.bvh, path.bvh:START-END (the file's frames, END exclusive) or "
                            "path.bvh:2s-4.5s (seconds) (default: none, the synthetic catches)")
    train.add_argument("--synthetic", type=int, default=11, metavar="N",
                       help="without --bvh: N synthetic catch trials, 500 give about 22,000 frames (default "
                            "%(default)s)")
    train.add_argument("--out", default="model.gplvm", metavar="FILE",
                       help="model file; the skeleton goes beside it, .skel (default %(default)s)")
    train.add_argument("--kind", default="sgplvm", metavar="KIND",
                       help=f"the model to make, as evaluate --method names it: {', '.join(TRAIN_KINDS)} "
                            "(default %(default)s, the plain model; paper makes the same model)")
    add_training_arguments(train)
    add_goal_arguments(train, orientation=False)
    add_velocity_argument(train, rule=False)
    add_fps_argument(train, "resample the BVH files to HZ frames per second, and say so; the model keeps the rate")
    add_sparse_arguments(train)
    add_part_latent_argument(train)
    add_quiet_argument(train)
    train.set_defaults(func=cmd_train)

    sel = sub.add_parser("select", help="choose a model by cross-validation on the training files (leave one "
                                        "trial out), refit the winner on all of them and save it")
    sel.add_argument("--train", nargs="+", required=True, metavar="FILE",
                     help="path.bvh, path.bvh:START-END (the file's frames) or path.bvh:2s-4.5s (seconds)")
    sel.add_argument("--out", default="model.gplvm", metavar="FILE",
                     help="model file; the skeleton goes beside it, .skel, and the choice and table, "
                          ".selection.json (default %(default)s)")
    add_training_arguments(sel, latent_dim=False)  # --latent-dims chooses it
    add_goal_arguments(sel)
    add_velocity_argument(sel)
    add_fps_argument(sel, "resample the BVH files to HZ frames per second, and say so; the model keeps the rate")
    add_selection_arguments(sel)
    add_quiet_argument(sel)
    sel.set_defaults(func=cmd_select)

    solve = sub.add_parser("solve", help="solve IK for hand targets (CSV) or a BVH's hand path",
                           description="Solve IK for hand targets (CSV) or a BVH's hand path. Exits 3 when a frame "
                                       "missed a hard goal (every file still written; --allow-missed: 0), 2 for bad "
                                       "input.")
    add_model_argument(solve)
    add_blend_arguments(solve)
    solve.add_argument("--skeleton", metavar="FILE", help="skeleton file (default: the model's .skel)")
    paths = solve.add_mutually_exclusive_group(required=True)
    paths.add_argument("--targets", metavar="CSV",
                       help="one frame per row: x, y, z per effector, then w, x, y, z per orientation goal; or "
                            "a header row naming the columns, in any order: right_hand_x, right_hand_y, ..., "
                            "head_qw, head_qx, ... (with one effector also x, y, z, qw, ...)")
    paths.add_argument("--bvh", metavar="FILE", help="take the goals' path (and skeleton) of this BVH file "
                                                       "(path.bvh, path.bvh:START-END or path.bvh:2s-4.5s), at "
                                                       "its own rate")
    add_goal_arguments(solve, saved_model=True)
    add_fps_argument(solve, "with --bvh: resample the file to HZ frames per second, and say so; with --targets: "
                            "the rows' rate (default there: the model's training rate); the output BVH is at it")
    add_plant_arguments(solve, "the --bvh motion", "; with --targets only first: where the first frame, "
                                                   "solved without the plant, puts them")
    add_restarts_argument(solve)
    add_bound_arguments(solve)
    add_velocity_rule_argument(solve)
    solve.add_argument("--out", default="solved", metavar="STEM",
                       help="output stem: writes STEM.csv (per frame the latent point, the pose and its status: ok "
                            "or missed), STEM.bvh and STEM.bvh.status.csv (default %(default)s)")
    add_gltf_argument(solve, "also write STEM.glb (glTF 2.0)")
    add_mm_per_unit_argument(solve)
    add_allow_missed_argument(solve)
    add_quiet_argument(solve)
    solve.set_defaults(func=cmd_solve)

    batch = sub.add_parser("batch", help="solve many clips' hand paths with a model, locally or on a Dask cluster",
                           description="Solve many clips' hand paths with a model, locally or on a Dask cluster. "
                                       "Exits 3 when a frame missed a hard goal (every file still written; "
                                       "--allow-missed: 0), 2 for bad input.")
    add_model_argument(batch)
    batch.add_argument("--bvh", nargs="+", required=True, metavar="FILE",
                       help="clips (path.bvh, path.bvh:START-END in the file's frames or path.bvh:2s-4.5s), each "
                            "solved with its own skeleton at its own rate")
    batch.add_argument("--out", required=True, metavar="DIR",
                       help="writes DIR/STEM_ik.bvh and its per-frame status DIR/STEM_ik.bvh.status.csv per clip, "
                            "and DIR/metrics.csv")
    batch.add_argument("--scheduler", metavar="ADDRESS",
                       help="a dask.distributed scheduler, tcp://host:8786 (default: none, this machine's cores)")
    add_mm_per_unit_argument(batch)
    add_goal_arguments(batch, saved_model=True)
    add_plant_arguments(batch, "each clip")
    add_fps_argument(batch, "resample every clip to HZ frames per second, and say so; each output BVH is at its "
                            "clip's rate")
    add_gltf_argument(batch, "also write DIR/STEM_ik.glb (glTF 2.0) per clip")
    add_restarts_argument(batch)
    add_bound_arguments(batch)
    add_velocity_rule_argument(batch)
    add_allow_missed_argument(batch)
    add_quiet_argument(batch)
    batch.set_defaults(func=cmd_batch)

    pose = sub.add_parser("pose", help="a local page to pose a character by dragging its hands and head "
                                       "(needs gplvm_ik[pose])")
    add_model_argument(pose, required=False)
    add_blend_arguments(pose, page=True)
    pose.add_argument("--skeleton", metavar="FILE", help="with --model: skeleton file (default: the model's .skel)")
    pose.add_argument("--train", nargs="+", metavar="FILE",
                      help="instead: fit a model on these BVH files first (default: none, give --model)")
    pose.add_argument("--joints", default="arms", help="with --train: upper, arms (both hands and the head) or "
                                                      "full (also the feet) (default %(default)s)")
    add_training_arguments(pose, max_train_frames=500)
    pose.add_argument("--host", default="127.0.0.1",
                      help="address to bind (default %(default)s: this machine only; others print a warning)")
    pose.add_argument("--port", type=int, default=8765, help="port, 0: any free one (default %(default)s)")
    pose.add_argument("--max-ms", type=float, default=8.0, metavar="MS",
                      help="time budget per answer, in ms (default %(default)s, within one 60 Hz display frame)")
    add_bound_arguments(pose)
    pose.add_argument("--no-budget", action="store_true", help="no time budget: every answer fully converged")
    pose.add_argument("--plant", metavar="A,...", default=None,
                      help="effectors pinned where the home pose has them from the start (and after Home), e.g. "
                           "left_foot,right_foot with --joints full: they stay while the other handles move "
                           "(default: none)")
    pose.set_defaults(func=cmd_pose)

    ev = sub.add_parser("evaluate", help="train on some files, solve the goal paths of others (the right hand by "
                                         "default), write JSON metrics")
    ev.add_argument("--train", nargs="+", required=True, metavar="FILE",
                    help="path.bvh, path.bvh:START-END (the file's frames) or path.bvh:2s-4.5s (seconds)")
    ev.add_argument("--test", nargs="+", required=True, metavar="FILE",
                    help="path.bvh, path.bvh:START-END (the file's frames) or path.bvh:2s-4.5s (seconds)")
    ev.add_argument("--method", required=True, help=method_help())
    add_training_arguments(ev)
    add_mm_per_unit_argument(ev)
    add_goal_arguments(ev)
    add_plant_arguments(ev, "each test file")
    add_bound_arguments(ev)
    ev.add_argument("--missing", metavar="PRESET|JOINTS", default=None,
                    help="a missing-marker task in place of the goals: these joints are missing, a preset ("
                         + ", ".join(MISSING_PRESETS) + ") or comma-separated modelled joints; every other "
                         "modelled joint's rotation and the root height are observed, and each test path is "
                         "scored on the missing joints' mean geodesic error, missing_err_deg (default: none)")
    add_velocity_argument(ev)
    add_fps_argument(ev)
    add_sparse_arguments(ev)
    add_part_latent_argument(ev)
    add_selection_arguments(ev)
    ev.add_argument("--json", required=True, metavar="OUT", help="the metrics' file (JSON), written at the end")
    ev.add_argument("--plot", metavar="DIR", help="also write fig4_poses.png there: the truth, this method and DLS "
                                                 "as stick figures at evenly spaced frames of each test path "
                                                 "(default: none)")
    add_quiet_argument(ev)
    ev.set_defaults(func=cmd_evaluate)
    return p
