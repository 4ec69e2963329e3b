"""The built-in synthetic catch data set."""

import numpy as np
import pytest

from gplvm_ik import datasets, rotations


@pytest.fixture(scope="module")
def catches():
    return datasets.synthetic_catches(n_trials=11, seed=0)


def test_layout(catches):
    d = catches
    Y = d.poses.Y
    assert len(d.trials) == 11 and d.poses.trials == d.trials and d.poses.fps == 25.0
    assert d.trials[0][0] == 0 and d.trials[-1][1] == len(Y)
    assert all(a[1] == b[0] for a, b in zip(d.trials, d.trials[1:]))
    assert Y.shape[1] == 3 + 4 * 6 == d.skeleton.feature_dim
    assert d.ball.shape == (len(Y), 3)
    assert "right_hand" in d.skeleton.effectors
    assert d.poses.modelled_joints == datasets.MODELLED
    assert all(a < c < b for (a, b), c in zip(d.trials, d.catch_frames))


def test_every_trial_starts_at_the_home_pose(catches):
    for a, _ in catches.trials:
        np.testing.assert_array_equal(catches.poses.Y[a], catches.home_pose)


def test_joint_angles_stay_within_human_ranges(catches):
    Y = catches.poses.Y
    for i, name in enumerate(datasets.MODELLED):
        order, lo, hi = datasets.JOINT_RANGES[name]
        angles = catches.angles[name]
        assert np.all(angles >= np.array(lo) - 1e-9), name
        assert np.all(angles <= np.array(hi) + 1e-9), name
        # The ranges constrain the very rotations in Y.
        q = Y[:, 3 + 4 * i: 7 + 4 * i]
        np.testing.assert_allclose(np.abs(np.sum(q * rotations.from_euler(order, angles), axis=1)), 1,
                                   atol=1e-12)


def test_the_hand_meets_the_ball_at_the_catch_frame(catches):
    hand = catches.skeleton.effector_positions(catches.poses.Y, "right_hand")
    for (a, b), c in zip(catches.trials, catches.catch_frames):
        assert np.linalg.norm(hand[c] - catches.ball[c]) < 0.02
        # Before the catch the ball flies ballistically (and is not at the hand).
        flight = catches.ball[a:c + 1]
        moving = np.linalg.norm(np.diff(flight, axis=0), axis=1) > 0
        acc = np.diff(flight[np.argmax(moving):], 2, axis=0) * 25.0 ** 2
        np.testing.assert_allclose(acc, np.tile([0, -9.81, 0], (len(acc), 1)), atol=1e-9)
        assert np.linalg.norm(hand[a] - catches.ball[a]) > 2.0


def test_trials_vary_in_style_and_motion_is_smooth(catches):
    points = np.array([s["catch_point"] for s in catches.styles])
    assert np.ptp(points, axis=0).min() > 0.15
    assert np.ptp([s["reaction"] for s in catches.styles]) > 0.05
    assert len({b - a for a, b in catches.trials}) > 3
    hand = catches.skeleton.effector_positions(catches.poses.Y, "right_hand")
    for a, b in catches.trials:
        speed = np.linalg.norm(np.diff(hand[a:b], axis=0), axis=1) * 25
        assert speed.max() < 4.0  # m/s: a human reach, no jumps


def test_deterministic_per_seed():
    a = datasets.synthetic_catches(n_trials=2, seed=3)
    b = datasets.synthetic_catches(n_trials=2, seed=3)
    c = datasets.synthetic_catches(n_trials=2, seed=4)
    np.testing.assert_array_equal(a.poses.Y, b.poses.Y)
    assert a.poses.Y.shape != c.poses.Y.shape or not np.array_equal(a.poses.Y, c.poses.Y)


@pytest.mark.parametrize("n", [0, -1, 2.5])
def test_bad_trial_count(n):
    with pytest.raises(ValueError, match="n_trials"):
        datasets.synthetic_catches(n_trials=n)
