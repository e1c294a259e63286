"""Sampling points of a point cloud: farthest-point orders and random subsets (pure torch).

The object encoder (:class:`graspgen.nn.pointcloud.PointCloudEncoder`) picks its centres with
these, and the DataModules precompute each object's farthest-point order once
(:func:`graspgen.data.objects.object_sample_orders`).
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["farthest_point_sample", "random_point_sample"]


@torch.no_grad()
def farthest_point_sample(points: Tensor, num_samples: int) -> Tensor:
    """Greedy farthest-point sampling, deterministic (starts at the point farthest from the
    centroid).

    The result is a farthest-point *ordering*: its first ``m`` columns are the FPS sample of size
    ``m`` for every ``m ≤ M``. FPS depends only on pairwise distances (and the centroid), so a
    rigidly moved cloud gives the same indices, up to floating-point ties.

    Args:
        points: ``(B, P, 3)``.
        num_samples: ``M``; if ``M ≥ P`` all ``P`` points are returned, in farthest-point order.

    Returns:
        ``(B, min(M, P))`` long indices into ``P``.
    """
    b, p, _ = points.shape
    m = min(num_samples, p)
    device = points.device
    index = torch.empty(m, b, dtype=torch.long, device=device)
    if m == 0:
        return index.t()
    # One contiguous (B, P) row per coordinate and two preallocated buffers: the squared
    # distance is summed as (dx² + dy²) + dz², bit-identical to ((points - c) ** 2).sum(-1).
    x, y, z = (points[..., k].contiguous() for k in range(3))
    flat = points.reshape(b * p, 3)
    offset = torch.arange(b, device=device) * p
    centroid = points.mean(dim=1, keepdim=True)
    farthest = ((points - centroid) ** 2).sum(-1).argmax(-1)  # (B,)
    nearest = torch.full((b, p), float("inf"), dtype=points.dtype, device=device)
    dist, tmp = torch.empty_like(nearest), torch.empty_like(nearest)
    for i in range(m):
        index[i] = farthest
        chosen = flat.index_select(0, farthest + offset)  # (B, 3)
        torch.sub(x, chosen[:, 0:1], out=dist)
        dist.mul_(dist)
        torch.sub(y, chosen[:, 1:2], out=tmp)
        dist.add_(tmp.mul_(tmp))
        torch.sub(z, chosen[:, 2:3], out=tmp)
        dist.add_(tmp.mul_(tmp))
        torch.minimum(nearest, dist, out=nearest)
        farthest = nearest.argmax(-1)
    return index.t().contiguous()


def random_point_sample(points: Tensor, num_samples: int, generator: torch.Generator | None = None) -> Tensor:
    """``(B, P, 3)`` → ``(B, M)`` indices of ``M`` distinct random points per sample."""
    b, p, _ = points.shape
    if num_samples >= p:
        return torch.arange(p, device=points.device).expand(b, p).clone()
    scores = torch.rand(b, p, device=points.device, generator=generator)
    return scores.argsort(dim=1)[:, :num_samples]
