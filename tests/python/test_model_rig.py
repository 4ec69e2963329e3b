"""The model carries its rig (ScaledGPLVM.rig, ModelRig): what it was
trained on is saved with it, read back by the API and the command line,
and a skeleton or BVH of another rig is refused with one line naming the
first difference; the same rig with other bone lengths passes; model files
written before models kept their rig load without one."""

import pickle
import re
import struct

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import FileFormatError, IKSolver, ModelRig, ScaledGPLVM, cli, load_bvh
from rig_fixtures import RIG_NAMES, bvh_text, full_body

MAGIC = b"GPLVMIK\x1a"


def _write(path, joints, frames=40, seed=0, edit=None):
    text = bvh_text(joints, frames=frames, seed=seed)
    path.write_text(edit(text) if edit else text)
    return path


def _cc(**changes):
    """The Character Creator humanoid [(name, parent, offset)], with ``changes``."""
    return full_body(RIG_NAMES["character_creator"], **changes)


@pytest.fixture(scope="module")
def rig_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("rigs")
    cc = _cc()
    taller = [(n, p, tuple(1.15 * np.asarray(o))) for n, p, o in cc]  # another person: other bone lengths
    # The same joints in the same order, but the left toe hangs on the calf.
    calf = [n for n, _, _ in cc].index("CC_Base_L_Calf")
    rehung = [(n, calf if n == "CC_Base_L_ToeBase" else p, o) for n, p, o in cc]
    return {
        "train": _write(d / "train.bvh", cc),
        "taller": _write(d / "taller.bvh", taller, seed=1),
        "cmu": _write(d / "cmu.bvh", full_body(RIG_NAMES["cmu_bvh"]), seed=2),
        "rehung": _write(d / "rehung.bvh", rehung, seed=3),
        # Every joint's rotation channels in another order (Z X Y -> X Y Z).
        "channels": _write(d / "channels.bvh", cc, seed=4,
                           edit=lambda t: t.replace("Zrotation Xrotation Yrotation", "Xrotation Yrotation Zrotation")),
    }


@pytest.fixture(scope="module")
def arms_model(rig_files):
    data = load_bvh(rig_files["train"]).to_features(joints="arms")
    return ScaledGPLVM(latent_dim=2).fit(data, max_iters=15, seed=0, progress=False), data


def test_a_model_fitted_on_poses_of_a_file_records_its_rig(arms_model, tmp_path):
    model, data = arms_model
    rig = model.rig
    assert isinstance(rig, ModelRig)
    motion = load_bvh(data.sources[0])
    assert list(rig.joint_names) == motion.joint_names and list(rig.parents) == list(motion.parents)
    assert [list(c) for c in rig.channels] == motion.channels
    assert list(rig.rotated_joints) == data.modelled_joints and rig.preset == "arms"
    assert rig.fps == pytest.approx(25.0) and rig.velocity_fps == 0
    assert rig.mm_per_unit == 10.0 and "centimetres" in rig.length_unit
    assert rig.feature_dim == data.Y.shape[1] == model.Y.shape[1]
    assert rig.quaternion_columns[0] == 3 and rig.quaternion_columns[-1] == rig.feature_dim - 4
    # Kept by the file, by pickling (Dask) and by the C++ record itself.
    model.save(tmp_path / "m.gplvm")
    back = ScaledGPLVM.load(tmp_path / "m.gplvm")
    assert back.rig == rig
    assert pickle.loads(pickle.dumps(model)).rig == rig
    assert ModelRig.from_json(model.core.rig_json) == rig
    # A model of bare poses knows none, and may be told.
    bare = ScaledGPLVM(latent_dim=2).fit(data.Y, max_iters=3, seed=0, progress=False)
    assert bare.rig is None
    bare.rig = rig
    assert bare.rig == rig
    with pytest.raises(ValueError, match="the rig's poses have D = "):
        bare.rig = ModelRig.of(load_bvh(data.sources[0]).to_features(joints="upper").skeleton)


@pytest.mark.parametrize("name, difference", [
    ("cmu", "the model was trained on a rig whose joint 0 is 'CC_Base_Hip'; cmu.bvh's joint 0 is 'Hips'"),
    ("rehung", "joint 22 'CC_Base_L_ToeBase' hangs on joint 21 'CC_Base_L_Foot'; in rehung.bvh it hangs on "
               "joint 20 'CC_Base_L_Calf'"),
    ("channels", "joint 0 'CC_Base_Hip' has channels Xposition Yposition Zposition Zrotation Xrotation Yrotation; "
                 "in channels.bvh it has Xposition Yposition Zposition Xrotation Yrotation Zrotation"),
])
def test_a_motion_of_another_rig_is_refused_naming_the_first_difference(arms_model, rig_files, name, difference):
    model, _ = arms_model
    motion = load_bvh(rig_files[name])
    with pytest.raises(ValueError) as err:
        motion.to_features(rig=model.rig)
    assert difference in str(err.value) and "\n" not in str(err.value)
    # Its skeleton, given straight to the solver, is refused too (a skeleton
    # file keeps no channels: only names and hierarchy are compared there).
    if name != "channels":
        with pytest.raises(ValueError, match="the model was trained on a rig whose joint"):
            IKSolver(model, motion.to_features(joints="arms").skeleton, ["right_hand"])


def test_the_same_rig_with_other_bone_lengths_passes_with_the_models_joints(arms_model, rig_files):
    model, data = arms_model
    taller = load_bvh(rig_files["taller"]).to_features(rig=model.rig)  # no joints=: the model's, 'arms'
    assert taller.modelled_joints == data.modelled_joints and taller.Y.shape[1] == model.Y.shape[1]
    assert not np.allclose(taller.skeleton.offsets, data.skeleton.offsets)
    solver = IKSolver(model, taller.skeleton, ["right_hand", "left_hand"])
    goal = np.stack([taller.effector_positions(e)[0] for e in ("right_hand", "left_hand")])
    answer = solver.solve(goal)
    assert answer.error < 1e-3  # cm: a pose of this person's that the model knows, reached
    np.testing.assert_allclose(taller.skeleton.effector_positions(answer.y[None], "left_hand")[0], goal[1], atol=1e-3)
    # Asking for other joints than the model's is refused; the same ones pass.
    with pytest.raises(ValueError, match=r"the modelled joints asked for \('upper', .*are not the model's \('arms'"):
        load_bvh(rig_files["taller"]).to_features(rig=model.rig, joints="upper")
    assert load_bvh(rig_files["taller"]).to_features(rig=model.rig, joints="arms").Y.shape == taller.Y.shape


def test_a_skeleton_of_another_pose_layout_is_refused(arms_model, rig_files):
    model, _ = arms_model
    upper = load_bvh(rig_files["taller"]).to_features(joints="upper").skeleton
    with pytest.raises(ValueError, match=r"the model was trained on poses of \d+ modelled joints \(.*\); the "
                                         r"skeleton's have \d+"):
        IKSolver(model, upper, ["right_hand"])
    with_velocities = load_bvh(rig_files["taller"]).to_features(joints="arms", velocities=True).skeleton
    with pytest.raises(ValueError, match="poses without velocity columns; the skeleton's poses with velocity"):
        model.rig.check(with_velocities)


def _container(path):
    raw = path.read_bytes()
    assert raw[:8] == MAGIC
    (size,) = struct.unpack("<Q", raw[16:24])
    return raw[:16], raw[24:24 + size]


def _fnv1a64(data: bytes) -> int:
    h = 0xcbf29ce484222325
    for b in data:
        h = ((h ^ b) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def _write_container(path, head, payload):
    path.write_bytes(head + struct.pack("<Q", len(payload)) + payload + struct.pack("<Q", _fnv1a64(payload)))


def _text_part(rig_json: str) -> bytes:
    data = rig_json.encode()
    return struct.pack("<Q", len(data)) + data


def old_model_file(model, path):
    """``model`` saved as a file written before models kept their rig: the
    payload without its last part (the rig description), checksummed again."""
    model.save(path)
    head, payload = _container(path)
    tail = _text_part(model.core.rig_json)
    assert payload.endswith(tail)
    _write_container(path, head, payload[:-len(tail)])
    return path


def test_old_model_files_load_without_a_rig_and_bad_descriptions_are_refused(arms_model, tmp_path):
    model, data = arms_model
    old = ScaledGPLVM.load(old_model_file(model, tmp_path / "old.gplvm"))
    assert old.rig is None
    np.testing.assert_array_equal(old.predict(model.X[:3])[0], model.predict(model.X[:3])[0])
    IKSolver(old, data.skeleton, ["right_hand"])  # nothing to check it against
    # A description that is not one is refused, naming the file.
    model.save(tmp_path / "bad.gplvm")
    head, payload = _container(tmp_path / "bad.gplvm")
    tail = _text_part(model.core.rig_json)
    _write_container(tmp_path / "bad.gplvm", head, payload[:-len(tail)] + _text_part('{"rig_format": 99}'))
    with pytest.raises(FileFormatError, match=r"bad.gplvm.*rig description that cannot be read \(rig_format 99; "
                                              r"this build reads 1\)"):
        ScaledGPLVM.load(tmp_path / "bad.gplvm")


@pytest.mark.parametrize("text, problem", [
    ("[]", "not a JSON object"),
    ('{"rig_format": 1}', "no 'joint_names'"),
    ("not json", "Expecting value"),
])
def test_from_json_names_what_is_wrong(text, problem):
    with pytest.raises(ValueError, match=re.escape(problem)):
        ModelRig.from_json(text)


def test_set_rig_json_takes_text_only(arms_model):
    model, _ = arms_model
    core = pickle.loads(pickle.dumps(model.core))
    with pytest.raises(ValueError, match="the rig description must be UTF-8 text"):
        core.set_rig_json(b"\xff")
    assert core.rig_json == model.core.rig_json  # left as it was


# -- the command line ------------------------------------------------------------

@pytest.fixture(scope="module")
def arms_model_file(rig_files, tmp_path_factory):
    path = tmp_path_factory.mktemp("cli_model") / "m.gplvm"
    assert cli.main(["train", "--bvh", str(rig_files["train"]), "--joints", "arms", "--out", str(path),
                     "--max-iters", "15", "--quiet"]) == 0
    return path


def _solve(capsys, model, bvh, out, *extra):
    code = cli.main(["solve", "--model", str(model), "--bvh", str(bvh), "--out", str(out), "--quiet",
                     "--allow-missed", *map(str, extra)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_solve_uses_the_models_joints_without_joints(arms_model_file, rig_files, tmp_path, capsys):
    code, out, err = _solve(capsys, arms_model_file, rig_files["taller"], tmp_path / "s", "--effectors",
                            "right_hand,left_hand")
    assert code == 0, err
    header = (tmp_path / "s.csv").read_text().splitlines()[0].split(",")
    assert any(h.startswith("CC_Base_L_Forearm.") for h in header)  # the left arm: 'arms', as at train
    assert "warning" not in err


@pytest.mark.parametrize("name, words", [
    ("cmu", "joint 0 is 'CC_Base_Hip'; cmu.bvh's joint 0 is 'Hips'"),
    ("rehung", "'CC_Base_L_ToeBase' hangs on joint 21"),
    ("channels", "has channels"),
])
def test_solve_refuses_a_bvh_of_another_rig_in_one_line(arms_model_file, rig_files, tmp_path, capsys, name, words):
    code, out, err = _solve(capsys, arms_model_file, rig_files[name], tmp_path / "s")
    assert code == 2
    assert err.startswith("gplvm-ik solve: error: the model was trained on a rig whose") and words in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_solve_refuses_joints_that_are_not_the_models(arms_model_file, rig_files, tmp_path, capsys):
    code, _, err = _solve(capsys, arms_model_file, rig_files["taller"], tmp_path / "s", "--joints", "upper")
    assert code == 2 and "are not the model's ('arms'" in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []
    np.savetxt(tmp_path / "t.csv", [[-0.2, 1.2, 0.3]], delimiter=",")
    code = cli.main(["solve", "--model", str(arms_model_file), "--targets", str(tmp_path / "t.csv"), "--joints",
                     "full", "--out", str(tmp_path / "s"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "are not the model's ('arms'" in err and not (tmp_path / "s.csv").exists()


def test_solve_refuses_a_skeleton_file_of_another_rig(arms_model_file, rig_files, tmp_path, capsys):
    load_bvh(rig_files["cmu"]).to_features(joints="arms").skeleton.save(tmp_path / "cmu.skel")
    np.savetxt(tmp_path / "t.csv", [[-20, 120, 30]], delimiter=",")
    code = cli.main(["solve", "--model", str(arms_model_file), "--skeleton", str(tmp_path / "cmu.skel"),
                     "--targets", str(tmp_path / "t.csv"), "--out", str(tmp_path / "s"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "cmu.skel's joint 0 is 'Hips'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s.csv").exists()


def test_pose_refuses_a_skeleton_file_of_another_rig_before_serving(arms_model_file, rig_files, tmp_path, capsys):
    pytest.importorskip("aiohttp")
    load_bvh(rig_files["cmu"]).to_features(joints="arms").skeleton.save(tmp_path / "cmu.skel")
    code = cli.main(["pose", "--model", str(arms_model_file), "--skeleton", str(tmp_path / "cmu.skel"),
                     "--port", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "cmu.skel's joint 0 is 'Hips'" in err and len(err.strip().splitlines()) == 1


def test_batch_refuses_a_clip_of_another_rig_before_any_work(arms_model_file, rig_files, tmp_path, capsys):
    code = cli.main(["batch", "--model", str(arms_model_file), "--bvh", str(rig_files["taller"]),
                     str(rig_files["cmu"]), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "cmu.bvh's joint 0 is 'Hips'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_an_old_model_file_solves_with_joints_and_says_what_it_lacks(arms_model_file, rig_files, tmp_path, capsys):
    old = old_model_file(ScaledGPLVM.load(arms_model_file), tmp_path / "old.gplvm")
    (tmp_path / "old.skel").write_bytes(arms_model_file.with_suffix(".skel").read_bytes())
    code, _, err = _solve(capsys, old, rig_files["taller"], tmp_path / "s", "--joints", "arms")
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gplvm-ik solve: warning: ") and "old.gplvm" in lines[0]
    assert "--joints must be given as at train" in lines[0]
    # Without --joints it cannot know the model's: the poses do not fit, one line, exit 2.
    code, _, err = _solve(capsys, old, rig_files["taller"], tmp_path / "s2")
    assert code == 2 and "see --joints" in err.strip().splitlines()[-1] and not (tmp_path / "s2.csv").exists()


def test_evaluate_refuses_a_test_file_of_another_rig(rig_files, tmp_path, capsys):
    code = cli.main(["evaluate", "--train", str(rig_files["train"]), "--test", str(rig_files["rehung"]),
                     "--method", "nn", "--joints", "arms", "--json", str(tmp_path / "o.json"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "the training files have a rig whose joint 22 'CC_Base_L_ToeBase' hangs on" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "o.json").exists()


def test_the_package_exports_model_rig():
    assert gplvm_ik.ModelRig is ModelRig
