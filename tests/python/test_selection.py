"""Cross-validated model selection (gplvm_ik.select, gplvm-ik select,
evaluate --method auto): the folds, the scores against a direct
computation, shared fits, determinism across workers and Dask, the refit,
the saved choice, and that the choice never depends on the test files."""

import argparse
import dataclasses
import json
import re
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import solved_csv
import gplvm_ik
from gplvm_ik import cli, datasets, evaluation, methods, selection
from gplvm_ik.cli import files, solve
from gplvm_ik.selection import Candidate, Grid, make_folds

try:
    import distributed  # noqa: F401
    HAVE_DASK = True
except ImportError:
    HAVE_DASK = False

SMALL = Grid(kinds=("sgplvm", "bc"), latent_dims=(2, 3), restarts=(0, 2))
ITERS = 40


@pytest.fixture(scope="module")
def data():
    """Four synthetic catch trials (about 40 frames each; the trials of conftest's catch_files)."""
    return datasets.synthetic_catches(n_trials=4, seed=5).poses


@pytest.fixture(scope="module")
def small(data):
    return gplvm_ik.select(data, SMALL, max_iters=ITERS, workers=1)


def test_folds_leave_one_trial_out_or_group_many_trials():
    trials = [(0, 10), (10, 25), (25, 40)]
    folds = make_folds(trials)
    assert [f.held_out for f in folds] == [((0, 10),), ((10, 25),), ((25, 40),)]
    assert folds[1].train == ((0, 10), (25, 40)) and folds[1].label == "trial 1 left out"
    many = [(10 * i, 10 * i + 10) for i in range(11)]
    folds = make_folds(many)
    assert len(folds) == selection.MAX_TRIAL_FOLDS
    held = [r for f in folds for r in f.held_out]
    assert sorted(held) == many  # every trial left out exactly once, neighbours together
    assert folds[0].held_out == tuple(many[:3]) and folds[0].label == "trials 0, 1, 2 left out"
    for f in folds:
        assert sorted(f.train + f.held_out) == many
    assert len(make_folds(many, folds=11)) == 11 and len(make_folds(many, folds=2)) == 2


def test_fewer_than_three_trials_give_contiguous_blocks():
    folds = make_folds([(0, 90)])
    assert [f.held_out for f in folds] == [((0, 30),), ((30, 60),), ((60, 90),)]
    # The middle block splits the trial: two training sequences, not one joined path.
    assert folds[1].train == ((0, 30), (60, 90)) and folds[1].label == "frames 30-60 left out"
    assert folds[0].train == ((30, 90),)
    # Two trials: a block across their boundary is solved as one path per trial.
    block = make_folds([(0, 30), (30, 60)], folds=4)[1]  # frames 15-30 of trial 0 only
    assert block.held_out == ((15, 30),)
    across = make_folds([(0, 25), (25, 60)], folds=3)[1]  # frames 20-40: both trials
    assert across.held_out == ((20, 25), (25, 40)) and across.train == ((0, 20), (40, 60))
    with pytest.raises(ValueError, match="too few"):
        make_folds([(0, 8)])
    with pytest.raises(ValueError, match="folds must be an integer >= 2"):
        make_folds([(0, 90)], folds=1)


def test_the_grid_validates_and_orders_its_candidates():
    assert len(Grid().candidates()) == 36
    assert Grid(("bc",), (2, 3), (0, 2)).candidates() == [Candidate("bc", 2, 0), Candidate("bc", 2, 2),
                                                          Candidate("bc", 3, 0), Candidate("bc", 3, 2)]
    with pytest.raises(ValueError, match="paper is sgplvm with restarts 0"):
        Grid(kinds=("paper",))
    with pytest.raises(ValueError, match="unknown model kind"):
        Grid(kinds=("nn",))
    with pytest.raises(ValueError, match="repeated"):
        Grid(latent_dims=(2, 2))
    with pytest.raises(ValueError, match="restarts must be integers >= 0"):
        Grid(restarts=(-1,))


def test_scores_are_the_mean_pose_error_of_ik_on_the_left_out_trial(data, small):
    """One candidate's fold score, computed directly: fit on the other
    trials (one BLAS thread, as the selection's fits), solve the left-out
    trial's hand path from home, mean pose error."""
    c = Candidate("bc", 3, 0)
    fold = small.folds[2]
    assert fold.held_out == (data.trials[2],)
    train = gplvm_ik.PoseData.concatenate([data.trial(i) for i in (0, 1, 3)])
    with selection.serial_blas():
        model, _ = methods.fit_model(train, 3, ITERS, 0, progress=False, back_constraints="rbf")
        test = data.trial(2)
        result, _ = methods.solve_test("sgplvm", model, train, test, restarts=0)
    want = evaluation.pose_errors_deg(test.skeleton, result.Y, test.Y).mean()
    assert small.score(c).fold_scores[2] == pytest.approx(want, rel=1e-12)
    # Restarts change the score (the same fit, another IK): both rows are real.
    assert small.score(c).fold_scores != small.score(Candidate("bc", 3, 2)).fold_scores


def test_the_lowest_mean_wins_and_the_table_holds_every_candidate(small):
    assert [r.candidate for r in small.table] == SMALL.candidates()
    means = [r.mean for r in small.table]
    assert small.chosen == small.table[int(np.argmin(means))].candidate
    for r in small.table:
        assert len(r.fold_scores) == 4 and r.min <= r.mean <= r.max
        assert r.std == pytest.approx(np.std(r.fold_scores, ddof=1))
    text = small.format_table()
    assert text.splitlines()[1].startswith(small.chosen.label) and text.count("<- chosen") == 1
    d = small.to_dict()
    assert d["chosen"]["label"] == small.chosen.label and len(d["table"]) == 8 and len(d["folds"]) == 4
    json.dumps(d)


def test_ties_keep_the_earlier_candidate(data, monkeypatch):
    monkeypatch.setattr(selection, "_fold_scores", lambda *a, **k: {"scores": {0: 5.0, 2: 5.0}, "fit_seconds": 0,
                                                                     "solve_seconds": 0})
    sel = gplvm_ik.select(data, Grid(("bc", "sgplvm"), (3, 2)), refit=False, workers=1)
    assert sel.chosen == Candidate("bc", 3, 0) and sel.model is None


def test_each_kind_and_dimension_is_fitted_once_per_fold(data, monkeypatch):
    calls = []
    real = selection.fit_model

    def counting(train, q, iters, seed, progress=True, **kind):
        calls.append((len(train.Y), q, tuple(sorted(kind))))
        return real(train, q, iters, seed, progress=progress, **kind)

    monkeypatch.setattr(selection, "fit_model", counting)
    gplvm_ik.select(data, SMALL, max_iters=5, refit_iters=7, workers=1)
    assert len(calls) == 2 * 2 * 4 + 1  # (kind, q) x folds, then the refit on all frames
    assert calls[-1][0] == len(data.Y)


def test_folds_give_the_same_scores_on_any_number_of_threads(data, small):
    two = gplvm_ik.select(data, SMALL, max_iters=ITERS, workers=2, progress=True)
    assert [r.fold_scores for r in two.table] == [r.fold_scores for r in small.table]  # to the last bit
    assert two.chosen == small.chosen


@pytest.mark.skipif(not HAVE_DASK, reason="dask.distributed is not installed (pip install gplvm_ik[distributed])")
def test_folds_on_a_dask_cluster_give_the_local_scores(data, small):
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        remote = gplvm_ik.select(data, SMALL, max_iters=ITERS, client=client, progress=True)
    assert [r.fold_scores for r in remote.table] == [r.fold_scores for r in small.table]


def test_the_winner_is_refitted_as_fit_model_fits_it(data, small):
    c = small.chosen
    want, _ = methods.fit_model(data, c.latent_dim, ITERS, 0, progress=False, **c.model_options)
    np.testing.assert_array_equal(small.model.X, want.X)
    assert small.model.has_back_constraints == (c.kind == "bc")
    solver = small.solver()
    assert solver.restarts == c.restarts and solver.effectors == ["right_hand"]


def test_one_trial_selects_on_blocks_with_orientation_goals(data):
    one = data.trial(0)
    sk = one.skeleton.with_effectors(["head"])
    one = gplvm_ik.PoseData(Y=one.Y, skeleton=sk, fps=one.fps, trials=one.trials)
    sel = gplvm_ik.select(one, Grid(("sgplvm",), (2,), (0,)), ("right_hand", "head"), ("head",), max_iters=20,
                          workers=1)
    assert len(sel.folds) == 3 and all(len(f.held_out) == 1 for f in sel.folds)
    assert np.all(np.isfinite(sel.table[0].fold_scores))
    with pytest.raises(ValueError, match="no effector left_foot"):
        gplvm_ik.select(one, effectors=("left_foot",))


def test_save_writes_the_model_skeleton_and_choice(small, tmp_path):
    path = small.save(tmp_path / "m.gplvm")
    assert path == tmp_path / "m.selection.json"
    saved = json.loads(path.read_text())
    assert saved["chosen"]["restarts"] == small.chosen.restarts
    assert selection.saved_restarts(tmp_path / "m.gplvm") == small.chosen.restarts
    assert selection.saved_restarts(tmp_path / "other.gplvm") is None
    np.testing.assert_array_equal(gplvm_ik.ScaledGPLVM.load(tmp_path / "m.gplvm").X, small.model.X)
    assert gplvm_ik.Skeleton.load(tmp_path / "m.skel").feature_dim == small.skeleton.feature_dim
    # solve and batch take the saved restarts unless --restarts says otherwise.
    args = argparse.Namespace(restarts=None, model=str(tmp_path / "m.gplvm"))
    assert solve._ik_restarts(args) == small.chosen.restarts
    args.restarts = 5
    assert solve._ik_restarts(args) == 5
    args.restarts, args.model = None, str(tmp_path / "other.gplvm")
    assert solve._ik_restarts(args) == 2
    (tmp_path / "bad.selection.json").write_text("{}")
    with pytest.raises(ValueError, match="is not a selection file"):
        selection.saved_restarts(tmp_path / "bad.gplvm")


def test_the_saved_velocity_rule_goes_to_the_solver_and_the_commands(small, tmp_path):
    # A selection scored with the fixed rule solves with it: Selection.solver,
    # and solve / batch unless --velocity-rule says otherwise.
    assert small.settings["velocities"] is None and small.solver().velocity_from_previous is False
    fixed = dataclasses.replace(small, settings={**small.settings, "velocities": "fixed"})
    assert fixed.solver().velocity_from_previous is True
    assert fixed.solver(velocity_from_previous=False).velocity_from_previous is False
    fixed.save(tmp_path / "f.gplvm")
    small.save(tmp_path / "s.gplvm")
    assert selection.saved_velocity_rule(tmp_path / "f.gplvm") == "fixed"
    assert selection.saved_velocity_rule(tmp_path / "s.gplvm") is None
    assert selection.saved_velocity_rule(tmp_path / "none.gplvm") is None
    args = argparse.Namespace(velocity_rule=None, model=str(tmp_path / "f.gplvm"))
    assert solve._velocity_rule(args) is True
    args.velocity_rule = "free"
    assert solve._velocity_rule(args) is False
    args.velocity_rule, args.model = None, str(tmp_path / "s.gplvm")
    assert solve._velocity_rule(args) is False
    saved = json.loads((tmp_path / "f.selection.json").read_text())
    saved["settings"]["velocities"] = "sideways"
    (tmp_path / "f.selection.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match="unknown velocity rule 'sideways'"):
        selection.saved_velocity_rule(tmp_path / "f.gplvm")


@pytest.mark.parametrize("options, message", [
    ({"workers": 0}, "workers must be >= 1"), ({"workers": -2}, "workers must be >= 1"),
    ({"max_iters": 0}, "max_iters must be >= 1"), ({"refit_iters": 0}, "refit_iters must be >= 1")])
def test_bad_counts_are_refused_before_any_work(data, options, message):
    with pytest.raises(ValueError, match=message):
        gplvm_ik.select(data, SMALL, **options)


def corrupt(src, dst, rng):
    """The BVH at src with its frame lines shuffled and every channel noised."""
    lines = src.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.lower().startswith("frame time")) + 1
    frames = np.array([[float(v) for v in line.split()] for line in lines[start:]])
    frames = frames[rng.permutation(len(frames))] + rng.normal(0, 5.0, frames.shape)
    dst.write_text("\n".join(lines[:start] + [" ".join(f"{v:.6f}" for v in row) for row in frames]) + "\n")


def test_the_choice_never_depends_on_the_test_files(catch_files, tmp_path, monkeypatch, rng):
    """evaluate --method auto with a clean and with a corrupted test file:
    the same choice and table (the test metrics differ), and no test file
    is opened while the selection runs."""
    bad = tmp_path / "catch3_corrupted.bvh"
    corrupt(catch_files[3], bad, rng)
    opened, during = [], []
    real_load, real_select = files.load_bvh, selection.select

    def recording_load(path, *a, **k):
        opened.append(str(path))
        return real_load(path, *a, **k)

    def watched_select(*a, **k):
        before = len(opened)
        try:
            return real_select(*a, **k)
        finally:
            during.extend(opened[before:])

    monkeypatch.setattr(files, "load_bvh", recording_load)
    monkeypatch.setattr(selection, "select", watched_select)
    outs = []
    for test_file in (catch_files[3], bad):
        json_path = tmp_path / f"{test_file.stem}.json"
        assert cli.main(["evaluate", "--train", *map(str, catch_files[:3]), "--test", str(test_file), "--method",
                         "auto", "--kinds", "sgplvm,bc,gpdm", "--latent-dims", "2,3", "--max-iters", "30", "--json",
                         str(json_path), "--quiet"]) == 0
        outs.append(json.loads(json_path.read_text()))
    assert str(catch_files[3]) in opened and str(bad) in opened  # the test files were read, for the test
    assert during == []  # but not while choosing
    clean, dirty = (o["selection"] for o in outs)
    assert clean["chosen"] == dirty["chosen"] and clean["table"] == dirty["table"]
    assert clean["folds"] == dirty["folds"]
    assert outs[0]["tests"][0]["pose_err_deg"] != outs[1]["tests"][0]["pose_err_deg"]


def test_the_select_command_saves_a_model_that_solve_uses(catch_files, tmp_path):
    out = tmp_path / "auto.gplvm"
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "select", "--train", *map(str, catch_files[:3]),
                        "--kinds", "sgplvm,bc", "--latent-dims", "2", "--max-iters", "30", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert re.search(r"^selection 100% (\d+)/\1 ", r.stderr, re.M) and "\r" not in r.stderr  # its progress, as lines
    assert "<- chosen" in r.stdout and "3 folds: trial 0 left out" in r.stdout
    saved = json.loads((tmp_path / "auto.selection.json").read_text())
    assert len(saved["table"]) == 4 and saved["settings"]["max_iters"] == 30
    r = subprocess.run([sys.executable, "-m", "gplvm_ik", "solve", "--model", str(out), "--bvh", str(catch_files[3]),
                        "--out", str(tmp_path / "solved"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    solved = solved_csv.poses(tmp_path / "solved.csv")
    truth = files.load_spec(files.parse_spec(str(catch_files[3])), effectors=("right_hand",))
    solver = gplvm_ik.IKSolver(gplvm_ik.ScaledGPLVM.load(out), truth.skeleton,
                               restarts=saved["chosen"]["restarts"])
    want = solver.solve_trajectory(truth.skeleton.effector_positions(truth.Y))
    np.testing.assert_array_equal(solved[:, 2:], want.Y)


@pytest.fixture
def two_blas_threads():
    """The process at two BLAS threads for a test, and back afterwards."""
    before = gplvm_ik._core.blas_threads()
    if before == 0:
        pytest.skip("not linked against OpenBLAS: its thread count cannot be set")
    gplvm_ik._core.set_blas_threads(2)
    if gplvm_ik._core.blas_threads() != 2:
        gplvm_ik._core.set_blas_threads(before)
        pytest.skip("OpenBLAS refuses a second thread here")
    yield
    gplvm_ik._core.set_blas_threads(before)


def test_serial_blas_and_the_cores_own_guards_are_one_count(two_blas_threads):
    """Threads entering and leaving serial_blas (nested, at seeded random
    moments) beside threads fitting small models, whose every L_GP
    evaluation is a C++ serial section: inside serial_blas the process
    always has one BLAS thread (a C++ section ending must not restore two
    while Python is inside), and the count is back to two once all are done."""
    Y = np.random.default_rng(0).normal(size=(30, 4))
    wrong, errors = [], []
    start = threading.Barrier(5)

    def guards(seed):
        rng = np.random.default_rng(seed)
        start.wait()
        for i in range(100):
            with selection.serial_blas():
                seen = []
                for _ in range(10):  # while the fits' own sections come and go
                    seen.append(gplvm_ik._core.blas_threads())
                    time.sleep(rng.uniform(0, 1e-4))
                with selection.serial_blas():
                    seen.append(gplvm_ik._core.blas_threads())
                seen.append(gplvm_ik._core.blas_threads())
            if set(seen) != {1}:
                wrong.append((seed, i, seen))
            time.sleep(rng.uniform(0, 1e-4))

    def fits():
        start.wait()
        try:
            for _ in range(10):
                gplvm_ik.ScaledGPLVM(2).fit(Y, max_iters=40, progress=False)
        except Exception as e:  # reported below, not lost in the thread
            errors.append(e)

    threads = [threading.Thread(target=guards, args=(s,)) for s in (1, 2, 3)]
    threads += [threading.Thread(target=fits) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert not wrong, wrong[:5]
    assert gplvm_ik._core.blas_threads() == 2


def test_a_serial_blas_context_sets_one_thread_and_restores_on_errors(two_blas_threads):
    with pytest.raises(RuntimeError, match="inside"):
        with selection.serial_blas():
            assert gplvm_ik._core.blas_threads() == 1
            raise RuntimeError("inside")
    assert gplvm_ik._core.blas_threads() == 2
    guard = gplvm_ik._core.SerialBlas()
    with guard:
        with pytest.raises(RuntimeError, match="already entered"):
            guard.__enter__()
        # A count set meanwhile is the one restored; the process stays serial until then.
        gplvm_ik._core.set_blas_threads(1)
        assert gplvm_ik._core.blas_threads() == 1
    assert gplvm_ik._core.blas_threads() == 1


def test_scores_do_not_depend_on_the_process_blas_threads():
    """Fits above N = 160 use threaded BLAS (detail/blas_threads.hpp), whose
    rounding depends on the thread count: the selection runs its fits on
    one thread whatever the process has, and puts the count back."""
    big = datasets.synthetic_catches(n_trials=6, seed=1).poses
    grid = Grid(("sgplvm",), (2,), (2,))
    assert min(sum(b - a for a, b in f.train) for f in make_folds(big.trials, 3)) > 160
    before = gplvm_ik._core.blas_threads()
    if before == 0:
        pytest.skip("not linked against OpenBLAS: its thread count cannot be set")
    try:
        scores = []
        for threads in (1, 2):
            gplvm_ik._core.set_blas_threads(threads)
            scores.append(gplvm_ik.select(big, grid, folds=3, max_iters=30, refit=False, workers=1).table[0]
                          .fold_scores)
            assert gplvm_ik._core.blas_threads() == threads
    finally:
        gplvm_ik._core.set_blas_threads(before)
    assert scores[0] == scores[1]


def test_select_chooses_among_flat_and_hierarchical_kinds(data, tmp_path):
    """The hierarchical GP-LVM is a kind selection scores like the others
    (its IK on the left-out trials) and refits, saves and loads when it wins."""
    sel = gplvm_ik.select(data, Grid(("sgplvm", "hier"), (2,), (0,)), max_iters=20, workers=1)
    kinds = {row.candidate.kind for row in sel.table}
    assert kinds == {"sgplvm", "hier"}
    assert all(np.all(np.isfinite(row.fold_scores)) for row in sel.table)
    hier_only = gplvm_ik.select(data, Grid(("hier",), (2,), (0,)), max_iters=20, workers=1)
    assert isinstance(hier_only.model, gplvm_ik.HierarchicalGPLVM)
    r = hier_only.solver().solve_trajectory(data.skeleton.effector_positions(data.trial(1).Y[:5], "right_hand"))
    assert not r.missed.any()
    hier_only.model.save(tmp_path / "h.gplvm")
    assert isinstance(gplvm_ik.load_model(tmp_path / "h.gplvm"), gplvm_ik.HierarchicalGPLVM)
