"""The support an object stands on (a table, a shelf): signed distance, outline and top surface.

A :class:`Support` answers what the pipeline needs to keep a person out of the furniture and to
walk around it: :meth:`~Support.signed_distance` (metres, negative inside, differentiable w.r.t.
the points), a closed mesh (:attr:`~Support.vertices`, :attr:`~Support.faces`) for pictures and
motion files, the convex :meth:`~Support.footprint` of its horizontal outline for path planning,
the :meth:`~Support.top_height` under a point and a JSON :meth:`~Support.to_dict` for metadata.

Two kinds:

- :class:`BoxSupport`: a box, by default solid from the floor to its top (a table drawn and
  checked as a block: no body marker may enter it), exact analytic distance;
- :class:`MeshSupport`: any closed user mesh (a shelf), distance from a lazily built
  :class:`~graspgen.geometry.grid_sdf.GridSDF`.

:func:`auto_table` places a table under an object that stands above the floor, and
:func:`support_from_spec` turns a user's ``auto | none | HEIGHT | MESH`` into a support.

World: metres, z-up, floor z = 0. Pure geometry: imports nothing from the pipeline.
"""

from __future__ import annotations

import math
import numbers
import os
import warnings
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from graspgen.geometry.paths import convex_hull

__all__ = [
    "Support",
    "BoxSupport",
    "MeshSupport",
    "auto_table",
    "support_from_spec",
    "DEFAULT_TABLE_SIZE",
    "DEFAULT_EDGE_MARGIN",
    "FLOOR_TOLERANCE",
]

DEFAULT_TABLE_SIZE = (1.2, 0.6)  # metres: length (the side facing the person) × depth
DEFAULT_EDGE_MARGIN = 0.12  # metres from the object's near side to the table's near edge
FLOOR_TOLERANCE = 0.02  # metres: an object whose lowest point is this low stands on the floor
_SPEC_FORMS = "auto|none|HEIGHT|MESH (a height in metres such as 0.8, or a mesh file / trimesh.Trimesh)"

# Corner k of a box has the local signs (x, y, z) = bits (k & 1, k & 2, k & 4); faces are wound
# counter-clockwise seen from outside (trimesh's convention), two per side.
_BOX_FACES = np.array(
    [
        [0, 2, 3], [0, 3, 1],  # bottom (−z)
        [4, 5, 7], [4, 7, 6],  # top (+z)
        [0, 1, 5], [0, 5, 4],  # −y
        [2, 6, 7], [2, 7, 3],  # +y
        [0, 4, 6], [0, 6, 2],  # −x
        [1, 3, 7], [1, 7, 5],  # +x
    ],
    dtype=np.int64,
)  # fmt: skip


def _as_float_array(x, name: str, shape_text: str) -> np.ndarray:
    if isinstance(x, Tensor):
        x = x.detach().cpu().numpy()
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be numbers of shape {shape_text}, got {type(x).__name__}") from e
    return a


def _check_points(points, who: str, last: int = 3) -> None:
    if not torch.is_tensor(points) or points.shape[-1:] != (last,) or not points.is_floating_point():
        shape = tuple(points.shape) if torch.is_tensor(points) else type(points).__name__
        raise ValueError(f"{who}: points must be a floating tensor of shape (..., {last}), got {shape}")


def _safe_norm(v: Tensor) -> Tensor:
    """``|v|`` over the last axis with a zero (not NaN) gradient at ``v = 0``."""
    sq = (v * v).sum(-1)
    positive = sq > 0
    return torch.where(positive, torch.where(positive, sq, torch.ones_like(sq)).sqrt(), torch.zeros_like(sq))


class Support(ABC):
    """What an object stands on. Subclasses: :class:`BoxSupport`, :class:`MeshSupport`.

    Attributes:
        name: a short label (metadata, pictures).
    """

    name: str

    @abstractmethod
    def signed_distance(self, points: Tensor) -> Tensor:
        """Signed distance to the support, metres, negative inside.

        Args:
            points: ``(..., 3)`` floating tensor, world coordinates.

        Returns:
            ``(...)`` distances in the points' dtype and device, differentiable w.r.t. ``points``.
        """

    @property
    @abstractmethod
    def vertices(self) -> Tensor:
        """``(V, 3)`` float32 vertices of the support's closed surface mesh (world, metres)."""

    @property
    @abstractmethod
    def faces(self) -> Tensor:
        """``(F, 3)`` int64 triangles into :attr:`vertices`, counter-clockwise seen from outside."""

    @abstractmethod
    def footprint(self) -> Tensor:
        """``(N, 2)`` float64 corners of the convex polygon of its horizontal outline (xy),
        counter-clockwise seen from above."""

    @abstractmethod
    def top_height(self, xy: Tensor) -> Tensor:
        """Height of the support's highest surface above each point, metres.

        Args:
            xy: ``(..., 2)`` floating tensor of horizontal positions.

        Returns:
            ``(...)`` heights in ``xy``'s dtype; ``-inf`` where the support is not under the
            point (so ``top_height(xy).clamp_min(0)`` is the height a foot or object stands at
            there, and ``z >= top_height(xy)`` holds everywhere off the support).
        """

    @abstractmethod
    def to_dict(self) -> dict:
        """A JSON-serialisable description (``"type"`` plus the parameters), for metadata."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.to_dict()})"


class BoxSupport(Support):
    """A box support: a table drawn and checked as a solid block from the floor to its top.

    Args:
        centre_xy: ``(2,)`` horizontal centre, metres.
        size: ``(2,)`` ``(length, depth)``: the box's extent along its local x (rotated by
            ``yaw`` from world x) and local y, metres (default 1.2 × 0.6 m).
        height: the top surface's height ``z``, metres (> 0; default 0.8, a common table).
        yaw: rotation about z, radians (local x = ``(cos yaw, sin yaw)``).
        thickness: ``None`` for a solid box from the floor (simplest for "no body part may enter
            the table"); a number in ``(0, height]`` for a slab from ``height − thickness`` to
            ``height`` (a table top whose legs are not modelled).
        name: label for metadata.

    :meth:`signed_distance` is exact: outside, the Euclidean distance to the box; inside, minus
    the distance to the nearest face. Its gradient is the unit direction away from the box
    (undefined only on the box's medial planes inside, where torch picks one face).

    Example::

        table = BoxSupport((0.0, 0.5), height=0.8)
        table.signed_distance(torch.tensor([[0.0, 0.5, 1.0]]))   # tensor([0.2000])
    """

    def __init__(self, centre_xy, size=DEFAULT_TABLE_SIZE, height: float = 0.8, yaw: float = 0.0,
                 thickness: float | None = None, name: str = "table") -> None:  # fmt: skip
        c = _as_float_array(centre_xy, "BoxSupport: centre_xy", "(2,)")
        s = _as_float_array(size, "BoxSupport: size", "(2,)")
        if c.shape != (2,) or not np.isfinite(c).all():
            raise ValueError(f"BoxSupport: centre_xy must be 2 finite numbers (metres), got {c.tolist()}")
        if s.shape != (2,) or not (np.isfinite(s).all() and (s > 0).all()):
            raise ValueError(f"BoxSupport: size must be 2 positive numbers (length, depth) in metres, got {s.tolist()}")
        if not (isinstance(height, numbers.Real) and math.isfinite(height) and height > 0):
            raise ValueError(f"BoxSupport: height must be a positive number of metres, got {height!r}")
        if not (isinstance(yaw, numbers.Real) and math.isfinite(yaw)):
            raise ValueError(f"BoxSupport: yaw must be a finite angle in radians, got {yaw!r}")
        if thickness is not None and not (
            isinstance(thickness, numbers.Real) and math.isfinite(thickness) and 0 < thickness <= height
        ):
            raise ValueError(f"BoxSupport: thickness must be None or in (0, height={height}], got {thickness!r}")
        self.centre_xy = (float(c[0]), float(c[1]))
        self.size = (float(s[0]), float(s[1]))
        self.height = float(height)
        self.yaw = float(yaw)
        self.thickness = None if thickness is None else float(thickness)
        self.name = str(name)
        bottom = 0.0 if self.thickness is None else self.height - self.thickness
        self._centre = (self.centre_xy[0], self.centre_xy[1], 0.5 * (bottom + self.height))
        self._half = (0.5 * self.size[0], 0.5 * self.size[1], 0.5 * (self.height - bottom))

    @property
    def bottom(self) -> float:
        """Height of the box's lower face (0 for a solid box)."""
        return self._centre[2] - self._half[2]

    def _local(self, points: Tensor) -> Tensor:
        """``(..., 3)`` points in the box frame (centre at the origin, axes along its sides)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rel = points - torch.tensor(self._centre, dtype=points.dtype, device=points.device)
        x, y = c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]
        return torch.stack([x, y, rel[..., 2]], -1)

    def signed_distance(self, points: Tensor) -> Tensor:
        _check_points(points, "BoxSupport.signed_distance")
        q = self._local(points).abs() - torch.tensor(self._half, dtype=points.dtype, device=points.device)
        outside = _safe_norm(q.clamp_min(0))
        inside = q.amax(-1).clamp_max(0)
        return outside + inside

    def _corners_local(self) -> np.ndarray:
        k = np.arange(8)
        signs = np.stack([(k & 1) > 0, (k & 2) > 0, (k & 4) > 0], 1) * 2.0 - 1.0
        return signs * np.asarray(self._half)

    def _to_world(self, local: np.ndarray) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        x = c * local[..., 0] - s * local[..., 1] + self._centre[0]
        y = s * local[..., 0] + c * local[..., 1] + self._centre[1]
        return np.stack([x, y, local[..., 2] + self._centre[2]], -1)

    @property
    def vertices(self) -> Tensor:
        return torch.from_numpy(self._to_world(self._corners_local()).astype(np.float32))

    @property
    def faces(self) -> Tensor:
        return torch.from_numpy(_BOX_FACES.copy())

    def footprint(self) -> Tensor:
        """The 4 corners ``(4, 2)``: local (−,−), (+,−), (+,+), (−,+), counter-clockwise."""
        hx, hy = self._half[0], self._half[1]
        local = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        return torch.from_numpy(self._to_world(local)[:, :2].copy())

    def top_height(self, xy: Tensor) -> Tensor:
        """:attr:`height` where ``xy`` lies on the box's rectangle (edges included, 1e-9 m
        slack), ``-inf`` elsewhere; ``(..., 2)`` → ``(...)``."""
        _check_points(xy, "BoxSupport.top_height", last=2)
        pad = torch.cat([xy, torch.zeros_like(xy[..., :1])], -1)
        local = self._local(pad)
        on = (local[..., 0].abs() <= self._half[0] + 1e-9) & (local[..., 1].abs() <= self._half[1] + 1e-9)
        return torch.where(on, torch.full_like(xy[..., 0], self.height), torch.full_like(xy[..., 0], -math.inf))

    def to_dict(self) -> dict:
        return {
            "type": "box",
            "name": self.name,
            "centre_xy": list(self.centre_xy),
            "size": list(self.size),
            "height": self.height,
            "yaw": self.yaw,
            "thickness": self.thickness,
        }


class MeshSupport(Support):
    """Any closed user mesh as a support (a shelf, a counter with a sink, ...).

    Args:
        vertices: ``(V, 3)`` world coordinates, metres (tensor or array).
        faces: ``(F, 3)`` integer triangles, counter-clockwise seen from outside.
        name: label for metadata.
        spacing: node spacing of the signed-distance grid, metres; ``None`` picks the finest
            spacing ≥ 4 mm that keeps the padded grid under ~2 million nodes.
        padding: margin of the grid around the mesh, metres: queries farther out get an upper
            bound of the distance (still pointing away), which is all a collision check needs.
        band: the grid holds the exact distance at every node within ``band`` of the surface.

    :meth:`signed_distance` is a :class:`~graspgen.geometry.grid_sdf.GridSDF` built from the exact
    mesh distance on first use (about 4 s for a 1.2 m table on 2 CPU cores) and kept. Accuracy:
    within ``band`` of the surface (where a body part touches or enters the support) the
    trilinear error, 0 on flat faces and at most about half a grid cell at edges and thin parts;
    deeper inside or farther out, the interpolation of a 4× coarser exact grid (about a
    centimetre off, with the right sign); beyond ``padding`` an upper bound. The sign needs a
    closed (watertight) mesh; an open one is accepted with a warning.
    """

    def __init__(self, vertices, faces, name: str = "mesh", spacing: float | None = None,
                 padding: float = 0.10, band: float = 0.02) -> None:  # fmt: skip
        v = _as_float_array(vertices, "MeshSupport: vertices", "(V, 3)")
        f = faces.detach().cpu().numpy() if isinstance(faces, Tensor) else np.asarray(faces)
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise ValueError(f"MeshSupport: vertices must have shape (V, 3) with V > 0, got {v.shape}")
        if not np.isfinite(v).all():
            raise ValueError("MeshSupport: vertices contain NaN or inf")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.dtype.kind not in "iu":
            raise ValueError(f"MeshSupport: faces must be integer indices of shape (F, 3) with F > 0, got {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError(f"MeshSupport: face indices must lie in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]")
        if spacing is not None and not (math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"MeshSupport: spacing must be None or a positive number of metres, got {spacing!r}")
        if not (math.isfinite(padding) and padding >= 0):
            raise ValueError(f"MeshSupport: padding must be a non-negative number of metres, got {padding!r}")
        if not (math.isfinite(band) and band > 0):
            raise ValueError(f"MeshSupport: band must be a positive number of metres, got {band!r}")
        self._v, self._f = v, f.astype(np.int64)
        self.band = float(band)
        self.name = str(name)
        self.padding = float(padding)
        self.spacing = self._default_spacing() if spacing is None else float(spacing)
        self._grid = None
        self._triangles = None
        if not self._watertight():
            warnings.warn(
                f"MeshSupport {self.name!r}: the mesh is not watertight; the sign of its distance "
                "(inside/outside) may be wrong",
                stacklevel=2,
            )

    @classmethod
    def from_trimesh(cls, mesh, name: str | None = None, **kwargs) -> MeshSupport:
        """From a :class:`trimesh.Trimesh` (keyword arguments as in the constructor)."""
        label = name or (mesh.metadata.get("file_name") if isinstance(mesh.metadata, dict) else None) or "mesh"
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.faces), name=str(label), **kwargs)

    def _default_spacing(self) -> float:
        extent = self._v.max(0) - self._v.min(0) + 2 * self.padding
        return max(0.004, float(np.prod(np.maximum(extent, 1e-3)) / 2e6) ** (1 / 3))

    def _watertight(self) -> bool:
        # Every undirected edge shared by exactly two faces.
        e = np.sort(self._f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, counts = np.unique(e, axis=0, return_counts=True)
        return bool((counts == 2).all())

    @property
    def grid(self):
        """The :class:`~graspgen.geometry.grid_sdf.GridSDF`, built on first use."""
        if self._grid is None:
            from graspgen.geometry.grid_sdf import GridSDF

            self._grid = GridSDF.from_mesh(self._v, self._f, spacing=self.spacing, padding=self.padding, band=self.band)
        return self._grid

    def signed_distance(self, points: Tensor) -> Tensor:
        _check_points(points, "MeshSupport.signed_distance")
        grid = self.grid
        if grid.values.device != points.device:
            self._grid = grid = grid.to(points.device)
        return grid(points)

    @property
    def vertices(self) -> Tensor:
        return torch.from_numpy(self._v.astype(np.float32))

    @property
    def faces(self) -> Tensor:
        return torch.from_numpy(self._f.copy())

    def footprint(self) -> Tensor:
        """Convex hull ``(N, 2)`` of the vertices' xy, counter-clockwise."""
        return torch.from_numpy(convex_hull(self._v[:, :2]))

    def top_height(self, xy: Tensor) -> Tensor:
        """The highest point of the mesh surface straight above or below each ``xy``: a vertical
        ray against every triangle (exact up to float rounding; a point on an edge counts for
        both triangles), ``-inf`` where no triangle covers ``xy``. For a shelf that is the top
        board; the boards under it are seen through :meth:`signed_distance`. Cost: points ×
        faces, in chunks. ``(..., 2)`` → ``(...)``, differentiable w.r.t. ``xy`` on sloped tops."""
        _check_points(xy, "MeshSupport.top_height", last=2)
        if self._triangles is None:
            tri = self._v[self._f]  # (F, 3, 3)
            e1, e2 = tri[:, 1, :2] - tri[:, 0, :2], tri[:, 2, :2] - tri[:, 0, :2]
            det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
            keep = np.abs(det) > 1e-12  # vertical triangles have no top
            self._triangles = torch.from_numpy(tri[keep])
        tri = self._triangles.to(dtype=xy.dtype, device=xy.device)
        shape = xy.shape[:-1]
        q = xy.reshape(-1, 2)
        if len(tri) == 0:
            return torch.full(shape, -math.inf, dtype=xy.dtype, device=xy.device)
        a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        out = []
        step = max(1, 4_000_000 // len(tri))
        for s in range(0, len(q), step):
            r = q[s : s + step, None, :] - a[None, :, :2]  # (M, F, 2)
            u = (r[..., 0] * e2[:, 1] - r[..., 1] * e2[:, 0]) / det
            v = (e1[:, 0] * r[..., 1] - e1[:, 1] * r[..., 0]) / det
            tol = 1e-9
            hit = (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol)
            z = a[:, 2] + u * e1[:, 2] + v * e2[:, 2]
            out.append(torch.where(hit, z, torch.full_like(z, -math.inf)).amax(-1))
        return torch.cat(out).reshape(shape)

    def to_dict(self) -> dict:
        return {
            "type": "mesh",
            "name": self.name,
            "num_vertices": len(self._v),
            "num_faces": len(self._f),
            "bounds": [self._v.min(0).tolist(), self._v.max(0).tolist()],
        }


# ---------------------------------------------------------------------------------------------
# tables under objects


def _object_points(object_points, who: str) -> np.ndarray:
    p = _as_float_array(object_points, f"{who}: object_points", "(P, 3)")
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ValueError(f"{who}: object_points must have shape (P, 3) with P > 0, got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{who}: object_points contain NaN or inf")
    return p


def _place_table(p: np.ndarray, toward_xy, size, edge_margin: float, height: float, who: str,
                 name: str) -> BoxSupport:  # fmt: skip
    """The box of top ``height`` under the points ``p (P, 3)``, its long side facing ``toward_xy``."""
    s = _as_float_array(size, f"{who}: size", "(2,)")
    if s.shape != (2,) or not (np.isfinite(s).all() and (s > 0).all()):
        raise ValueError(f"{who}: size must be 2 positive numbers (length, depth) in metres, got {s.tolist()}")
    if not (math.isfinite(edge_margin) and edge_margin >= 0):
        raise ValueError(f"{who}: edge_margin must be a non-negative number of metres, got {edge_margin!r}")
    xy = p[:, :2]
    centre = 0.5 * (xy.min(0) + xy.max(0))
    u = None
    if toward_xy is not None:
        t = _as_float_array(toward_xy, f"{who}: toward_xy", "(2,)").reshape(-1)
        if t.shape != (2,) or not np.isfinite(t).all():
            raise ValueError(f"{who}: toward_xy must be None or 2 finite numbers (x, y), got {t.tolist()}")
        d = t - centre
        if np.linalg.norm(d) > 1e-6:
            u = d / np.linalg.norm(d)
    if u is None:  # nobody to face: the object in the middle of an unrotated table
        length = max(s[0], float(np.ptp(xy[:, 0])) + 2 * edge_margin)
        depth = max(s[1], float(np.ptp(xy[:, 1])) + 2 * edge_margin)
        return BoxSupport(centre, (length, depth), height, 0.0, name=name)
    v = np.array([u[1], -u[0]])  # the table's local x (along its long side); local y is u
    along, across = (xy - centre) @ u, (xy - centre) @ v
    # Grown, when the object is larger, so that its outline lies on the table with the margin.
    length = max(s[0], float(np.ptp(across)) + 2 * edge_margin)
    depth = max(s[1], float(np.ptp(along)) + 2 * edge_margin)
    near_edge = float(along.max()) + edge_margin
    table_centre = centre + (near_edge - 0.5 * depth) * u + 0.5 * float(across.min() + across.max()) * v
    return BoxSupport(table_centre, (length, depth), height, math.atan2(v[1], v[0]), name=name)


def auto_table(object_points, toward_xy=None, size=DEFAULT_TABLE_SIZE,
               edge_margin: float = DEFAULT_EDGE_MARGIN) -> BoxSupport | None:  # fmt: skip
    """The table under an object that stands above the floor, or ``None`` for one on the floor.

    The object stands above the floor when its lowest point is higher than 2 cm
    (:data:`FLOOR_TOLERANCE`). The table is a solid :class:`BoxSupport`:

    - top at the object's lowest point;
    - its long side (``size[0]``) facing ``toward_xy`` (the start pelvis): the depth axis points
      from the object's xy centre to it;
    - the object's side nearest to ``toward_xy`` ``edge_margin`` metres from the table's near
      edge, centred along that edge. A person coming from ``toward_xy`` stands at the edge and
      reaches ~12 cm (plus half the object) over the table, as one reaches for a cup near a
      table's edge, instead of the object sitting in the middle of a table too deep to reach
      across;
    - at least ``size``, grown when the object's outline plus ``edge_margin`` on each side would
      not fit.

    Without ``toward_xy`` (or with it at the object's centre) the object is put in the middle of
    an unrotated table.

    Args:
        object_points: ``(P, 3)`` the object's points in the world (tensor or array).
        toward_xy: ``(2,)`` where the person comes from, or ``None``.
        size: ``(length, depth)`` metres.
        edge_margin: metres from the object's near side to the near edge.

    Returns:
        a :class:`BoxSupport` named ``"auto table"``, or ``None``.
    """
    p = _object_points(object_points, "auto_table")
    lowest = float(p[:, 2].min())
    if lowest <= FLOOR_TOLERANCE:
        return None
    return _place_table(p, toward_xy, size, edge_margin, lowest, "auto_table", "auto table")


def support_from_spec(spec, object_points, toward_xy=None) -> Support | None:
    """A support from what a user wrote (CLI ``--support`` or a ``generate`` argument).

    Args:
        spec: one of

            - ``None`` or ``"none"``: no support (``None``);
            - ``"auto"``: :func:`auto_table` (``None`` for an object on the floor);
            - a number or a numeric string (``0.8``, ``"0.8"``): a :class:`BoxSupport` of the
              default size placed as :func:`auto_table` places it, with its top at that height
              (metres); the object's lowest point must lie within 2 cm of it;
            - a mesh file path (anything trimesh reads; world coordinates, metres) or a
              ``trimesh.Trimesh``: a :class:`MeshSupport`;
            - a :class:`Support`: returned as is.
        object_points: ``(P, 3)`` the object's points in the world.
        toward_xy: ``(2,)`` where the person comes from (the start pelvis), or ``None``.

    Raises:
        ValueError: an unknown form (the message names the value and the accepted forms), a
            height that is not positive, an object that would float above or sink into a table
            of that height by more than 2 cm (naming the height and the object's lowest point),
            or a mesh file that cannot be read.
    """
    if spec is None or isinstance(spec, Support):
        return spec
    if isinstance(spec, bool):
        raise ValueError(f"support {spec!r}: expected {_SPEC_FORMS}")
    if isinstance(spec, numbers.Real):
        return _height_table(float(spec), object_points, toward_xy)
    if isinstance(spec, str):
        text = spec.strip()
        if text.lower() == "none":
            return None
        if text.lower() == "auto":
            return auto_table(object_points, toward_xy)
        try:
            height = float(text)
        except ValueError:
            height = None
        if height is not None:
            return _height_table(height, object_points, toward_xy)
        if text and Path(text).expanduser().is_file():
            return _mesh_file(Path(text).expanduser())
        raise ValueError(
            f"support {spec!r}: not 'auto', 'none', a height in metres or an existing mesh file; expected {_SPEC_FORMS}"
        )
    if isinstance(spec, os.PathLike):
        path = Path(spec).expanduser()
        if not path.is_file():
            raise ValueError(f"support {str(spec)!r}: no such mesh file; expected {_SPEC_FORMS}")
        return _mesh_file(path)
    import trimesh

    if isinstance(spec, trimesh.Trimesh):
        return MeshSupport.from_trimesh(spec)
    raise ValueError(f"support {spec!r} (a {type(spec).__name__}): expected {_SPEC_FORMS}")


def _height_table(height: float, object_points, toward_xy) -> BoxSupport:
    if not (math.isfinite(height) and height > 0):
        raise ValueError(f"support height {height!r}: must be a positive number of metres; expected {_SPEC_FORMS}")
    p = _object_points(object_points, "support_from_spec")
    lowest = float(p[:, 2].min())
    gap = lowest - height
    if abs(gap) > FLOOR_TOLERANCE:
        how = "float above" if gap > 0 else "sink into"
        raise ValueError(
            f"support height {height:g} m: the object's lowest point is at {lowest:.3f} m, so it would {how} "
            f"the table by {abs(gap) * 100:.1f} cm (more than {FLOOR_TOLERANCE * 100:.0f} cm); give a height "
            f"within {FLOOR_TOLERANCE * 100:.0f} cm of {lowest:.3f}, 'auto' or 'none'"
        )
    return _place_table(p, toward_xy, DEFAULT_TABLE_SIZE, DEFAULT_EDGE_MARGIN, height, "support_from_spec", "table")


def _mesh_file(path: Path) -> MeshSupport:
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:
        raise ValueError(f"support mesh {str(path)!r}: cannot read it ({type(e).__name__}: {e})") from e
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"support mesh {str(path)!r}: holds no triangles")
    return MeshSupport(np.asarray(mesh.vertices), np.asarray(mesh.faces), name=path.stem)
