"""Signed distances between marker sets and an object given as surface points with normals.

Exact enough near the surface and differentiable in the moving points; used by the grasp-pose
losses, the pipeline's grasp ranking and the plausibility checks. For exact distances to a mesh
use :class:`graspgen.geometry.MeshSDF`.
"""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = [
    "marker_to_object_distance",
    "object_to_marker_distance",
    "smooth_signed_distance",
    "NearestNeighbours",
    "nearest_points",
    "point_spacing",
]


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


def nearest_points(query: Tensor, points: Tensor, k: int) -> Tensor:
    """``(B, N, k)`` indices of the ``k`` points of ``points (B, P, 3)`` nearest to each of
    ``query (B, N, 3)`` (no gradient)."""
    with torch.no_grad():
        return torch.cdist(query, points).topk(min(k, points.shape[1]), dim=-1, largest=False).indices


class NearestNeighbours:
    """:func:`nearest_points` for query points that move a little between calls (an optimiser's
    steps): each query keeps its ``candidates`` nearest surface points from its last full search,
    and its ``k`` nearest are picked among those — the same ``k`` points as a full search as long
    as the query has not moved more than half the gap between its ``k``-th and its last
    candidate's distance; a query that has is searched again in full (the others are not).

    Args:
        points: ``(B, P, 3)`` the surface points (fixed).
        k: neighbours returned; candidates: neighbours kept per query (``> k``).

    Attributes:
        searched: queries searched in full so far (over all calls).
    """

    def __init__(self, points: Tensor, k: int = 8, candidates: int = 48) -> None:
        self.points = points
        self.k = min(k, points.shape[1])
        self.candidates = min(max(candidates, self.k + 1), points.shape[1])
        self.searched = 0
        self._query: Tensor | None = None

    def _search(self, query: Tensor, rows: Tensor | None = None) -> None:
        """Full search of every query, or of the ``(b, n)`` pairs ``rows (V, 2)``."""
        if rows is None:
            dist, idx = torch.cdist(query, self.points).topk(self.candidates, dim=-1, largest=False)
            self._query, self._candidates = query.clone(), idx
            self._slack = self._gap(dist)
            self.searched += query.shape[0] * query.shape[1]
            return
        for b in rows[:, 0].unique().tolist():
            n = rows[rows[:, 0] == b, 1]
            dist, idx = torch.cdist(query[b, n], self.points[b]).topk(self.candidates, dim=-1, largest=False)
            self._query[b, n], self._candidates[b, n], self._slack[b, n] = query[b, n], idx, self._gap(dist)
            self.searched += len(n)

    def _gap(self, dist: Tensor) -> Tensor:
        if self.candidates >= self.points.shape[1]:  # every point is a candidate: never stale
            return torch.full_like(dist[..., 0], torch.inf)
        return 0.5 * (dist[..., -1] - dist[..., self.k - 1])

    def __call__(self, query: Tensor) -> Tensor:
        """``query (B, N, 3)`` → ``(B, N, k)`` indices into ``points``, nearest first."""
        with torch.no_grad():
            query = query.detach()
            if self._query is None or self._query.shape != query.shape:
                self._search(query)
            else:
                stale = (query - self._query).norm(dim=-1) >= self._slack
                if bool(stale.any()):
                    self._search(query, stale.nonzero())
            b, n, c = self._candidates.shape
            near = _gather(self.points, self._candidates.reshape(b, n * c)).reshape(b, n, c, 3)
            order = (near - query[:, :, None]).norm(dim=-1).topk(self.k, dim=-1, largest=False).indices
            return torch.gather(self._candidates, 2, order)


def point_spacing(points: Tensor, samples: int = 256) -> float:
    """Mean distance from a point of ``points (B, P, 3)`` to its nearest neighbour (over up to
    ``samples`` points of the first cloud)."""
    with torch.no_grad():
        sample = points[:1, :: max(1, points.shape[1] // samples)]
        return float(torch.cdist(sample, points[:1]).topk(2, dim=-1, largest=False).values[..., 1].mean())


def smooth_signed_distance(
    query: Tensor,
    points: Tensor,
    normals: Tensor,
    k: int = 8,
    sigma: float | None = None,
    neighbours: Tensor | None = None,
) -> Tensor:
    """Signed distance to the implicit surface of oriented points (implicit moving least squares).

    ``f(x) = Σ_i φ_i (x − p_i)·n_i / Σ_i φ_i`` over the ``k`` surface points nearest to ``x``,
    with ``φ_i = exp(−‖x − p_i‖² / σ²)``: a weighted mean of the distances to the tangent planes
    of nearby points. Unlike the nearest point's distance with its normal's sign
    (:func:`marker_to_object_distance`) it is smooth and its sign does not flip between two
    samples, so an optimiser cannot slide a point through the surface where the samples are
    sparse. Accurate near the surface (within about ``σ``), an underestimate of large distances.

    Args:
        query: ``(B, N, 3)``; points, normals: ``(B, P, 3)`` surface samples and outward normals.
        k: neighbours.
        sigma: kernel width (metres); default 1.5× :func:`point_spacing`.
        neighbours: ``(B, N, k)`` the neighbours' indices (:func:`nearest_points`), e.g. kept
            over several steps of an optimisation in which the query points move little.

    Returns:
        ``(B, N)``, negative inside; differentiable in ``query``.

    Two points of a floor (normals +z) and a query 1 cm below it:

    >>> import torch
    >>> points = torch.tensor([[[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]])
    >>> normals = torch.tensor([[[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]])
    >>> smooth_signed_distance(torch.tensor([[[0.005, 0.0, -0.01]]]), points, normals, k=2)
    tensor([[-0.0100]])
    """
    if sigma is None:
        sigma = 1.5 * point_spacing(points)
    idx = nearest_points(query, points, k) if neighbours is None else neighbours
    b, n, k = idx.shape
    flat = idx.reshape(b, n * k)
    p = _gather(points, flat).reshape(b, n, k, 3)
    nrm = _gather(normals, flat).reshape(b, n, k, 3)
    diff = query[:, :, None] - p
    w = torch.softmax(-diff.pow(2).sum(-1) / max(sigma, 1e-9) ** 2, dim=-1)
    return (w * (diff * nrm).sum(-1)).sum(-1)
