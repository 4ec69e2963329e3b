"""Many avatars in one call (IKSolver.streams): every avatar's answers are
its own stream's, exactly, whatever the thread count, with position and
orientation goals; reset starts every path over; bad input is refused."""

import numpy as np
import pytest

import gplvm_ik
from gplvm_ik import datasets

K, T = 5, 8


@pytest.fixture(scope="module")
def avatars():
    """A model of catches with the hand and the head as goals, and K paths:
    held-out catches, each avatar on its own (its own frames, shifted)."""
    data = datasets.synthetic_catches(n_trials=6, seed=1)
    sk = data.skeleton.with_effectors(["head"])
    poses = gplvm_ik.PoseData(Y=data.poses.Y, skeleton=sk, fps=data.poses.fps, trials=data.trials)
    model = gplvm_ik.ScaledGPLVM(2).fit(poses, max_iters=150, progress=False)
    test = datasets.synthetic_catches(n_trials=K, seed=9).poses
    effectors = ["right_hand", "head"]
    paths, heads = [], []
    for k in range(K):
        Y = test.trial(k).Y[5:5 + T]
        paths.append(np.stack([sk.effector_positions(Y, e) for e in effectors], axis=1) + 0.01 * k)
        heads.append(sk.effector_orientations(Y, "head"))
    return model, sk, effectors, np.array(paths), np.array(heads)  # [K, T, E, 3], [K, T, 4]


def alone(solver, paths, heads=None):
    """Each avatar's path through a stream of its own: [K][T] IKResults."""
    out = []
    for k in range(len(paths)):
        s = solver.stream()
        out.append([s.step(paths[k, t], None if heads is None else {"head": heads[k, t]}) for t in range(T)])
    return out


def assert_same(got, want):
    assert got.status == want.status
    np.testing.assert_array_equal(got.x, want.x)
    np.testing.assert_array_equal(got.y, want.y)
    assert got.error == want.error and got.objective == want.objective


@pytest.mark.parametrize("oriented", [False, True], ids=["positions", "with the head's orientation"])
def test_every_avatar_gets_its_own_streams_answers_on_any_thread_count(avatars, oriented):
    model, sk, effectors, paths, heads = avatars
    solver = gplvm_ik.IKSolver(model, sk, effectors)
    want = alone(solver, paths, heads if oriented else None)
    streams = solver.streams(K, threads=1)
    assert len(streams) == K and streams.threads == 1
    for threads in (1, 2, 3):
        streams.threads = threads
        assert streams.threads == threads
        for _ in range(2):  # the second pass after reset() gives the same again
            for t in range(T):
                orientation = None
                if oriented:  # a row per avatar: no goal for the hand (NaN), the headset's for the head
                    orientation = np.stack([np.full((K, 4), np.nan), heads[:, t]], axis=1)
                got = streams.step(paths[:, t], orientation)
                assert len(got) == K
                for k in range(K):
                    assert_same(got[k], want[k][t])
            assert streams.frames(0) == T
            streams.reset()
            assert streams.frames(K - 1) == 0
    # The avatars' paths differ, so do their answers: no avatar got another's.
    assert len({tuple(np.round(w[-1].y, 9)) for w in want}) == K


def test_one_effector_takes_k_by_3(avatars):
    model, sk, _, paths, _ = avatars
    solver = gplvm_ik.IKSolver(model, sk)
    got = solver.streams(K, threads=2).step(paths[:, 0, 0])
    want = [solver.stream().step(paths[k, 0, 0]) for k in range(K)]
    for g, w in zip(got, want):
        assert_same(g, w)


@pytest.mark.parametrize("call, message", [
    (lambda s: s.streams(0), r"K \(the avatars\) must be a positive integer; got 0"),
    (lambda s: s.streams(2.5), "K .* got 2.5"),
    (lambda s: s.streams(2, threads=0), r"threads must be a positive integer \(or None: every core\); got 0"),
    (lambda s: s.streams(2, threads=-1), "got -1"),
    (lambda s: setattr(s.streams(2), "threads", True), "got True"),
    (lambda s: s.streams(2).step(np.zeros((3, 2, 3))), r"one row per avatar \(2\); got 3"),
    (lambda s: s.streams(2).step(np.zeros((2, 3, 3))), r"targets must be \[T, 2, 3\]"),
    (lambda s: s.streams(2).step(np.full((2, 2, 3), np.inf)), "finite"),
    (lambda s: s.streams(2).frames(2), "avatar 2 is out of range: the streams have 2"),
])
def test_bad_input_is_refused_naming_what(avatars, call, message):
    model, sk, effectors, _, _ = avatars
    solver = gplvm_ik.IKSolver(model, sk, effectors)
    with pytest.raises((ValueError, IndexError), match=message):
        call(solver)


def test_a_refused_step_changes_no_avatar(avatars):
    model, sk, effectors, paths, _ = avatars
    solver = gplvm_ik.IKSolver(model, sk, effectors)
    streams = solver.streams(K, threads=2)
    streams.step(paths[:, 0])
    bad = paths[:, 1].copy()
    bad[3, 0, 0] = np.nan  # one NaN of three: not "no goal"
    with pytest.raises(ValueError):
        streams.step(bad)
    assert [streams.frames(k) for k in range(K)] == [1] * K
    got = streams.step(paths[:, 1])
    want = alone(solver, paths)
    for k in range(K):
        assert_same(got[k], want[k][1])


def test_a_cpp_host_steps_avatars_together_as_it_steps_them_alone(avatars, tmp_path, consumer_binary):
    """tests/consumer's parallel mode: K paths solved one by one, on threads,
    and as K avatars of one IkStreams, bit for bit; it prints the per-frame
    latency of the avatars' step."""
    import subprocess
    model, sk, _, paths, _ = avatars
    model.save(tmp_path / "m.gplvm")
    sk.save(tmp_path / "m.skel")
    np.savetxt(tmp_path / "targets.csv", paths[0, :, 0], delimiter=",")
    r = subprocess.run([consumer_binary, "parallel", tmp_path / "m.gplvm", tmp_path / "m.skel",
                        tmp_path / "targets.csv", "3"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "parallel = serial (bit-identical)" in r.stdout
    assert "3 avatars stepped together (IkStreams, 3 threads): per frame p50" in r.stdout, r.stdout
