"""Planted feet: effectors held where they stand (the first frame's place,
or the source motion's in each frame) as hard goals of their own, in every
solver, with their sliding measured and their misses told."""

import json
import pathlib

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import PoseData, Skeleton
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
    train = subsample(gplvm_ik.load_bvh(CMU / "002_06.bvh").to_features(joints="full", effectors=effectors), 150)
    whole = gplvm_ik.load_bvh(CMU / "002_05.bvh").to_features(joints="full", effectors=effectors)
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
