"""Footstep plans for generated motions (graspgen.refine.steps) and the gait statistics."""

import math

import numpy as np
import pytest

from graspgen.body.gait import GaitStatistics, swing_runs
from graspgen.refine import count_steps, plan_steps

T = 61


def straight_walk(distance: float = 1.0, heading: float = 0.0):
    """A pelvis walking ``distance`` m along ``heading`` over frames 0–45, then standing; the
    feet start and end side by side (ankles 8 cm up)."""
    u = np.clip(np.arange(T) / 45, 0, 1)
    u = u * u * (3 - 2 * u)
    forward = np.array([-math.sin(heading), math.cos(heading)])
    right = np.array([math.cos(heading), math.sin(heading)])
    pelvis = u[:, None] * distance * forward[None]
    yaw = np.full(T, heading)
    feet = np.stack([np.r_[-0.085 * right, 0.08], np.r_[0.085 * right, 0.08]])
    end = feet + np.r_[distance * forward, 0.0][None]
    return pelvis, yaw, feet, end


@pytest.mark.parametrize("distance", [0.4, 1.0, 2.5])
def test_steps_alternate_plant_and_end_on_the_end_feet(distance):
    pelvis, yaw, start, end = straight_walk(distance, heading=0.3)
    gait = GaitStatistics()
    plan = plan_steps(pelvis, yaw, start, yaw[:2], end, yaw[:2], gait=gait)
    feet = plan.feet
    n = len(plan.steps)
    wanted = max(2, gait.num_steps(float(np.linalg.norm(np.diff(pelvis, axis=0), axis=-1).sum())))
    if distance < 2:
        assert n == wanted
    else:  # 2.5 m in 1.5 s: as many steps as fit with swings of at least min_swing_frames
        assert 4 <= n < wanted
    assert min(e - s for _, s, e, _, _ in plan.steps) >= gait.min_swing_frames
    assert feet.planted.any(axis=1).all()  # a foot lands before the other lifts off
    assert [s[0] for s in plan.steps] == [(plan.first_foot + k) % 2 for k in range(n)]  # alternating
    windows = [(s, e) for _, s, e, _, _ in plan.steps]
    assert all(e1 <= s2 for (_, e1), (s2, _) in zip(windows, windows[1:], strict=False))  # one foot in the air
    assert np.allclose(feet.ankle[0], start) and np.allclose(feet.ankle[-1], end, atol=1e-9)
    # a planted foot does not move at all; the plan counts its own swings
    for f in range(2):
        still = feet.planted[1:, f] & feet.planted[:-1, f]
        assert np.abs(np.diff(feet.ankle[:, f], axis=0)[still]).max() < 1e-12
    assert count_steps(feet.planted) == n
    assert feet.ankle[:, :, 2].max() > 0.08 + 0.5 * gait.lift  # the swing lifts the foot


def test_a_standing_reach_makes_no_step():
    pelvis = np.zeros((T, 2))
    yaw = np.zeros(T)
    start = np.array([[-0.085, 0.0, 0.08], [0.085, 0.0, 0.08]])
    end = start + np.array([0.0, 0.01, 0.0])  # one centimetre: a shuffle, not a step
    plan = plan_steps(pelvis, yaw, start, yaw[:2], end, yaw[:2])
    assert plan.steps == [] and plan.feet.planted.all()
    speed = np.linalg.norm(np.diff(plan.feet.ankle, axis=0), axis=-1) * 30
    assert np.allclose(plan.feet.ankle[-1], end) and speed.max() < 0.075  # never faster than skating


def test_the_first_foot_is_the_one_the_motion_moves_first():
    pelvis, yaw, start, end = straight_walk(1.0)
    generated = np.repeat(start[None], T, 0)
    generated[10:, 1, 1] = np.linspace(0, 1.0, T - 10)  # the right foot moves from frame 10 on
    generated[25:, 0, 1] = np.linspace(0, 1.0, T - 25)
    plan = plan_steps(pelvis, yaw, start, yaw[:2], end, yaw[:2], generated_ankles=generated)
    assert plan.first_foot == 1
    forced = plan_steps(pelvis, yaw, start, yaw[:2], end, yaw[:2], generated_ankles=generated, first_foot=0)
    assert forced.first_foot == 0 and forced.steps[0][0] == 0


def test_gait_statistics_fit_the_steps_of_clips():
    paths, contacts = [], []
    for length, steps in ((0.4, 2), (0.8, 3), (1.2, 4), (1.6, 5)):
        paths.append(np.c_[np.zeros(T), np.linspace(0, length, T)])
        planted = np.ones((T, 4), dtype=bool)
        for k in range(steps):
            foot = k % 2
            planted[5 + 10 * k : 12 + 10 * k, [foot, foot + 2]] = False
        contacts.append(planted)
    gait = GaitStatistics.from_clips(paths, contacts)
    assert gait.steps_per_metre == pytest.approx(2.5, abs=1e-6)
    assert gait.steps_intercept == pytest.approx(1.0, abs=1e-6)
    assert [gait.num_steps(x) for x in (0.4, 1.6)] == [2, 5]
    assert swing_runs(contacts[0][:, 0]) == [(5, 12)]
    with pytest.raises(ValueError, match="at least 2 clips"):
        GaitStatistics.from_clips(paths[:1], contacts[:1])


def test_long_walks_space_their_steps_by_progress_with_half_steps_at_both_ends():
    from graspgen.refine.steps import WALK_STEPS, _progress_marks

    # a pelvis that speeds up from rest, cruises and stops: progress is not linear in time
    t = np.arange(200, dtype=np.float64)
    speed = np.clip(t / 40, 0, 1) * np.clip((199 - t) / 40, 0, 1)
    progress = np.cumsum(speed) / speed.sum()
    n = WALK_STEPS + 3
    marks = np.array(_progress_marks(progress, 0, 199, n))
    assert len(marks) == n + 1 and marks[0] == 0 and marks[-1] == pytest.approx(199)
    shares = np.diff(np.interp(marks, t, progress))
    np.testing.assert_allclose(shares[1:-1], 1 / (n - 1), rtol=1e-6)  # equal shares of the progress
    np.testing.assert_allclose(shares[[0, -1]], 0.5 / (n - 1), rtol=1e-6)  # half a share first and last
    # while the pelvis speeds up, a share takes longer than at cruise
    assert marks[2] - marks[1] > marks[n // 2 + 1] - marks[n // 2]
