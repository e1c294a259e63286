import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from graspgen.geometry import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_rot6d,
    rot6d_to_matrix,
    rotation_about_z,
)


def random_axis_angle(n, max_angle=math.pi, dtype=torch.float64):
    axis = torch.nn.functional.normalize(torch.randn(n, 3, dtype=dtype), dim=-1)
    return axis * torch.rand(n, 1, dtype=dtype) * max_angle


def test_axis_angle_to_matrix_matches_scipy():
    aa = random_axis_angle(64)
    expected = Rotation.from_rotvec(aa.numpy()).as_matrix()
    np.testing.assert_allclose(axis_angle_to_matrix(aa).numpy(), expected, atol=1e-12)


def test_axis_angle_round_trip_including_zero_and_near_pi():
    aa = torch.cat([random_axis_angle(64, max_angle=math.pi - 1e-3), torch.zeros(1, 3, dtype=torch.float64)])
    aa = torch.cat([aa, torch.tensor([[0.0, 0.0, math.pi - 1e-6], [1e-9, 0.0, 0.0]], dtype=torch.float64)])
    back = matrix_to_axis_angle(axis_angle_to_matrix(aa))
    np.testing.assert_allclose(back.numpy(), aa.numpy(), atol=1e-6)


def test_matrix_to_axis_angle_at_exactly_pi_gives_same_rotation():
    aa = torch.tensor([[math.pi, 0.0, 0.0], [0.0, math.pi / math.sqrt(2), math.pi / math.sqrt(2)]], dtype=torch.float64)
    m = axis_angle_to_matrix(aa)
    np.testing.assert_allclose(axis_angle_to_matrix(matrix_to_axis_angle(m)).numpy(), m.numpy(), atol=1e-9)


def test_rot6d_round_trip_and_projection():
    m = axis_angle_to_matrix(random_axis_angle(32))
    np.testing.assert_allclose(rot6d_to_matrix(matrix_to_rot6d(m)).numpy(), m.numpy(), atol=1e-12)
    r = rot6d_to_matrix(torch.randn(32, 6, dtype=torch.float64))
    eye = torch.eye(3, dtype=torch.float64).expand(32, 3, 3)
    np.testing.assert_allclose((r.transpose(1, 2) @ r).numpy(), eye.numpy(), atol=1e-12)
    np.testing.assert_allclose(torch.linalg.det(r).numpy(), np.ones(32), atol=1e-12)


def test_gradients_finite_at_zero_rotation():
    aa = torch.zeros(2, 3, requires_grad=True)
    axis_angle_to_matrix(aa).sum().backward()
    assert torch.isfinite(aa.grad).all()


@pytest.mark.parametrize("angle", [0.0, 0.3, -2.0, math.pi])
def test_rotation_about_z_is_counter_clockwise(angle):
    r = rotation_about_z(torch.tensor(angle, dtype=torch.float64))
    x = r @ torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    np.testing.assert_allclose(x.numpy(), [math.cos(angle), math.sin(angle), 0.0], atol=1e-12)
    aa = torch.tensor([0.0, 0.0, angle], dtype=torch.float64)
    np.testing.assert_allclose(r.numpy(), axis_angle_to_matrix(aa).numpy(), atol=1e-12)


def test_matrix_to_quaternion_is_the_rotation_at_every_pivot():
    """Against the quaternion's own rotation formula, at rotations by π about each axis (where a
    trace-only formula divides by zero) and near it, with w ≥ 0."""
    from graspgen.geometry.rotations import matrix_to_quaternion

    g = torch.Generator().manual_seed(2)
    aa = torch.randn(400, 3, generator=g, dtype=torch.float64) * 2
    aa[:3] = torch.eye(3, dtype=torch.float64) * math.pi
    aa[3:100] = torch.nn.functional.normalize(aa[3:100], dim=-1) * (math.pi - 1e-7)
    aa[100] = 0
    r = axis_angle_to_matrix(aa)
    q = matrix_to_quaternion(r)
    assert q.shape == (400, 4) and (q[:, 0] >= 0).all()
    w, x, y, z = q.unbind(-1)
    rebuilt = torch.stack(
        [
            torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    torch.testing.assert_close(rebuilt, r, atol=1e-9, rtol=0)
    torch.testing.assert_close(q[100], torch.tensor([1.0, 0, 0, 0], dtype=torch.float64))
