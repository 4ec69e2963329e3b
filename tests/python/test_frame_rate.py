"""The clip's own frame rate: kept by default in training features, solving
and output; --fps resamples on request and says so; frame ranges count the
file's own frames, or seconds with an s suffix."""

import json
import pathlib

import numpy as np
import pytest

from gplvm_ik import ScaledGPLVM, cli, datasets, load_bvh, write_bvh
from gplvm_ik.cli import files

CMU = pathlib.Path(__file__).resolve().parents[2].parent / "shared" / "data" / "cmu"


@pytest.fixture(scope="module")
def clip120(tmp_path_factory):
    """A synthetic catch (25 Hz) resampled to 120 Hz and written by the
    package's BVH writer: about 1.6 s, 200 frames."""
    folder = tmp_path_factory.mktemp("rate")
    data = datasets.synthetic_catches(n_trials=2, seed=7).poses.trial(0)
    data.to_bvh(folder / "catch25.bvh")
    fine = load_bvh(folder / "catch25.bvh").to_features(fps=120)
    write_bvh(folder / "catch120.bvh", fine.skeleton, fine.Y, 1.0 / 120)
    return folder / "catch120.bvh"


@pytest.fixture(scope="module")
def model120(clip120, tmp_path_factory):
    out = tmp_path_factory.mktemp("model120") / "m.gplvm"
    assert cli.main(["train", "--bvh", str(clip120), "--out", str(out), "--max-iters", "15", "--quiet"]) == 0
    return out


def _same_poses(A, B):
    """Root translations equal and every quaternion the same rotation (either sign)."""
    np.testing.assert_allclose(A[:, :3], B[:, :3], atol=1e-9)
    qa, qb = A[:, 3:].reshape(len(A), -1, 4), B[:, 3:].reshape(len(B), -1, 4)
    np.testing.assert_allclose(np.abs(np.sum(qa * qb, axis=2)), 1.0, atol=1e-9)


def test_features_keep_the_files_rate_unless_asked(clip120):
    motion = load_bvh(clip120)
    assert motion.fps == pytest.approx(120.0)
    data = motion.to_features()
    assert data.fps == pytest.approx(120.0) and len(data.Y) == motion.num_frames
    thirty = motion.to_features(fps=30)
    assert thirty.fps == 30.0 and len(thirty.Y) == int(np.floor(motion.duration * 30 + 1e-6)) + 1
    _same_poses(thirty.Y[:5], data.Y[:20:4])  # every 4th frame of 120 Hz is one at 30 Hz
    assert motion.to_features(velocities=True).skeleton.velocity_fps == pytest.approx(120.0)


def test_a_120_hz_file_keeps_its_rate_through_train_and_solve(clip120, model120, tmp_path, capsys):
    capsys.readouterr()
    frames = load_bvh(clip120).num_frames
    model = ScaledGPLVM.load(model120)
    assert model.rig.fps == pytest.approx(120.0) and len(model.Y) == frames  # not resampled to 25 Hz
    # Solving the file: its own rate in and out.
    assert cli.main(["solve", "--model", str(model120), "--bvh", str(clip120), "--out", str(tmp_path / "s"),
                     "--quiet", "--allow-missed", "--gltf"]) == 0
    out = capsys.readouterr()
    assert f"solved {frames} frames at 120 Hz" in out.out and "resampled" not in out.err
    solved = load_bvh(tmp_path / "s.bvh")
    assert solved.num_frames == frames and solved.fps == pytest.approx(120.0, rel=1e-8)
    assert "Frame Time: 0.00833333333" in (tmp_path / "s.bvh").read_text()
    gltf = json.loads(_gltf_json(tmp_path / "s.glb"))
    assert gltf["accessors"][gltf["animations"][0]["samplers"][0]["input"]]["max"][0] == \
        pytest.approx((frames - 1) / 120, rel=1e-6)
    # Targets from a CSV: the rows are at the model's training rate unless --fps says.
    np.savetxt(tmp_path / "t.csv", [[-0.2, 0.9, 0.35], [-0.21, 0.91, 0.35]], delimiter=",")
    assert cli.main(["solve", "--model", str(model120), "--targets", str(tmp_path / "t.csv"), "--out",
                     str(tmp_path / "t_out"), "--quiet", "--allow-missed"]) == 0
    assert load_bvh(tmp_path / "t_out.bvh").fps == pytest.approx(120.0, rel=1e-8)
    assert cli.main(["solve", "--model", str(model120), "--targets", str(tmp_path / "t.csv"), "--out",
                     str(tmp_path / "t50"), "--fps", "50", "--quiet", "--allow-missed"]) == 0
    assert load_bvh(tmp_path / "t50.bvh").fps == pytest.approx(50.0)
    # batch: each clip's BVH at its rate.
    assert cli.main(["batch", "--model", str(model120), "--bvh", str(clip120), "--out", str(tmp_path / "b"),
                     "--quiet", "--allow-missed"]) == 0
    batch = load_bvh(tmp_path / "b" / "catch120_ik.bvh")
    assert batch.num_frames == frames and batch.fps == pytest.approx(120.0, rel=1e-8)


def _gltf_json(path) -> str:
    raw = pathlib.Path(path).read_bytes()
    length = int.from_bytes(raw[12:16], "little")
    return raw[20:20 + length].decode()


def test_fps_resamples_on_request_and_says_so(clip120, model120, tmp_path, capsys):
    capsys.readouterr()
    assert cli.main(["solve", "--model", str(model120), "--bvh", str(clip120), "--fps", "30", "--out",
                     str(tmp_path / "s"), "--quiet", "--allow-missed"]) == 0
    out = capsys.readouterr()
    assert "gplvm-ik solve: resampled 1 of 1 file to 30 Hz (--fps): 1 from 120 Hz" in out.err
    want = len(load_bvh(clip120).to_features(fps=30).Y)
    assert f"solved {want} frames at 30 Hz" in out.out
    solved = load_bvh(tmp_path / "s.bvh")
    assert solved.num_frames == want and solved.fps == pytest.approx(30.0)
    # Training at another rate: the model keeps that one.
    assert cli.main(["train", "--bvh", str(clip120), "--fps", "40", "--out", str(tmp_path / "m40.gplvm"),
                     "--max-iters", "5", "--quiet"]) == 0
    out = capsys.readouterr()
    assert "resampled 1 of 1 file to 40 Hz (--fps): 1 from 120 Hz" in out.err and "at 40 Hz" in out.out
    assert ScaledGPLVM.load(tmp_path / "m40.gplvm").rig.fps == 40.0
    # The rate it is at already: said, nothing resampled.
    assert cli.main(["train", "--bvh", str(clip120), "--fps", "120", "--out", str(tmp_path / "m120.gplvm"),
                     "--max-iters", "5", "--quiet"]) == 0
    assert "--fps 120: 1 file at 120 Hz already, none resampled" in capsys.readouterr().err


def test_ranges_count_the_files_own_frames_or_seconds(clip120):
    whole = load_bvh(clip120).to_features()
    frames = files.load_spec(files.parse_spec(f"{clip120}:30-90"))
    assert len(frames.Y) == 60 and frames.fps == pytest.approx(120.0) and frames.sources == ["catch120.bvh:30-90"]
    _same_poses(frames.Y, whole.Y[30:90])
    seconds = files.load_spec(files.parse_spec(f"{clip120}:0.25s-0.75s"))  # frames 30 to 89 at 120 Hz
    assert seconds.sources == ["catch120.bvh:0.25s-0.75s"]
    np.testing.assert_array_equal(seconds.Y, frames.Y)
    # Resampled, a range still counts the file's frames: 0.5 s at 30 Hz.
    assert len(files.load_spec(files.parse_spec(f"{clip120}:30-90"), fps=30).Y) == 15


@pytest.mark.parametrize("spec, message", [
    ("{f}:2s-900", "give both ends in frames (500-900) or both in seconds (2s-4.5s)"),
    ("{f}:3s-1s", "END must be greater than START"),
    ("{f}:a-b", "use path.bvh:START-END in the file's frames (500-900) or seconds (2s-4.5s)"),
    ("{f}:0-99999", "range 0-99999 is outside"),
    ("{f}:1s-99s", "range 1s-99s is outside"),
])
def test_bad_ranges_are_one_line_errors(clip120, tmp_path, capsys, spec, message):
    code = cli.main(["train", "--bvh", spec.replace("{f}", str(clip120)), "--out", str(tmp_path / "m.gplvm"),
                     "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    if "outside" in message:
        frames = load_bvh(clip120).num_frames
        assert f"{frames} frames at 120 Hz" in err
    assert list(tmp_path.iterdir()) == []


def test_training_files_of_different_rates_need_fps(clip120, catch_files, tmp_path, capsys):
    code = cli.main(["train", "--bvh", str(catch_files[0]), str(clip120), "--out", str(tmp_path / "m.gplvm"),
                     "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "different frame rates (catch0.bvh 25 Hz, catch120.bvh 120 Hz): pass --fps" in err
    assert not (tmp_path / "m.gplvm").exists()
    assert cli.main(["train", "--bvh", str(catch_files[0]), str(clip120), "--fps", "25", "--out",
                     str(tmp_path / "m.gplvm"), "--max-iters", "5", "--quiet"]) == 0
    assert "resampled 1 of 2 files to 25 Hz (--fps): 1 from 120 Hz" in capsys.readouterr().err
    for bad in ("0", "-5", "nan"):
        assert cli.main(["train", "--bvh", str(clip120), "--fps", bad, "--out", str(tmp_path / "x.gplvm")]) == 2
        assert "--fps must be a rate > 0" in capsys.readouterr().err
    assert cli.main(["train", "--fps", "30", "--out", str(tmp_path / "x.gplvm")]) == 2
    assert "--fps apply to BVH files" in capsys.readouterr().err


def test_evaluate_counts_test_ranges_in_the_files_frames(clip120, tmp_path, capsys):
    assert cli.main(["evaluate", "--train", str(clip120), "--test", f"{clip120}:0.5s-1s", f"{clip120}:12-36",
                     "--method", "nn", "--json", str(tmp_path / "o.json"), "--quiet"]) == 0
    tests = json.loads((tmp_path / "o.json").read_text())["tests"]
    assert [t["frames"] for t in tests] == [60, 24]


def test_a_dynamics_model_at_another_rate_than_its_training_one_is_warned_of(clip120, catch_files, tmp_path,
                                                                              capsys):
    assert cli.main(["evaluate", "--train", str(catch_files[0]), "--test", f"{clip120}:0-40", "--method", "gpdm",
                     "--max-iters", "5", "--json", str(tmp_path / "o.json"), "--quiet"]) == 0
    warning = ("gplvm-ik evaluate: warning: the model's dynamics step at its training rate, 25 Hz; solving at "
               "120 Hz (pass --fps 25 to resample to it)")
    assert warning in capsys.readouterr().err
    # The plain model's poses do not depend on the rate: no word.
    assert cli.main(["evaluate", "--train", str(catch_files[0]), "--test", f"{clip120}:0-40", "--method", "sgplvm",
                     "--max-iters", "5", "--json", str(tmp_path / "p.json"), "--quiet"]) == 0
    assert "warning" not in capsys.readouterr().err
    # At one rate (--fps 25 for both): none either.
    assert cli.main(["evaluate", "--train", str(catch_files[0]), "--test", f"{clip120}:0-40", "--method", "gpdm",
                     "--max-iters", "5", "--fps", "25", "--json", str(tmp_path / "q.json"), "--quiet"]) == 0
    assert "warning" not in capsys.readouterr().err


@pytest.mark.skipif(not CMU.is_dir(), reason="../shared/data/cmu is not present")
def test_real_60_hz_files_are_read_at_60_hz():
    motion = load_bvh(CMU / "006_14.bvh")
    data = motion.to_features()
    assert data.fps == pytest.approx(60.0, rel=1e-4) and len(data.Y) == motion.num_frames
    assert len(files.load_spec(files.parse_spec(f"{CMU / '006_14.bvh'}:1s-2s")).Y) == 60
