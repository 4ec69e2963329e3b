"""glTF 2.0 export: every joint of every frame where our FK puts it (read
back by gltf_reference.py, a reader written from the specification), the
stick figure skinned to the bones, and the Khronos validator's verdict
(node and the npm package gltf-validator, which `make test` installs into
build/node; without them that test skips and says why)."""

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

from gltf_reference import Gltf
from gplvm_ik import datasets, load_bvh
from gplvm_ik.gltf import write_gltf

ROOT = pathlib.Path(__file__).resolve().parents[2]
CMU = ROOT.parent / "shared" / "data" / "cmu"
VALIDATOR_DIR = pathlib.Path(os.environ.get("GPLVM_IK_NODE_DIR", ROOT / "build" / "node"))
VALIDATE = ROOT / "tools" / "node" / "validate_gltf.js"
NODE = shutil.which("node")
pytest.importorskip("pygltflib", reason="pygltflib is not installed (pip install 'gplvm_ik[gltf]')")


def moving_catch(seed=2):
    """A synthetic catch whose root has a bone offset and walks away from the origin."""
    d = datasets.synthetic_catches(n_trials=1, seed=seed)
    is_root = (d.skeleton.parents < 0)[:, None]
    skeleton = d.skeleton.with_offsets(d.skeleton.offsets + np.array([0.3, 0.6, -0.2]) * is_root)
    Y = d.poses.Y.copy()
    Y[:, :3] += np.linspace([0, 0, 0], [1.5, 0.1, -2.0], len(Y))
    return skeleton, Y


def cases():
    """(label, skeleton, poses [T, D], metres per unit) to export."""
    skeleton, Y = moving_catch()
    yield "moving catch", skeleton, Y, 1.0
    if CMU.is_dir():
        motion = load_bvh(CMU / "143_20_30fps.bvh")  # every joint of a real rig, in ASF units
        yield "CMU 143_20", motion.skeleton, motion.features()[::10], 2.54 / 45.0


def joint_worlds(path, skeleton):
    """World matrices [T, J, 4, 4] of the skeleton's joints as the file defines them."""
    g = Gltf(path)
    _, W = g.world_matrices()
    return g, W[:, [g.node_index(n) for n in skeleton.joint_names]]


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("label, skeleton, Y, scale", [pytest.param(*c, id=c[0]) for c in cases()])
def test_every_joint_of_every_frame_is_where_our_fk_puts_it(tmp_path, suffix, label, skeleton, Y, scale):
    path = tmp_path / f"motion{suffix}"
    write_gltf(path, skeleton, Y, 1 / 25, metres_per_unit=scale)
    g, W = joint_worlds(path, skeleton)
    ours = skeleton.joint_positions(Y) * scale
    size = np.ptp(ours.reshape(-1, 3), axis=0).max()
    assert W.shape[:2] == ours.shape[:2]
    np.testing.assert_allclose(W[..., :3, 3], ours, rtol=0, atol=1e-6 * size)
    # The rotations too: a joint's world frame carries its effector (the hand tip) where we do.
    for name in skeleton.effectors:
        joint, offset = skeleton.effector(name)
        j = skeleton.joint_index(joint)
        tip = W[:, j, :3, :3] @ (offset * scale) + W[:, j, :3, 3]
        np.testing.assert_allclose(tip, skeleton.effector_positions(Y, name) * scale, rtol=0, atol=1e-6 * size)
    times = g.accessor(g.json["animations"][0]["samplers"][0]["input"])[:, 0]
    np.testing.assert_allclose(times, np.arange(len(Y)) / 25, rtol=1e-6)
    assert len(g.json["animations"]) == 1 and g.json["asset"]["version"] == "2.0"


def test_the_stick_figure_follows_the_bones(tmp_path):
    """Skinned as a viewer skins it (sum of weight x joint world x inverse
    bind matrix), every stick runs from a joint to its child or effector at
    every frame: the inverse bind matrices and joint weights are right."""
    skeleton, Y = moving_catch(seed=4)
    write_gltf(tmp_path / "m.glb", skeleton, Y, 1 / 25)
    g, W = joint_worlds(tmp_path / "m.glb", skeleton)
    skin = g.json["skins"][0]
    mesh_node = next(n for n in g.json["nodes"] if "mesh" in n)
    assert mesh_node["skin"] == 0 and "translation" not in mesh_node and "children" not in mesh_node
    assert [g.json["nodes"][i]["name"] for i in skin["joints"]] == skeleton.joint_names
    prim = g.json["meshes"][0]["primitives"][0]
    V = g.accessor(prim["attributes"]["POSITION"])
    joints = g.accessor(prim["attributes"]["JOINTS_0"]).astype(int)
    weights = g.accessor(prim["attributes"]["WEIGHTS_0"])
    ibm = g.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
    P = skeleton.joint_positions(Y)
    size = np.ptp(P.reshape(-1, 3), axis=0).max()
    tips = np.stack([skeleton.effector_positions(Y, e) for e in skeleton.effectors], axis=1)
    points = np.concatenate([P, tips], axis=1)  # [T, J + E, 3]: where a stick may end
    Vh = np.hstack([V, np.ones((len(V), 1))])
    ends_used = set()
    for t in range(len(Y)):
        skinning = np.einsum("vk,vkab,vkbc->vac", weights, W[t][joints], ibm[joints])
        skinned = np.einsum("vab,vb->va", skinning, Vh)[:, :3]
        for ends in (skinned[0::6], skinned[1::6]):  # each stick's head and tail
            d = np.linalg.norm(ends[:, None] - points[t][None], axis=-1)
            assert d.min(axis=1).max() < 1e-5 * size, f"frame {t}: a stick ends away from every joint"
            ends_used |= set(d.argmin(axis=1).tolist())
    # Every joint that is not on its parent, and every effector, has a stick.
    on_parent = {j for j, p in enumerate(skeleton.parents)
                 if p >= 0 and np.linalg.norm(skeleton.offsets[j]) < 1e-6 * size}
    assert ends_used == set(range(points.shape[1])) - on_parent
    # The rest of the skin: the bind pose's joints put each vertex back where it is stored.
    rest = skeleton.rest_pose()
    write_gltf(tmp_path / "rest.glb", skeleton, rest[None], 1 / 25)
    _, W_rest = joint_worlds(tmp_path / "rest.glb", skeleton)
    np.testing.assert_allclose(W_rest[0] @ ibm, np.tile(np.eye(4), (len(ibm), 1, 1)), atol=1e-6)


def test_lengths_are_scaled_to_metres_and_nothing_else_is(tmp_path):
    skeleton, Y = moving_catch()
    write_gltf(tmp_path / "m.glb", skeleton, Y, 1 / 30)
    write_gltf(tmp_path / "cm.glb", skeleton, Y, 1 / 30, metres_per_unit=0.01)
    _, W = joint_worlds(tmp_path / "m.glb", skeleton)
    _, Wcm = joint_worlds(tmp_path / "cm.glb", skeleton)
    np.testing.assert_allclose(Wcm[..., :3, 3], 0.01 * W[..., :3, 3], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(Wcm[..., :3, :3], W[..., :3, :3], atol=1e-6)
    bare = tmp_path / "bare.gltf"
    write_gltf(bare, skeleton, Y[:1], 1 / 30, stick_figure=False)  # one frame, no mesh
    doc = json.loads(bare.read_text())
    assert "meshes" not in doc and "skins" not in doc and len(doc["nodes"]) == skeleton.num_joints


def test_bad_input_is_a_value_error_and_leaves_the_old_file(tmp_path):
    skeleton, Y = moving_catch()
    path = tmp_path / "keep.glb"
    path.write_bytes(b"old")
    bad_nan = Y.copy()
    bad_nan[3, 5] = np.nan
    for args, message in [((Y[:, :-1], 1 / 25), r"Y must be \[T, 27\]"), ((bad_nan, 1 / 25), "finite"),
                          ((Y, 0.0), "frame_time"), ((np.zeros((0, 27)), 1 / 25), "T >= 1")]:
        with pytest.raises(ValueError, match=message):
            write_gltf(path, skeleton, *args)
    with pytest.raises(ValueError, match="metres_per_unit"):
        write_gltf(path, skeleton, Y, 1 / 25, metres_per_unit=-1)
    assert path.read_bytes() == b"old" and os.listdir(tmp_path) == ["keep.glb"]


def test_without_pygltflib_the_export_asks_for_the_gltf_extra(tmp_path):
    code = ("import sys; sys.modules['pygltflib'] = None\n"
            "from gplvm_ik import datasets, MissingExtraError\nfrom gplvm_ik.gltf import write_gltf\n"
            "d = datasets.synthetic_catches(n_trials=1, seed=0)\n"
            "try:\n    write_gltf('x.glb', d.skeleton, d.poses.Y, 0.04)\n"
            "except MissingExtraError as e:\n    print(e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.stdout.strip() == "glTF export needs pygltflib, which is not installed: pip install 'gplvm_ik[gltf]'"


def validate(path) -> dict:
    r = subprocess.run([NODE, str(VALIDATE), str(VALIDATOR_DIR), str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


needs_validator = pytest.mark.skipif(
    NODE is None or not (VALIDATOR_DIR / "node_modules" / "gltf-validator").is_dir(),
    reason=f"node or the npm package gltf-validator is missing (looked in {VALIDATOR_DIR}; tools/node_deps.sh "
           "installs it, and make test runs that)")


@needs_validator
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_the_khronos_validator_finds_no_error_and_no_warning(tmp_path, suffix):
    files = []
    for k, (label, skeleton, Y, scale) in enumerate(cases()):
        files.append(tmp_path / f"{k}{suffix}")
        write_gltf(files[-1], skeleton, Y, 1 / 25, metres_per_unit=scale)
    skeleton, Y = moving_catch()
    files.append(tmp_path / f"bare{suffix}")
    write_gltf(files[-1], skeleton, Y[:1], 1 / 25, stick_figure=False)
    for path in files:
        report = validate(path)
        issues = report["issues"]
        assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), json.dumps(issues["messages"], indent=1)
        assert not issues["truncated"] and report["info"]["animationCount"] == 1


@needs_validator
def test_the_validator_check_can_fail(tmp_path):
    skeleton, Y = moving_catch()
    write_gltf(tmp_path / "m.gltf", skeleton, Y, 1 / 25)
    doc = json.loads((tmp_path / "m.gltf").read_text())
    doc["nodes"][1]["rotation"] = [0.0, 0.0, 0.6, 0.6]  # in range, not unit
    (tmp_path / "broken.gltf").write_text(json.dumps(doc))
    issues = validate(tmp_path / "broken.gltf")["issues"]
    assert issues["numErrors"] >= 1, issues
    assert "ROTATION_NON_UNIT" in [m["code"] for m in issues["messages"]], issues["messages"]
