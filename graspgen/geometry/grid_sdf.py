"""A precomputed signed-distance grid for one object mesh: fast, differentiable lookups.

:class:`GridSDF` samples the exact signed distance (:class:`~graspgen.geometry.sdf.MeshSDF`,
negative inside) on a regular grid once per mesh and answers queries by trilinear interpolation
in torch, so gradients w.r.t. the query points come from autograd. A query costs eight gathers
and a few multiply-adds per point: hundreds of times cheaper than an exact query
(``benchmarks/bench_fitting.py`` measures the ratio against ``trimesh.proximity.signed_distance``).

Build (:meth:`GridSDF.from_mesh`): the exact distance is evaluated on every fine grid node that
can lie within ``band`` (+ one cell diagonal) of the surface; the other nodes, which are far from
the surface, take the trilinear interpolation of a coarse grid (4× the spacing) that is itself
exact at its nodes. Which fine nodes are "near" is decided with the 1-Lipschitz bound
``|d(p)| ≥ |d(q)| − |p − q|`` from the nearest coarse node ``q``, so no near node is missed.

Accuracy: within ``band`` of the surface the error is the trilinear interpolation error of the
exact field on cells of size ``spacing``: ~0 on flat faces, O(h²·curvature) on curved ones and at
most ~h/2 at kinks of the field (sharp edges seen from inside, the mid-plane of thin parts); the
default 2 mm spacing keeps it ≤ 1 mm (tested on a sphere, a box and a thin plate).

Outside the grid: the distance to the grid box plus the value at the closest boundary point
(an upper bound of the true distance, continuous across the boundary, gradient pointing away).
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen._files import atomic_write_npz

__all__ = ["GridSDF", "GRID_SDF_FORMAT"]

GRID_SDF_FORMAT = "graspgen-grid-sdf/1"
_COARSE_FACTOR = 4


def _mesh_arrays(mesh, faces=None) -> tuple[np.ndarray, np.ndarray]:
    """``vertices (V, 3)`` float64 and ``faces (F, 3)`` int64 from a trimesh, a ``(vertices, faces)`` pair
    or two arrays."""
    if faces is None:
        if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
            v, f = mesh.vertices, mesh.faces
        elif isinstance(mesh, (tuple, list)) and len(mesh) == 2:
            v, f = mesh
        else:
            raise TypeError(
                "GridSDF.from_mesh: expected a trimesh.Trimesh or a (vertices (V, 3), faces (F, 3)) pair, "
                f"got {type(mesh).__name__}"
            )
    else:
        v, f = mesh, faces
    v = np.asarray(v.detach().cpu() if isinstance(v, Tensor) else v, dtype=np.float64)
    f = np.asarray(f.detach().cpu() if isinstance(f, Tensor) else f)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"GridSDF.from_mesh: vertices must have shape (V, 3) with V > 0, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.dtype.kind not in "iu":
        raise ValueError(
            f"GridSDF.from_mesh: faces must be integer indices of shape (F, 3) with F > 0, got {f.shape} {f.dtype}"
        )
    if not np.isfinite(v).all():
        raise ValueError("GridSDF.from_mesh: vertices contain NaN or inf")
    return v, f.astype(np.int64)


def _trilinear(values: Tensor, origin: Tensor, spacing: float, points: Tensor) -> Tensor:
    """Trilinear interpolation of ``values (X, Y, Z)`` at ``points (M, 3)`` inside the grid → ``(M,)``."""
    dims = values.shape
    u = (points - origin) / spacing  # continuous grid coordinates
    upper = torch.tensor([d - 1 for d in dims], dtype=u.dtype, device=u.device)
    u = torch.minimum(torch.maximum(u, torch.zeros_like(u)), upper)
    i0 = torch.minimum(u.detach().floor(), (upper - 1).clamp_min(0)).long()  # cell index, last cell for u == upper
    f = u - i0.to(u.dtype)  # (M, 3) in [0, 1]
    ny, nz = dims[1], dims[2]
    flat = values.reshape(-1)
    base = (i0[:, 0] * ny + i0[:, 1]) * nz + i0[:, 2]
    sx, sy, sz = (ny * nz if dims[0] > 1 else 0), (nz if dims[1] > 1 else 0), (1 if dims[2] > 1 else 0)
    fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
    c000, c001 = flat[base], flat[base + sz]
    c010, c011 = flat[base + sy], flat[base + sy + sz]
    c100, c101 = flat[base + sx], flat[base + sx + sz]
    c110, c111 = flat[base + sx + sy], flat[base + sx + sy + sz]
    c00 = torch.lerp(c000, c001, fz)
    c01 = torch.lerp(c010, c011, fz)
    c10 = torch.lerp(c100, c101, fz)
    c11 = torch.lerp(c110, c111, fz)
    return torch.lerp(torch.lerp(c00, c01, fy), torch.lerp(c10, c11, fy), fx)


class GridSDF(nn.Module):
    """Signed distance (negative inside, metres) sampled on a regular grid; call it on ``(..., 3)`` points.

    Args:
        values: ``(X, Y, Z)`` signed distances at the nodes ``origin + spacing · (i, j, k)``.
        origin: ``(3,)`` position of node ``(0, 0, 0)``.
        spacing: node spacing in metres.

    Build with :meth:`from_mesh`, save with :meth:`save` and reload with :meth:`load`
    (``.npz``, no pickles). A module: ``.to(device)`` moves the grid.

    Example::

        sdf = GridSDF.from_mesh(trimesh.creation.icosphere(3, radius=0.05))
        d = sdf(points)            # (..., 3) → (...), differentiable w.r.t. points
    """

    def __init__(self, values, origin, spacing: float) -> None:
        super().__init__()
        values = torch.as_tensor(
            np.asarray(values.detach().cpu() if isinstance(values, Tensor) else values), dtype=torch.float32
        )
        origin = torch.as_tensor(
            np.asarray(origin.detach().cpu() if isinstance(origin, Tensor) else origin), dtype=torch.float32
        )
        if values.dim() != 3 or min(values.shape) < 2:
            raise ValueError(
                f"GridSDF: values must have shape (X, Y, Z) with every size >= 2, got {tuple(values.shape)}"
            )
        if origin.shape != (3,):
            raise ValueError(f"GridSDF: origin must have shape (3,), got {tuple(origin.shape)}")
        if not (spacing > 0 and math.isfinite(spacing)):
            raise ValueError(f"GridSDF: spacing must be a positive number of metres, got {spacing}")
        if not torch.isfinite(values).all():
            raise ValueError("GridSDF: values contain NaN or inf")
        self.spacing = float(spacing)
        self.register_buffer("values", values.contiguous(), persistent=False)
        self.register_buffer("origin", origin, persistent=False)

    # ---- build -------------------------------------------------------------------------------
    @classmethod
    def from_mesh(
        cls,
        mesh,
        faces=None,
        *,
        spacing: float | None = None,
        resolution: int | None = None,
        padding: float = 0.03,
        band: float = 0.02,
        max_nodes: int = 8_000_000,
        chunk_size: int = 16384,
    ) -> GridSDF:
        """Sample the exact signed distance of a closed mesh on a grid.

        Args:
            mesh: a ``trimesh.Trimesh``, a ``(vertices (V, 3), faces (F, 3))`` pair, or
                ``vertices (V, 3)`` with ``faces`` given separately.
            spacing: node spacing in metres (default 2 mm, unless ``resolution`` is given).
            resolution: cells along the longest side of the padded box (instead of ``spacing``).
            padding: margin around the mesh's bounding box, metres.
            band: the exact values are computed for every node within ``band`` (+ one cell
                diagonal) of the surface: the accuracy promise holds for queries there.
            max_nodes: largest grid allowed; a finer request is coarsened to fit (with a warning).
            chunk_size: points per exact query (peak memory).

        Returns:
            the grid SDF (float32, CPU).
        """
        from graspgen.geometry.sdf import MeshSDF

        v, f = _mesh_arrays(mesh, faces)
        if spacing is not None and resolution is not None:
            raise ValueError("GridSDF.from_mesh: give spacing or resolution, not both")
        if padding < 0 or band <= 0:
            raise ValueError(f"GridSDF.from_mesh: need padding >= 0 and band > 0, got {padding}, {band}")
        lo, hi = v.min(0) - padding, v.max(0) + padding
        extent = hi - lo
        if resolution is not None:
            if int(resolution) < 2:
                raise ValueError(f"GridSDF.from_mesh: resolution must be >= 2, got {resolution}")
            spacing = float(extent.max()) / int(resolution)
        spacing = 0.002 if spacing is None else float(spacing)
        if not spacing > 0:
            raise ValueError(f"GridSDF.from_mesh: spacing must be positive, got {spacing}")
        # Coarse and fine grids share nodes: fine index = 4 × coarse index.
        coarse_spacing = spacing * _COARSE_FACTOR

        def dims_for(h: float) -> np.ndarray:
            return np.maximum(np.ceil(extent / (h * _COARSE_FACTOR)).astype(np.int64), 1) * _COARSE_FACTOR + 1

        dims = dims_for(spacing)
        if int(np.prod(dims)) > max_nodes:
            new = spacing * (np.prod(dims) / max_nodes) ** (1 / 3) * 1.01
            while int(np.prod(dims_for(new))) > max_nodes:
                new *= 1.05
            warnings.warn(
                f"GridSDF.from_mesh: a {spacing * 1000:.2f} mm grid would have {int(np.prod(dims))} nodes "
                f"(> max_nodes={max_nodes}); using {new * 1000:.2f} mm",
                stacklevel=2,
            )
            spacing, coarse_spacing = new, new * _COARSE_FACTOR
            dims = dims_for(spacing)
        cdims = (dims - 1) // _COARSE_FACTOR + 1
        # Centre the (slightly larger) grid on the padded box.
        origin = (lo + hi) / 2 - (dims - 1) * spacing / 2

        exact = MeshSDF(v, f, chunk_size=chunk_size)

        def query(points: np.ndarray) -> np.ndarray:
            out = np.empty(len(points), dtype=np.float32)
            with torch.no_grad():
                for s in range(0, len(points), chunk_size):
                    q = torch.from_numpy(points[s : s + chunk_size].astype(np.float32))
                    out[s : s + chunk_size] = exact(q).numpy()
            return out

        def nodes(index: np.ndarray, h: float) -> np.ndarray:
            return origin + index * h

        cidx = np.stack(np.meshgrid(*[np.arange(n) for n in cdims], indexing="ij"), -1).reshape(-1, 3)
        coarse = query(nodes(cidx, coarse_spacing)).reshape(*cdims)

        fidx = np.stack(np.meshgrid(*[np.arange(n) for n in dims], indexing="ij"), -1).reshape(-1, 3)
        nearest = np.rint(fidx / _COARSE_FACTOR).astype(np.int64)
        lower_bound = np.abs(coarse[nearest[:, 0], nearest[:, 1], nearest[:, 2]]) - coarse_spacing * math.sqrt(3) / 2
        near = lower_bound < band + spacing * math.sqrt(3)
        values = np.empty(len(fidx), dtype=np.float32)
        # Far nodes: trilinear in the coarse grid (exact at shared nodes, off by a few mm elsewhere).
        far = ~near
        if far.any():
            coarse_t = torch.from_numpy(coarse)
            pts = torch.from_numpy(nodes(fidx[far], spacing).astype(np.float32))
            values[far] = _trilinear(coarse_t, torch.from_numpy(origin.astype(np.float32)), coarse_spacing, pts).numpy()
        values[near] = query(nodes(fidx[near], spacing))
        grid = cls(values.reshape(*dims), origin, spacing)
        grid.exact_nodes = int(near.sum())
        return grid

    # ---- query -------------------------------------------------------------------------------
    @property
    def upper_corner(self) -> Tensor:
        """``(3,)`` position of the last node."""
        return self.origin + self.spacing * torch.tensor(
            [d - 1 for d in self.values.shape], dtype=self.origin.dtype, device=self.origin.device
        )

    def forward(self, points: Tensor) -> Tensor:
        """Signed distance, negative inside.

        Args:
            points: ``(..., 3)`` floating tensor (on the grid's device).

        Returns:
            ``(...)`` distances in metres, the points' dtype; differentiable w.r.t. ``points``.
        """
        if not torch.is_tensor(points) or points.shape[-1:] != (3,) or not points.is_floating_point():
            shape = tuple(points.shape) if torch.is_tensor(points) else type(points).__name__
            raise ValueError(f"GridSDF: points must be a floating tensor of shape (..., 3), got {shape}")
        shape = points.shape[:-1]
        q = points.reshape(-1, 3)
        values, origin = self.values.to(q.dtype), self.origin.to(q.dtype)
        hi = self.upper_corner.to(q.dtype)
        inside_q = torch.minimum(torch.maximum(q, origin), hi)
        d = _trilinear(values, origin, self.spacing, inside_q)
        off = q - inside_q
        sq = (off * off).sum(-1)
        # sqrt has an infinite gradient at 0 (points inside the box): keep it out of the graph there.
        outside = torch.where(sq > 0, torch.where(sq > 0, sq, torch.ones_like(sq)).sqrt(), torch.zeros_like(sq))
        return (d + outside).reshape(shape)

    # ---- files -------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write ``values``, ``origin``, ``spacing`` and ``format`` to an ``.npz`` atomically."""
        arrays = {
            "values": self.values.cpu().numpy(),
            "origin": self.origin.cpu().numpy(),
            "spacing": np.asarray(self.spacing),
            "format": np.asarray(GRID_SDF_FORMAT),
        }
        return atomic_write_npz(path, arrays, what="grid SDF file")

    @classmethod
    def load(cls, path: str | os.PathLike) -> GridSDF:
        """Read a file written by :meth:`save` (never unpickles).

        Raises:
            FileNotFoundError: no such file.
            ValueError: not a grid SDF file (the message names the file and key).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such grid SDF file")
        try:
            with np.load(path, allow_pickle=False) as data:
                fmt = str(data["format"]) if "format" in data.files else ""
                if fmt != GRID_SDF_FORMAT:
                    raise ValueError(f"{path}: key 'format' is {fmt!r}, expected {GRID_SDF_FORMAT!r}")
                missing = [k for k in ("values", "origin", "spacing") if k not in data.files]
                if missing:
                    raise ValueError(f"{path}: missing keys {missing}")
                values, origin, spacing = data["values"], data["origin"], float(data["spacing"])
        except ValueError:
            raise
        except Exception as e:
            raise ValueError(f"{path}: not a readable grid SDF .npz ({type(e).__name__}: {e})") from e
        return cls(values, origin, spacing)

    @classmethod
    def cached(cls, mesh, path: str | os.PathLike, faces=None, **kwargs) -> GridSDF:
        """:meth:`load` ``path`` when it exists, else :meth:`from_mesh` and :meth:`save` there."""
        path = Path(path)
        if path.is_file():
            return cls.load(path)
        grid = cls.from_mesh(mesh, faces, **kwargs)
        grid.save(path)
        return grid

    def extra_repr(self) -> str:
        return f"dims={tuple(self.values.shape)}, spacing={self.spacing:.4g} m, origin={self.origin.tolist()}"
