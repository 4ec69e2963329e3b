"""The demo's report.html: self-contained, and its pose viewer runs in a real
browser (headless Chromium, when installed: `make test` installs Debian's
chromium; elsewhere these tests skip and say why)."""

import asyncio
import json
import re

import numpy as np
import pytest
from browser import CHROMIUM, SKIP_REASON, Browser, host_of, load, off_machine

from gplvm_ik import datasets, evaluation, report

needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason=SKIP_REASON)


def _viewer_data(page: str) -> dict:
    m = re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', page, re.S)
    assert m, "no viewer data in the page"
    return json.loads(m.group(1))


def test_the_report_is_one_file_that_loads_nothing(demo_dir):
    page = (demo_dir / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:|#)""", page), "the page refers to another file"
    assert not re.search(r"https?://", page), "the page names a network address"
    assert "<script src" not in page and "<link" not in page
    assert page.count("<img") == 4 and page.count('src="data:image/png;base64,') == 4
    data = _viewer_data(page)
    test, train = data["trajectories"]  # the held-out path first
    assert [f["name"] for f in test["figures"]] == ["truth", "scaled GPLVM IK", "DLS"]
    metrics = json.loads((demo_dir / "metrics.json").read_text())
    assert len(test["targets"]) == metrics["results"]["test"]["sgplvm"]["frames"]
    assert len(train["targets"]) == metrics["results"]["train"]["sgplvm"]["frames"]
    for traj in (test, train):
        T, J = len(traj["targets"]), len(traj["parents"])
        assert np.asarray(traj["ball"]).shape == (T, 3)
        for f in traj["figures"]:
            assert np.asarray(f["joints"]).shape == (T, J, 3)
        truth = traj["figures"][0]
        assert truth["pose_err_deg"] is None and len(traj["figures"][1]["pose_err_deg"]) == T
    # The page's mean pose errors are the metrics' (rounded to 0.01 degree per frame).
    ours = np.mean(test["figures"][1]["pose_err_deg"])
    assert ours == pytest.approx(metrics["results"]["test"]["sgplvm"]["pose_err_deg"]["mean"], abs=0.01)


def test_the_viewer_record_holds_the_true_joint_positions():
    d = datasets.synthetic_catches(n_trials=2, seed=3)
    trial = d.poses.trial(1)
    targets = trial.effector_positions()
    view = report.trajectory_view("a </script> label", trial.skeleton, trial.fps, targets,
                                  {"truth": trial.Y, "shifted": np.roll(trial.Y, 3, axis=0)})
    P = trial.skeleton.joint_positions(trial.Y)
    np.testing.assert_allclose(view["figures"][0]["joints"], P, atol=1e-5 * np.ptp(P))
    assert max(view["figures"][1]["pose_err_deg"]) > 1 and view["figures"][0]["pose_err_deg"] is None
    with pytest.raises(ValueError, match="figure 'short' has 3 frames"):
        report.trajectory_view("x", trial.skeleton, 25, targets, {"truth": trial.Y, "short": trial.Y[:3]})
    metrics = {"latent_dim": 2, "train_frames": 1, "train_seconds": 0.0, "results": {}}
    page = report.render(metrics, "a <test>", [view])
    assert "a </script> label" not in page and _viewer_data(page)["trajectories"][0]["label"] == "a </script> label"
    assert "a &lt;test&gt;" in page


def test_the_latent_jump_ratio_is_explained_where_it_is_shown(demo_dir):
    metrics = json.loads((demo_dir / "metrics.json").read_text())
    own = metrics["train_jump_ratio"]
    assert own > 1  # the training paths' largest step is more than their median
    page = (demo_dir / "report.html").read_text()
    table_end = page.index("</table>")
    note = page[table_end:page.index("</p>", table_end)]
    assert "latent jump ratio*" in page[:table_end] and "in units of the median step within the training paths" in note
    assert f"The training paths' own largest step is {own:.3g} of their median step" in note
    # Without the training paths' own ratio (a metrics file of before), still explained.
    page = report.render({"latent_dim": 2, "train_frames": 1, "train_seconds": 0.0, "results": {}}, "x", [])
    assert "in units of the median step within the training paths" in page and "own largest step" not in page


def test_the_training_jump_ratio_is_the_largest_step_within_a_trial_over_the_median():
    X = np.array([[0.0], [1.0], [2.0], [12.0], [100.0], [101.0], [103.0]])
    trials = [(0, 4), (4, 7)]  # steps 1, 1, 10 | 1, 2; the jump between the trials is not a step
    assert evaluation.training_jump_ratio(X, trials) == pytest.approx(10.0)
    assert evaluation.latent_jump_ratio(X[:4], X, trials) == pytest.approx(10.0)
    assert evaluation.training_jump_ratio(X, [(0, 1)]) is None


@needs_chromium
def test_the_network_check_sees_a_page_that_loads_from_the_network(tmp_path):
    page = tmp_path / "loads.html"
    page.write_text('<html><body><img src="http://example.com/x.png">'
                    '<iframe src="http://frame.example.org/"></iframe>'
                    '<script src="https://cdn.jsdelivr.net/npm/three"></script></body></html>')
    loaded = load(tmp_path, page.as_uri())
    assert sorted(host_of(q) for q in loaded.off_machine) == ["cdn.jsdelivr.net", "example.com", "frame.example.org"]


@needs_chromium
def test_the_network_check_counts_a_pages_requests_not_the_browsers(tmp_path):
    """Another tab's loads (standing in for the browser's own background
    traffic, which arrives at the proxy the same way) are not the page's."""
    quiet, noisy = tmp_path / "quiet.html", tmp_path / "noisy.html"
    quiet.write_text("<html><body>nothing to load</body></html>")
    noisy.write_text('<html><body><img src="http://example.net/y.png"></body></html>')

    async def scenario():
        async with Browser(tmp_path / "profile") as b:
            a = await b.page(quiet.as_uri())
            other = await b.page(noisy.as_uri())
            await asyncio.sleep(0.5)
            return a.requests, other.requests
    mine, theirs = asyncio.run(scenario())
    assert off_machine(mine) == [] and [host_of(u) for u in off_machine(theirs)] == ["example.net"]


@needs_chromium
def test_the_viewer_runs_in_headless_chromium(demo_dir, tmp_path):
    url = (demo_dir / "report.html").as_uri()
    frames = json.loads((demo_dir / "metrics.json").read_text())["results"]["test"]["sgplvm"]["frames"]
    shot = tmp_path / "report.png"
    page = load(tmp_path, url, until="/frame \\d+ \\/ \\d+/.test(document.body.innerText)", screenshot=shot)
    assert page.off_machine == [], f"the page made network requests: {page.off_machine}"
    assert page.console_errors == [], page.console_errors
    m = re.search(r'<div id="viewer"[^>]*data-viewer-frames="(\d+)"', page.dom)
    assert m, "the viewer did not load: no data-viewer-frames on #viewer"
    assert int(m.group(1)) == frames
    assert re.search(r"frame \d+ / %d" % frames, page.dom)  # the readout was written
    assert shot.exists()
    import matplotlib.image
    rgb = (matplotlib.image.imread(str(shot))[..., :3] * 255).round().astype(int)
    assert rgb.shape[:2] == (900, 1100)
    flat = rgb.reshape(-1, 3)
    assert len(np.unique(flat, axis=0)) > 100, "the screenshot is (nearly) blank"
    # Each figure's colour is on the canvas: the truth, our IK and DLS were drawn.
    for name, hexcode in zip(("truth", "scaled GPLVM IK", "DLS"), report.COLOURS):
        colour = np.array([int(hexcode[k:k + 2], 16) for k in (1, 3, 5)])
        near = np.sum(np.abs(flat - colour).max(axis=1) <= 12)
        assert near > 300, f"the {name} figure is not on the screenshot ({near} pixels of {hexcode})"
