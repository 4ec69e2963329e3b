"""Failures are told: every frame's status (ok or missed: a hard goal out
of reach) in what solve, batch and evaluate write, a summary line, and exit
3 from solve and batch when a frame missed (--allow-missed: 0)."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import solved_csv
import gplvm_ik
from gplvm_ik import Skeleton, load_bvh
from gplvm_ik.cli import main
from gplvm_ik.cli.errors import EXIT_MISSED
from gplvm_ik.frame_status import FrameStatus, frame_ranges

UNREACHABLE = (2, 3)  # frames whose hand target is 4 m up (the catches are in metres)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def targets_csv(catch_model_file, catch_files, tmp_path):
    """Six hand targets along a held-out catch, frames 2 and 3 4 m above the floor."""
    skeleton = Skeleton.load(catch_model_file.with_suffix(".skel"))
    t = skeleton.effector_positions(load_bvh(catch_files[3]).to_features().Y[:6], "right_hand")
    t[2], t[3] = [0.0, 4.0, 0.3], [0.1, 4.2, 0.3]
    np.savetxt(tmp_path / "t.csv", t, delimiter=",")
    return tmp_path / "t.csv", t


def test_an_unreachable_target_exits_3_and_its_frames_are_marked_missed(catch_model_file, targets_csv, tmp_path):
    path, t = targets_csv
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "solve", "--model", str(catch_model_file), "--targets",
                        str(path), "--out", str(tmp_path / "s"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == EXIT_MISSED == 3, r.stderr
    assert r.stderr.count("\n") == 1 and "2 frames missed a hard goal" in r.stderr and "exit 3" in r.stderr
    table, status = solved_csv.read(tmp_path / "s.csv")
    want = ["missed" if i in UNREACHABLE else "ok" for i in range(6)]
    assert status["status"] == want
    assert [s == "infeasible" for s in status["solver_status"]] == [w == "missed" for w in want]
    # The goal error is the solved hand's distance to its target, in mm (the files are in metres).
    hand = Skeleton.load(catch_model_file.with_suffix(".skel")).effector_positions(table[:, 2:], "right_hand")
    err_mm = np.linalg.norm(hand - t, axis=1) * 1000
    np.testing.assert_allclose([float(v) for v in status["goal_err_mm"]], err_mm, rtol=1e-12, atol=1e-9)
    assert err_mm[list(UNREACHABLE)].min() > 1000 and np.delete(err_mm, UNREACHABLE).max() < 1e-3
    # The BVH's sidecar says the same, frame by frame.
    side = _rows(tmp_path / "s.bvh.status.csv")
    assert [int(row["frame"]) for row in side] == list(range(6)) and [row["status"] for row in side] == want
    worst = int(np.argmax(err_mm))
    assert (f"2 of 6 frames missed a hard goal (frames 2-3); the worst by {err_mm[worst]:.4g} mm (right_hand, "
            f"frame {worst})") in r.stdout


def test_allow_missed_exits_0_and_still_tells(catch_model_file, targets_csv, tmp_path, capsys):
    path, _ = targets_csv
    assert main(["solve", "--model", str(catch_model_file), "--targets", str(path), "--out", str(tmp_path / "s"),
                 "--quiet", "--allow-missed"]) == 0
    out = capsys.readouterr()
    assert "2 of 6 frames missed a hard goal" in out.out and out.err == ""
    assert solved_csv.read(tmp_path / "s.csv")[1]["status"].count("missed") == 2


def test_a_bad_length_unit_is_bad_input_and_writes_nothing(catch_model_file, targets_csv, catch_files, tmp_path,
                                                           capsys):
    for command in (["solve", "--targets", str(targets_csv[0]), "--out", str(tmp_path / "s")],
                    ["batch", "--bvh", str(catch_files[3]), "--out", str(tmp_path / "b")]):
        assert main(command + ["--model", str(catch_model_file), "--mm-per-unit", "0", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--mm-per-unit must be > 0; got 0" in err, err
    assert not list(tmp_path.glob("s*")) and not list(tmp_path.glob("b/*"))


def test_reachable_targets_exit_0_with_every_frame_ok(catch_model_file, catch_files, tmp_path, capsys):
    assert main(["solve", "--model", str(catch_model_file), "--bvh", str(catch_files[3]), "--out",
                 str(tmp_path / "s"), "--quiet"]) == 0
    frames = len(load_bvh(catch_files[3]).to_features().Y)
    assert f"all {frames} frames met their hard goals" in capsys.readouterr().out
    assert set(solved_csv.read(tmp_path / "s.csv")[1]["status"]) == {"ok"}
    assert {row["status"] for row in _rows(tmp_path / "s.bvh.status.csv")} == {"ok"}


def test_orientation_goals_get_their_own_columns(catch_model_file, catch_files, tmp_path):
    assert main(["solve", "--model", str(catch_model_file), "--bvh", str(catch_files[3]), "--effectors",
                 "right_hand,head", "--orientation", "head", "--out", str(tmp_path / "s"), "--quiet"]) == 0
    side = _rows(tmp_path / "s.bvh.status.csv")
    assert list(side[0]) == ["frame", "status", "solver_status", "goal_err_mm", "goal_effector",
                             "orientation_err_deg", "orientation_effector"]
    assert {row["orientation_effector"] for row in side} == {"head"}
    assert max(float(row["orientation_err_deg"]) for row in side) < 1e-3


def _raised(src, dst, frames, by):
    """A copy of BVH ``src`` with the root raised by ``by`` (its Yposition) in ``frames``."""
    lines = src.read_text().splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("Frame Time")) + 1
    for k in frames:
        values = lines[start + k].split()
        values[1] = repr(float(values[1]) + by)
        lines[start + k] = " ".join(values)
    dst.write_text("\n".join(lines) + "\n")
    return dst


def test_batch_tells_which_clips_and_frames_missed(catch_model_file, catch_files, tmp_path, capsys):
    high = _raised(catch_files[3], tmp_path / "high.bvh", range(10, 15), 3.0)  # the hand path 3 m up there
    args = ["batch", "--model", str(catch_model_file), "--bvh", str(catch_files[2]), str(high), "--quiet"]
    assert main(args + ["--out", str(tmp_path / "b")]) == EXIT_MISSED
    out = capsys.readouterr()
    assert "high.bvh: 5 of 43 frames missed a hard goal (frames 10-14)" in out.out
    assert "1 of 2 clips missed a hard goal (5 frames)" in out.out and "exit 3" in out.err
    metrics = {row["file"]: row for row in _rows(tmp_path / "b" / "metrics.csv")}
    assert metrics["high.bvh"]["missed_frames"] == "5" and metrics["high.bvh"]["worst_miss_effector"] == "right_hand"
    assert float(metrics["high.bvh"]["worst_miss_mm"]) > 1000
    assert metrics["catch2.bvh"]["missed_frames"] == "0" and metrics["catch2.bvh"]["worst_miss_mm"] == ""
    side = _rows(tmp_path / "b" / metrics["high.bvh"]["status_csv"])
    assert [int(row["frame"]) for row in side if row["status"] == "missed"] == list(range(10, 15))
    assert {row["status"] for row in _rows(tmp_path / "b" / "catch2_ik.bvh.status.csv")} == {"ok"}
    assert main(args + ["--out", str(tmp_path / "b2"), "--allow-missed"]) == 0
    assert "1 of 2 clips missed a hard goal" in capsys.readouterr().out


def test_evaluate_keeps_exit_0_and_writes_the_missed_frames(catch_files, tmp_path, capsys):
    high = _raised(catch_files[3], tmp_path / "high.bvh", [4, 5, 9], 3.0)
    assert main(["evaluate", "--train", *map(str, catch_files[:3]), "--test", str(high), "--method", "sgplvm",
                 "--max-iters", "30", "--json", str(tmp_path / "e.json"), "--quiet"]) == 0  # misses are results
    status = json.loads((tmp_path / "e.json").read_text())["tests"][0]["goal_status"]
    assert status["missed"] == 3 and status["missed_frames"] == [4, 5, 9]
    assert status["worst_miss"]["effector"] == "right_hand" and status["worst_miss"]["frame"] in (4, 5, 9)
    assert "3 of 43 frames missed a hard goal (frames 4-5, 9)" in capsys.readouterr().out


def test_soft_goals_are_not_hard_goals(catch_model_file, catch_files):
    model = gplvm_ik.ScaledGPLVM.load(catch_model_file)
    skeleton = Skeleton.load(catch_model_file.with_suffix(".skel"))
    Y = load_bvh(catch_files[3]).to_features().Y[:3]
    t = np.stack([skeleton.effector_positions(Y, "right_hand"), skeleton.effector_positions(Y, "head")], axis=1)
    t[:, 1] += [0.0, 3.0, 0.0]  # the head 3 m up: out of reach
    weights = [0.0, 1.0]  # and soft
    result = gplvm_ik.IKSolver(model, skeleton, ["right_hand", "head"], weights=weights).solve_trajectory(t)
    soft = FrameStatus.of(result, skeleton, ["right_hand", "head"], t, 1000.0, weights=weights)
    assert not soft.missed.any() and soft.summary() == "all 3 frames met their hard goals"
    assert soft.goal_effector == ["right_hand"] * 3 and soft.goal_err_mm.max() < 1e-3
    # Made hard, the same goal is missed on every frame, on the head.
    result = gplvm_ik.IKSolver(model, skeleton, ["right_hand", "head"]).solve_trajectory(t)
    hard = FrameStatus.of(result, skeleton, ["right_hand", "head"], t, 1000.0)
    assert hard.missed.all() and hard.goal_effector == ["head"] * 3 and hard.goal_err_mm.min() > 1000
    assert hard.to_dict()["missed_frames"] == [0, 1, 2] and hard.worst_miss()["effector"] == "head"


def test_frame_ranges():
    assert frame_ranges([3, 4, 5, 9, 11, 12]) == "3-5, 9, 11-12"
    assert frame_ranges(range(0, 20, 2), most=3) == "0, 2, 4 and 7 more ranges"
