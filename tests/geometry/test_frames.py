import math

import numpy as np
import pytest
import torch

from graspgen.geometry import (
    FloorTransform,
    canonicalize_motion,
    forward_direction,
    from_pelvis_tokens,
    linear_interpolation,
    object_frame,
    rotation_about_z,
    to_pelvis_tokens,
)


def body_facing(yaw: float, position=(0.0, 0.0, 0.9), num_joints: int = 22) -> torch.Tensor:
    """A rough T-pose whose forward direction is at ``yaw`` from +x (so yaw=pi/2 faces +y)."""
    joints = torch.randn(num_joints, 3, dtype=torch.float64) * 0.2
    joints[0] = 0.0
    # facing +y: right hip at +x, left hip at -x
    joints[1] = torch.tensor([-0.1, 0.0, -0.05], dtype=torch.float64)
    joints[2] = torch.tensor([0.1, 0.0, -0.05], dtype=torch.float64)
    r = rotation_about_z(torch.tensor(yaw - math.pi / 2, dtype=torch.float64))
    return joints @ r.T + torch.tensor(position, dtype=torch.float64)


def test_body_facing_plus_y_has_forward_plus_y():
    f = forward_direction(body_facing(math.pi / 2)[None])
    np.testing.assert_allclose(f[0].numpy(), [0.0, 1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 1.0, -2.5, math.pi])
def test_forward_direction_follows_rotation_and_ignores_tilt(yaw):
    joints = body_facing(yaw)
    joints[2, 2] += 0.3  # a tilted pelvis still faces the same way on the floor
    f = forward_direction(joints[None])[0]
    np.testing.assert_allclose(f.numpy(), [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-12)


def test_canonicalize_puts_frame0_at_origin_facing_plus_y_and_inverts_exactly():
    b, t = 3, 7
    motion = torch.stack(
        [
            torch.stack([body_facing(y + 0.05 * k, (1.0 + k * 0.1, -2.0, 0.9)) for k in range(t)])
            for y in (0.3, 2.0, -1.2)
        ]
    )
    canon, transform = canonicalize_motion(motion)
    assert canon.shape == (b, t, 22, 3)
    np.testing.assert_allclose(canon[:, 0, 0, :2].numpy(), 0.0, atol=1e-12)
    np.testing.assert_allclose(canon[..., 2].numpy(), motion[..., 2].numpy(), atol=1e-12)  # heights unchanged
    f = forward_direction(canon[:, 0])
    np.testing.assert_allclose(f.numpy(), np.tile([0.0, 1.0, 0.0], (b, 1)), atol=1e-12)
    np.testing.assert_allclose(transform.invert(canon).numpy(), motion.numpy(), atol=1e-12)
    # any other points of the same motions go through the same transform
    markers = torch.randn(b, t, 143, 3, dtype=torch.float64)
    np.testing.assert_allclose(transform.invert(transform.apply(markers)).numpy(), markers.numpy(), atol=1e-12)


def test_floor_transform_preserves_distances_and_yaw():
    yaw = torch.tensor([0.4, -1.3], dtype=torch.float64)
    tr = FloorTransform.from_yaw_translation(
        yaw, torch.tensor([[1.0, 2.0, 5.0], [0.0, -1.0, 3.0]], dtype=torch.float64)
    )
    assert torch.all(tr.translation[:, 2] == 0)
    np.testing.assert_allclose(tr.yaw.numpy(), yaw.numpy(), atol=1e-12)
    p = torch.randn(2, 10, 3, dtype=torch.float64)
    q = tr.apply(p)
    np.testing.assert_allclose(torch.cdist(p, p).numpy(), torch.cdist(q, q).numpy(), atol=1e-12)


def test_object_frame_centres_xy_and_keeps_height():
    pts = torch.randn(2, 100, 3, dtype=torch.float64) + torch.tensor([3.0, -1.0, 0.8], dtype=torch.float64)
    local = object_frame(pts).apply(pts)
    np.testing.assert_allclose(local.mean(1)[:, :2].numpy(), 0.0, atol=1e-12)
    np.testing.assert_allclose(local[..., 2].numpy(), pts[..., 2].numpy(), atol=1e-12)


def test_pelvis_tokens_round_trip():
    joints = torch.randn(2, 5, 22, 3)
    tokens = to_pelvis_tokens(joints)
    assert tokens.shape == (2, 5, 23, 3)
    assert torch.equal(tokens[:, :, 0], joints[:, :, 0])
    assert torch.all(tokens[:, :, 1] == 0)  # the pelvis relative to itself
    torch.testing.assert_close(from_pelvis_tokens(tokens), joints, rtol=0, atol=1e-6)


def test_linear_interpolation_endpoints_and_midpoint():
    start, end = torch.randn(4, 22, 3), torch.randn(4, 22, 3)
    path = linear_interpolation(start, end, 61)
    assert path.shape == (4, 61, 22, 3)
    assert torch.equal(path[:, 0], start) and torch.equal(path[:, -1], end)
    torch.testing.assert_close(path[:, 30], (start + end) / 2)
    steps = path.diff(dim=1)
    torch.testing.assert_close(steps, steps[:, :1].expand_as(steps))  # constant velocity


def test_linear_interpolation_rejects_bad_input():
    with pytest.raises(ValueError, match="num_frames"):
        linear_interpolation(torch.zeros(1, 2, 3), torch.zeros(1, 2, 3), 1)
    with pytest.raises(ValueError, match="same shape"):
        linear_interpolation(torch.zeros(1, 2, 3), torch.zeros(1, 3, 3), 5)
