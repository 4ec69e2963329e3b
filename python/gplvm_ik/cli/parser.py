"""The ``gplvm-ik`` argument parser: its subcommands and their options
(the docs' command-line page is made from it)."""

from __future__ import annotations

import argparse
import sys

from gplvm_ik.cli.demo import cmd_demo
from gplvm_ik.cli.evaluate import cmd_evaluate, method_help
from gplvm_ik.cli.options import (add_gltf_argument, add_goal_arguments, add_restarts_argument, add_sparse_arguments,
                                  add_velocity_argument, add_velocity_rule_argument)
from gplvm_ik.cli.pose import cmd_pose
from gplvm_ik.cli.select import add_selection_arguments, cmd_select
from gplvm_ik.cli.solve import cmd_batch, cmd_solve
from gplvm_ik.cli.train import cmd_train
from gplvm_ik.methods import TRAIN_KINDS


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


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
    add_sparse_arguments(demo)
    add_gltf_argument(demo, "also write every motion as glTF 2.0 (.glb) beside its BVH")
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
    add_goal_arguments(train, orientation=False)
    add_velocity_argument(train, rule=False)
    add_sparse_arguments(train)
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
    add_goal_arguments(sel)
    add_velocity_argument(sel)
    add_selection_arguments(sel)
    sel.add_argument("--quiet", action="store_true")
    sel.set_defaults(func=cmd_select)

    solve = sub.add_parser("solve", help="solve IK for hand targets (CSV) or a BVH's hand path")
    solve.add_argument("--model", required=True)
    solve.add_argument("--skeleton", help="skeleton file (default: the model's .skel)")
    solve.add_argument("--targets", help="CSV, one frame per row: x, y, z per effector, then w, x, y, z per "
                                         "orientation goal")
    solve.add_argument("--bvh", help="take the goals' path (and skeleton) of this BVH file")
    add_goal_arguments(solve)
    add_restarts_argument(solve)
    add_velocity_rule_argument(solve)
    solve.add_argument("--out", default="solved", help="output stem: writes STEM.csv and STEM.bvh")
    add_gltf_argument(solve, "also write STEM.glb (glTF 2.0)")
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
    add_goal_arguments(batch)
    add_gltf_argument(batch, "also write DIR/STEM_ik.glb (glTF 2.0) per clip")
    add_restarts_argument(batch)
    add_velocity_rule_argument(batch)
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
    ev.add_argument("--method", required=True, help=method_help())
    ev.add_argument("--latent-dim", type=int, default=2)
    ev.add_argument("--max-train-frames", type=int, default=None, metavar="M")
    ev.add_argument("--max-iters", type=int, default=300)
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--mm-per-unit", type=float, default=None, metavar="F")
    add_goal_arguments(ev)
    add_velocity_argument(ev)
    add_sparse_arguments(ev)
    add_selection_arguments(ev)
    ev.add_argument("--json", required=True, metavar="OUT")
    ev.add_argument("--plot", metavar="DIR", help="also write fig4_poses.png there: the truth, this method and DLS "
                                                 "as stick figures at evenly spaced frames of each test path")
    ev.add_argument("--quiet", action="store_true")
    ev.set_defaults(func=cmd_evaluate)
    return p
