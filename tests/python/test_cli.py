"""The gplvm-ik command: evaluate's JSON, the demo's files, bad input."""

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import solved_csv
from gltf_reference import joint_positions
from gplvm_ik import HierarchicalGPLVM, cli, load_bvh, load_model, methods, units
from gplvm_ik.model import ScaledGPLVM

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"
KEYS = {"method", "latent_dim", "train_frames", "train_seconds", "mm_per_unit", "inducing", "approximation", "tests",
        "effectors", "orientation_goals", "planted", "plant_from", "joints", "selection", "velocities", "root",
        "limits", "missing"}
TEST_KEYS = {"file", "frames", "hand_err_mm", "pose_err_deg", "pose_step_err_deg", "latent_jump_ratio",
             "ms_per_frame", "converged_fraction", "goals", "effectors", "goal_status", "missing_err_deg"}


def run(*args):
    return subprocess.run([sys.executable, "-m", "gplvm_ik", *map(str, args)], capture_output=True, text=True)


def check_schema(out):
    assert set(out) == KEYS
    for t in out["tests"]:
        assert set(t) == TEST_KEYS
        assert set(t["hand_err_mm"]) == {"mean", "max"} and set(t["pose_err_deg"]) == {"mean", "max"}
        assert set(t["pose_step_err_deg"]) == {"mean", "max"}
        assert set(t["ms_per_frame"]) == {"median", "p95", "p99", "max"}
        assert set(t["goal_status"]) == {"frames", "missed", "missed_frames", "worst_miss"}
        assert t["goal_status"]["frames"] == t["frames"]
        assert t["goal_status"]["missed"] == len(t["goal_status"]["missed_frames"])
        assert t["converged_fraction"] == pytest.approx(1 - t["goal_status"]["missed"] / t["frames"])


@pytest.mark.parametrize("method", cli.EVALUATE_METHODS)
def test_evaluate_writes_the_schema_and_meets_targets(catch_files, tmp_path, method):
    args = ["evaluate", "--train", *catch_files[:3], "--test", catch_files[3], f"{catch_files[0]}:5-25",
            "--method", method, "--max-iters", "60", "--json", tmp_path / "out.json", "--quiet"]
    r = run(*args)
    assert r.returncode == 0, r.stderr
    assert "assuming 1000 mm per file unit (metres)" in r.stderr
    out = json.loads((tmp_path / "out.json").read_text())
    check_schema(out)
    # The frame time by its tail, as the JSON has it.
    for t in out["tests"]:
        ms = t["ms_per_frame"]
        assert f"ms/frame median {ms['median']:.3g}, p99 {ms['p99']:.3g}, max {ms['max']:.3g}" in r.stdout, r.stdout
    assert out["method"] == method and out["mm_per_unit"] == 1000.0 and len(out["tests"]) == 2
    assert (out["selection"] is None) == (method != "auto")
    assert out["tests"][1]["file"] == "catch0.bvh:5-25" and out["tests"][1]["frames"] == 20
    for t in out["tests"]:
        assert t["hand_err_mm"]["max"] < 1.0
        # The goal's error by FK of the solved poses is the solver's own report.
        for k in ("mean", "max"):
            assert t["effectors"]["right_hand"]["err_mm"][k] == pytest.approx(t["hand_err_mm"][k], rel=1e-6, abs=1e-9)
        assert t["converged_fraction"] == 1.0
        assert (t["latent_jump_ratio"] is None) == (method in ("dls", "nn", "mean"))
        assert t["missing_err_deg"] is None
    # A rerun with the same seed gives the same numbers (timings aside).
    r2 = run(*args[:-3], "--json", tmp_path / "again.json", "--quiet")
    again = json.loads((tmp_path / "again.json").read_text())
    if method == "auto":
        assert again["selection"]["table"] == out["selection"]["table"]
    for a, b in zip(out["tests"], again["tests"]):
        assert a["pose_err_deg"] == b["pose_err_deg"] and a["hand_err_mm"] == b["hand_err_mm"]
        assert a["latent_jump_ratio"] == b["latent_jump_ratio"]
    assert r2.returncode == 0


@pytest.mark.skipif(not CMU.is_dir(), reason="../shared/data/cmu is not present")
def test_evaluate_on_real_cmu_trials(tmp_path):
    r = run("evaluate", "--train", CMU / "006_02.bvh", CMU / "006_10.bvh", "--test", CMU / "006_14.bvh",
            "--method", "sgplvm", "--max-train-frames", "200", "--max-iters", "40", "--fps", "25", "--json",
            tmp_path / "cmu.json", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "(centimetres)" in r.stderr
    assert "gplvm-ik evaluate: resampled 3 of 3 files to 25 Hz (--fps): 3 from 60 Hz" in r.stderr
    out = json.loads((tmp_path / "cmu.json").read_text())
    check_schema(out)
    assert out["mm_per_unit"] == 10.0 and out["train_frames"] == 200
    assert out["tests"][0]["frames"] == 100


def test_mm_per_unit_inference_on_real_rigs():
    if not CMU.is_dir():
        pytest.skip("../shared/data/cmu is not present")
    from gplvm_ik import load_bvh
    assert units.infer_mm_per_unit(load_bvh(CMU / "002_05.bvh").skeleton)[0] == 10.0
    assert units.infer_mm_per_unit(load_bvh(CMU / "143_20_30fps.bvh").skeleton)[1] == "CMU ASF units"


@pytest.mark.parametrize("args, message", [
    (["evaluate", "--train", "missing.bvh", "--test", "missing.bvh", "--method", "dls", "--json", "o.json"],
     "no such file: missing.bvh"),
    (["evaluate", "--train", "{f}:9-3", "--test", "{f}", "--method", "dls", "--json", "o.json"], "bad range"),
    (["evaluate", "--train", "{f}:0-9999", "--test", "{f}", "--method", "dls", "--json", "o.json"],
     "outside"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "magic", "--json", "o.json"],
     "unknown method 'magic'"),
    (["evaluate", "--train", "{f}"], "required"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "nn", "--effectors", "right_hand,lefthand", "--json",
      "o.json"], "unknown effector 'lefthand': neither a common effector"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "nn", "--effectors", "right_hand,left_hand", "--json",
      "o.json"], "effector 'left_hand' is on joint 'left_hand', which joints='upper' does not model"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "nn", "--orientation", "head", "--json", "o.json"],
     "orientation goals need their effector among the effectors (right_hand); not among them: head"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "nn", "--joints", "legs", "--json", "o.json"],
     "unknown joint preset 'legs'"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "nn", "--joints", "full", "--json", "o.json"],
     "cannot recognise this rig for joints='full' (no joint for: right_thigh"),
    (["solve", "--model", "{f}", "--effectors", "right_hand,,head", "--targets", "t.csv"], "empty effector name"),
    (["solve", "--model", "{f}"], "one of the arguments --targets --bvh is required"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "nn", "--folds", "3", "--json", "o.json"],
     "--folds choose among models for --method auto only"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "auto", "--kinds", "bc,magic", "--json", "o.json"],
     "unknown model kind(s) magic for selection"),
    (["select", "--train", "{f}", "--kinds", "paper"], "paper is sgplvm with restarts 0"),
    (["select", "--train", "{f}", "--latent-dims", "2,x"], "--latent-dims needs comma-separated whole numbers"),
    (["select", "--train", "{f}", "--workers", "0"], "--workers must be >= 1"),
    (["evaluate", "--train", "{f}", "--test", "{f}", "--method", "auto", "--inducing", "20", "--json", "o.json"],
     "--method auto selects among dense models"),
])
def test_bad_command_lines_give_one_line_errors(catch_files, tmp_path, args, message):
    args = [a.replace("{f}", str(catch_files[0])) for a in args]
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", *args], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode != 0
    assert message in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.parametrize("method", ["sgplvm", "hier", "nn", "dls", "oracle"])
def test_evaluate_with_several_goals_and_a_head_orientation(catch_files, tmp_path, method):
    r = run("evaluate", "--train", *catch_files[:3], "--test", catch_files[3], "--method", method, "--max-iters", "60",
            "--effectors", "right_hand,head", "--orientation", "head", "--json", tmp_path / "g.json", "--quiet")
    assert r.returncode == 0, r.stderr
    out = json.loads((tmp_path / "g.json").read_text())
    check_schema(out)
    assert out["effectors"] == ["right_hand", "head"] and out["orientation_goals"] == ["head"]
    t = out["tests"][0]
    assert t["goals"] == "right_hand+head +head orientation"
    assert set(t["effectors"]) == {"right_hand", "head"}
    assert set(t["effectors"]["head"]) == {"err_mm", "orientation_err_deg"}
    assert set(t["effectors"]["right_hand"]) == {"err_mm"}
    for e in t["effectors"].values():  # every goal met, measured by FK of the solved poses
        assert e["err_mm"]["max"] < 1.0
    assert t["effectors"]["head"]["orientation_err_deg"]["max"] < 0.1
    assert t["converged_fraction"] == 1.0


def test_solve_with_several_goals_from_a_csv(catch_files, tmp_path):
    r = run("train", "--bvh", *catch_files[:3], "--out", tmp_path / "m.gplvm", "--max-iters", "30", "--quiet")
    assert r.returncode == 0, r.stderr
    from gplvm_ik import Skeleton, load_bvh
    skeleton = Skeleton.load(tmp_path / "m.skel")
    assert skeleton.effectors == ["right_hand", "head"]
    truth = load_bvh(catch_files[3]).to_features()
    Y = truth.Y[:5]
    table = np.hstack([skeleton.effector_positions(Y, "right_hand"), skeleton.effector_positions(Y, "head"),
                       skeleton.effector_orientations(Y, "head")])
    np.savetxt(tmp_path / "t.csv", table, delimiter=",")
    r = run("solve", "--model", tmp_path / "m.gplvm", "--targets", tmp_path / "t.csv", "--effectors",
            "right_hand,head", "--orientation", "head", "--out", tmp_path / "solved", "--quiet")
    assert r.returncode == 0, r.stderr
    solved = solved_csv.poses(tmp_path / "solved.csv")[:, 2:]
    np.testing.assert_allclose(skeleton.effector_positions(solved, "head"), table[:, 3:6], atol=1e-6)
    np.testing.assert_allclose(skeleton.effector_positions(solved, "right_hand"), table[:, :3], atol=1e-6)
    np.savetxt(tmp_path / "short.csv", table[:, :6], delimiter=",")
    r = run("solve", "--model", tmp_path / "m.gplvm", "--targets", tmp_path / "short.csv", "--effectors",
            "right_hand,head", "--orientation", "head", "--out", tmp_path / "s", "--quiet")
    assert r.returncode == 2 and "must have 10 columns (x, y, z per effector: right_hand, head; then w, x, y, z per " \
        "orientation goal: head); it has 6" in r.stderr


def test_demo_writes_every_file(demo_dir):
    names = {p.name for p in demo_dir.iterdir()}
    assert {"fig1_latent.png", "fig2_train_ik.png", "fig3_test_ik.png", "fig4_poses.png", "metrics.json",
            "model.gplvm", "model.skel", "report.html"} <= names
    assert {f"{n}_{k}.{x}" for n in ("train", "test") for k in ("truth", "ik", "dls") for x in ("bvh", "glb")} <= names
    assert not [n for n in names if ".tmp" in n]
    metrics = json.loads((demo_dir / "metrics.json").read_text())
    assert metrics["results"]["train"]["sgplvm"]["hand_err_mm"]["max"] < 1.0
    for fig in ("fig1_latent.png", "fig4_poses.png"):
        assert (demo_dir / fig).read_bytes()[:4] == b"\x89PNG"


def test_evaluate_plot_writes_the_pose_strips(catch_files, tmp_path):
    r = run("evaluate", "--train", *catch_files[:3], "--test", catch_files[3], "--method", "nn",
            "--json", tmp_path / "m.json", "--plot", tmp_path / "figs", "--quiet")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "figs" / "fig4_poses.png").read_bytes()[:4] == b"\x89PNG"
    r = run("evaluate", "--train", *catch_files[:2], "--test", catch_files[2], catch_files[3], "--method", "dls",
            "--json", tmp_path / "m2.json", "--plot", tmp_path / "figs2", "--quiet")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "figs2").iterdir()) == ["fig4_poses_1_catch2.bvh.png",
                                                                        "fig4_poses_2_catch3.bvh.png"]


def test_train_and_solve(catch_files, tmp_path):
    r = run("train", "--bvh", *catch_files[:3], "--out", tmp_path / "m.gplvm", "--max-iters", "30", "--quiet")
    assert r.returncode == 0, r.stderr
    targets = np.array([[-0.2, 0.9, 0.35], [-0.22, 0.92, 0.36]])
    np.savetxt(tmp_path / "t.csv", targets, delimiter=",")
    r = run("solve", "--model", tmp_path / "m.gplvm", "--targets", tmp_path / "t.csv", "--out",
            tmp_path / "solved", "--quiet")
    assert r.returncode == 0, r.stderr
    solved = solved_csv.poses(tmp_path / "solved.csv")
    assert solved.shape[0] == 2 and (tmp_path / "solved.bvh").exists()
    r = run("solve", "--model", tmp_path / "m.gplvm", "--bvh", catch_files[3], "--out", tmp_path / "s2", "--quiet",
            "--gltf")
    assert r.returncode == 0, r.stderr
    assert "s2.glb" in r.stdout
    # s2.glb holds the solved poses of s2.csv, in metres (the files are).
    skeleton = load_bvh(catch_files[3]).to_features().skeleton
    Y = solved_csv.poses(tmp_path / "s2.csv")[:, 2:]
    P = skeleton.joint_positions(Y)
    np.testing.assert_allclose(joint_positions(tmp_path / "s2.glb", skeleton.joint_names), P, atol=1e-6 * np.ptp(P))
    r = _run_without("pygltflib", "solve", "--model", tmp_path / "m.gplvm", "--bvh", catch_files[3], "--out",
                     tmp_path / "s3", "--quiet", "--gltf")
    assert r.returncode == 2 and "--gltf needs pygltflib" in r.stderr and "gplvm_ik[gltf]" in r.stderr
    assert not (tmp_path / "s3.csv").exists()


@pytest.mark.parametrize("kind", methods.TRAIN_KINDS)
def test_train_makes_every_kind_of_model(catch_files, tmp_path, kind):
    q = 3 if kind == "bc+lle" else 2
    r = run("train", "--bvh", *catch_files[:3], "--kind", kind, "--latent-dim", q, "--out", tmp_path / "m.gplvm",
            "--max-iters", "10", "--quiet")
    assert r.returncode == 0, r.stderr
    assert f"trained a {kind} model (q = {q})" in r.stdout
    model = load_model(tmp_path / "m.gplvm")
    want = methods.MODEL_KINDS[kind]
    assert model.latent_dim == q
    if want.get("model") == "hierarchical":
        assert isinstance(model, HierarchicalGPLVM) and model.core.root_latent_dim == q
        assert [name for name, _ in model.parts] == ["torso", "right_arm"]  # the default joints, "upper"
        return
    assert model.has_back_constraints == (want.get("back_constraints") == "rbf")
    assert model.dynamics == want.get("dynamics")
    assert model.topology == want.get("topology")


def test_train_refuses_kinds_that_make_no_model_and_takes_inducing_with_lle(catch_files, tmp_path):
    for kind in ("dls", "nn", "oracle", "magic"):
        r = run("train", "--bvh", *catch_files[:2], "--kind", kind, "--out", tmp_path / "m.gplvm", "--quiet")
        assert r.returncode == 2
        assert r.stderr.count("\n") == 1 and f"--kind {kind} makes no model" in r.stderr, r.stderr
        assert ", ".join(methods.TRAIN_KINDS) in r.stderr
    assert not (tmp_path / "m.gplvm").exists()
    r = run("train", "--bvh", *catch_files[:2], "--kind", "lle", "--inducing", "12", "--out", tmp_path / "s.gplvm",
            "--max-iters", "5", "--quiet")
    assert r.returncode == 0, r.stderr
    sparse = ScaledGPLVM.load(tmp_path / "s.gplvm")
    assert sparse.is_sparse and sparse.topology == "lle"
    r = run("train", "--bvh", *catch_files[:2], "--kind", "bc", "--inducing", "12", "--out", tmp_path / "b.gplvm",
            "--quiet")
    assert r.returncode == 2 and "not with back constraints" in r.stderr


def _run_without(module, *args, cwd=None):
    """The command with ``module`` unimportable, as on a host without that extra."""
    code = f"import sys; sys.modules[{module!r}] = None; from gplvm_ik.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_without_matplotlib_the_figures_ask_for_the_plots_extra(catch_files, tmp_path):
    r = _run_without("matplotlib", "demo", "--out", tmp_path / "out", "--trials", "2", "--max-iters", "5")
    assert r.returncode == 2
    assert r.stderr.strip() == ("gplvm-ik demo: error: the demo (its figures) needs matplotlib, which is not "
                                "installed: pip install 'gplvm_ik[plots]'")
    assert not (tmp_path / "out" / "model.gplvm").exists()  # it said so before training
    r = _run_without("matplotlib", "evaluate", "--train", *catch_files[:2], "--test", catch_files[2], "--method",
                     "dls", "--json", tmp_path / "m.json", "--plot", tmp_path / "figs", "--quiet")
    assert r.returncode == 2 and "--plot needs matplotlib" in r.stderr and "gplvm_ik[plots]" in r.stderr
    assert not (tmp_path / "m.json").exists()
    # Everything that draws nothing works without it.
    r = _run_without("matplotlib", "evaluate", "--train", *catch_files[:2], "--test", catch_files[2], "--method",
                     "dls", "--json", tmp_path / "m.json", "--quiet")
    assert r.returncode == 0, r.stderr
    code = ("import sys; sys.modules['matplotlib'] = None\nfrom gplvm_ik import plots, MissingExtraError\n"
            "try:\n    plots.ik_result('x.png', 25, None, None, None, 'title')\n"
            "except MissingExtraError as e:\n    print(e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.stdout.strip() == "plotting needs matplotlib, which is not installed: pip install 'gplvm_ik[plots]'"


def test_evaluate_and_solve_take_the_bounds(tmp_path, catch_files, catch_model_file):
    """--root and --limits reach every method and the JSON says which; a bad
    margin is one line, exit 2, before any work."""
    js = tmp_path / "m.json"
    for method in ("sgplvm", "nn", "dls"):
        r = run("evaluate", "--train", *map(str, catch_files[:2]), "--test", str(catch_files[3]), "--method", method,
                "--max-iters", "20", "--root", "fixed", "--limits", "data", "--json", str(js), "--quiet")
        assert r.returncode == 0, r.stderr
        out = json.loads(js.read_text())
        assert (out["root"], out["limits"]) == ("fixed", "data")
    r = run("evaluate", "--train", *map(str, catch_files[:2]), "--test", str(catch_files[3]), "--method", "dls",
            "--root", "bounded", "--root-margin", "-1", "--json", str(tmp_path / "bad.json"), "--quiet")
    assert r.returncode == 2 and "--root-margin must be finite and >= 0" in r.stderr
    assert not (tmp_path / "bad.json").exists()
    r = run("solve", "--model", str(catch_model_file), "--bvh", str(catch_files[3]), "--root", "fixed",
            "--out", str(tmp_path / "s"), "--quiet", "--allow-missed")
    assert r.returncode == 0, r.stderr
    Y = np.loadtxt(tmp_path / "s.csv", delimiter=",", skiprows=1, usecols=range(2, 9))  # the root's entries
    np.testing.assert_allclose(Y, np.broadcast_to(Y[0], Y.shape), atol=1e-9)
