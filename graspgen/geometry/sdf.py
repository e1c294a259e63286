"""Fast exact signed distances to a triangle mesh, in torch (differentiable w.r.t. the points).

:class:`MeshSDF` is built once per mesh. The build lays a regular grid of cells over the mesh's
bounding box padded by ``padding`` and stores, for every cell, the list of triangles that can be
the closest triangle to *any* point inside that cell. A query prunes its cell's list further with a
cheap lower bound and then measures exact point–triangle distances to the few survivors — no
interpolation — so results match an exact reference (trimesh) to float precision, at sharp edges
and corners too.

Lower bound of the distance from q to triangle t: t lies in the disk of radius ρ_t (its largest
centroid–vertex distance) around its centroid m_t in its plane (unit normal n_t), so with
h = ⟨q − m_t, n_t⟩ and s = |q − m_t − h n_t|, dist(q, t)² ≥ h² + max(0, s − ρ_t)². Unlike a
bounding sphere this stays tight far from the surface, so lists stay short at any distance.

Pruning: for a point (or a cell centre) c, let u(c) be the exact distance to the triangle with the
smallest lower bound (so u ≥ udf(c)). For a cell of half-diagonal r and any q in it,
udf(q) ≤ u(c) + r and dist(q, t) ≥ lb(c, t) − r, so t can only be closest to q if
lb(c, t) ≤ u(c) + 2r. The build applies this coarse-to-fine (children of a cell only test their
parent's list); a query applies it with r = 0.

Sign: negative inside, from the angle-weighted pseudonormal of the closest feature (face, edge or
vertex; Bærentzen & Aanæs 2005), which is exact for a closed, consistently oriented mesh.

Gradient: d(q) = ⟨q − c, g⟩ with the closest point c and the unit direction g = sign·(q − c)/|q − c|
held constant, so ∂d/∂q = g, the true gradient of the signed distance (envelope theorem). On the
surface itself g is the pseudonormal.

Outside the padded box a point q gets d(q') + |q − q'| with q' the point clamped to the box: an
upper bound of the true distance, positive, continuous, exact in the limit q → box. With the
default padding (6 cm around the bounding box) every point within 5 cm of the surface is inside
the box and therefore exact.

Resolution trade-off (``resolution`` = cells along the longest padded axis): accuracy never
depends on it. Finer cells give shorter lists (faster queries) but cost more build time and
memory; coarser cells build faster. See ``benchmarks/bench_sdf.py`` and ``docs/benchmarks.md``.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import Tensor, nn

__all__ = ["MeshSDF", "closest_point_on_triangles"]

# Feature codes returned by closest_point_on_triangles (index into the per-face pseudonormal table).
FACE, VERTEX_A, VERTEX_B, VERTEX_C, EDGE_AB, EDGE_BC, EDGE_CA = range(7)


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
    dot = torch.linalg.vecdot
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


def _disk_bounds(corners: Tensor) -> Tensor:
    """Per-triangle bounding disk ``(F, 7)``: centroid (3), unit normal (3, zero if degenerate), radius (1)."""
    centroid = corners.mean(1)
    radius = (corners - centroid[:, None]).norm(dim=-1).amax(-1)
    cross = torch.linalg.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    norm = cross.norm(dim=-1, keepdim=True)
    normal = torch.where(norm > 0, cross / norm.clamp_min(torch.finfo(cross.dtype).tiny), torch.zeros_like(cross))
    return torch.cat([centroid, normal, radius[:, None]], dim=1)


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
    return ((points - closest) ** 2).sum(-1)


def _lower_bounds(points: Tensor, row: Tensor, tri: Tensor, bounds: Tensor) -> Tensor:
    """Distance ``(K,)`` from ``points[row]`` to the bounding disk of triangle ``tri`` (≤ the true distance).

    Args:
        points: ``(M, 3)``; row, tri: ``(K,)`` pair indices; bounds: ``(F, 7)`` from :func:`_disk_bounds`.
    """
    b = bounds.index_select(0, tri)
    offset = points.index_select(0, row) - b[:, :3]
    h = torch.linalg.vecdot(offset, b[:, 3:6])
    in_plane = (torch.linalg.vecdot(offset, offset) - h * h).clamp_min(0).sqrt()
    return torch.hypot(h, (in_plane - b[:, 6]).clamp_min(0))


def _prune(
    points: Tensor, row: Tensor, tri: Tensor, slack: Tensor, corners: Tensor, bounds: Tensor, seed: Tensor
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Which (point, triangle) pairs can hold the closest triangle of some point within slack/2 of the point.

    Args:
        points: ``(M, 3)`` points or cell centres.
        row, tri: ``(K,)`` pairs (point index, triangle index), sorted by row.
        slack: ``(M,)`` 2·(cell half-diagonal); 0 for a single point.
        corners: ``(F, 3, 3)`` triangles; bounds: ``(F, 7)`` from :func:`_disk_bounds`.
        seed: ``(M,)`` a triangle near each point (the owner of the nearest surface sample).

    Returns:
        ``keep (K,)`` bool, ``lower (K,)`` the pairs' lower bounds, ``nearest (M,)`` the better of
        the seed and the triangle with the smallest lower bound, and ``upper (M,)`` the exact
        distance to it (≥ the distance to the mesh).
    """
    lower = _lower_bounds(points, row, tri, bounds)
    _, by_bound = _segment_argmin(lower, row, tri, len(points))
    upper_seed = _squared_distance(points, corners.index_select(0, seed)).sqrt()
    upper_bound = _squared_distance(points, corners.index_select(0, by_bound)).sqrt()
    nearest = torch.where(upper_bound < upper_seed, by_bound, seed)
    upper = torch.minimum(upper_bound, upper_seed)
    # A small tolerance keeps ties and float rounding on the safe (conservative) side.
    tol = 1e-6 + 1e-5 * upper
    keep = lower <= (upper + slack + tol).index_select(0, row)
    return keep, lower, nearest, upper


class MeshSDF(nn.Module):
    """Exact signed distance to one triangle mesh, negative inside, differentiable w.r.t. points.

    Build once per mesh, then call on any ``(..., 3)`` tensor of points (metres). An
    :class:`torch.nn.Module`, so ``.to(device)`` / ``.to(torch.float64)`` move it, and it can live
    inside a LightningModule (its buffers are not saved in checkpoints).

    Args:
        vertices: ``(V, 3)`` numpy array or tensor.
        faces: ``(F, 3)`` integer indices, counter-clockwise seen from outside (trimesh's
            convention); a closed mesh for a meaningful sign.
        padding: margin (metres) around the bounding box inside which results are exact.
        resolution: cells along the longest padded axis (speed/memory only, never accuracy).
        max_pairs: points are processed in chunks of at most this many point–triangle pairs
            (bounds peak memory, ~100 bytes per pair).

    Example::

        sdf = MeshSDF.from_trimesh(trimesh.creation.icosphere(3, radius=0.05))
        sdf(torch.tensor([[0.0, 0.0, 0.06]]))   # ≈ 0.01 (outside); at the centre ≈ −0.05
    """

    def __init__(
        self,
        vertices,
        faces,
        padding: float = 0.06,
        resolution: int = 24,
        max_pairs: int = 250_000,
    ) -> None:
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
        if not padding > 0 or resolution < 1 or max_pairs < 1:
            raise ValueError(
                f"MeshSDF: need padding > 0, resolution >= 1, max_pairs >= 1; got {padding}, {resolution}, {max_pairs}"
            )
        self.max_pairs = int(max_pairs)

        lo = v.min(0) - padding
        extent = v.max(0) + padding - lo
        cell = float(extent.max()) / resolution
        dims = np.maximum(np.ceil(extent / cell - 1e-9).astype(np.int64), 1)
        corners = torch.from_numpy(v[f])
        bounds = _disk_bounds(corners)
        cell_start, cell_count, cell_best, candidates, candidate_lower = _build_cell_lists(
            corners.float(), bounds.float(), lo, cell, dims, self.max_pairs
        )

        self.register_buffer("corners", corners.float(), persistent=False)  # (F, 3, 3)
        self.register_buffer("bounds", bounds.float(), persistent=False)  # (F, 7)
        self.register_buffer("normals", torch.from_numpy(_pseudonormals(v, f)).float(), persistent=False)
        self.register_buffer("lo", torch.from_numpy(lo).float(), persistent=False)
        self.register_buffer("hi", torch.from_numpy(lo + dims * cell).float(), persistent=False)
        self.register_buffer("dims", torch.from_numpy(dims), persistent=False)
        self.register_buffer("cell_start", cell_start, persistent=False)
        self.register_buffer("cell_count", cell_count, persistent=False)
        self.register_buffer("cell_best", cell_best, persistent=False)
        self.register_buffer("candidates", candidates.int(), persistent=False)  # int32 halves the memory
        self.register_buffer("candidate_lower", candidate_lower.float(), persistent=False)
        self.cell_size = cell

    @classmethod
    def from_trimesh(cls, mesh, **kwargs) -> MeshSDF:
        """Build from a :class:`trimesh.Trimesh` (keyword arguments as in the constructor)."""
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.faces), **kwargs)

    @property
    def mean_list_length(self) -> float:
        """Mean number of triangles listed per cell (what the cheap pruning costs per point)."""
        return float(self.cell_count.double().mean())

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
        if q.shape[0] == 0:
            return q.new_zeros(shape)
        in_box = q.clamp(self.lo.to(q.dtype), self.hi.to(q.dtype))
        gap = (q - in_box).norm(dim=-1)  # 0 inside the box
        with torch.no_grad():
            closest, direction = self._closest(in_box.detach())
        d = ((in_box - closest) * direction).sum(-1) + gap
        return d.reshape(shape)

    def _closest(self, q: Tensor) -> tuple[Tensor, Tensor]:
        """Closest surface point ``(M, 3)`` and unit signed-distance gradient ``(M, 3)`` for in-box points."""
        dtype = q.dtype
        corners, bounds = self.corners.to(dtype), self.bounds.to(dtype)
        cell = ((q - self.lo.to(dtype)) / self.cell_size).floor().long()
        cell = torch.minimum(cell.clamp_min(0), self.dims - 1)
        flat = (cell[:, 0] * self.dims[1] + cell[:, 1]) * self.dims[2] + cell[:, 2]
        # Points of the same cell read the same list: sorting them by cell keeps the gathers cache-friendly.
        order = torch.argsort(flat)
        q, cell, flat = q[order], cell[order], flat[order]
        start, count = self.cell_start[flat], self.cell_count[flat]

        # Upper bound: exact distance to the cell centre's most promising triangle. Lower bounds are
        # 1-Lipschitz, so only list entries with lb(centre) ≤ upper + |q − centre| can matter; the
        # lists are sorted by lb(centre), which makes that a prefix found by binary search.
        seed = self.cell_best[flat]
        upper = _squared_distance(q, corners.index_select(0, seed)).sqrt()
        centre = self.lo.to(dtype) + (cell.to(dtype) + 0.5) * self.cell_size
        threshold = (upper + (q - centre).norm(dim=-1)) * (1 + 1e-5) + 1e-6
        lower_sorted = self.candidate_lower.to(dtype)
        lo, hi = torch.zeros_like(count), count.clone()
        for _ in range(int(count.max()).bit_length()):
            mid = (lo + hi) // 2
            below = lower_sorted[(start + mid).clamp_max(len(lower_sorted) - 1)] <= threshold
            go_right = below & (lo < hi)
            lo = torch.where(go_right, mid + 1, lo)
            hi = torch.where(go_right | (lo >= hi), hi, mid)
        prefix = lo

        best = seed.clone()
        for a, b in _chunks(prefix, self.max_pairs):
            row, local = _ragged_pairs(prefix[a:b])
            tri = self.candidates.index_select(0, start[a:b].index_select(0, row) + local).long()
            pts = q[a:b]
            zero = torch.zeros(len(pts), dtype=dtype, device=q.device)
            keep, _, _, _ = _prune(pts, row, tri, zero, corners, bounds, seed[a:b])
            row, tri = row[keep], tri[keep]
            sq = _squared_distance(pts.index_select(0, row), corners.index_select(0, tri))
            low, winner = _segment_argmin(sq, row, tri, len(pts))
            found = torch.isfinite(low)
            best[a:b] = torch.where(found, winner, seed[a:b])

        tri = corners[best]
        closest, feature = closest_point_on_triangles(q, tri[:, 0], tri[:, 1], tri[:, 2])
        normal = self.normals.to(dtype)[best, feature]
        offset = q - closest
        dist = offset.norm(dim=-1, keepdim=True)
        side = torch.where((offset * normal).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(dtype)
        unit_normal = normal / normal.norm(dim=-1, keepdim=True).clamp_min(torch.finfo(dtype).tiny)
        # On the surface the offset has no direction: the pseudonormal is the gradient there.
        direction = torch.where(dist > 1e-12, side * offset / dist.clamp_min(torch.finfo(dtype).tiny), unit_normal)
        unsorted = torch.empty_like(order)
        unsorted[order] = torch.arange(len(order), device=order.device)
        return closest[unsorted], direction[unsorted]


def _chunks(counts: Tensor, max_pairs: int):
    """Consecutive row ranges ``(lo, hi)`` whose total count stays ≤ max_pairs (at least one row each)."""
    ends = torch.cumsum(counts, 0)
    lo = 0
    while lo < len(counts):
        done = int(ends[lo - 1]) if lo else 0
        hi = max(int(torch.searchsorted(ends, done + max_pairs, right=True)), lo + 1)
        yield lo, hi
        lo = hi


def _build_cell_lists(
    corners: Tensor, bounds: Tensor, lo: np.ndarray, cell: float, dims: np.ndarray, max_pairs: int
) -> tuple[Tensor, ...]:
    """Per-cell triangle lists, coarse to fine, in CSR layout over the C-ordered leaf grid.

    Args:
        corners: ``(F, 3, 3)`` triangles; bounds: ``(F, 7)`` their disks (float32 is enough here:
            the pruning tolerance is far above float32 rounding at object scale).
        lo: ``(3,)`` grid origin; cell: leaf cell size; dims: ``(3,)`` leaf cells per axis.

    Returns:
        ``cell_start (G,)``, ``cell_count (G,)``, ``cell_best (G,)`` (the triangle with the smallest
        lower bound at the cell centre), ``candidates (L,)`` int64 triangle ids sorted within each
        cell by ``candidate_lower (L,)``, their lower bounds at the cell centre; G = prod(dims).
    """
    levels = max(0, math.ceil(math.log2(max(int(dims.max()), 1) / 4)))  # coarsest grid ≤ 4 cells per axis
    origin = torch.from_numpy(lo).to(corners.dtype)
    leaf_dims = torch.from_numpy(dims)
    num_faces = len(corners)
    offsets = torch.stack(torch.meshgrid(*[torch.arange(2)] * 3, indexing="ij"), dim=-1).reshape(-1, 3)

    # Surface samples (about four per leaf cell area, at least the centroids) give every cell centre
    # a nearby triangle, hence a tight upper bound even where bounding disks are loose (long,
    # skinny triangles).
    area = 0.5 * torch.linalg.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]).norm(dim=-1)
    per_face = (area / (cell / 2) ** 2).ceil().long().clamp(1, 64)
    if int(per_face.sum()) > 400_000:  # cap the sample count on huge or finely tessellated meshes
        per_face = torch.ones_like(per_face)
    sample_owner = torch.repeat_interleave(torch.arange(num_faces), per_face)
    weights = torch.from_numpy(np.random.default_rng(0).dirichlet(np.ones(3), size=len(sample_owner)))
    samples = torch.einsum("sk,skd->sd", weights.to(corners.dtype), corners[sample_owner])
    sample_tree = cKDTree(samples.numpy())
    sample_owner = sample_owner.numpy()

    coarse_dims = -(-leaf_dims // 2**levels)
    cells = torch.stack(torch.meshgrid(*[torch.arange(int(n)) for n in coarse_dims], indexing="ij"), -1).reshape(-1, 3)
    from_parent = torch.zeros(len(cells), dtype=torch.long)
    parent_count = torch.tensor([num_faces])  # a virtual root listing every triangle
    parent_list = torch.arange(num_faces)
    for level in range(levels, -1, -1):
        size = cell * 2**level
        if level < levels:  # split every cell of the previous level into its (up to) 8 children
            level_dims = -(-leaf_dims // 2**level)
            children = (cells[:, None] * 2 + offsets).reshape(-1, 3)
            from_parent = torch.arange(len(cells)).repeat_interleave(8)
            inside = (children < level_dims).all(-1)
            cells, from_parent = children[inside], from_parent[inside]
        centres = origin + (cells.to(corners.dtype) + 0.5) * size
        seed = torch.from_numpy(sample_owner[sample_tree.query(centres.numpy())[1]])
        slack = torch.full((len(cells),), math.sqrt(3.0) * size, dtype=corners.dtype)  # 2 · half-diagonal
        parent_start = torch.cumsum(parent_count, 0) - parent_count
        counts = parent_count[from_parent]
        new_count = torch.zeros(len(cells), dtype=torch.long)
        best = torch.zeros(len(cells), dtype=torch.long)
        rows, lists, lowers = [], [], []
        for a, b in _chunks(counts, max_pairs):
            row, local = _ragged_pairs(counts[a:b])
            tri = parent_list.index_select(0, parent_start[from_parent[a:b]].index_select(0, row) + local)
            keep, lower, best[a:b], _ = _prune(centres[a:b], row, tri, slack[a:b], corners, bounds, seed[a:b])
            new_count[a:b] = torch.bincount(row[keep], minlength=b - a)
            rows.append(row[keep] + a)
            lists.append(tri[keep])  # rows stay in order, so lists stay grouped by cell
            lowers.append(lower[keep])
        parent_count, parent_list = new_count, torch.cat(lists)

    # Sort each leaf list by its lower bound at the cell centre (stable sorts: by value, then by cell).
    row, lower = torch.cat(rows), torch.cat(lowers)
    # One sort on (cell, lower bound) packed into a float64 key: the fraction resolves lower bounds
    # to ~1e-11 of their range, far below the pruning tolerance.
    order = torch.sort(row.double() + lower.double() / (float(lower.max()) * 1.001 + 1e-12)).indices
    flat = (cells[:, 0] * leaf_dims[1] + cells[:, 1]) * leaf_dims[2] + cells[:, 2]
    num_cells = int(leaf_dims.prod())
    cell_count = torch.zeros(num_cells, dtype=torch.long)
    cell_start = torch.zeros(num_cells, dtype=torch.long)
    cell_best = torch.zeros(num_cells, dtype=torch.long)
    cell_count[flat] = parent_count
    cell_start[flat] = torch.cumsum(parent_count, 0) - parent_count
    cell_best[flat] = best
    return cell_start, cell_count, cell_best, parent_list[order], lower[order]
