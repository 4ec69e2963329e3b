"""Skeletons, forward kinematics, BVH in and out, and training features."""

import pathlib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bvh_reference
from rig_fixtures import bvh_text
import gplvm_ik
from gplvm_ik import rotations
from finite_diff import central_jacobian, relative_error

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
CMU_FILES = sorted(CMU.glob("*.bvh")) if CMU.is_dir() else []
needs_cmu = pytest.mark.skipif(not CMU_FILES, reason="../shared/data/cmu is not present")


def chain_skeleton():
    names = ["root", "spine", "neck", "clav", "shoulder", "elbow", "wrist", "finger"]
    parents = [-1, 0, 1, 1, 3, 4, 5, 6]
    offsets = [[0, 0.9, 0], [0, 0.2, 0.01], [0, 0.25, 0], [-0.05, 0.22, 0.02], [-0.15, 0, 0],
               [-0.28, 0, 0], [-0.25, 0.01, 0], [-0.08, 0, 0.01]]
    fixed = np.tile([1.0, 0, 0, 0], (8, 1))
    fixed[2] = [0.9, 0.1, -0.2, 0.1]
    return gplvm_ik.Skeleton(names, parents, offsets, fixed, [0], [0, 1, 3, 4, 5, 6],
                             [("right_hand", 6, [-0.09, 0.01, 0.02])])


def scipy_fk(skel, y):
    """World joint positions by scipy Rotation composition."""
    P, R = {}, {}
    for j, p in enumerate(skel.parents):
        t = skel.offsets[j].copy()
        if j in skel.translated_joints:
            s = 3 * skel.translated_joints.index(j)
            t += y[s:s + 3]
        if j in skel.rotated_joints:
            s = 3 * len(skel.translated_joints) + 4 * skel.rotated_joints.index(j)
            w, x, yy, z = y[s:s + 4]
        else:
            w, x, yy, z = skel.fixed_rotations[j]
        local = Rotation.from_quat([x, yy, z, w])  # scipy is scalar-last
        P[j] = t if p < 0 else P[p] + R[p].apply(t)
        R[j] = local if p < 0 else R[p] * local
    return np.array([P[j] for j in range(len(skel.parents))]), R


def test_fk_matches_scipy_composition(rng):
    skel = chain_skeleton()
    for _ in range(10):
        y = rng.normal(size=skel.feature_dim)
        np.testing.assert_allclose(skel.joint_positions(y), scipy_fk(skel, y)[0], atol=1e-12)
    Y = rng.normal(size=(6, skel.feature_dim))
    P = skel.joint_positions(Y)
    assert P.shape == (6, 8, 3)
    tips = skel.effector_positions(Y, "right_hand")
    for t in range(6):
        _, R = scipy_fk(skel, Y[t])
        np.testing.assert_allclose(tips[t], P[t, 6] + R[6].apply([-0.09, 0.01, 0.02]), atol=1e-12)


def test_effector_jacobian_matches_central_differences(rng):
    skel = chain_skeleton()
    for _ in range(5):
        y = rng.normal(size=skel.feature_dim)
        J = skel.effector_jacobian(y, "right_hand")
        assert J.shape == (3, skel.feature_dim)
        numeric = central_jacobian(lambda v: skel.effector_positions(v, "right_hand"), y)
        assert relative_error(J, numeric) < 1e-7


def test_skeleton_bad_input_and_files(tmp_path):
    skel = chain_skeleton()
    with pytest.raises(ValueError, match="D = 27"):
        skel.joint_positions(np.zeros(5))
    with pytest.raises(ValueError, match="unknown effector 'left_hand'; the effectors are: right_hand"):
        skel.effector_positions(np.ones(27), "left_hand")
    with pytest.raises(ValueError, match="root, spine, neck"):
        skel.joint_index("knee")
    skel.save(tmp_path / "s.skel")
    back = gplvm_ik.Skeleton.load(tmp_path / "s.skel")
    y = np.linspace(0.1, 1, 27)
    np.testing.assert_array_equal(back.joint_positions(y), skel.joint_positions(y))
    (tmp_path / "cut.skel").write_bytes((tmp_path / "s.skel").read_bytes()[:40])
    with pytest.raises(gplvm_ik.FileFormatError):
        gplvm_ik.Skeleton.load(tmp_path / "cut.skel")


@pytest.mark.parametrize("order", ["XYZ", "ZYX", "YXZ", "ZXY", "XZY", "YZX"])
def test_euler_round_trip_matches_scipy(rng, order):
    angles = rng.uniform(-np.pi, np.pi, size=(50, 3))
    angles[:, 1] = rng.uniform(-1.5, 1.5, size=50)
    q = rotations.from_euler(order, angles)
    ref = Rotation.from_euler(order, angles).as_quat()  # intrinsic, scalar-last
    np.testing.assert_allclose(np.abs(np.sum(q[:, [1, 2, 3, 0]] * ref, axis=1)), 1.0, atol=1e-12)
    back = rotations.from_euler(order, rotations.to_euler(order, q))
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-12)


@needs_cmu
@pytest.mark.parametrize("path", CMU_FILES, ids=lambda p: p.name)
def test_joint_positions_equal_independent_fk(path):
    motion = gplvm_ik.load_bvh(path)
    names, expected = bvh_reference.joint_positions(path)
    assert motion.joint_names == names
    P = motion.joint_positions()
    scale = np.abs(expected).max()
    np.testing.assert_allclose(P, expected, rtol=0, atol=1e-9 * scale)


@needs_cmu
def test_cmu_catch_trial_facts():
    motion = gplvm_ik.load_bvh(CMU / "143_20_30fps.bvh")
    assert motion.num_frames == 326 and motion.frame_time == pytest.approx(1 / 30, rel=1e-5)
    assert motion.has_reference_frame
    data = motion.to_features()
    assert data.rig == "cmu_bvh"
    assert data.modelled_joints == ["Hips", "LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head",
                                    "RightShoulder", "RightArm", "RightForeArm", "RightHand"]
    assert data.Y.shape[1] == 3 + 4 * 11
    # 325 frames of motion (frame 0 dropped) at the file's own 30 Hz; 10.8 s at 25 Hz when asked.
    assert len(data.Y) == 325 and data.fps == pytest.approx(30.0, rel=1e-5)
    assert len(motion.to_features(fps=25.0).Y) == int(np.floor(324 * motion.frame_time * 25 + 1e-9)) + 1
    assert "right_hand" in data.skeleton.effectors
    cc = gplvm_ik.load_bvh(CMU / "006_14.bvh")
    assert not cc.has_reference_frame
    cdata = cc.to_features()
    assert cdata.rig == "character_creator" and "CC_Base_R_Hand" in cdata.modelled_joints


def _turned(motion, angle, shift):
    """The same motion turned by ``angle`` about +Y and shifted by ``shift``."""
    values = motion.values.copy()
    names = motion.channels[0]
    cols = list(range(len(names)))
    rot_cols = [c for c, n in zip(cols, names) if n.endswith("rotation")]
    pos_cols = [c for c, n in zip(cols, names) if n.endswith("position")]
    order = "".join(n[0] for n in names if n.endswith("rotation"))
    q = motion.local_rotations()[:, 0]
    turn = rotations.axis_angle("Y", np.full(len(q), angle))
    values[:, rot_cols] = np.degrees(rotations.to_euler(order, rotations.multiply(turn, q)))
    pos = motion.offsets[0] + motion.local_translations()[:, 0]
    new_pos = rotations.rotate(turn, pos) + shift - motion.offsets[0]
    values[:, pos_cols] = new_pos[:, ["XYZ".index(n[0]) for n in names if n.endswith("position")]]
    return gplvm_ik.Motion(motion.joint_names, motion.parents, motion.offsets, motion.channels,
                           motion.end_sites, motion.frame_time, values)


@needs_cmu
@pytest.mark.parametrize("name", ["143_20_30fps.bvh", "006_10.bvh"])
def test_features_do_not_depend_on_where_the_motion_happens(name):
    motion = gplvm_ik.load_bvh(CMU / name)
    moved = _turned(motion, 2.1, np.array([130.0, 0.0, -75.0]))
    # The moved motion really is elsewhere...
    assert np.abs(moved.joint_positions() - motion.joint_positions()).max() > 50
    a, b = motion.to_features(skip_reference=True), moved.to_features(skip_reference=True)
    # ...and its features are the same.
    np.testing.assert_allclose(b.Y, a.Y, atol=1e-9)


@needs_cmu
def test_resampling_keeps_duration_and_hand_path():
    motion = gplvm_ik.load_bvh(CMU / "006_14.bvh")  # 60 fps
    data = motion.to_features(fps=25.0)
    assert (len(data.Y) - 1) / 25.0 == pytest.approx(motion.duration, abs=1 / 25)
    full = motion.to_features(fps=60.0)
    assert len(full.Y) == motion.num_frames
    # Every 12th frame at 60 Hz is every 5th at 25 Hz: the same instants.
    np.testing.assert_allclose(data.Y[::5], full.Y[::12][: len(data.Y[::5])], atol=1e-9)
    # Quaternion signs are continuous.
    q = data.Y[:, 3:].reshape(len(data.Y), -1, 4)
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) > 0)


@needs_cmu
def test_bvh_write_read_compare(tmp_path):
    data = gplvm_ik.load_bvh(CMU / "143_20_30fps.bvh").to_features()  # at the file's 30 Hz
    data.to_bvh(tmp_path / "out.bvh")
    back = gplvm_ik.load_bvh(tmp_path / "out.bvh")
    assert back.joint_names == data.skeleton.joint_names
    assert back.frame_time == pytest.approx(0.0333333, rel=1e-9) and back.num_frames == len(data.Y)
    expected = data.skeleton.joint_positions(data.Y)
    np.testing.assert_allclose(back.joint_positions(), expected, atol=1e-6 * np.abs(expected).max())
    again = back.to_features()
    np.testing.assert_allclose(again.effector_positions(), data.effector_positions(), atol=1e-5)


def test_bvh_round_trip_without_shared_data(tmp_path):
    skel = chain_skeleton()
    rng = np.random.default_rng(5)
    Y = rng.normal(size=(7, skel.feature_dim))
    gplvm_ik.write_bvh(tmp_path / "c.bvh", skel, Y, 0.04)
    back = gplvm_ik.load_bvh(tmp_path / "c.bvh")
    np.testing.assert_allclose(back.joint_positions(), skel.joint_positions(Y), atol=1e-7)


GOOD = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
0 0 0 10 20 30 5 5 5
1 0 0 10 20 30 5 5 5
"""


def test_a_small_file_loads(tmp_path):
    (tmp_path / "ok.bvh").write_text(GOOD)
    m = gplvm_ik.load_bvh(tmp_path / "ok.bvh")
    assert m.joint_names == ["Hips", "Spine"] and m.num_frames == 2
    R = Rotation.from_euler("ZXY", [10, 20, 30], degrees=True)
    np.testing.assert_allclose(m.joint_positions()[0, 1], R.apply([0, 1, 0]), atol=1e-12)


@pytest.mark.parametrize("edit, line, message", [
    (lambda s: s.replace("  {\n    OFFSET 0 1 0\n    CHANNELS", "    OFFSET 0 1 0\n    CHANNELS", 1), 7,
     "expected '{' after line 6"),
    (lambda s: s.replace("}\nMOTION", "MOTION"), 15, "not closed|hierarchy is closed"),
    (lambda s: s.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), 9, "says 4 channels but lists 3"),
    (lambda s: s.replace("1 0 0 10 20 30 5 5 5", "1 0 0 10 20 30 5 5"), 20, "8 numbers"),
    (lambda s: s.replace("1 0 0 10 20 30 5 5 5", "1 0 0 10 abc 30 5 5 5"), 20, "'abc' is not a number"),
    (lambda s: s.replace("Frames: 2", "Frames: 3"), 20, "declares 3 frames but holds 2"),
    (lambda s: s.replace("Yrotation\n  JOINT", "Wrotation\n  JOINT"), 5, "unknown channel"),
    (lambda s: s.replace("HIERARCHY", "HIERARCH"), 1, "starts with HIERARCHY"),
])
def test_malformed_bvh_names_the_line(tmp_path, edit, line, message):
    (tmp_path / "bad.bvh").write_text(edit(GOOD))
    with pytest.raises(gplvm_ik.BvhError, match=message) as info:
        gplvm_ik.load_bvh(tmp_path / "bad.bvh")
    assert f"bad.bvh:{line}:" in str(info.value)


def test_unknown_joints_and_rigs_name_what_exists(tmp_path):
    (tmp_path / "ok.bvh").write_text(GOOD)
    m = gplvm_ik.load_bvh(tmp_path / "ok.bvh")
    with pytest.raises(ValueError, match="cannot recognise this rig.*The joints are: Hips, Spine"):
        m.to_features()
    with pytest.raises(ValueError, match="unknown modelled joint 'Chest': none of its 2 joints is close"):
        m.to_features(joints=["Hips", "Chest"])
    with pytest.raises(ValueError, match="unknown hand joint 'spine': did you mean 'Spine'"):
        m.to_features(joints=["Hips", "Spine"], hand="spine")
    data = m.to_features(joints=["Hips", "Spine"], hand="Spine")
    assert data.skeleton.effectors == ["right_hand"]
    np.testing.assert_allclose(data.skeleton.effector("right_hand")[1], [0, 1, 0])


def _humanoid(names):
    """names: root, spine, chest, neck, head, r_clavicle, r_upper, r_fore, r_hand, r_tip, l_clavicle, r_thigh."""
    root, spine, chest, neck, head, rc, ru, rf, rh, tip, lc, rt = names
    return [(root, -1, (0, 100, 0)), (spine, 0, (0, 10, 0)), (chest, 1, (0, 15, 0)), (neck, 2, (0, 20, 0)),
            (head, 3, (0, 10, 0)), (rc, 2, (-3, 18, 0)), (ru, 5, (-15, 0, 0)), (rf, 6, (-28, 0, 0)),
            (rh, 7, (-25, 0, 0)), (tip, 8, (-9, 0, 0)), (lc, 2, (3, 18, 0)), (rt, 0, (-10, -5, 0))]


@pytest.mark.parametrize("rig, names, expected_tip", [
    ("mixamo", ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Neck", "mixamorig:Head",
                "mixamorig:RightShoulder", "mixamorig:RightArm", "mixamorig:RightForeArm", "mixamorig:RightHand",
                "mixamorig:RightHandMiddle1", "mixamorig:LeftShoulder", "mixamorig:RightUpLeg"],
     "mixamorig:RightHandMiddle1"),
    ("cmu_asf", ["root", "lowerback", "thorax", "lowerneck", "head", "rclavicle", "rhumerus", "rradius",
                 "rwrist", "rfingers", "lclavicle", "rfemur"], "rfingers"),
    ("cmu_bvh", ["Hips", "LowerBack", "Spine1", "Neck", "Head", "RightShoulder", "RightArm", "RightForeArm",
                 "RightHand", "RightHandIndex1", "LeftShoulder", "RightUpLeg"], "RightHandIndex1"),
])
def test_rig_detection_by_naming_convention(tmp_path, rig, names, expected_tip):
    (tmp_path / "rig.bvh").write_text(bvh_text(_humanoid(names)))
    motion = gplvm_ik.load_bvh(tmp_path / "rig.bvh")
    data = motion.to_features()
    assert data.rig == rig
    # The paper's set: torso chain, neck and head, right clavicle, shoulder, elbow, wrist; no legs or left arm.
    assert data.modelled_joints == [names[i] for i in (0, 1, 2, 3, 4, 5, 6, 7, 8)]
    joint, offset = data.skeleton.effector("right_hand")
    assert joint == names[8]
    np.testing.assert_allclose(offset, [-9, 0, 0], atol=1e-12)
    # The effector is the tip joint's position.
    P = motion.joint_positions()
    tip_index = motion.joint_names.index(expected_tip)
    np.testing.assert_allclose(motion.skeleton.effector_positions(motion.features()), P[:, tip_index], atol=1e-9)


@pytest.mark.parametrize("frames, frame_time, message", [
    ("-3", "0.04", "Frames must be >= 0"),
    ("2", "inf", "Frame Time must be a number of seconds"),
    ("2", "1e300", "Frame Time must be a number of seconds"),
    ("2", "nan", "Frame Time must be a number of seconds"),
    ("99999999999", "0.04", "declares 99999999999 frames but holds 2"),
])
def test_absurd_frame_counts_and_times_are_bvh_errors(tmp_path, frames, frame_time, message):
    text = ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n"
            "  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\n"
            f"Frames: {frames}\nFrame Time: {frame_time}\n0 0 0\n0 0 1\n")
    (tmp_path / "a.bvh").write_text(text)
    with pytest.raises(gplvm_ik.BvhError, match=message) as e:
        gplvm_ik.load_bvh(tmp_path / "a.bvh")
    assert "\n" not in str(e.value)


def test_absurd_numbers_are_bvh_errors(tmp_path):
    text = ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n"
            "  End Site\n  {\n    OFFSET 0 1e300 0\n  }\n}\nMOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0\n")
    (tmp_path / "a.bvh").write_text(text)
    with pytest.raises(gplvm_ik.BvhError, match="plausible size"):
        gplvm_ik.load_bvh(tmp_path / "a.bvh")


def test_a_brace_after_an_offset_is_a_bvh_error(tmp_path):
    """Found by the atheris fuzz run: '{' at the end of an OFFSET line used to
    push nothing onto the joint stack and fail later with a TypeError."""
    text = ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0 {\n  CHANNELS 3 Xposition Yposition Zposition\n"
            "}\nMOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0\n")
    (tmp_path / "a.bvh").write_text(text)
    with pytest.raises(gplvm_ik.BvhError, match=":4: unexpected '{'"):
        gplvm_ik.load_bvh(tmp_path / "a.bvh")
