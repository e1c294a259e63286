"""A pure-PyTorch point-cloud encoder (PointNet++-lite): no compiled extensions.

Two set-abstraction levels (farthest-point or random sampling of centres, kNN grouping,
shared MLP, max-pool), a global max-pooled feature, and feature propagation back to every
input point by inverse-distance interpolation over the 3 nearest centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

__all__ = [
    "PointCloudFeatures",
    "PointCloudEncoder",
    "farthest_point_sample",
    "random_point_sample",
    "knn_indices",
    "gather_points",
    "interpolate_features",
]


def gather_points(x: Tensor, index: Tensor) -> Tensor:
    """Batched gather: ``x (B, P, C)`` and ``index (B, *S)`` long → ``(B, *S, C)``."""
    b = x.shape[0]
    flat = index.reshape(b, -1)
    out = torch.gather(x, 1, flat.unsqueeze(-1).expand(-1, -1, x.shape[-1]))
    return out.view(*index.shape, x.shape[-1])


@torch.no_grad()
def farthest_point_sample(points: Tensor, num_samples: int) -> Tensor:
    """Greedy farthest-point sampling, deterministic (starts at the point farthest from the
    centroid).

    Args:
        points: ``(B, P, 3)``.
        num_samples: ``M`` (if ``M ≥ P`` every point is returned in order).

    Returns:
        ``(B, M)`` long indices into ``P``.
    """
    b, p, _ = points.shape
    if num_samples >= p:
        return torch.arange(p, device=points.device).expand(b, p).clone()
    index = torch.empty(b, num_samples, dtype=torch.long, device=points.device)
    centroid = points.mean(dim=1, keepdim=True)
    farthest = ((points - centroid) ** 2).sum(-1).argmax(-1)  # (B,)
    nearest = torch.full((b, p), float("inf"), dtype=points.dtype, device=points.device)
    rows = torch.arange(b, device=points.device)
    for i in range(num_samples):
        index[:, i] = farthest
        chosen = points[rows, farthest].unsqueeze(1)  # (B, 1, 3)
        nearest = torch.minimum(nearest, ((points - chosen) ** 2).sum(-1))
        farthest = nearest.argmax(-1)
    return index


def random_point_sample(points: Tensor, num_samples: int, generator: torch.Generator | None = None) -> Tensor:
    """``(B, P, 3)`` → ``(B, M)`` indices of ``M`` distinct random points per sample."""
    b, p, _ = points.shape
    if num_samples >= p:
        return torch.arange(p, device=points.device).expand(b, p).clone()
    scores = torch.rand(b, p, device=points.device, generator=generator)
    return scores.argsort(dim=1)[:, :num_samples]


def knn_indices(query: Tensor, points: Tensor, k: int) -> Tensor:
    """Indices of the ``k`` nearest ``points (B, P, 3)`` of each ``query (B, M, 3)`` → ``(B, M, k)``."""
    k = min(k, points.shape[1])
    dist = torch.cdist(query, points)
    return dist.topk(k, dim=-1, largest=False).indices


def interpolate_features(
    target: Tensor, source: Tensor, source_features: Tensor, k: int = 3, eps: float = 1e-8
) -> Tensor:
    """Inverse-distance interpolation of features from ``source`` points to ``target`` points.

    Args:
        target: ``(B, P, 3)``.
        source: ``(B, M, 3)``.
        source_features: ``(B, M, C)``.
        k: nearest sources used per target point.

    Returns:
        ``(B, P, C)``.
    """
    k = min(k, source.shape[1])
    dist = torch.cdist(target, source)
    d, idx = dist.topk(k, dim=-1, largest=False)
    weight = 1.0 / (d + eps)
    weight = weight / weight.sum(-1, keepdim=True)
    return (gather_points(source_features, idx) * weight.unsqueeze(-1)).sum(-2)


def _mlp(widths: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, c) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(a, c))
        if i < len(widths) - 2:
            layers += [nn.LayerNorm(c), nn.GELU()]
    return nn.Sequential(*layers)


class _SetAbstraction(nn.Module):
    """Sample centres, group ``k`` neighbours, shared MLP on ``[p − centre, f]``, max-pool."""

    def __init__(self, in_features: int, widths: list[int], num_centers: int, neighbors: int) -> None:
        super().__init__()
        self.num_centers = num_centers
        self.neighbors = neighbors
        self.mlp = _mlp([3 + in_features, *widths])

    def forward(self, points: Tensor, features: Tensor, sampling: str) -> tuple[Tensor, Tensor]:
        if sampling == "fps":
            center_index = farthest_point_sample(points, self.num_centers)
        else:
            center_index = random_point_sample(points, self.num_centers)
        centers = gather_points(points, center_index)  # (B, M, 3)
        group = knn_indices(centers, points, self.neighbors)  # (B, M, k)
        relative = gather_points(points, group) - centers.unsqueeze(2)
        grouped = torch.cat([relative, gather_points(features, group)], dim=-1)
        return centers, self.mlp(grouped).amax(dim=2)


@dataclass
class PointCloudFeatures:
    """Output of :class:`PointCloudEncoder`.

    Attributes:
        point_features: ``(B, P, C_point)`` per input point.
        global_feature: ``(B, C_global)``.
        centers: ``(B, M, 3)`` the second-level centres.
        center_features: ``(B, M, C)`` their features (compact object tokens).
    """

    point_features: Tensor
    global_feature: Tensor
    centers: Tensor
    center_features: Tensor


class PointCloudEncoder(nn.Module):
    """PointNet++-lite over ``P`` points with unit normals (P = 2048 by convention).

    Args:
        num_centers: centres of the two set-abstraction levels (default 512, 128).
        neighbors: kNN group size at both levels.
        dim: width of the centre features ``C``.
        point_dim: width of the per-point features.
        global_dim: width of the global feature.
        sampling: ``"fps"`` (farthest-point, deterministic) or ``"random"`` (faster; a new
            subset every call, a mild augmentation).
    """

    def __init__(
        self,
        num_centers: tuple[int, int] = (512, 128),
        neighbors: int = 32,
        dim: int = 128,
        point_dim: int = 64,
        global_dim: int = 256,
        sampling: str = "fps",
    ) -> None:
        super().__init__()
        if sampling not in ("fps", "random"):
            raise ValueError(f"sampling must be 'fps' or 'random', got {sampling!r}")
        self.sampling = sampling
        half = max(dim // 2, 8)
        self.sa1 = _SetAbstraction(3, [half, half, dim], num_centers[0], neighbors)
        self.sa2 = _SetAbstraction(dim, [dim, dim], num_centers[1], neighbors)
        self.global_mlp = _mlp([3 + dim, dim, global_dim])
        self.fp2 = _mlp([2 * dim, dim, dim])
        self.fp1 = _mlp([dim + 6, dim, point_dim])

    def forward(self, points: Tensor, normals: Tensor) -> PointCloudFeatures:
        """
        Args:
            points: ``(B, P, 3)``.
            normals: ``(B, P, 3)`` unit normals.

        Returns:
            :class:`PointCloudFeatures`.
        """
        if points.dim() != 3 or points.shape[-1] != 3 or normals.shape != points.shape:
            raise ValueError(
                f"expected points and normals (B, P, 3), got {tuple(points.shape)} and {tuple(normals.shape)}"
            )
        c1, f1 = self.sa1(points, normals, self.sampling)
        c2, f2 = self.sa2(c1, f1, self.sampling)
        global_feature = self.global_mlp(torch.cat([c2, f2], dim=-1)).amax(dim=1)
        f1 = self.fp2(torch.cat([interpolate_features(c1, c2, f2), f1], dim=-1))
        per_point = self.fp1(torch.cat([interpolate_features(points, c1, f1), points, normals], dim=-1))
        return PointCloudFeatures(per_point, global_feature, c2, f2)
