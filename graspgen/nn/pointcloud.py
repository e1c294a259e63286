"""A pure-PyTorch point-cloud encoder (PointNet++-lite): no compiled extensions.

Two set-abstraction levels (farthest-point or random sampling of centres, kNN grouping,
shared MLP, max-pool), a global max-pooled feature, and feature propagation back to every
input point by inverse-distance interpolation over the 3 nearest centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from graspgen.geometry.sampling import farthest_point_sample, random_point_sample
from graspgen.nn.pretrained import init_config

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
    """Group ``k`` neighbours around given centres, shared MLP on ``[p − centre, f]``, max-pool."""

    def __init__(self, in_features: int, widths: list[int], num_centers: int, neighbors: int) -> None:
        super().__init__()
        self.num_centers = num_centers
        self.neighbors = neighbors
        self.mlp = _mlp([3 + in_features, *widths])

    def forward(self, points: Tensor, features: Tensor, center_index: Tensor) -> tuple[Tensor, Tensor]:
        """``points (B, P, 3)``, ``features (B, P, F)``, ``center_index (B, M)`` long into ``P``
        → centres ``(B, M, 3)`` and their features ``(B, M, C)``."""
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
        sampling: ``"fps"`` (farthest-point, deterministic: the level-2 centres are the first
            ``M2`` level-1 centres in FPS order, i.e. the FPS sample of size ``M2`` of the whole
            cloud, so an order computed once per object can be passed to :meth:`forward`) or
            ``"random"`` (faster; a new subset every call, a mild augmentation).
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
        config = init_config(locals())
        super().__init__()
        self.config = config  # saved as the spec of an injected encoder (graspgen.nn.pretrained)
        if sampling not in ("fps", "random"):
            raise ValueError(f"sampling must be 'fps' or 'random', got {sampling!r}")
        self.sampling = sampling
        half = max(dim // 2, 8)
        self.sa1 = _SetAbstraction(3, [half, half, dim], num_centers[0], neighbors)
        self.sa2 = _SetAbstraction(dim, [dim, dim], num_centers[1], neighbors)
        self.global_mlp = _mlp([3 + dim, dim, global_dim])
        self.fp2 = _mlp([2 * dim, dim, dim])
        self.fp1 = _mlp([dim + 6, dim, point_dim])

    def center_indices(self, points: Tensor, sample_order: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """Centre indices of the two set-abstraction levels.

        With ``sampling="fps"`` the level-1 centres are the first ``M1`` points of a
        farthest-point ordering of the cloud (``sample_order`` when it has at least ``M1``
        columns, else ``farthest_point_sample(points, M1)``), and the level-2 centres are the
        first ``M2`` level-1 centres — the FPS sample of size ``M2`` of the full cloud. So the
        result is the same with or without a precomputed order. With ``sampling="random"``
        ``sample_order`` is ignored and both levels draw random subsets.

        Args:
            points: ``(B, P, 3)``.
            sample_order: optional ``(B, S)`` long, a farthest-point ordering of each cloud
                (``farthest_point_sample(points, S)``, e.g. computed once per object).

        Returns:
            ``(B, M1')`` long into ``P`` and ``(B, M2')`` long into the level-1 centres, with
            ``M1' = min(M1, P)`` and ``M2' = min(M2, M1')``.
        """
        b, p, _ = points.shape
        if sample_order is not None:
            if sample_order.dim() != 2 or sample_order.shape[0] != b or sample_order.shape[1] > p:
                raise ValueError(
                    f"sample_order must be (B, S) = ({b}, S ≤ {p}) for points {tuple(points.shape)}, "
                    f"got {tuple(sample_order.shape)}"
                )
            if sample_order.dtype != torch.long:
                raise ValueError(f"sample_order must be torch.long (int64), got {sample_order.dtype}")
            if sample_order.device != points.device:
                raise ValueError(f"sample_order is on {sample_order.device}, points on {points.device}")
        m1 = min(self.sa1.num_centers, p)
        m2 = min(self.sa2.num_centers, m1)
        if self.sampling == "random":
            level1 = random_point_sample(points, m1)
            # a random subset of the m1 level-1 centres (random_point_sample reads only the shape)
            return level1, random_point_sample(points[:, :m1], m2)
        if sample_order is not None and sample_order.shape[1] >= m1:
            level1 = sample_order[:, :m1]
        else:
            level1 = farthest_point_sample(points, m1)
        return level1, torch.arange(m2, device=points.device).expand(b, m2)

    def forward(self, points: Tensor, normals: Tensor, sample_order: Tensor | None = None) -> PointCloudFeatures:
        """
        Args:
            points: ``(B, P, 3)``.
            normals: ``(B, P, 3)`` unit normals.
            sample_order: optional ``(B, S)`` long farthest-point ordering of each cloud
                (``farthest_point_sample(points, S)``); with ``S ≥ M1`` the encoder skips its own
                FPS and gives the same output as without it. Ignored with ``sampling="random"``.
                See :meth:`center_indices`.

        Returns:
            :class:`PointCloudFeatures`.
        """
        if points.dim() != 3 or points.shape[-1] != 3 or normals.shape != points.shape:
            raise ValueError(
                f"expected points and normals (B, P, 3), got {tuple(points.shape)} and {tuple(normals.shape)}"
            )
        index1, index2 = self.center_indices(points, sample_order)
        c1, f1 = self.sa1(points, normals, index1)
        c2, f2 = self.sa2(c1, f1, index2)
        global_feature = self.global_mlp(torch.cat([c2, f2], dim=-1)).amax(dim=1)
        f1 = self.fp2(torch.cat([interpolate_features(c1, c2, f2), f1], dim=-1))
        per_point = self.fp1(torch.cat([interpolate_features(points, c1, f1), points, normals], dim=-1))
        return PointCloudFeatures(per_point, global_feature, c2, f2)
