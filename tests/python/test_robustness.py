"""Nothing a user gave is lost, and shared solvers are safe: an interrupted
fit, a save that fails halfway, one IKSolver shared by 8 threads."""

import subprocess
import sys
import threading

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets


@pytest.fixture(scope="module")
def catches():
    return datasets.synthetic_catches(n_trials=5, seed=9)


def test_an_interrupted_fit_keeps_its_last_iterate_and_says_so(catches):
    def interrupt(info):
        if info.iteration == 5:
            raise KeyboardInterrupt
    model = gplvm_ik.ScaledGPLVM(2, dynamics="gpdm")
    with pytest.raises(KeyboardInterrupt, match="interrupted at iteration 5: the model holds that iterate"):
        model.fit(catches.poses, max_iters=100, callback=interrupt)
    assert model.is_fitted and model.fit_status == "interrupted" and model.fit_iterations == 5
    assert len(model.history) == 5
    # The same as a fit of exactly 5 iterations.
    five = gplvm_ik.ScaledGPLVM(2, dynamics="gpdm").fit(catches.poses, max_iters=5)
    np.testing.assert_array_equal(model.X, five.X)
    mean, var = model.predict(model.X[:3])
    assert np.all(np.isfinite(mean)) and np.all(var > 0)


def test_a_fit_that_fails_leaves_the_model_as_it_was(catches):
    model = gplvm_ik.ScaledGPLVM(2).fit(catches.poses, max_iters=10)
    X = model.X.copy()
    with pytest.raises(ValueError):
        model.fit(catches.poses.Y[:, :0], max_iters=10)
    def broken(info):
        raise RuntimeError("callback bug")
    with pytest.raises(RuntimeError, match="callback bug"):
        model.fit(catches.poses, max_iters=10, callback=broken)
    np.testing.assert_array_equal(model.X, X)
    assert model.fit_status != "interrupted"


SAVE_UNDER_A_FILE_SIZE_LIMIT = """
import resource, signal, sys
import gplvm_ik
from gplvm_ik import datasets
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a failed write returns EFBIG instead of killing us
d = datasets.synthetic_catches(n_trials=5, seed=9)
model = gplvm_ik.ScaledGPLVM(2).fit(d.poses, max_iters=3)
resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))  # the model file is larger: the write stops halfway
try:
    model.save(sys.argv[1])
except Exception as e:
    print(type(e).__name__, e)
    sys.exit(3)
"""


@pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_FSIZE and SIGXFSZ as on Linux")
def test_a_save_that_fails_halfway_leaves_the_previous_file_intact(catches, tmp_path):
    path = tmp_path / "model.gplvm"
    old = gplvm_ik.ScaledGPLVM(2).fit(catches.poses, max_iters=1)
    old.save(path)
    before = path.read_bytes()
    assert len(before) > 4096
    r = subprocess.run([sys.executable, "-c", SAVE_UNDER_A_FILE_SIZE_LIMIT, str(path)], capture_output=True, text=True)
    assert r.returncode == 3, r.stderr
    assert r.stdout.startswith("OSError") and "failed" in r.stdout and str(path) in r.stdout, r.stdout
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.gplvm"]  # no temporary file left behind
    np.testing.assert_array_equal(gplvm_ik.ScaledGPLVM.load(path).X, old.X)


def test_saving_where_a_file_cannot_be_written_is_an_oserror_naming_the_path(catches, tmp_path):
    model = gplvm_ik.ScaledGPLVM(2).fit(catches.poses, max_iters=1)
    missing = tmp_path / "no such folder" / "model.gplvm"
    for save, path in [(model.save, missing), (catches.skeleton.save, missing.with_suffix(".skel"))]:
        with pytest.raises(FileNotFoundError) as info:
            save(path)
        assert info.value.filename == str(path) and str(path) in str(info.value)
    folder = tmp_path / "a folder"
    folder.mkdir()
    with pytest.raises(OSError) as info:  # the path is a folder: the rename onto it fails
        model.save(folder)
    assert info.value.filename == str(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a folder"]  # no temporary file left behind
    assert list(folder.iterdir()) == []


def test_one_solver_shared_by_eight_threads_gives_the_serial_answers(catches):
    model = gplvm_ik.ScaledGPLVM(2, back_constraints="rbf").fit(catches.poses, max_iters=60, seed=0)
    solver = gplvm_ik.IKSolver(model, catches.skeleton)
    base = catches.skeleton.effector_positions(catches.poses.trial(4).Y)
    paths = [base + 0.004 * np.array([np.cos(i), np.sin(i), 0.5]) for i in range(8)]
    serial = [solver.solve_trajectory(p) for p in paths]
    threaded = [None] * 8
    barrier = threading.Barrier(8)

    def work(i):
        barrier.wait()  # all at once
        threaded[i] = solver.solve_trajectory(paths[i])
    pool = [threading.Thread(target=work, args=(i,)) for i in range(8)]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    pooled = solver.solve_trajectories(paths)  # all cores
    for s, t, p in zip(serial, threaded, pooled):
        np.testing.assert_array_equal(t.Y, s.Y)
        np.testing.assert_array_equal(t.X, s.X)
        np.testing.assert_array_equal(p.Y, s.Y)
    # Streams are per thread too.
    streamed = [None] * 8

    def stream_work(i):
        barrier.wait()
        st = solver.stream()
        streamed[i] = np.array([st.step(t).y for t in paths[i]])
    pool = [threading.Thread(target=stream_work, args=(i,)) for i in range(8)]
    for t in pool:
        t.start()
    for t in pool:
        t.join()
    for s, y in zip(serial, streamed):
        np.testing.assert_array_equal(y, s.Y)
