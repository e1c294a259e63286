"""Rotation conversions between axis-angle, rotation matrices, unit quaternions and the 6D representation.

All functions are batched over leading dimensions and differentiable. Matrices act on
column vectors (``x' = R @ x``). The 6D representation (Zhou et al., 2019) is the first two
*columns* of the matrix, concatenated: ``(..., 6) = [R[:, 0], R[:, 1]]``.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = [
    "axis_angle_to_matrix",
    "matrix_to_axis_angle",
    "matrix_to_rot6d",
    "rot6d_to_matrix",
    "rotation_about_z",
    "euler_to_matrix",
    "matrix_to_euler",
    "matrix_to_quaternion",
]


def _skew(v: Tensor) -> Tensor:
    """Cross-product matrices ``[v]_x`` of ``v (..., 3)`` → ``(..., 3, 3)``."""
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(*v.shape[:-1], 3, 3)


def axis_angle_to_matrix(axis_angle: Tensor) -> Tensor:
    """Rodrigues' formula.

    Args:
        axis_angle: ``(..., 3)``, direction = axis, norm = angle in radians.

    Returns:
        ``(..., 3, 3)`` rotation matrices.

    A quarter turn about +z takes +x to +y (matrices act on column vectors), for any batch shape:

    >>> import math, torch
    >>> R = axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.pi / 2]))
    >>> (R @ torch.tensor([1.0, 0.0, 0.0])).round(decimals=4)
    tensor([0., 1., 0.])
    >>> axis_angle_to_matrix(torch.zeros(4, 22, 3)).shape
    torch.Size([4, 22, 3, 3])
    """
    angle = axis_angle.norm(dim=-1, keepdim=True)[..., None]  # (..., 1, 1)
    k = _skew(axis_angle)
    # sin(t)/t and (1-cos t)/t^2 with Taylor series near zero keep gradients finite.
    small = angle < 1e-4
    safe = torch.where(small, torch.ones_like(angle), angle)
    a = torch.where(small, 1 - angle**2 / 6, torch.sin(safe) / safe)
    b = torch.where(small, 0.5 - angle**2 / 24, (1 - torch.cos(safe)) / safe**2)
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device)
    return eye + a * k + b * (k @ k)


def matrix_to_axis_angle(matrix: Tensor) -> Tensor:
    """Inverse of :func:`axis_angle_to_matrix`, angles in ``[0, pi]``.

    Uses the quaternion route, which is stable for every angle including 0 and pi.

    Args:
        matrix: ``(..., 3, 3)`` rotation matrices.

    Returns:
        ``(..., 3)`` axis-angle vectors.

    Three quarter turns about +z come back as one quarter turn about −z (the angle is at most pi):

    >>> import math, torch
    >>> matrix_to_axis_angle(axis_angle_to_matrix(torch.tensor([0.0, 0.0, 1.5 * math.pi])))
    tensor([ 0.0000,  0.0000, -1.5708])
    """
    m = matrix
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Four candidate quaternions; pick the best-conditioned per matrix (Shepperd's method).
    q_abs = torch.sqrt(
        torch.clamp(
            torch.stack(
                [
                    1 + m00 + m11 + m22,
                    1 + m00 - m11 - m22,
                    1 - m00 + m11 - m22,
                    1 - m00 - m11 + m22,
                ],
                dim=-1,
            ),
            min=1e-12,
        )
    )
    cand = torch.stack(
        [
            torch.stack(
                [
                    q_abs[..., 0] ** 2,
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                ],
                -1,
            ),
            torch.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    q_abs[..., 1] ** 2,
                    m[..., 1, 0] + m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                ],
                -1,
            ),
            torch.stack(
                [
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] + m[..., 0, 1],
                    q_abs[..., 2] ** 2,
                    m[..., 2, 1] + m[..., 1, 2],
                ],
                -1,
            ),
            torch.stack(
                [
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 2, 0] + m[..., 0, 2],
                    m[..., 2, 1] + m[..., 1, 2],
                    q_abs[..., 3] ** 2,
                ],
                -1,
            ),
        ],
        dim=-2,
    ) / (2 * q_abs[..., None])
    best = q_abs.argmax(dim=-1)
    quat = torch.gather(cand, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    quat = quat / quat.norm(dim=-1, keepdim=True)
    # Same rotation for q and -q: take w >= 0 so the angle lies in [0, pi].
    quat = torch.where(quat[..., :1] < 0, -quat, quat)
    w, xyz = quat[..., 0], quat[..., 1:]
    sin_half = xyz.norm(dim=-1)
    angle = 2 * torch.atan2(sin_half, w)
    small = sin_half < 1e-6
    scale = torch.where(small, 2 / w.clamp(min=1e-12), angle / sin_half.clamp(min=1e-12))
    return xyz * scale[..., None]


def matrix_to_rot6d(matrix: Tensor) -> Tensor:
    """``(..., 3, 3)`` → ``(..., 6)``: the first two columns.

    >>> import torch
    >>> matrix_to_rot6d(torch.tensor([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]))
    tensor([1., 4., 7., 2., 5., 8.])
    """
    return torch.cat([matrix[..., :, 0], matrix[..., :, 1]], dim=-1)


def rot6d_to_matrix(rot6d: Tensor) -> Tensor:
    """Gram–Schmidt from ``(..., 6)`` to ``(..., 3, 3)``; exact inverse of :func:`matrix_to_rot6d`
    on rotation matrices, and a projection onto SO(3) for any other input.

    The first column is normalised, the second made orthogonal to it, the third is their cross product:

    >>> import torch
    >>> rot6d_to_matrix(torch.tensor([2.0, 0.0, 0.0, 1.0, 1.0, 0.0]))
    tensor([[1., 0., 0.],
            [0., 1., 0.],
            [0., 0., 1.]])
    """
    a1, a2 = rot6d[..., :3], rot6d[..., 3:]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = torch.nn.functional.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def rotation_about_z(angle: Tensor) -> Tensor:
    """Rotations about the vertical axis.

    Args:
        angle: ``(...)`` radians, counter-clockwise seen from above.

    Returns:
        ``(..., 3, 3)``.

    Counter-clockwise seen from above: a positive angle turns +x towards +y.

    >>> import math, torch
    >>> (rotation_about_z(torch.tensor(math.pi / 6)) @ torch.tensor([1.0, 0.0, 0.0])).round(decimals=4)
    tensor([0.8660, 0.5000, 0.0000])
    """
    c, s = torch.cos(angle), torch.sin(angle)
    o, i = torch.zeros_like(angle), torch.ones_like(angle)
    return torch.stack([c, -s, o, s, c, o, o, o, i], dim=-1).reshape(*angle.shape, 3, 3)


def euler_to_matrix(angles: Tensor) -> Tensor:
    """``R = Rz(γ) · Ry(β) · Rx(α)`` from ``angles (..., 3) = (α, β, γ)`` → ``(..., 3, 3)``
    (the procedural body's joint-angle convention).

    ``(0, 0, γ)`` is :func:`rotation_about_z`, and :func:`matrix_to_euler` inverts it:

    >>> import torch
    >>> torch.allclose(euler_to_matrix(torch.tensor([0.0, 0.0, 0.7])), rotation_about_z(torch.tensor(0.7)))
    True
    >>> matrix_to_euler(euler_to_matrix(torch.tensor([0.1, -0.2, 0.3])))
    tensor([ 0.1000, -0.2000,  0.3000])
    """
    a, b, g = angles.unbind(-1)
    ca, sa, cb, sb, cg, sg = a.cos(), a.sin(), b.cos(), b.sin(), g.cos(), g.sin()
    rows = [
        cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa,
        sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa,
        -sb, cb * sa, cb * ca,
    ]  # fmt: skip
    return torch.stack(rows, dim=-1).reshape(*angles.shape[:-1], 3, 3)


def matrix_to_euler(matrix: Tensor) -> Tensor:
    """Inverse of :func:`euler_to_matrix` for ``β ∈ (−π/2, π/2)``: ``(..., 3, 3)`` → ``(..., 3)``."""
    beta = torch.asin((-matrix[..., 2, 0]).clamp(-1.0, 1.0))
    alpha = torch.atan2(matrix[..., 2, 1], matrix[..., 2, 2])
    gamma = torch.atan2(matrix[..., 1, 0], matrix[..., 0, 0])
    return torch.stack([alpha, beta, gamma], dim=-1)


def matrix_to_quaternion(matrix: Tensor) -> Tensor:
    """Unit quaternions ``(..., 4)`` as ``(w, x, y, z)``, ``w ≥ 0``, of rotation matrices ``(..., 3, 3)``.

    Shepperd's method: of 4·w², 4·x², 4·y², 4·z² (from the trace and the diagonal) the largest is
    taken directly and the others from the off-diagonal sums and differences divided by it, so
    no branch divides by a small number (rotations by π included). glTF wants ``(x, y, z, w)``:
    ``q[..., [1, 2, 3, 0]]``.
    """
    m = matrix
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    sq = torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], dim=-1)
    pivot = sq.argmax(dim=-1, keepdim=True)
    s = 2 * sq.gather(-1, pivot).clamp_min(1e-12).sqrt()  # 4·q_pivot
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s01, s02, s12 = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1]
    quarter = s[..., 0] ** 2 / 4
    candidates = torch.stack(
        [
            torch.stack([quarter, d21, d02, d10], dim=-1),  # w largest
            torch.stack([d21, quarter, s01, s02], dim=-1),  # x largest
            torch.stack([d02, s01, quarter, s12], dim=-1),  # y largest
            torch.stack([d10, s02, s12, quarter], dim=-1),  # z largest
        ],
        dim=-2,
    )
    q = candidates.gather(-2, pivot[..., None].expand(*pivot.shape[:-1], 1, 4))[..., 0, :] / s
    q = torch.nn.functional.normalize(q, dim=-1)
    return torch.where(q[..., :1] < 0, -q, q)
