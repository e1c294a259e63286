"""Walks into the final approach (graspgen.pipeline.walk) on hand-made motions."""

import math

import numpy as np
import pytest
import torch

from graspgen.body.joints import body_forward
from graspgen.geometry.interpolation import linear_interpolation
from graspgen.geometry.paths import path_length, shortest_path
from graspgen.pipeline.placement import soft_standing_body, standing_pose
from graspgen.pipeline.walk import (
    WalkSettings,
    approach_start,
    heading_of,
    needs_walk,
    resample_frames,
    walk_into_approach,
)

FPS = 30.0


def _standing(x, y, facing_deg):
    """A standing body at (x, y) facing ``facing_deg`` (counter-clockwise from +x)."""
    a = math.radians(facing_deg)
    centre = torch.tensor([x + math.cos(a), y + math.sin(a), 0.9])
    return standing_pose(centre, 1.0, facing_deg + 180.0, soft_standing_body())[0]


def test_heading_and_approach_start():
    grasp = _standing(0.0, 0.0, 90.0)  # facing +y
    start = _standing(3.0, -2.0, 0.0)
    assert float(heading_of(grasp)) == pytest.approx(0.0, abs=1e-5)
    assert float(heading_of(start)) == pytest.approx(-math.pi / 2, abs=1e-5)
    w = approach_start(start[None], grasp[None], 1.0)[0]
    np.testing.assert_allclose(w[0, :2], [0.0, -1.0], atol=1e-5)  # 1 m behind the grasp
    np.testing.assert_allclose(body_forward(w)[:2], [0.0, 1.0], atol=1e-5)  # facing as the grasp does
    # the same body: pelvis-relative joints are the start's, turned
    rel_w, rel_s = w - w[:1], start - start[:1]
    assert torch.allclose((rel_w.norm(dim=-1)), rel_s.norm(dim=-1), atol=1e-5)


def test_needs_walk_for_far_starts_and_blocked_ways():
    table = [np.array([[-0.6, -0.3], [0.6, -0.3], [0.6, 0.3], [-0.6, 0.3]])]
    grasp = np.array([0.0, -0.6])
    assert not needs_walk(np.array([0.0, -1.6]), grasp, table, 1.5, 0.1)  # 1 m straight in front
    assert needs_walk(np.array([0.0, -4.6]), grasp, table, 1.5, 0.1)  # too far
    assert needs_walk(np.array([0.0, 0.9]), grasp, table, 1.5, 0.1)  # across the table


def _approach(start, grasp, frames=61):
    """A smooth hand-made approach: minimum-jerk from start to grasp."""
    tau = torch.linspace(0, 1, frames)
    s = (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[None, :, None, None]
    return start[:, None] + s * (grasp - start)[:, None]


def test_walk_into_approach_is_one_smooth_walk_at_the_given_speed():
    grasp = _standing(0.0, 0.0, 90.0)[None]
    start = _standing(-3.0, -4.0, 180.0)[None]  # 5 m away, facing away from the object
    w = approach_start(start, grasp, 1.0)
    approach = _approach(w, grasp)
    path = shortest_path(start[0, 0, :2].double().numpy(), w[0, 0, :2].double().numpy(), [])
    joints, info = walk_into_approach(start, approach, [path], FPS, speed=0.8)
    t = joints.shape[1]
    assert torch.allclose(joints[:, 0], start) and torch.allclose(joints[:, -1], grasp, atol=1e-6)
    j = info["splice_frame"][0]
    torch.testing.assert_close(joints[0, -(61 - j) :], approach[0, j:].to(joints))  # the approach's frames end it
    # the walk goes at the asked speed: its cruise is within 15 % of it, and the duration follows
    assert info["cruise_speed"][0] == pytest.approx(0.8, rel=0.15)
    assert (t - 1) / FPS > path_length(path) / 0.8
    pelvis = joints[0, :, 0, :2]
    speed = (pelvis[1:] - pelvis[:-1]).norm(dim=-1) * FPS
    assert float(speed.max()) < 1.2 and float((speed[1:] - speed[:-1]).abs().max()) * FPS < 3.0  # no jumps
    # bones are kept: every frame is the start body turned and moved, then the approach
    bones = (joints[0, :, 1:] - joints[0, :, :1]).norm(dim=-1)
    assert float((bones[: info["walk_frames"][0]] - bones[0]).abs().max()) < 0.05
    # it turns to walk: the heading at mid-walk is along the path
    mid = info["walk_frames"][0] // 2
    d = pelvis[mid + 1] - pelvis[mid - 1]
    walk_dir = math.atan2(-float(d[0]), float(d[1]))
    assert abs(math.remainder(float(heading_of(joints[0, mid])) - walk_dir, 2 * math.pi)) < 0.15


def test_walk_frames_follow_num_frames_and_too_few_are_refused():
    grasp = _standing(0.0, 0.0, 90.0)[None]
    start = _standing(0.0, -4.0, 90.0)[None]
    w = approach_start(start, grasp, 1.0)
    path = shortest_path(start[0, 0, :2].double().numpy(), w[0, 0, :2].double().numpy(), [])
    joints, info = walk_into_approach(start, _approach(w, grasp), [path], FPS, 0.8, num_frames=200)
    assert joints.shape[1] == 200
    with pytest.raises(ValueError, match="faster than"):
        walk_into_approach(start, _approach(w, grasp), [path], FPS, 0.8, num_frames=75, max_speed=1.8)


def test_walk_settings_refuse_negative_values():
    with pytest.raises(ValueError, match="body_radius"):
        WalkSettings(body_radius=-0.1)


def test_resample_keeps_the_ends_and_is_linear_in_time():
    a = torch.zeros(1, 3, 22, 3)
    b = torch.ones(1, 22, 3)
    motion = linear_interpolation(a[:, 0], b, 61)
    out = resample_frames(motion, 121)
    assert out.shape == (1, 121, 22, 3)
    torch.testing.assert_close(out, linear_interpolation(a[:, 0], b, 121))
