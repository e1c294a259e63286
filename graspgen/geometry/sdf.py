"""Fast exact signed distances to a triangle mesh, in torch (differentiable w.r.t. the points).

:class:`MeshSDF` is built once per mesh: a balanced bounding-volume hierarchy over the triangles
(median splits along the longest axis, all leaves at the same depth, a few triangles per leaf).
A query walks the tree level by level for all points at once (a frontier of (point, node) pairs,
pure tensor ops, any device), discards nodes that cannot hold the closest triangle, and measures
exact point–triangle distances to the triangles of the surviving leaves. There is no grid and no
interpolation: results are exact everywhere (to float precision), at sharp edges and corners
too, and the cost grows with log(F), so dense meshes (tens of thousands of faces) are fine.

Node bound: the node's triangles lie in a "puck" — the cylinder of radius ρ and half-height τ
around the plane through a centre m with unit normal n (the node's mean face normal) — so with
h = ⟨q − m, n⟩ and s = |q − m − h n|, dist(q, node)² ≥ max(0, |h| − τ)² + max(0, s − ρ)².
For near-planar patches (τ ≪ ρ) this stays tight far from the surface, unlike a bounding sphere
or an axis-aligned box.

Pruning: every point keeps an upper bound u of its distance to the mesh, tightened at each level
with the exact distance to a representative triangle of its most promising node; a node is
dropped when its lower bound exceeds u. The true closest triangle's ancestors are never dropped.

Sign: negative inside, from the angle-weighted pseudonormal of the closest feature (face, edge or
vertex; Bærentzen & Aanæs 2005), exact for a closed, consistently oriented mesh.

Gradient: d(q) = ⟨q − c, g⟩ with the closest point c and the unit direction g = sign·(q − c)/|q − c|
held constant, so ∂d/∂q = g, the true gradient of the signed distance (envelope theorem). On the
surface itself g is the pseudonormal.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor, nn

__all__ = ["MeshSDF", "closest_point_on_triangles"]

# Feature codes returned by closest_point_on_triangles (index into the per-face pseudonormal table).
FACE, VERTEX_A, VERTEX_B, VERTEX_C, EDGE_AB, EDGE_BC, EDGE_CA = range(7)


def _dot(a: Tensor, b: Tensor) -> Tensor:
    """Dot product over the last axis (size 3): ``(..., 3) · (..., 3) → (...)``.

    Written out with ``addcmul``: on CPU this is several times faster than ``linalg.vecdot`` or
    ``(a * b).sum(-1)``, whose reductions over a length-3 axis dominate the query time.
    """
    return torch.addcmul(torch.addcmul(a[..., 0] * b[..., 0], a[..., 1], b[..., 1]), a[..., 2], b[..., 2])


def closest_point_on_triangles(p: Tensor, a: Tensor, b: Tensor, c: Tensor) -> tuple[Tensor, Tensor]:
    """Closest point on triangles (a, b, c) to points p, and which feature of the triangle it lies on.

    Voronoi-region test of Ericson, *Real-Time Collision Detection* §5.1.5, evaluated for all
    regions at once and selected with ``torch.where`` (no Python branching, works on any device).

    Args:
        p, a, b, c: ``(M, 3)`` points and triangle corners (broadcastable).

    Returns:
        ``closest (M, 3)`` and ``feature (M,)`` int64: 0 face interior, 1–3 vertex a/b/c,
        4–6 edge ab/bc/ca.
    """
    ab, ac, ap = b - a, c - a, p - a
    dot = _dot
    d1, d2 = dot(ab, ap), dot(ac, ap)
    ab_ab, ac_ac, ab_ac = dot(ab, ab), dot(ac, ac), dot(ab, ac)
    # Ericson's d3..d6 (dot products with p − b and p − c) from d1, d2 and the triangle's Gram matrix.
    d3, d4 = d1 - ab_ab, d2 - ab_ac
    d5, d6 = d1 - ab_ac, d2 - ac_ac
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2

    def safe_div(num: Tensor, den: Tensor) -> Tensor:
        # Degenerate triangles make some denominators vanish; those regions are then never chosen
        # by a non-degenerate test, and the clamp keeps NaNs out of the unused branches.
        tiny = torch.finfo(den.dtype).tiny
        return num / torch.where(den.abs() > tiny, den, torch.full_like(den, tiny))

    # The answer is a + v·ab + w·ac; select (v, w) per region. Face interior is the default
    # (lowest priority in Ericson's sequence); the other regions follow in reverse priority so
    # that the highest-priority match is written last.
    denom = va + vb + vc
    v, w = safe_div(vb, denom), safe_div(vc, denom)
    feature = torch.full(d1.shape, FACE, dtype=torch.long, device=p.device)
    zero, one = torch.zeros_like(d1), torch.ones_like(d1)
    t_bc = safe_div(d4 - d3, (d4 - d3) + (d5 - d6))
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), 1 - t_bc, t_bc, EDGE_BC),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), zero, safe_div(d2, d2 - d6), EDGE_CA),
        ((d6 >= 0) & (d5 <= d6), zero, one, VERTEX_C),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), safe_div(d1, d1 - d3), zero, EDGE_AB),
        ((d3 >= 0) & (d4 <= d3), one, zero, VERTEX_B),
        ((d1 <= 0) & (d2 <= 0), zero, zero, VERTEX_A),
    ]
    for mask, v_region, w_region, code in regions:
        v = torch.where(mask, v_region, v)
        w = torch.where(mask, w_region, w)
        feature = feature.masked_fill(mask, code)
    closest = a + ab * v[..., None] + ac * w[..., None]
    return closest, feature


def _pseudonormals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle-weighted pseudonormals of every feature of every face.

    Args:
        vertices: ``(V, 3)`` float64.
        faces: ``(F, 3)`` int64, counter-clockwise seen from outside.

    Returns:
        ``(F, 7, 3)``: face normal, vertex a/b/c pseudonormals, edge ab/bc/ca pseudonormals
        (indexed by the feature codes of :func:`closest_point_on_triangles`), not normalised
        (only the sign of a dot product is used).
    """
    tri = vertices[faces]  # (F, 3, 3)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(cross, axis=1, keepdims=True)
    face_n = np.divide(cross, norm, out=np.zeros_like(cross), where=norm > 0)

    # Vertex: sum of incident face normals weighted by the face's angle at that vertex.
    vertex_n = np.zeros_like(vertices)
    for k in range(3):
        e1 = tri[:, (k + 1) % 3] - tri[:, k]
        e2 = tri[:, (k + 2) % 3] - tri[:, k]
        cosang = (e1 * e2).sum(1) / np.maximum(np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1), 1e-300)
        angle = np.arccos(np.clip(cosang, -1.0, 1.0))
        np.add.at(vertex_n, faces[:, k], face_n * angle[:, None])

    # Edge: sum of the normals of the faces that share it (two on a closed manifold).
    edges = np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1).reshape(-1, 2)
    _, inverse = np.unique(np.sort(edges, axis=1), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    edge_sum = np.zeros((inverse.max() + 1, 3))
    np.add.at(edge_sum, inverse, np.repeat(face_n, 3, axis=0))
    edge_n = edge_sum[inverse].reshape(-1, 3, 3)

    return np.concatenate([face_n[:, None], vertex_n[faces], edge_n], axis=1)


def _to_numpy(x, dtype) -> np.ndarray:
    if isinstance(x, Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=dtype)


def _ragged_pairs(counts: Tensor) -> tuple[Tensor, Tensor]:
    """For rows with ``counts (M,)`` items: the row of every item and its index within the row, ``(K,)`` each."""
    row = torch.repeat_interleave(torch.arange(len(counts), device=counts.device), counts)
    first = torch.cumsum(counts, 0) - counts
    local = torch.arange(len(row), device=counts.device) - first.index_select(0, row)
    return row, local


def _segment_argmin(values: Tensor, row: Tensor, tri: Tensor, num_rows: int) -> tuple[Tensor, Tensor]:
    """Per row, the minimum of ``values (K,)`` and the triangle id ``tri (K,)`` attaining it, ``(M,)`` each."""
    low = torch.full((num_rows,), math.inf, dtype=values.dtype, device=values.device)
    low = low.scatter_reduce(0, row, values, reduce="amin")
    winner = values <= low.index_select(0, row)
    best = torch.zeros(num_rows, dtype=torch.long, device=values.device)
    best = best.scatter_reduce(0, row[winner], tri[winner], reduce="amax", include_self=False)
    return low, best


def _squared_distance(points: Tensor, corners: Tensor) -> Tensor:
    """Exact squared distance ``(K,)`` from ``points (K, 3)`` to triangles ``corners (K, 3, 3)``."""
    closest, _ = closest_point_on_triangles(points, corners[:, 0], corners[:, 1], corners[:, 2])
    offset = points - closest
    return _dot(offset, offset)


def _puck_distance(points: Tensor, bounds: Tensor, index: Tensor) -> Tensor:
    """Distance ``(K,)`` from ``points (3, K)`` (coordinates as rows) to the pucks ``bounds[:, index]``: a lower bound.

    Args:
        bounds: ``(8, B)`` rows m (3), n (3), ρ, τ — one contiguous row per quantity, so the
            gathers and the arithmetic below run on contiguous arrays.
    """
    b = bounds.index_select(1, index)
    ox, oy, oz = points[0] - b[0], points[1] - b[1], points[2] - b[2]
    h = torch.addcmul(torch.addcmul(ox * b[3], oy, b[4]), oz, b[5])
    sq = torch.addcmul(torch.addcmul(ox * ox, oy, oy), oz, oz)
    in_plane = torch.addcmul(sq, h, h, value=-1).clamp_min_(0).sqrt_()
    return torch.hypot((h.abs_() - b[7]).clamp_min_(0), (in_plane - b[6]).clamp_min_(0))


def _face_pucks(corners: Tensor) -> Tensor:
    """Each triangle's own puck ``(F, 8)``: centroid, unit normal, radius (largest centroid–vertex distance), τ = 0."""
    centroid = corners.mean(1)
    radius = (corners - centroid[:, None]).norm(dim=-1).amax(-1)
    cross = torch.linalg.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    norm = cross.norm(dim=-1, keepdim=True)
    # A degenerate triangle has no plane: a zero normal turns its puck into a ball of that radius.
    normal = torch.where(norm > 0, cross / norm.clamp_min(1e-300), torch.zeros_like(cross))
    return torch.cat([centroid, normal, radius[:, None], torch.zeros_like(radius)[:, None]], dim=1)


def _level_boundaries(num_faces: int, level: int) -> Tensor:
    """Start of every node's triangle range at ``level`` (2^level nodes), plus the end: ``(2^level + 1,)``."""
    i = torch.arange(2**level + 1, dtype=torch.long)
    return (i * num_faces) // 2**level


def _build_tree(corners: Tensor, leaf_size: int) -> tuple[Tensor, Tensor, Tensor, int]:
    """Balanced BVH over ``corners (F, 3, 3)`` (float64).

    Returns:
        ``order (F,)`` triangle ids in tree order (node i of level d covers positions
        [⌊iF/2^d⌋, ⌊(i+1)F/2^d⌋)), ``bounds (2^(D+1) − 1, 8)`` node pucks in level order (node i of
        level d at row 2^d − 1 + i), ``representative (same,)`` a triangle near each node's middle,
        and the leaf depth D.
    """
    num_faces = len(corners)
    depth = max(0, math.ceil(math.log2(num_faces / leaf_size))) if num_faces > leaf_size else 0
    centroid = corners.mean(1)
    order = torch.arange(num_faces)
    positions = torch.arange(num_faces)
    for level in range(depth):  # sort every node's triangles along its longest axis, then halve
        node = torch.searchsorted(_level_boundaries(num_faces, level), positions, right=True) - 1
        c = centroid[order]
        n_nodes = 2**level
        lo = torch.full((n_nodes, 3), math.inf, dtype=c.dtype).scatter_reduce(
            0, node[:, None].expand(-1, 3), c, reduce="amin"
        )
        hi = torch.full((n_nodes, 3), -math.inf, dtype=c.dtype).scatter_reduce(
            0, node[:, None].expand(-1, 3), c, reduce="amax"
        )
        axis = (hi - lo).argmax(-1)
        extent = (hi - lo).gather(1, axis[:, None])[:, 0]
        coord = c.gather(1, axis[node][:, None])[:, 0] - lo.gather(1, axis[:, None])[:, 0][node]
        key = node.double() + coord / (extent[node] * 1.001 + 1e-30)  # node, then coordinate in [0, 1)
        order = order[torch.argsort(key)]

    face_cross = torch.linalg.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    all_bounds, all_reps = [], []
    for level in range(depth + 1):
        starts = _level_boundaries(num_faces, level)
        node = torch.searchsorted(starts, positions, right=True) - 1
        n_nodes = 2**level
        tri = corners[order]  # (F, 3, 3) in tree order
        counts = (starts[1:] - starts[:-1]).to(tri.dtype)
        centre = torch.zeros(n_nodes, 3, dtype=tri.dtype).index_add_(0, node, centroid[order]) / counts[:, None]
        normal = torch.zeros(n_nodes, 3, dtype=tri.dtype).index_add_(0, node, face_cross[order])
        norm = normal.norm(dim=-1, keepdim=True)
        fallback = torch.tensor([0.0, 0.0, 1.0], dtype=tri.dtype).expand_as(normal)
        normal = torch.where(norm > 1e-12 * counts[:, None].clamp_min(1), normal / norm.clamp_min(1e-300), fallback)
        offset = tri - centre[node][:, None]  # (F, 3, 3) vertices relative to their node's centre
        h = _dot(offset, normal[node][:, None])
        s = (_dot(offset, offset) - h * h).clamp_min(0).sqrt()
        thickness = torch.zeros(n_nodes, dtype=tri.dtype).scatter_reduce(0, node, h.abs().amax(-1), reduce="amax")
        radius = torch.zeros(n_nodes, dtype=tri.dtype).scatter_reduce(0, node, s.amax(-1), reduce="amax")
        all_bounds.append(torch.cat([centre, normal, radius[:, None], thickness[:, None]], dim=1))
        all_reps.append(order[(starts[:-1] + starts[1:]) // 2])
    return order, torch.cat(all_bounds), torch.cat(all_reps), depth


class MeshSDF(nn.Module):
    """Exact signed distance to one triangle mesh, negative inside, differentiable w.r.t. points.

    Build once per mesh, then call on any ``(..., 3)`` tensor of points (metres). An
    :class:`torch.nn.Module`, so ``.to(device)`` / ``.to(torch.float64)`` move it, and it can live
    inside a LightningModule (its buffers are not saved in checkpoints).

    Args:
        vertices: ``(V, 3)`` numpy array or tensor.
        faces: ``(F, 3)`` integer indices, counter-clockwise seen from outside (trimesh's
            convention); a closed mesh for a meaningful sign.
        leaf_size: triangles per leaf (≥ 2); speed only, never accuracy.
        chunk_size: points processed together (bounds peak memory, ~10 kB per point).

    Example::

        sdf = MeshSDF.from_trimesh(trimesh.creation.icosphere(3, radius=0.05))
        sdf(torch.tensor([[0.0, 0.0, 0.06]]))   # ≈ 0.01 (outside); at the centre ≈ −0.05
    """

    def __init__(self, vertices, faces, leaf_size: int = 4, chunk_size: int = 16384) -> None:
        super().__init__()
        v = _to_numpy(vertices, np.float64)
        f = _to_numpy(faces, np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise ValueError(f"MeshSDF: vertices must have shape (V, 3) with V > 0, got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise ValueError(f"MeshSDF: faces must have shape (F, 3) with F > 0, got {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError(f"MeshSDF: face indices must lie in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]")
        if not np.isfinite(v).all():
            raise ValueError("MeshSDF: vertices contain NaN or inf")
        if leaf_size < 2 or chunk_size < 1:
            raise ValueError(f"MeshSDF: need leaf_size >= 2 and chunk_size >= 1, got {leaf_size}, {chunk_size}")
        self.chunk_size = int(chunk_size)
        corners = torch.from_numpy(v[f])
        order, bounds, representative, depth = _build_tree(corners, leaf_size)
        self.depth = depth
        self.register_buffer("corners", corners.float(), persistent=False)  # (F, 3, 3)
        self.register_buffer("face_bounds", _face_pucks(corners).T.float().contiguous(), persistent=False)  # (8, F)
        self.register_buffer("normals", torch.from_numpy(_pseudonormals(v, f)).float(), persistent=False)
        self.register_buffer("order", order, persistent=False)  # (F,) triangles in tree order
        self.register_buffer("node_bounds", bounds.T.float().contiguous(), persistent=False)  # (8, 2^(D+1) − 1)
        self.register_buffer("node_representative", representative, persistent=False)
        self.register_buffer("leaf_starts", _level_boundaries(len(f), depth), persistent=False)  # (2^D + 1,)

    @classmethod
    def from_trimesh(cls, mesh, **kwargs) -> MeshSDF:
        """Build from a :class:`trimesh.Trimesh` (keyword arguments as in the constructor)."""
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.faces), **kwargs)

    def forward(self, points: Tensor) -> Tensor:
        """Signed distance, negative inside.

        Args:
            points: ``(..., 3)`` floating tensor on the module's device.

        Returns:
            ``(...)`` signed distances in metres, same dtype; differentiable w.r.t. ``points``.
        """
        if not torch.is_tensor(points) or points.shape[-1:] != (3,) or not points.is_floating_point():
            shape = tuple(points.shape) if torch.is_tensor(points) else type(points).__name__
            raise ValueError(f"MeshSDF: points must be a floating tensor of shape (..., 3), got {shape}")
        if points.device != self.corners.device:
            raise ValueError(f"MeshSDF: points are on {points.device} but the SDF is on {self.corners.device}")
        shape = points.shape[:-1]
        q = points.reshape(-1, 3)
        with torch.no_grad():
            parts = [self._closest(q[i : i + self.chunk_size].detach()) for i in range(0, len(q), self.chunk_size)]
        if not parts:
            return q.new_zeros(shape)
        closest = torch.cat([p[0] for p in parts])
        direction = torch.cat([p[1] for p in parts])
        return ((q - closest) * direction).sum(-1).reshape(shape)

    def _closest(self, q: Tensor) -> tuple[Tensor, Tensor]:
        """Closest surface point ``(M, 3)`` and unit signed-distance gradient ``(M, 3)``."""
        dtype, device, m = q.dtype, q.device, len(q)
        corners, bounds = self.corners.to(dtype), self.node_bounds.to(dtype)
        tol = 1e-6  # absolute slack (metres) on top of a relative 1e-5: pruning stays conservative
        upper = torch.full((m,), math.inf, dtype=dtype, device=device)
        row = torch.arange(m, device=device)
        node = torch.zeros(m, dtype=torch.long, device=device)
        two = torch.tensor([0, 1], device=device)
        q_rows = q.T.contiguous()  # (3, M)
        for level in range(self.depth + 1):
            index = node + (2**level - 1)
            lower = _puck_distance(q_rows.index_select(1, row), bounds, index)
            # Tighten each point's upper bound with the representative triangle of its most promising node.
            _, best = _segment_argmin(lower, row, index, m)
            rep = self.node_representative.index_select(0, best)
            upper = torch.minimum(upper, _squared_distance(q, corners.index_select(0, rep)).sqrt())
            keep = (lower <= upper.index_select(0, row) * (1 + 1e-5) + tol).nonzero().squeeze(1)
            row, node = row.index_select(0, keep), node.index_select(0, keep)
            if level < self.depth:
                row = row.repeat_interleave(2)
                node = (2 * node[:, None] + two).reshape(-1)

        # Leaves: exact distances to their triangles.
        counts = self.leaf_starts[node + 1] - self.leaf_starts[node]
        pair, local = _ragged_pairs(counts)
        tri = self.order.index_select(0, self.leaf_starts.index_select(0, node).index_select(0, pair) + local)
        row = row.index_select(0, pair)
        # A triangle's own bounding disk is a cheap last filter before the exact distances.
        lower = _puck_distance(q_rows.index_select(1, row), self.face_bounds.to(dtype), tri)
        keep = (lower <= upper.index_select(0, row) * (1 + 1e-5) + tol).nonzero().squeeze(1)
        row, tri = row.index_select(0, keep), tri.index_select(0, keep)
        sq = _squared_distance(q.index_select(0, row), corners.index_select(0, tri))
        _, best = _segment_argmin(sq, row, tri, m)

        tri = corners[best]
        closest, feature = closest_point_on_triangles(q, tri[:, 0], tri[:, 1], tri[:, 2])
        normal = self.normals.to(dtype)[best, feature]
        offset = q - closest
        dist = offset.norm(dim=-1, keepdim=True)
        side = torch.where((offset * normal).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(dtype)
        unit_normal = normal / normal.norm(dim=-1, keepdim=True).clamp_min(torch.finfo(dtype).tiny)
        # On the surface the offset has no direction: the pseudonormal is the gradient there.
        direction = torch.where(dist > 1e-12, side * offset / dist.clamp_min(torch.finfo(dtype).tiny), unit_normal)
        return closest, direction
