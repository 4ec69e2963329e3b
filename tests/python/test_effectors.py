"""Several goals at once: effectors by name on every rig the loader knows,
modelled-joint presets, orientation goals on some effectors, and the
multi-goal lookup, IK and classical IK."""

import pathlib
import subprocess

import numpy as np
import pytest

import bvh_reference
import gplvm_ik
from gplvm_ik import rigs
from gplvm_ik._names import near_matches
from gplvm_ik.baselines import DLSSolver, NearestPoseSolver, OracleSolver
from gplvm_ik.mocap import home_pose
from rig_fixtures import RIG_NAMES, ROLE_ORDER, bvh_text, full_body

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
needs_cmu = pytest.mark.skipif(not (CMU / "006_02.bvh").is_file(), reason="../shared/data/cmu is not present")

# The role (rig_fixtures.FULL_BODY) of the joint each common effector's point is.
SITE_ROLE = {"right_hand": "r_tip", "left_hand": "l_tip", "head": "head", "right_foot": "r_foot",
             "left_foot": "l_foot", "pelvis": "root"}
# The joint each common effector hangs on (its frame is that joint's).
FRAME_ROLE = {"right_hand": "r_wrist", "left_hand": "l_wrist", "head": "head", "right_foot": "r_foot",
              "left_foot": "l_foot", "pelvis": "root"}
TORSO = ["root", "spine", "chest", "neck", "head"]
PRESET_ROLES = {
    "upper": TORSO + ["r_clavicle", "r_upper_arm", "r_forearm", "r_wrist"],
    "arms": TORSO + ["r_clavicle", "r_upper_arm", "r_forearm", "r_wrist", "l_clavicle", "l_upper_arm", "l_forearm",
                     "l_wrist"],
}
PRESET_ROLES["full"] = PRESET_ROLES["arms"] + ["r_thigh", "r_shin", "r_foot", "l_thigh", "l_shin", "l_foot"]
PRESET_EFFECTORS = {"upper": ["right_hand", "head"], "arms": ["right_hand", "left_hand", "head"],
                    "full": ["right_hand", "left_hand", "head", "right_foot", "left_foot"]}


def _rig_file(tmp_path, rig, frames=4, drop=(), seed=0):
    path = tmp_path / f"{rig}.bvh"
    path.write_text(bvh_text(full_body(RIG_NAMES[rig], drop), frames=frames, seed=seed))
    return path


def _joint(rig, role):
    return RIG_NAMES[rig][ROLE_ORDER.index(role)]


def _same_rotation(q_wxyz, scipy_rotation):
    """|cos| of half the angle between quaternions [T, 4] (w, x, y, z) and scipy rotations."""
    ref = scipy_rotation.as_quat()  # x, y, z, w
    return np.abs(np.sum(q_wxyz[:, [1, 2, 3, 0]] * ref, axis=1))


@pytest.mark.parametrize("rig", sorted(RIG_NAMES))
def test_named_effectors_land_on_their_joints(tmp_path, rig):
    path = _rig_file(tmp_path, rig)
    motion = gplvm_ik.load_bvh(path)
    names, P, R = bvh_reference.joint_transforms(path)
    skeleton = motion.skeleton.with_effectors(["pelvis"])
    assert skeleton.effectors == list(rigs.DEFAULT_EFFECTORS) + ["pelvis"]
    Y = motion.features()
    for effector, role in SITE_ROLE.items():
        j = names.index(_joint(rig, role))
        np.testing.assert_allclose(skeleton.effector_positions(Y, effector), P[:, j], atol=1e-9,
                                   err_msg=f"{rig}: {effector}")
        frame = names.index(_joint(rig, FRAME_ROLE[effector]))
        assert skeleton.effector(effector)[0] == names[frame]
        assert np.all(_same_rotation(skeleton.effector_orientations(Y, effector), R[frame]) > 1 - 1e-12)


@pytest.mark.parametrize("rig", sorted(RIG_NAMES))
@pytest.mark.parametrize("preset", ["upper", "arms", "full"])
def test_presets_model_their_limbs_and_carry_their_effectors(tmp_path, rig, preset):
    path = _rig_file(tmp_path, rig)
    names, P, _ = bvh_reference.joint_transforms(path)
    data = gplvm_ik.load_bvh(path).to_features(joints=preset)
    expected = sorted(names.index(_joint(rig, r)) for r in PRESET_ROLES[preset])
    assert data.modelled_joints == [names[j] for j in expected]
    assert data.skeleton.effectors == PRESET_EFFECTORS[preset]
    # The body frame is a rigid motion of the file's world: the distances between
    # effectors are the file's, since every joint on their chains is modelled.
    effs = data.skeleton.effectors
    ours = {e: data.skeleton.effector_positions(data.Y, e) for e in effs}
    truth = {e: P[:, names.index(_joint(rig, SITE_ROLE[e]))] for e in effs}
    for a in effs:
        for b in effs:
            np.testing.assert_allclose(np.linalg.norm(ours[a] - ours[b], axis=1),
                                       np.linalg.norm(truth[a] - truth[b], axis=1), atol=1e-9)


def test_a_preset_names_what_the_rig_lacks(tmp_path):
    path = _rig_file(tmp_path, "cmu_bvh", drop=("r_thigh", "l_thigh"))
    motion = gplvm_ik.load_bvh(path)
    assert motion.to_features(joints="arms").skeleton.effectors == ["right_hand", "left_hand", "head"]
    with pytest.raises(ValueError, match=r"joints='full' \(no joint for: right_thigh, right_shin, right_foot, "
                                         r"left_thigh, left_shin, left_foot\)") as info:
        motion.to_features(joints="full")
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="unknown joint preset 'legs'; choose one of: upper, arms, full"):
        motion.to_features(joints="legs")
    with pytest.raises(ValueError, match="effector 'right_foot' needs the rig's right foot"):
        motion.skeleton.with_effectors(["right_foot"])


def test_effectors_must_be_modelled_and_known(tmp_path):
    motion = gplvm_ik.load_bvh(_rig_file(tmp_path, "mixamo"))
    with pytest.raises(ValueError, match="effector 'left_hand' is on joint 'mixamorig:LeftHand', which "
                                         "joints='upper' does not model; model it with to_features"
                                         r"\(joints='arms'\)"):
        motion.to_features(effectors=["right_hand", "left_hand"])
    with pytest.raises(ValueError, match="unknown effector 'left_hnd': neither a common effector"):
        motion.to_features(effectors=["left_hnd"])
    data = motion.to_features(joints="arms", effectors=["left_hand", "mixamorig:LeftForeArm"])
    assert data.skeleton.effectors == ["left_hand", "mixamorig:LeftForeArm"]
    assert data.skeleton.effector("mixamorig:LeftForeArm")[0] == "mixamorig:LeftForeArm"
    with pytest.raises(ValueError, match="effector 'right_foot' is on joint 'mixamorig:RightFoot', which this "
                                         "skeleton does not model"):
        data.skeleton.with_effectors(["right_foot"])


def test_an_unknown_name_gets_its_near_matches_not_every_joint(tmp_path):
    motion = gplvm_ik.load_bvh(_rig_file(tmp_path, "character_creator"))
    with pytest.raises(ValueError) as info:
        motion.to_features(joints="arms", effectors=["right_hand", "lefthand"])
    message = str(info.value)
    assert message.endswith("nor a joint of this rig; did you mean 'left_hand'?"), message
    with pytest.raises(ValueError) as info:
        motion.to_features(joints="arms", effectors=["CC_Base_L_Hnad"])
    message = str(info.value)
    assert "did you mean 'CC_Base_L_Hand'" in message  # the closest first
    named = [n for n in motion.joint_names if f"'{n}'" in message]
    assert 1 <= len(named) <= 4 < len(motion.joint_names), message  # a few, not the rig's every joint
    with pytest.raises(ValueError, match="effector 'x': unknown joint 'CC_Base_Haed': did you mean 'CC_Base_Head'"):
        motion.to_features(joints="arms", effectors={"x": "CC_Base_Haed"})
    with pytest.raises(ValueError, match="joints is close$"):
        motion.to_features(joints="arms", effectors={"x": "banana"})


def test_near_matches_ignore_case_separators_and_the_shared_prefix():
    joints = ["CC_Base_Hip", "CC_Base_L_Hand", "CC_Base_R_Hand", "CC_Base_Head"]
    assert near_matches("lhand", joints)[0] == "CC_Base_L_Hand"
    assert near_matches("cc_base_r_hand", joints)[0] == "CC_Base_R_Hand"
    assert near_matches("banana", joints) == []
    assert len(near_matches("hand", [f"Hand{i}" for i in range(100)])) == 4


def test_with_effectors_adds_replaces_and_round_trips(tmp_path):
    data = gplvm_ik.load_bvh(_rig_file(tmp_path, "character_creator")).to_features(joints="arms")
    sk = data.skeleton.with_effectors({"head": ("CC_Base_Head", [0.0, 8.0, 10.0]), "elbow": "CC_Base_L_Forearm",
                                       "left_hand": None})
    assert sk.effectors == ["right_hand", "left_hand", "head", "elbow"]
    joint, offset = sk.effector("head")
    assert joint == "CC_Base_Head"
    np.testing.assert_array_equal(offset, [0.0, 8.0, 10.0])
    # The offset lies in the head's frame: the point is the head joint plus R_head offset.
    R = sk.effector_orientations(data.Y, "head")
    base = data.skeleton.effector_positions(data.Y, "head")
    for t in range(len(data.Y)):
        w, x, y, z = R[t]
        M = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(sk.effector_positions(data.Y[t], "head"), base[t] + M @ [0, 8, 10], atol=1e-9)
    sk.save(tmp_path / "s.skel")
    loaded = gplvm_ik.Skeleton.load(tmp_path / "s.skel")
    assert loaded.effectors == sk.effectors
    for e in sk.effectors:
        assert loaded.effector(e)[0] == sk.effector(e)[0]
        np.testing.assert_array_equal(loaded.effector(e)[1], sk.effector(e)[1])
    with pytest.raises(ValueError, match="effector 'x': the offset must be 3 finite numbers"):
        sk.with_effectors({"x": ("CC_Base_Head", [0, np.nan, 0])})
    with pytest.raises(ValueError, match="effector 'x': unknown joint 'Head'"):
        sk.with_effectors({"x": "Head"})
    with pytest.raises(ValueError, match="not the string 'head'"):
        sk.with_effectors("head")


def _small_arms_data(tmp_path, frames=80):
    """A CC-named humanoid with a little motion in every joint, features of both arms."""
    return gplvm_ik.load_bvh(_rig_file(tmp_path, "character_creator", frames=frames, seed=3)).to_features(
        joints="arms")


@pytest.mark.parametrize("effectors", [("right_hand", "head"), ("right_hand", "left_hand", "head")])
def test_multi_effector_lookup_is_brute_force_over_the_training_poses(tmp_path, rng, effectors):
    data = _small_arms_data(tmp_path)
    sk = data.skeleton
    nn = NearestPoseSolver(data, sk, effectors)
    points = np.stack([sk.effector_positions(data.Y, e) for e in effectors], axis=1)  # [N, E, 3]
    targets = points[rng.integers(0, len(points), 12)] + rng.normal(scale=2.0, size=(12, len(effectors), 3))
    brute = [int(np.argmin([sum(np.sum((targets[t, e] - points[i, e]) ** 2) for e in range(len(effectors)))
                            for i in range(len(points))])) for t in range(len(targets))]
    np.testing.assert_array_equal(nn.lookup(targets), brute)
    # Reachable targets (the effectors of poses not among the training poses), [T, E, 3]:
    # this failed with 2+ effectors (the targets were converted twice).
    held_out = _small_arms_data(tmp_path, frames=100).Y[80:]
    reachable = np.stack([sk.effector_positions(held_out, e) for e in effectors], axis=1)
    r = NearestPoseSolver(gplvm_ik.PoseData(Y=data.Y, skeleton=sk, fps=data.fps, trials=[(0, len(data.Y))]), sk,
                          effectors).solve_trajectory(reachable)
    for e, name in enumerate(effectors):
        assert np.max(np.linalg.norm(sk.effector_positions(r.Y, name) - reachable[:, e], axis=1)) < 1e-5


def _fit(data, iters=60, **kind):
    return gplvm_ik.ScaledGPLVM(2, **kind).fit(data, max_iters=iters, seed=0)


def test_multi_goal_ik_meets_every_goal_with_an_orientation_on_one(tmp_path):
    data = _small_arms_data(tmp_path, frames=100)
    train = gplvm_ik.PoseData(Y=data.Y[:80], skeleton=data.skeleton, fps=data.fps, trials=[(0, 80)])
    test_Y = data.Y[80:]
    sk = data.skeleton
    model = _fit(train)
    effectors = ["right_hand", "left_hand", "head"]
    targets = np.stack([sk.effector_positions(test_Y, e) for e in effectors], axis=1)
    head_q = sk.effector_orientations(test_Y, "head")
    solver = gplvm_ik.IKSolver(model, sk, effectors)
    results = {
        "ik": solver.solve_trajectory(targets, orientations={"head": head_q}),
        "dls": DLSSolver(sk, home_pose(train), effectors).solve_trajectory(targets, orientations={"head": head_q}),
        "nn": NearestPoseSolver(train, sk, effectors).solve_trajectory(targets, orientations={"head": head_q}),
        "oracle": OracleSolver(model, sk, effectors).solve_trajectory(targets, test_Y, orientations={"head": head_q}),
    }
    for method, r in results.items():
        for e, name in enumerate(effectors):  # every goal, checked by FK, not by the solver's own report
            err = np.linalg.norm(sk.effector_positions(r.Y, name) - targets[:, e], axis=1)
            assert np.max(err) < 1e-6 * solver.scale, (method, name, np.max(err))
        angle = 2 * np.arccos(np.clip(np.abs(np.sum(sk.effector_orientations(r.Y, "head") * head_q, axis=1)), 0, 1))
        assert np.max(angle) < 1e-5, (method, np.max(angle))
        assert np.max(r.orientation_errors) < 1e-5
    # Without the orientation the head is free to turn: the answers differ.
    free = solver.solve_trajectory(targets)
    assert np.max(np.abs(free.Y - results["ik"].Y)) > 1e-4
    # A mapping and the [T, E, 4] array with NaN for the others are the same goals.
    full = np.full((len(test_Y), 3, 4), np.nan)
    full[:, 2] = head_q
    np.testing.assert_array_equal(solver.solve_trajectory(targets, orientations=full).Y, results["ik"].Y)
    stream = solver.stream()
    for t in range(3):
        r = stream.step(targets[t], orientation={"head": head_q[t]})
        np.testing.assert_array_equal(r.y, results["ik"].Y[t])
    with pytest.raises(ValueError, match="orientation goal for 'neck', which is not one of this solver's effectors"):
        solver.solve_trajectory(targets, orientations={"neck": head_q})
    bad = full.copy()
    bad[1, 2, 1] = np.nan
    with pytest.raises(ValueError, match="frame 1, effector 2 must be a finite unit quaternion"):
        solver.solve_trajectory(targets, orientations=bad)
    # Several paths at once, with their orientations, give the same frames.
    many = solver.solve_trajectories([targets, targets], threads=2, orientations_list=[{"head": head_q}, None])
    np.testing.assert_array_equal(many[0].Y, results["ik"].Y)
    np.testing.assert_array_equal(many[1].Y, free.Y)


@needs_cmu
def test_three_trackers_on_real_motion_meet_every_goal():
    """Both hands and the head (with its rotation) of an unseen real trial."""
    train = gplvm_ik.load_bvh(CMU / "006_02.bvh").to_features(25.0, joints="arms")
    test = gplvm_ik.load_bvh(CMU / "006_14.bvh").to_features(25.0, joints="arms")
    idx = np.linspace(0, len(train.Y) - 1, 120).round().astype(int)
    train = gplvm_ik.PoseData(Y=train.Y[idx], skeleton=train.skeleton, fps=train.fps, trials=[(0, len(idx))])
    model = _fit(train, iters=100)
    effectors = ["right_hand", "left_hand", "head"]
    sk = test.skeleton
    Y = test.Y[:40]
    targets = np.stack([sk.effector_positions(Y, e) for e in effectors], axis=1)
    head_q = sk.effector_orientations(Y, "head")
    r = gplvm_ik.IKSolver(model, sk, effectors).solve_trajectory(targets, orientations={"head": head_q})
    for e, name in enumerate(effectors):
        assert np.max(np.linalg.norm(sk.effector_positions(r.Y, name) - targets[:, e], axis=1)) < 0.01  # cm: 0.1 mm
    assert np.max(r.orientation_errors) < np.radians(0.1)
    assert r.converged_fraction == 1.0


def test_cpp_host_streams_several_goals_with_an_orientation(tmp_path, consumer_binary):
    data = _small_arms_data(tmp_path, frames=100)
    train = gplvm_ik.PoseData(Y=data.Y[:80], skeleton=data.skeleton, fps=data.fps, trials=[(0, 80)])
    model = _fit(train)
    model.save(tmp_path / "m.gplvm")
    data.skeleton.save(tmp_path / "m.skel")
    effectors = ["right_hand", "left_hand", "head"]
    Y = data.Y[80:]
    targets = np.stack([data.skeleton.effector_positions(Y, e) for e in effectors], axis=1)
    head_q = data.skeleton.effector_orientations(Y, "head")
    np.savetxt(tmp_path / "t.csv", np.hstack([targets.reshape(len(Y), -1), head_q]), delimiter=",", fmt="%.17g")
    out = subprocess.run([consumer_binary, "stream", str(tmp_path / "m.gplvm"), str(tmp_path / "m.skel"),
                          str(tmp_path / "t.csv"), str(tmp_path / "poses.csv"), *effectors, "--orientation", "head"],
                         check=True, capture_output=True, text=True).stdout
    assert "orientation error (degrees)" in out
    poses = np.loadtxt(tmp_path / "poses.csv", delimiter=",", ndmin=2)
    expected = gplvm_ik.IKSolver(model, data.skeleton, effectors).solve_trajectory(targets,
                                                                                 orientations={"head": head_q})
    np.testing.assert_array_equal(poses[:, :2], expected.X)
    np.testing.assert_array_equal(poses[:, 2:], expected.Y)
    bad = subprocess.run([consumer_binary, "stream", str(tmp_path / "m.gplvm"), str(tmp_path / "m.skel"),
                          str(tmp_path / "t.csv"), str(tmp_path / "x.csv"), *effectors], capture_output=True, text=True)
    assert bad.returncode != 0 and "targets must have 9 columns" in bad.stderr


def test_observed_joints_are_orientation_goals_without_positions(tmp_path):
    """The missing-data reconstruction: joints observed by their rotations
    alone (a target of NaN: no position goal), the pelvis by its position."""
    data = _small_arms_data(tmp_path, frames=100)
    observed = ["CC_Base_Spine02", "CC_Base_Head", "CC_Base_L_Upperarm", "CC_Base_L_Forearm", "CC_Base_L_Hand"]
    sk = data.skeleton.with_effectors(observed + ["pelvis"])
    train = gplvm_ik.PoseData(Y=data.Y[:80], skeleton=sk, fps=data.fps, trials=[(0, 80)])
    model = _fit(train)
    Y = data.Y[80:90]
    effectors = observed + ["pelvis"]
    targets = np.full((len(Y), len(effectors), 3), np.nan)
    targets[:, -1] = sk.effector_positions(Y, "pelvis")
    rotations = {j: sk.effector_orientations(Y, j) for j in observed}
    for solver in (gplvm_ik.IKSolver(model, sk, effectors), DLSSolver(sk, home_pose(train), effectors),
                   NearestPoseSolver(train, sk, effectors)):
        r = solver.solve_trajectory(targets, orientations=rotations)
        np.testing.assert_allclose(sk.effector_positions(r.Y, "pelvis"), targets[:, -1], atol=1e-6,
                                   err_msg=f"{type(solver).__name__} {r.statuses}")
        for j in observed:
            angle = 2 * np.arccos(np.clip(np.abs(np.sum(sk.effector_orientations(r.Y, j) * rotations[j], 1)), 0, 1))
            assert np.max(angle) < 1e-5, (type(solver).__name__, j)
        # Observed world rotations fix the observed joints' local rotations: the
        # left arm's are the truth's, whatever the method.
        for j in ("CC_Base_L_Forearm", "CC_Base_L_Hand"):
            s = sk.core.rotation_slot(sk.joint_index(j))
            q, t = r.Y[:, s:s + 4], Y[:, s:s + 4]
            cos = np.abs(np.sum(q * t, 1)) / np.linalg.norm(q, axis=1) / np.linalg.norm(t, axis=1)
            assert np.min(cos) > 1 - 1e-9
    # The lookup leaves out effectors without a position goal: here it is the pelvis alone.
    nn = NearestPoseSolver(train, sk, effectors)
    pelvis = sk.effector_positions(train.Y, "pelvis")
    brute = [int(np.argmin(np.sum((pelvis - p) ** 2, axis=1))) for p in targets[:, -1]]
    np.testing.assert_array_equal(nn.lookup(targets), brute)
    with pytest.raises(ValueError, match="needs an orientation goal"):
        gplvm_ik.IKSolver(model, sk, effectors).solve_trajectory(targets)


@needs_cmu
def test_a_leg_filled_in_from_twenty_observed_joints_meets_every_goal():
    """Twenty orientation goals (every joint but the right leg's) and the
    pelvis position: many goals whose projection converges slowly, and
    must not be cut short (a stall rule once left 2-degree misses here)."""
    data = gplvm_ik.load_bvh(CMU / "143_20_30fps.bvh").to_features(25.0, joints="full")
    train = gplvm_ik.PoseData(Y=data.Y[:180], skeleton=data.skeleton, fps=data.fps, trials=[(0, 180)])
    model = _fit(train, iters=300)
    missing = ["RightUpLeg", "RightLeg", "RightFoot"]
    observed = [j for j in data.modelled_joints if j not in missing]
    effectors = observed + ["pelvis"]
    sk = data.skeleton.with_effectors(effectors)
    truth = data.Y[180:270]
    targets = np.full((len(truth), len(effectors), 3), np.nan)
    targets[:, -1] = sk.effector_positions(truth, "pelvis")
    r = gplvm_ik.IKSolver(model, sk, effectors).solve_trajectory(
        targets, orientations={j: sk.effector_orientations(truth, j) for j in observed})
    assert r.converged_fraction == 1.0
    assert np.max(r.orientation_errors) < 1e-5
    assert np.max(np.linalg.norm(sk.effector_positions(r.Y, "pelvis") - targets[:, -1], axis=1)) < 1e-5
