"""Procedural graspable objects: analytic signed distances (torch, differentiable) and watertight
meshes extracted from them by marching tetrahedra.

Every object lives in its own frame: z up, resting on the plane z = 0 (its support), metres.
Signed distances are negative inside. They are exact for single primitives and for the outside
of unions (``min``); inside a union or a hollowed shape they are a bound with the right sign,
which is all the mesh extraction and the optimisation need. Contact labels and acceptance
checks are computed against the extracted mesh, not against these functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch
import trimesh
from torch import Tensor

__all__ = [
    "OBJECT_KINDS",
    "SyntheticObject",
    "make_object",
    "marching_tetrahedra",
    "sd_polygon_2d",
]

OBJECT_KINDS: tuple[str, ...] = (
    "mug",
    "bottle",
    "can",
    "box",
    "bowl",
    "wineglass",
    "sphere",
    "phone",
    "camera",
    "binoculars",
    "toothpaste",
)


# ---------------------------------------------------------------------------------------------
# primitives; points (..., 3) → (...)


def sd_polygon_2d(q: Tensor, poly: Tensor) -> Tensor:
    """Exact signed distance to a closed 2-D polygon (negative inside).

    Args:
        q: ``(M, 2)`` points; poly: ``(K, 2)`` vertices in order (closed implicitly).

    Returns:
        ``(M,)``.
    """
    a = poly
    b = torch.roll(poly, -1, dims=0)
    e = b - a  # (K, 2)
    w = q[:, None, :] - a[None]  # (M, K, 2)
    t = ((w * e).sum(-1) / (e * e).sum(-1).clamp_min(1e-18)).clamp(0, 1)
    d = (w - t[..., None] * e).norm(dim=-1).min(dim=1).values
    # Even–odd crossing test of a ray towards +x.
    cond = (a[None, :, 1] > q[:, None, 1]) != (b[None, :, 1] > q[:, None, 1])
    x_cross = (
        a[None, :, 0]
        + (q[:, None, 1] - a[None, :, 1])
        * e[None, :, 0]
        / torch.where(e[:, 1].abs() < 1e-18, torch.full_like(e[:, 1], 1e-18), e[:, 1])[None]
    )
    inside = ((cond & (q[:, None, 0] < x_cross)).sum(dim=1) % 2) == 1
    return torch.where(inside, -d, d)


def sd_revolved(p: Tensor, profile: Tensor) -> Tensor:
    """A solid of revolution about z from a ``(K, 2)`` (r, z) profile polygon that touches the axis."""
    flat = p.reshape(-1, 3)
    q = torch.stack([flat[:, :2].norm(dim=-1), flat[:, 2]], dim=-1)
    return sd_polygon_2d(q, profile.to(p)).reshape(p.shape[:-1])


def sd_box(p: Tensor, center, half, rounding: float = 0.0) -> Tensor:
    """Rounded box with ``half`` extents (outer size, rounding included)."""
    c = torch.as_tensor(center, dtype=p.dtype, device=p.device)
    h = torch.as_tensor(half, dtype=p.dtype, device=p.device) - rounding
    q = (p - c).abs() - h
    outside = q.clamp_min(0).norm(dim=-1)
    inside = q.max(dim=-1).values.clamp_max(0)
    return outside + inside - rounding


def sd_capsule(p: Tensor, a, b, radius: float) -> Tensor:
    a = torch.as_tensor(a, dtype=p.dtype, device=p.device)
    b = torch.as_tensor(b, dtype=p.dtype, device=p.device)
    ab = b - a
    t = (((p - a) * ab).sum(-1) / (ab * ab).sum()).clamp(0, 1)
    return (p - a - t[..., None] * ab).norm(dim=-1) - radius


def sd_cylinder(p: Tensor, center, axis: int, radius: float, half_length: float, rounding: float = 0.0) -> Tensor:
    """Capped cylinder along a coordinate axis (0, 1, 2), edges rounded by ``rounding``."""
    c = torch.as_tensor(center, dtype=p.dtype, device=p.device)
    rel = p - c
    others = [i for i in range(3) if i != axis]
    r = rel[..., others].norm(dim=-1)
    d = torch.stack([r - (radius - rounding), rel[..., axis].abs() - (half_length - rounding)], dim=-1)
    return d.clamp_min(0).norm(dim=-1) + d.max(dim=-1).values.clamp_max(0) - rounding


def sd_torus_xz(p: Tensor, center, major: float, minor: float) -> Tensor:
    """Torus whose ring lies in the x–z plane (axis along y)."""
    c = torch.as_tensor(center, dtype=p.dtype, device=p.device)
    rel = p - c
    ring = rel[..., [0, 2]].norm(dim=-1) - major
    return torch.stack([ring, rel[..., 1]], dim=-1).norm(dim=-1) - minor


# ---------------------------------------------------------------------------------------------
# objects


@dataclass
class SyntheticObject:
    """One procedural object instance.

    Attributes:
        name: unique name, e.g. ``"mug_000"``.
        kind: one of :data:`OBJECT_KINDS`.
        params: the sampled dimensions (metres).
        bounds: ``(2, 3)`` lower/upper corner of a box holding the object (object frame).
        voxel: mesh extraction step (metres).
    """

    name: str
    kind: str
    params: dict[str, float]
    bounds: np.ndarray
    voxel: float
    _profile: Tensor | None = field(default=None, repr=False)

    def sdf(self, points: Tensor) -> Tensor:
        """Signed distance ``(...)`` of object-frame ``points (..., 3)``, negative inside."""
        k, q = self.kind, self.params
        p = points
        if self._profile is not None and k != "mug":
            return sd_revolved(p, self._profile)
        if k == "mug":
            body = sd_revolved(p, self._profile)
            radius, height = q["radius"], q["height"]
            torus = sd_torus_xz(p, (radius + 0.012, 0.0, 0.5 * height), 0.3 * height, q["handle_thickness"])
            outside_body = (radius - 0.003) - p[..., :2].norm(dim=-1)
            return torch.minimum(body, torch.maximum(torus, outside_body))
        if k == "sphere":
            r = q["radius"]
            return (p - torch.tensor([0.0, 0.0, r]).to(p)).norm(dim=-1) - r
        if k in ("box", "phone"):
            hx, hy, hz = q["half_x"], q["half_y"], q["half_z"]
            return sd_box(p, (0.0, 0.0, hz), (hx, hy, hz), q["rounding"])
        if k == "camera":
            hx, hy, hz = q["half_x"], q["half_y"], q["half_z"]
            body = sd_box(p, (0.0, 0.0, hz), (hx, hy, hz), 0.006)
            lens_len = q["lens_length"]
            lens = sd_cylinder(
                p, (0.2 * hx, hy + 0.5 * lens_len - 0.004, hz), 1, q["lens_radius"], 0.5 * lens_len + 0.004, 0.003
            )
            return torch.minimum(body, lens)
        if k == "binoculars":
            r, hl, gap = q["radius"], q["half_length"], q["spacing"]
            tubes = [sd_cylinder(p, (s * gap, 0.0, r), 1, r, hl, 0.004) for s in (-1, 1)]
            eyes = [sd_cylinder(p, (s * gap, -hl - 0.015, r), 1, 0.65 * r, 0.02, 0.003) for s in (-1, 1)]
            bridge = sd_box(p, (0.0, 0.2 * hl, r), (gap, 0.3 * hl, 0.35 * r), 0.004)
            d = torch.minimum(torch.minimum(tubes[0], tubes[1]), torch.minimum(eyes[0], eyes[1]))
            return torch.minimum(d, bridge)
        if k == "toothpaste":
            a, c, hl = q["half_width"], q["half_thickness"], q["half_length"]
            # A capsule along y flattened in z (a distance bound), and a screw cap at +y.
            scaled = torch.stack([p[..., 0], p[..., 1], (p[..., 2] - c) * (a / c)], dim=-1)
            body = sd_capsule(scaled, (0.0, -hl + a, 0.0), (0.0, hl - a, 0.0), a) * (c / a)
            cap = sd_cylinder(p, (0.0, hl + 0.008, c), 1, 0.55 * c + 0.004, 0.014, 0.002)
            return torch.minimum(body, cap)
        raise KeyError(f"unknown object kind {k!r}")

    def mesh(self) -> trimesh.Trimesh:
        """Watertight triangle mesh of the zero level set (object frame)."""
        return marching_tetrahedra(self.sdf, self.bounds[0], self.bounds[1], self.voxel)

    @property
    def top_height(self) -> float:
        return float(self.bounds[1, 2])


def _smooth_curve(r0: float, r1: float, z0: float, z1: float, n: int = 8) -> list[tuple[float, float]]:
    """Quarter-ellipse from (r0, z0) to (r1, z1), bulging outwards (bowl and glass walls)."""
    ts = np.linspace(0, 1, n)
    return [(r0 + (r1 - r0) * math.sin(t * math.pi / 2), z0 + (z1 - z0) * (1 - math.cos(t * math.pi / 2))) for t in ts]


def make_object(kind: str, name: str, rng: np.random.Generator) -> SyntheticObject:
    """Sample one object of ``kind`` with random real-world dimensions.

    Args:
        kind: one of :data:`OBJECT_KINDS`.
        name: its unique name.
        rng: the random generator (the only source of randomness).
    """
    if kind not in OBJECT_KINDS:
        raise KeyError(f"unknown object kind {kind!r}; known: {list(OBJECT_KINDS)}")
    s = float(rng.uniform(0.88, 1.12))
    profile = None
    voxel = 0.003
    if kind == "mug":
        r, h, w, b = 0.041 * s, 0.095 * float(rng.uniform(0.92, 1.08)) * s, 0.007, 0.009
        c = 0.004
        profile = [(0, 0), (r - c, 0), (r, c), (r, h), (r - w, h), (r - w, b), (0, b)]
        params = {"radius": r, "height": h, "handle_thickness": 0.0065}
        bounds = [(-r - 0.01, -r - 0.01, -0.01), (r + 0.012 + 0.3 * h + 0.015, r + 0.01, h + 0.01)]
        voxel = 0.003
    elif kind == "bottle":
        r, h, rn = 0.034 * s, 0.21 * float(rng.uniform(0.9, 1.15)) * s, 0.013
        c = 0.004
        profile = [
            (0, 0),
            (r - c, 0),
            (r, c),
            (r, 0.62 * h),
            (0.75 * r, 0.76 * h),
            (rn, 0.86 * h),
            (rn, h - 0.002),
            (rn - 0.002, h),
            (0, h),
        ]
        params = {"radius": r, "height": h}
    elif kind == "can":
        r, h, c = 0.033 * s, 0.122 * s, 0.005
        profile = [(0, 0), (r - c, 0), (r, c), (r, h - c), (r - c, h), (0, h)]
        params = {"radius": r, "height": h}
    elif kind == "bowl":
        R, h, w, rb = 0.075 * s, 0.06 * s, 0.007, 0.035 * s
        outer = _smooth_curve(rb, R, 0.0, h)
        inner = _smooth_curve(rb - w, R - w, w, h)[::-1]
        profile = [(0, 0), *outer, *inner[:-1], (0, w)]
        params = {"radius": R, "height": h}
    elif kind == "wineglass":
        R, h, stem, base = 0.04 * s, 0.19 * s, 0.0055, 0.034 * s
        z0 = 0.45 * h
        outer = _smooth_curve(stem, R, z0, h, n=9)
        inner = _smooth_curve(0.001, R - 0.005, z0 + 0.012, h, n=9)[::-1]
        profile = [(0, 0), (base, 0), (base, 0.005), (stem, 0.012), *outer, *inner, (0, z0 + 0.012)]
        params = {"radius": R, "height": h}
        voxel = 0.003
    elif kind == "sphere":
        r = float(rng.uniform(0.035, 0.055))
        params = {"radius": r}
        bounds = [(-r - 0.01, -r - 0.01, -0.01), (r + 0.01, r + 0.01, 2 * r + 0.01)]
    elif kind == "box":
        hx, hy, hz = 0.05 * s * float(rng.uniform(0.85, 1.2)), 0.035 * s, 0.065 * s * float(rng.uniform(0.8, 1.2))
        params = {"half_x": hx, "half_y": hy, "half_z": hz, "rounding": 0.004}
    elif kind == "phone":
        # Upright in a stand, screen facing ±y (lying flat it would leave no room for the fingers).
        params = {"half_x": 0.036 * s, "half_y": 0.0048, "half_z": 0.074 * s, "rounding": 0.0035}
        voxel = 0.0025
    elif kind == "camera":
        params = {
            "half_x": 0.062 * s,
            "half_y": 0.034 * s,
            "half_z": 0.044 * s,
            "lens_radius": 0.028 * s,
            "lens_length": 0.04 * s,
        }
        hx, hy, hz = params["half_x"], params["half_y"], params["half_z"]
        bounds = [(-hx - 0.01, -hy - 0.01, -0.01), (hx + 0.01, hy + params["lens_length"] + 0.01, 2 * hz + 0.01)]
    elif kind == "binoculars":
        params = {"radius": 0.031 * s, "half_length": 0.065 * s, "spacing": 0.037 * s}
        r, hl, g = params["radius"], params["half_length"], params["spacing"]
        bounds = [(-g - r - 0.01, -hl - 0.05, -0.01), (g + r + 0.01, hl + 0.01, 2 * r + 0.01)]
    elif kind == "toothpaste":
        params = {"half_width": 0.022 * s, "half_thickness": 0.0135 * s, "half_length": 0.085 * s}
        a, c, hl = params["half_width"], params["half_thickness"], params["half_length"]
        bounds = [(-a - 0.01, -hl - 0.01, -0.01), (a + 0.01, hl + 0.035, 2 * c + 0.01)]
    if profile is not None:
        rmax = max(p[0] for p in profile)
        zmax = max(p[1] for p in profile)
        if kind != "mug":
            bounds = [(-rmax - 0.01, -rmax - 0.01, -0.01), (rmax + 0.01, rmax + 0.01, zmax + 0.01)]
    if kind in ("box", "phone"):
        hx, hy, hz = params["half_x"], params["half_y"], params["half_z"]
        bounds = [(-hx - 0.01, -hy - 0.01, -0.01), (hx + 0.01, hy + 0.01, 2 * hz + 0.01)]
    prof = torch.tensor(profile, dtype=torch.float64) if profile is not None else None
    return SyntheticObject(
        name=name,
        kind=kind,
        params={k: float(v) for k, v in params.items()},
        bounds=np.array(bounds, dtype=np.float64),
        voxel=voxel,
        _profile=prof,
    )


# ---------------------------------------------------------------------------------------------
# marching tetrahedra

# Corner c of a grid cube sits at (c & 1, c >> 1 & 1, c >> 2 & 1). The six tetrahedra around the
# 0–7 diagonal (Kuhn triangulation) split shared faces identically in neighbouring cubes, so the
# extracted surface has no cracks.
_CORNERS = np.array([[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)])
_TETS = np.array([(0, 1, 3, 7), (0, 1, 5, 7), (0, 2, 3, 7), (0, 2, 6, 7), (0, 4, 5, 7), (0, 4, 6, 7)])
_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


def marching_tetrahedra(sdf, lo, hi, voxel: float) -> trimesh.Trimesh:
    """Extract the zero level set of ``sdf`` on a regular grid as a watertight triangle mesh.

    Args:
        sdf: callable ``(M, 3) float64 tensor → (M,)`` signed distance, negative inside.
        lo, hi: ``(3,)`` corners of the sampled box (the surface must lie strictly inside).
        voxel: grid step.

    Returns:
        A :class:`trimesh.Trimesh` with outward-facing triangles.
    """
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    n = np.ceil((hi - lo) / voxel).astype(int) + 1
    axes = [lo[i] + voxel * np.arange(n[i]) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    with torch.no_grad():
        vals = np.concatenate(
            [sdf(torch.from_numpy(chunk)).numpy() for chunk in np.array_split(grid, max(1, len(grid) // 200_000))]
        )
    vals = np.where(vals == 0, 1e-9, vals).astype(np.float64)
    inside = (vals < 0).reshape(n)
    # Cubes whose corners disagree in sign.
    c = np.zeros((n[0] - 1, n[1] - 1, n[2] - 1, 8), dtype=bool)
    for k, (dx, dy, dz) in enumerate(_CORNERS):
        c[..., k] = inside[dx : dx + n[0] - 1, dy : dy + n[1] - 1, dz : dz + n[2] - 1]
    mixed = np.argwhere(c.any(-1) & ~c.all(-1))  # (C, 3)
    corner_ids = ((mixed[:, None, 0] + _CORNERS[None, :, 0]) * n[1] + (mixed[:, None, 1] + _CORNERS[None, :, 1])) * n[
        2
    ] + (mixed[:, None, 2] + _CORNERS[None, :, 2])  # (C, 8)
    tet = corner_ids[:, _TETS].reshape(-1, 4)  # (T, 4) grid ids
    tin = vals[tet] < 0
    count = tin.sum(1)
    tris: list[np.ndarray] = []  # rows of 3 edges, each edge (i, j) grid ids → (R, 3, 2)
    sides: list[np.ndarray] = []  # the tet of each triangle (for orientation)
    rows = np.arange(len(tet))
    # One vertex on its own side: a triangle on its three edges.
    for lone_inside in (True, False):
        sel = count == (1 if lone_inside else 3)
        t, m = tet[sel], tin[sel]
        lone = np.argmax(m if lone_inside else ~m, axis=1)
        oth = _OTHERS[lone]
        a = t[np.arange(len(t)), lone]
        e = np.stack([np.stack([a, t[np.arange(len(t)), oth[:, k]]], -1) for k in range(3)], 1)
        tris.append(e)
        sides.append(rows[sel])
    # Two against two: a quad split into two triangles.
    sel = count == 2
    t, m = tet[sel], tin[sel]
    order = np.argsort(~m, axis=1, kind="stable")  # inside vertices first
    ia, ib, oc, od = (t[np.arange(len(t)), order[:, k]] for k in range(4))
    ac, ad, bd, bc = (np.stack(x, -1) for x in ((ia, oc), (ia, od), (ib, od), (ib, oc)))
    tris += [np.stack([ac, ad, bd], 1), np.stack([ac, bd, bc], 1)]
    sides += [rows[sel], rows[sel]]
    edges = np.concatenate(tris)  # (R, 3, 2)
    owner = np.concatenate(sides)
    lo_id, hi_id = np.minimum(edges[..., 0], edges[..., 1]), np.maximum(edges[..., 0], edges[..., 1])
    key = lo_id.astype(np.int64) * len(vals) + hi_id
    uniq, inv = np.unique(key.reshape(-1), return_inverse=True)
    ei, ej = uniq // len(vals), uniq % len(vals)
    fi, fj = vals[ei], vals[ej]
    w = fi / (fi - fj)
    verts = grid[ei] + w[:, None] * (grid[ej] - grid[ei])
    faces = inv.reshape(-1, 3)
    # Orient each triangle from inside to outside of its tetrahedron.
    tv = grid[tet[owner]]
    tm = tin[owner]
    cin = (tv * tm[..., None]).sum(1) / tm.sum(1, keepdims=True)
    cout = (tv * ~tm[..., None]).sum(1) / (~tm).sum(1, keepdims=True)
    # Orientation from edge midpoints: same sign as the real triangle, never degenerate.
    mid = 0.5 * (grid[ei] + grid[ej])
    tri = mid[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = (normal * (cout - cin)).sum(-1) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return trimesh.Trimesh(vertices=verts, faces=faces, process=False)
