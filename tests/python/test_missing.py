"""Missing markers as a task (gplvm_ik.missing): the presets on every rig the
loader knows, bad names, what each method fills in (the lookup's pose, home,
the mean pose), and the learned prior on synthetic data where the missing
joint follows from the observed ones."""

import json
import subprocess
import sys

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets, methods
from gplvm_ik.missing import MISSING_PRESETS, MissingJoints, solve_missing
from gplvm_ik.mocap import PoseData, home_pose, mean_pose
from rig_fixtures import RIG_NAMES, ROLE_ORDER, bvh_text, full_body

# The roles (rig_fixtures.FULL_BODY) each preset leaves missing on a whole body.
PRESET_ROLES = {
    "right_leg": {"r_thigh", "r_shin", "r_foot"},
    "left_leg": {"l_thigh", "l_shin", "l_foot"},
    "legs": {"r_thigh", "r_shin", "r_foot", "l_thigh", "l_shin", "l_foot"},
    "right_arm": {"r_clavicle", "r_upper_arm", "r_forearm", "r_wrist"},
    "left_arm": {"l_clavicle", "l_upper_arm", "l_forearm", "l_wrist"},
    "arms": {"r_clavicle", "r_upper_arm", "r_forearm", "r_wrist", "l_clavicle", "l_upper_arm", "l_forearm",
             "l_wrist"},
    "head": {"neck", "head"},
    "upper": {"spine", "chest", "neck", "head", "r_clavicle", "r_upper_arm", "r_forearm", "r_wrist", "l_clavicle",
              "l_upper_arm", "l_forearm", "l_wrist"},
}


@pytest.fixture(scope="module")
def split():
    """Synthetic catches split by trial: six to train on, two unseen, and a
    model of the six."""
    d = datasets.synthetic_catches(n_trials=8, seed=3).poses
    train = PoseData.concatenate([d.trial(i) for i in range(6)])
    test = PoseData.concatenate([d.trial(i) for i in range(6, 8)])
    return train, test, gplvm_ik.ScaledGPLVM(2).fit(train, max_iters=100, seed=0)


def whole_body(tmp_path, rig):
    path = tmp_path / f"{rig}.bvh"
    path.write_text(bvh_text(full_body(RIG_NAMES[rig]), frames=6))
    return gplvm_ik.load_bvh(path).to_features(joints="full")


@pytest.mark.parametrize("rig", sorted(RIG_NAMES))
def test_presets_leave_a_limbs_own_joints_missing_on_every_rig(tmp_path, rig):
    data = whole_body(tmp_path, rig)
    name_of = dict(zip(ROLE_ORDER, RIG_NAMES[rig]))
    for preset, roles in PRESET_ROLES.items():
        task = MissingJoints.of(data.skeleton, preset)
        assert set(task.missing) == {name_of[r] for r in roles}, preset
        assert task.observed[0] == name_of["root"] and not set(task.observed) & set(task.missing)
        assert set(task.observed) | set(task.missing) == set(data.modelled_joints)
        assert task.label == preset and task.effectors == task.observed
    assert set(PRESET_ROLES) == set(MISSING_PRESETS)
    # Joint names, as a list or one comma-separated string.
    two = [name_of["r_forearm"], name_of["r_wrist"]]
    assert MissingJoints.of(data.skeleton, ",".join(two)).missing == tuple(two)
    assert MissingJoints.of(data.skeleton, two[::-1]).missing == tuple(two)  # pose order


def test_bad_presets_and_joints_are_refused_in_one_line(tmp_path, split):
    data = whole_body(tmp_path, "cmu_bvh")
    cases = [("right_lge", "unknown missing joint or preset 'right_lge': did you mean 'right_leg'"),
             ("RightArm,Nose", "unknown missing joint or preset 'Nose'"),
             ("Hips", "the root 'Hips' cannot be missing"),
             ("RightToeBase", "joint 'RightToeBase' is not modelled"),
             ("RightArm,RightArm", "named twice"),
             ("", "missing must be a preset"),
             ("RightArm,,Head", "missing must be a preset")]
    for spec, message in cases:
        with pytest.raises(ValueError, match=message) as e:
            MissingJoints.of(data.skeleton, spec)
        assert "\n" not in str(e.value)
    upper_only = split[0].skeleton  # the synthetic catcher: torso, neck, right arm
    with pytest.raises(ValueError, match="needs the right leg, which the model does not model") as e:
        MissingJoints.of(upper_only, "right_leg")
    assert "\n" not in str(e.value)


def test_the_learned_prior_fills_in_a_joint_the_observed_ones_determine(split):
    """In the synthetic catches every joint moves along one minimum-jerk path
    between home and the catch posture, so the elbow follows from the
    shoulder and the wrist: on unseen trials the model must put it far
    nearer the truth than the mean training pose or home, and meet every
    observed joint's rotation and the root height."""
    train, test, model = split
    scores = {m: solve_missing(m, model if methods.lookup(m).needs_model else None, train, test, "right_forearm")
              for m in ("sgplvm", "mean", "dls", "nn", "oracle")}
    learned = scores["sgplvm"].mean_deg
    assert learned < 0.5 * scores["mean"].mean_deg and learned < 0.5 * scores["dls"].mean_deg, \
        {m: s.mean_deg for m, s in scores.items()}
    for m, s in scores.items():
        assert s.errors_deg.shape == (len(test.Y),) and np.all(np.isfinite(s.errors_deg))
        assert not np.any(s.result.missed), m
        sk = s.test.skeleton
        for joint in s.task.observed:  # observed joints: their capture's rotation, met
            q, q_true = sk.effector_orientations(s.result.Y, joint), sk.effector_orientations(test.Y, joint)
            assert np.min(np.abs(np.sum(q * q_true, axis=1))) > 1 - 1e-8, (m, joint)
        root = s.task.observed[0]
        np.testing.assert_allclose(sk.effector_positions(s.result.Y, root), sk.effector_positions(test.Y, root),
                                   atol=1e-6)


def test_baselines_leave_a_missing_leaf_where_their_start_has_it(split):
    """The wrist moves no observed joint, so DLS keeps it at its start: home
    for dls, the mean training pose for mean, and for nn the training pose
    whose observed joints lie nearest the capture's (a brute-force lookup)."""
    train, test, _ = split
    task = MissingJoints.of(train.skeleton, "right_hand")
    sk = task.skeleton(train.skeleton)
    s = sk.core.rotation_slot(sk.joint_index("right_hand"))

    def wrist(Y):
        q = np.atleast_2d(Y)[:, s:s + 4]
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    def same(a, b):
        assert np.min(np.abs(np.sum(wrist(a) * wrist(b), axis=1))) > 1 - 1e-6

    same(solve_missing("dls", None, train, test, task).result.Y, home_pose(train))
    same(solve_missing("mean", None, train, test, task).result.Y, mean_pose(train))
    points = lambda Y: np.hstack([sk.effector_positions(Y, e) for e in task.effectors])  # noqa: E731
    d2 = ((points(test.Y)[:, None, :] - points(train.Y)[None, :, :]) ** 2).sum(-1)
    same(solve_missing("nn", None, train, test, task).result.Y, train.Y[np.argmin(d2, axis=1)])


def test_solve_missing_needs_a_model_for_a_learned_method(split):
    train, test, _ = split
    with pytest.raises(ValueError, match="method sgplvm needs a fitted model"):
        solve_missing("sgplvm", None, train, test, "right_forearm")
    with pytest.raises(ValueError, match="unknown method 'magic'"):
        solve_missing("magic", None, train, test, "right_forearm")


def run(*args):
    return subprocess.run([sys.executable, "-m", "gplvm_ik", *map(str, args)], capture_output=True, text=True)


@pytest.mark.parametrize("method", ["sgplvm", "nn", "mean"])
def test_evaluate_missing_writes_the_missing_joints_error(catch_files, tmp_path, method):
    out = tmp_path / "m.json"
    r = run("evaluate", "--train", *catch_files[:3], "--test", catch_files[3], "--method", method, "--max-iters", "40",
            "--missing", "right_forearm,right_hand", "--json", out, "--quiet")
    assert r.returncode == 0, r.stderr
    result = json.loads(out.read_text())
    assert result["missing"] == {"label": "right_forearm,right_hand", "joints": ["right_forearm", "right_hand"]}
    modelled = gplvm_ik.load_bvh(catch_files[3]).to_features().modelled_joints
    assert result["effectors"] == [j for j in modelled if j not in ("right_forearm", "right_hand")]
    assert result["orientation_goals"] == result["effectors"]
    t = result["tests"][0]
    assert set(t["missing_err_deg"]) == {"mean", "max"}
    assert 0 < t["missing_err_deg"]["mean"] <= t["missing_err_deg"]["max"] < 180
    # The observed joints are met, so all of the pose error is the missing joints' (2 of them).
    share = 2 / len(modelled)
    assert t["pose_err_deg"]["mean"] == pytest.approx(t["missing_err_deg"]["mean"] * share, rel=1e-4, abs=1e-6)
    assert t["converged_fraction"] == 1.0
    assert f"missing joints (right_forearm,right_hand) error {t['missing_err_deg']['mean']:.3g} deg mean" in r.stdout


@pytest.mark.parametrize("args, message", [
    (["--missing", "right_lge"], "unknown missing joint or preset 'right_lge'"),
    (["--missing", "right_leg"], "needs the right leg, which the model does not model"),
    (["--missing", "torso"], "the root 'torso' cannot be missing"),
    (["--missing", " "], "--missing needs a preset"),
    (["--missing", "right_arm", "--effectors", "right_hand"], "--missing sets the goals"),
    (["--missing", "right_arm", "--method", "auto"], "--missing scores one method at a time"),
])
def test_evaluate_refuses_bad_missing_tasks_in_one_line(catch_files, tmp_path, args, message):
    if "--method" not in args:
        args = args + ["--method", "nn"]
    r = run("evaluate", "--train", *catch_files[:2], "--test", catch_files[3], "--json", tmp_path / "x.json",
            "--quiet", *args)
    assert r.returncode == 2
    assert message in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "x.json").exists()
