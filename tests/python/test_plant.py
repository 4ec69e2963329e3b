"""Planted feet: effectors held where they stand (the first frame's place,
or the source motion's in each frame) as hard goals of their own, in every
solver, with their sliding measured and their misses told."""

import csv
import json
import pathlib

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import PoseData, Skeleton
from gplvm_ik.cli import main
from gplvm_ik.cli.errors import EXIT_MISSED
from gplvm_ik import evaluation
from gplvm_ik.evaluation import effector_steps
from gplvm_ik.frame_status import FrameStatus
from gplvm_ik.goals import Goals
from gplvm_ik.ik import TrajectoryResult
from gplvm_ik.methods import solve_test
from gplvm_ik.mocap import subsample

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
needs_cmu = pytest.mark.skipif(not (CMU / "002_05.bvh").is_file(), reason="../shared/data/cmu is not present")

REACH = ("right_hand", "left_hand", "head")
FEET = ("left_foot", "right_foot")
PLANTED = Goals(REACH, planted=FEET)
TEST_FRAMES = slice(80, 120)  # of 002_05 at 25 Hz: punches, the feet moving 10 cm at most
MM = 10.0  # the Character Creator rig is in centimetres


# -- the goals ------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("make, message", [
    (lambda: Goals(("right_hand",), planted=("left_foot", "left_foot")), "an effector is planted twice"),
    (lambda: Goals(("right_hand", "left_foot"), planted=("left_foot",)),
     "left_foot is both a goal with targets and planted"),
    (lambda: Goals(("right_hand",), planted=("left_foot",), plant_from="last"),
     "plant_from must be 'first' or 'source'; got 'last'"),
    (lambda: Goals.parse("right_hand", None, None, "source"), "it needs planted effectors"),
    (lambda: Goals.parse("right_hand", None, "left_foot,"), "empty effector name in 'left_foot,'"),
])
def test_bad_plants_are_refused_in_one_line(make, message):
    with pytest.raises(ValueError, match=message) as info:
        make()
    assert "\n" not in str(info.value)


def _line_skeleton():
    """One translated root with two effectors on it: its position is the pose's first three entries."""
    return Skeleton(["root"], [-1], np.zeros((1, 3)), effectors=[("hand", 0, [0.0, 0.0, 0.0]),
                                                                  ("foot", 0, [0.0, 0.0, 0.0])])


def _poses(points):
    return np.hstack([np.asarray(points, float), np.tile([1.0, 0.0, 0.0, 0.0], (len(points), 1))])


def test_plant_targets_are_the_first_frame_or_the_source_frame_by_frame():
    sk = _line_skeleton()
    data = PoseData(Y=_poses([[0, 0, 0], [3, 4, 0], [3, 4, 0], [3, 4, 12]]), skeleton=sk, fps=25.0,
                    trials=[(0, 4)])
    first = Goals(("hand",), planted=("foot",)).targets(data)
    assert first.shape == (4, 2, 3)
    np.testing.assert_array_equal(first[:, 0], data.Y[:, :3])        # the goal's own path
    np.testing.assert_array_equal(first[:, 1], np.zeros((4, 3)))      # the foot where frame 0 has it
    source = Goals(("hand",), planted=("foot",), plant_from="source").targets(data)
    np.testing.assert_array_equal(source[:, 1], data.Y[:, :3])
    goals = Goals(("hand",), planted=("foot",))
    np.testing.assert_array_equal(goals.with_plant(np.ones((4, 3)), [[7.0, 8.0, 9.0]])[:, 1], [[7, 8, 9]] * 4)
    with pytest.raises(ValueError, match=r"the plant must be \[1, 3\] or \[4, 1, 3\]"):
        goals.with_plant(np.ones((4, 3)), np.zeros((2, 3)))
    assert goals.solved_effectors == ("hand", "foot") and goals.columns == ("hand_x", "hand_y", "hand_z")


def test_sliding_against_a_hand_computed_reference():
    """The foot at (0,0,0), (3,4,0), (3,4,0), (3,4,12) cm: steps of 5, 0 and 12 cm."""
    sk = _line_skeleton()
    Y = _poses([[0, 0, 0], [3, 4, 0], [3, 4, 0], [3, 4, 12]])
    np.testing.assert_allclose(effector_steps(sk, Y, "foot"), [5.0, 0.0, 12.0])
    assert effector_steps(sk, Y[:1], "foot").shape == (0,)
    data = PoseData(Y=Y, skeleton=sk, fps=25.0, trials=[(0, 4)])
    T = len(Y)
    result = TrajectoryResult(X=np.zeros((T, 0)), Y=Y, errors=np.zeros(T), statuses=["converged"] * T,
                              iterations=np.ones(T, int), objectives=np.zeros(T), ms_per_frame=np.ones(T))
    m = evaluation.test_metrics("dls", result, data, "line", MM, goals=Goals(("hand",), planted=("foot",)))
    foot = m["effectors"]["foot"]
    assert foot["planted"] == "first"
    assert foot["sliding_mm"] == pytest.approx({"mean": (50 + 0 + 120) / 3, "max": 120.0})
    assert foot["err_mm"] == pytest.approx({"mean": (0 + 50 + 50 + 130) / 4, "max": 130.0})  # from (0, 0, 0)
    assert "sliding_mm" not in m["effectors"]["hand"]


def test_frame_status_covers_the_planted_goals():
    """A foot off its plant is a goal error like a hand's: the status names it."""
    sk = _line_skeleton()
    Y = _poses([[0, 0, 0], [0, 0, 0.5]])
    data = PoseData(Y=Y, skeleton=sk, fps=25.0, trials=[(0, 2)])
    goals = Goals(("hand",), planted=("foot",))
    targets = goals.targets(data)
    targets[1, 0] = Y[1, :3]  # the hand met; the foot 0.5 cm from where it stood
    result = TrajectoryResult(X=np.zeros((2, 0)), Y=Y, errors=np.zeros(2), statuses=["converged", "infeasible"],
                              iterations=np.ones(2, int), objectives=np.zeros(2), ms_per_frame=np.ones(2))
    status = FrameStatus.of(result, sk, goals.solved_effectors, targets, MM)
    assert status.goal_effector[1] == "foot" and status.goal_err_mm[1] == pytest.approx(5.0)
    assert status.summary() == "1 of 2 frames missed a hard goal (frame 1); the worst by 5 mm (foot, frame 1)"


# -- on a rig trial -------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rig():
    """(model, train, test): a model of 150 frames of 002_06 (bend over, scoop, reach) with the legs
    modelled, and 40 frames of the unseen trial 002_05 (punches), the effectors hands, head and feet."""
    if not (CMU / "002_05.bvh").is_file():
        pytest.skip("../shared/data/cmu is not present")
    effectors = list(REACH + FEET)
    train = subsample(gplvm_ik.load_bvh(CMU / "002_06.bvh").to_features(25.0, joints="full", effectors=effectors), 150)
    whole = gplvm_ik.load_bvh(CMU / "002_05.bvh").to_features(25.0, joints="full", effectors=effectors)
    Y = whole.Y[TEST_FRAMES]
    test = PoseData(Y=Y, skeleton=whole.skeleton, fps=whole.fps, trials=[(0, len(Y))])
    model = gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=100, seed=0)
    return model, train, test


def _feet(test, Y):
    return np.stack([test.skeleton.effector_positions(Y, f) for f in FEET], axis=1)  # [T, 2, 3]


@needs_cmu
@pytest.mark.parametrize("method", ["sgplvm", "nn", "dls"])
def test_every_solver_keeps_planted_feet_within_a_millimetre(rig, method):
    model, train, test = rig
    planted, _ = solve_test(method, model, train, test, goals=PLANTED)
    free, _ = solve_test(method, model, train, test, goals=Goals(REACH))
    stand = _feet(test, test.Y[:1])  # where the first frame has them, computed here, not by Goals
    drift = np.linalg.norm(_feet(test, planted.Y) - stand, axis=2) * MM
    assert drift.max() < 1.0, (method, drift.max())
    assert planted.converged_fraction == 1.0
    for e in REACH:  # the hands and head still reach their targets
        err = np.linalg.norm(test.skeleton.effector_positions(planted.Y, e)
                             - test.skeleton.effector_positions(test.Y, e), axis=1) * MM
        assert err.max() < 1.0, (method, e, err.max())
    # Without the plant the same solver lets the feet wander: the test above would fail if planting were ignored.
    assert (np.linalg.norm(_feet(test, free.Y) - stand, axis=2) * MM).max() > 20.0


@needs_cmu
def test_feet_planted_from_the_source_follow_it(rig):
    model, train, test = rig
    r, targets = solve_test("sgplvm", model, train, test, goals=Goals(REACH, planted=FEET, plant_from="source"))
    np.testing.assert_array_equal(targets[:, 3:], _feet(test, test.Y))
    assert (np.linalg.norm(_feet(test, r.Y) - _feet(test, test.Y), axis=2) * MM).max() < 1.0


# -- the command line -----------------------------------------------------------------------------------------------

def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@needs_cmu
def test_evaluate_reports_sliding_and_the_planted_goals(tmp_path, capsys):
    out = tmp_path / "e.json"
    assert main(["evaluate", "--train", str(CMU / "002_05.bvh:0-100"), "--test", str(CMU / "002_06.bvh:100-120"),
                 "--method", "dls", "--joints", "full", "--effectors", ",".join(REACH), "--plant", ",".join(FEET),
                 "--json", str(out), "--quiet"]) == 0
    report = json.loads(out.read_text())
    assert report["planted"] == list(FEET) and report["plant_from"] == "first"
    test = report["tests"][0]
    for foot in FEET:
        assert test["effectors"][foot]["planted"] == "first"
        assert test["effectors"][foot]["sliding_mm"]["max"] < 1e-3 and test["effectors"][foot]["err_mm"]["max"] < 1e-3
    assert test["goal_status"]["missed"] == 0
    printed = capsys.readouterr().out
    assert "left_foot sliding " in printed and "right_foot sliding " in printed and "mm/frame mean" in printed


@needs_cmu
@pytest.mark.parametrize("args, message", [
    (["--plant", "left_fot"], "unknown effector 'left_fot'"),
    (["--plant", "left_foot,right_hand"], "right_hand is both a goal with targets and planted"),
    (["--plant-from", "source"], "it needs planted effectors (--plant)"),
])
def test_evaluate_refuses_bad_plants_in_one_line(tmp_path, capsys, args, message):
    out = tmp_path / "e.json"
    assert main(["evaluate", "--train", str(CMU / "002_05.bvh:0-100"), "--test", str(CMU / "002_06.bvh:100-120"),
                 "--method", "dls", "--joints", "full", "--effectors", ",".join(REACH), "--json", str(out),
                 "--quiet"] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not out.exists()


@pytest.fixture(scope="module")
def rig_model(tmp_path_factory):
    """A model saved by gplvm-ik train on 100 frames of 002_05 with the legs modelled."""
    if not (CMU / "002_05.bvh").is_file():
        pytest.skip("../shared/data/cmu is not present")
    path = tmp_path_factory.mktemp("rig") / "m.gplvm"
    assert main(["train", "--bvh", str(CMU / "002_05.bvh:0-100"), "--joints", "full", "--max-iters", "60",
                 "--out", str(path), "--quiet"]) == 0
    return path


def _shifted_targets(skeleton, Y, by_cm):
    """Hands and head of poses Y [T, 3, 3], all moved ``by_cm`` sideways (x) from the third frame on: a step."""
    t = np.stack([skeleton.effector_positions(Y, e) for e in REACH], axis=1)
    t[2:, :, 0] += by_cm
    return t


@needs_cmu
def test_solve_exits_3_when_planted_feet_cannot_stay_and_0_without_the_plant(rig_model, tmp_path, capsys):
    """Hands and head 80 cm sideways: the free body steps there (the root
    moves); with both feet planted it cannot, and those frames are missed,
    the status naming the goal farthest off. Fails if the plant were ignored."""
    skeleton = Skeleton.load(rig_model.with_suffix(".skel"))
    Y = gplvm_ik.load_bvh(CMU / "002_05.bvh").to_features(25.0, joints="full").Y[40:46]
    t = _shifted_targets(skeleton, Y, 80.0)
    header = ",".join(f"{e}_{c}" for e in REACH for c in "xyz")
    np.savetxt(tmp_path / "t.csv", t.reshape(len(t), -1), delimiter=",", header=header, comments="")
    base = ["solve", "--model", str(rig_model), "--targets", str(tmp_path / "t.csv"), "--effectors", ",".join(REACH),
            "--quiet"]
    assert main(base + ["--out", str(tmp_path / "free")]) == 0
    capsys.readouterr()
    assert main(base + ["--plant", ",".join(FEET), "--out", str(tmp_path / "planted")]) == EXIT_MISSED
    printed = capsys.readouterr()
    assert "planted left_foot, right_foot where the first frame has them" in printed.out
    assert "4 of 6 frames missed a hard goal (frames 2-5)" in printed.out
    side = _rows(tmp_path / "planted.bvh.status.csv")
    assert [row["status"] for row in side] == ["ok"] * 2 + ["missed"] * 4
    assert {row["goal_effector"] for row in side[2:]} <= set(REACH + FEET)
    # The feet stood where the first frame, solved without the plant, put them, in the frames that met the goals.
    solved = np.loadtxt(tmp_path / "planted.csv", delimiter=",", skiprows=1, usecols=range(2, 2 + skeleton.feature_dim))
    feet = np.stack([skeleton.effector_positions(solved, f) for f in FEET], axis=1)
    assert (np.linalg.norm(feet[1] - feet[0], axis=1) * MM).max() < 1e-3
    free = np.loadtxt(tmp_path / "free.csv", delimiter=",", skiprows=1, usecols=range(2, 2 + skeleton.feature_dim))
    free_feet = np.stack([skeleton.effector_positions(free, f) for f in FEET], axis=1)
    assert (np.linalg.norm(free_feet[-1] - free_feet[0], axis=1) * MM).min() > 300  # the free body stepped


@needs_cmu
def test_solve_refuses_a_source_plant_without_a_source(rig_model, tmp_path, capsys):
    np.savetxt(tmp_path / "t.csv", np.zeros((2, 9)), delimiter=",")
    assert main(["solve", "--model", str(rig_model), "--targets", str(tmp_path / "t.csv"), "--effectors",
                 ",".join(REACH), "--plant", ",".join(FEET), "--plant-from", "source", "--out", str(tmp_path / "s"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--plant-from source needs the source motion: give --bvh" in err
    assert not list(tmp_path.glob("s*"))


@needs_cmu
def test_batch_plants_the_feet_of_every_clip(rig_model, tmp_path):
    assert main(["batch", "--model", str(rig_model), "--bvh", str(CMU / "002_06.bvh:100-115"), "--joints", "full",
                 "--effectors", ",".join(REACH), "--plant", ",".join(FEET), "--out", str(tmp_path / "b"),
                 "--allow-missed", "--quiet"]) == 0
    row = _rows(tmp_path / "b" / "metrics.csv")[0]
    for foot in FEET:
        assert float(row[f"{foot}_sliding_mm_max"]) < 1e-3 and float(row[f"{foot}_err_mm_max"]) < 1e-3


# -- the posing page ------------------------------------------------------------------------------------------------

@needs_cmu
def test_the_posing_session_keeps_planted_feet_while_a_hand_is_dragged(rig):
    from gplvm_ik.pose import PoseModel, PoseSession
    model, _, test = rig
    with pytest.raises(ValueError, match="cannot plant left_fot: the skeleton's effectors are"):
        PoseModel(model, test.skeleton, planted=["left_fot"])
    shared = PoseModel(model, test.skeleton, planted=FEET)
    assert shared.init_message()["planted"] == list(FEET)
    session = PoseSession(shared)
    stand = _feet(test, shared.home_y[None, :])[0]
    hand = test.skeleton.effector_positions(shared.home_y, "right_hand")
    replies = []
    for i in range(5):
        session.handle(json.dumps({"type": "drag", "effector": "right_hand",
                                   "target": (hand + [0.0, 4.0 * i, 6.0 * i]).tolist(), "seq": i}))
        replies.append(session.run(session.take()))
    for reply in replies:
        assert set(FEET) <= set(reply["solved"]["effectors"])
        feet = np.array([reply["effector_positions"][f] for f in FEET])
        assert (np.linalg.norm(feet - stand, axis=1) * MM).max() < 1.0
    session.handle(json.dumps({"type": "home", "seq": 9}))
    assert set(FEET) <= session.pinned


@needs_cmu
@pytest.mark.parametrize("command, message", [
    (["solve", "--targets", "T.csv", "--effectors", ",".join(REACH), "--plant", "left_fot", "--out", "S"],
     "has no effector left_fot; its effectors are: "),
    (["pose", "--plant", "left_foot,left_fot"], "--plant: cannot plant left_fot: the skeleton's effectors are "),
    (["pose", "--plant", "left_foot,"], "--plant: empty effector name in 'left_foot,'"),
])
def test_solve_and_pose_refuse_unknown_plants_in_one_line(rig_model, tmp_path, capsys, command, message):
    if command[0] == "pose":
        pytest.importorskip("aiohttp")  # gplvm-ik pose needs the pose extra
    np.savetxt(tmp_path / "T.csv", np.zeros((2, 9)), delimiter=",")
    command = [str(tmp_path / c) if c in ("T.csv", "S") else c for c in command]
    assert main(command + ["--model", str(rig_model)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not list(tmp_path.glob("S*"))
