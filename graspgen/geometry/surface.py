"""Signed distances between marker sets and an object given as surface points with normals.

Exact enough near the surface and differentiable in the moving points; used by the grasp-pose
losses, the pipeline's grasp ranking and the plausibility checks. For exact distances to a mesh
use :class:`graspgen.geometry.MeshSDF`.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["marker_to_object_distance", "object_to_marker_distance"]


def _gather(x: Tensor, index: Tensor) -> Tensor:
    """``x (B, P, C)``, ``index (B, M)`` → ``(B, M, C)``."""
    return torch.gather(x, 1, index.unsqueeze(-1).expand(-1, -1, x.shape[-1]))


def _safe_norm(x: Tensor, eps: float = 1e-12) -> Tensor:
    return (x.pow(2).sum(-1) + eps).sqrt()  # finite gradient at 0


def _sign(x: Tensor) -> Tensor:
    return torch.where(x < 0, -torch.ones_like(x), torch.ones_like(x))


def marker_to_object_distance(markers: Tensor, points: Tensor, normals: Tensor) -> Tensor:
    """Signed distance of each marker to the object, from its nearest surface point.

    ``d = ‖m − p‖ · sign((m − p)·n)`` with ``p, n`` the nearest object point and its outward
    normal: negative inside. The nearest point is picked without gradient; ``d`` is
    differentiable in ``m``.

    Args:
        markers: ``(B, N, 3)``.
        points, normals: ``(B, P, 3)``.

    Returns:
        ``(B, N)``.

    Two surface points of a floor-like object (normals +z); one marker 2 cm above it, one 1 cm
    inside:

    >>> import torch
    >>> points = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    >>> normals = torch.tensor([[[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]])
    >>> markers = torch.tensor([[[0.0, 0.0, 0.02], [1.0, 0.0, -0.01]]])
    >>> marker_to_object_distance(markers, points, normals)
    tensor([[ 0.0200, -0.0100]])
    """
    with torch.no_grad():
        nearest = torch.cdist(markers, points).argmin(-1)  # (B, N)
    diff = markers - _gather(points, nearest)
    return _safe_norm(diff) * _sign((diff * _gather(normals, nearest)).sum(-1))


def object_to_marker_distance(points: Tensor, normals: Tensor, markers: Tensor) -> Tensor:
    """Signed distance from each object point to its nearest marker.

    ``d = ‖m − p‖ · sign((m − p)·n_p)``: negative when the nearest marker lies behind the
    point's tangent plane (inside the object). Differentiable in the markers.

    Args:
        points, normals: ``(B, P, 3)``.
        markers: ``(B, N, 3)``.

    Returns:
        ``(B, P)``.

    The same object and markers as in :func:`marker_to_object_distance`, seen from the points:

    >>> import torch
    >>> points = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    >>> normals = torch.tensor([[[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]])
    >>> markers = torch.tensor([[[0.0, 0.0, 0.02], [1.0, 0.0, -0.01]]])
    >>> object_to_marker_distance(points, normals, markers)
    tensor([[ 0.0200, -0.0100]])
    """
    with torch.no_grad():
        nearest = torch.cdist(points, markers).argmin(-1)  # (B, P)
    diff = _gather(markers, nearest) - points
    return _safe_norm(diff) * _sign((diff * normals).sum(-1))
