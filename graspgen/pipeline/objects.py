"""The object a body grasps, in world coordinates, from whatever a user has at hand."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

__all__ = ["MIN_OBJECT_POINTS", "UNITS", "UP_AXES", "GraspObject", "as_tensor", "check_mesh", "file_frame", "load_mesh"]

UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
"""Length units a mesh file may be written in → metres per unit."""

UP_AXES: tuple[str, ...] = ("z", "y")
"""The up axis a mesh file may be written with: ``"z"`` (the world's) or ``"y"`` (glTF, OBJ exports
of many tools), turned z-up by :func:`file_frame`."""

MIN_OBJECT_POINTS = 512
"""The fewest surface points an object may have. The default object encoder
(``configs/stage_grasp_pose_*.yaml``) takes 512 farthest-point centres from the cloud in its first
level: with fewer points every point is a centre and the object's features are unlike those of
the 2048-point clouds the models are trained with. Hand–object distances (ranking, refinement,
plausibility checks) are measured to the nearest point: on a mug-sized object 512 points lie
about 1 cm apart, so a distance reads up to ~5 mm off (2048 points: ~2.5 mm)."""


def _non_finite_rows(x) -> np.ndarray:
    """Indices of the rows of ``x (N, C)`` (numpy or torch) holding a NaN or inf."""
    x = x.detach().cpu().numpy() if isinstance(x, Tensor) else np.asarray(x)
    if x.size == 0:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(~np.isfinite(x.reshape(len(x), -1)).all(axis=1))


def _describe_rows(bad: np.ndarray, total: int, what: str, shown: int = 5) -> str:
    """``"2 of 8 vertices are NaN or inf (indices 2, 5)"``."""
    first = ", ".join(str(int(i)) for i in bad[:shown])
    more = ", ..." if len(bad) > shown else ""
    verb = "is" if len(bad) == 1 else "are"
    return f"{len(bad)} of {total} {what} {verb} NaN or inf (indices {first}{more})"


def as_tensor(x, name: str, dtype=torch.float32) -> Tensor:
    """numpy / torch / nested lists → a float tensor (no copy for tensors of that dtype)."""
    if isinstance(x, Tensor):
        return x.detach().to(dtype)
    try:
        return torch.as_tensor(np.asarray(x), dtype=dtype)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{name} must be a numpy array or a tensor, got {type(x).__name__}") from e


def _pose_matrix(pose) -> Tensor:
    """A ``(4, 4)`` rigid transform, or ``(R (3, 3), t (3,))``, → ``(4, 4)`` float64."""
    if isinstance(pose, tuple | list) and len(pose) == 2:
        m = torch.eye(4, dtype=torch.float64)
        m[:3, :3] = as_tensor(pose[0], "object_pose rotation", torch.float64)
        m[:3, 3] = as_tensor(pose[1], "object_pose translation", torch.float64)
        return m
    m = as_tensor(pose, "object_pose", torch.float64)
    if m.shape != (4, 4):
        raise ValueError(f"object_pose must be a (4, 4) matrix or (R (3, 3), t (3,)), got shape {tuple(m.shape)}")
    return m


def file_frame(units: str = "m", up: str = "z") -> np.ndarray:
    """The ``(4, 4)`` float64 transform from a mesh file's frame to the world's (metres, z-up):
    scale by :data:`UNITS` ``[units]``, then, for ``up="y"``, turn y-up into z-up by +90° about x
    (right-handed): x stays, y → z, z → −y, i.e. ``(x, y, z) → (x, −z, y)``.

    >>> file_frame("cm", "y") @ [10.0, 20.0, 30.0, 1.0]
    array([ 0.1, -0.3,  0.2,  1. ])

    Raises:
        ValueError: ``units`` not one of ``m``, ``cm``, ``mm``, or ``up`` not ``z`` or ``y``.
    """
    if units not in UNITS:
        raise ValueError(
            f"units must be one of {', '.join(map(repr, UNITS))} (the mesh file's length unit), got {units!r}"
        )
    if up not in UP_AXES:
        raise ValueError(f"up must be 'z' or 'y' (the mesh file's up axis; the world is z-up), got {up!r}")
    m = np.eye(4)
    if up == "y":
        m[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]  # Rx(+90°)
    m[:3, :3] *= UNITS[units]
    return m


def load_mesh(path: str | os.PathLike):
    """Read a mesh file (anything trimesh reads) as one :class:`trimesh.Trimesh`, unprocessed
    (vertices as written); checked with :func:`check_mesh`.

    Raises:
        FileNotFoundError: no such file.
        ValueError: unreadable, a point cloud, no faces or area, NaN or inf vertices.
    """
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"object mesh {path}: no such file")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:
        raise ValueError(f"object mesh {path}: trimesh cannot read it ({type(e).__name__}: {e})") from e
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"object mesh {path}: not a triangle mesh (trimesh read a {type(mesh).__name__})")
    if len(mesh.faces) == 0:
        try:  # force="mesh" drops a point cloud's vertices: say what the file holds
            plain = trimesh.load(path, process=False)
        except Exception:
            plain = None
        if isinstance(plain, trimesh.PointCloud):
            raise ValueError(
                f"object mesh {path}: a point cloud of {len(plain.vertices)} points without faces, not a mesh; "
                "give a triangle mesh, or from Python GraspObject.from_points(points (P, 3), normals (P, 3)) "
                f"with P >= {MIN_OBJECT_POINTS} surface points"
            )
    check_mesh(mesh, f"object mesh {path}")
    return mesh


def check_mesh(mesh, where: str = "object mesh") -> None:
    """Raise ``ValueError`` (starting with ``where``) for a mesh without faces or area, or with
    NaN / inf vertices (their count and first indices)."""
    vertices = np.asarray(mesh.vertices)
    bad = _non_finite_rows(vertices)
    if len(bad):
        raise ValueError(
            f"{where}: {_describe_rows(bad, len(vertices), 'vertices')}; every vertex must be (x, y, z) "
            "finite, in metres"
        )
    if len(mesh.faces) == 0 or not mesh.area > 0:
        raise ValueError(
            f"{where}: {len(vertices)} vertices, {len(mesh.faces)} faces, area {float(mesh.area):g} m²: "
            "it has no faces or zero area (an empty mesh); expected a triangle mesh with faces (F, 3), F > 0"
        )


@dataclass
class GraspObject:
    """An object in the world: surface points with normals, and its mesh when there is one.

    World is z-up with the floor at z = 0, metres.

    Attributes:
        points: ``(P, 3)`` surface samples, ``P >= MIN_OBJECT_POINTS`` (512; the default models
            are trained with 2048).
        normals: ``(P, 3)`` unit outward normals.
        vertices: ``(V, 3)`` mesh vertices, or ``None``.
        faces: ``(F, 3)`` int64 triangle indices, or ``None``.
        name: a label for files and pictures.
    """

    points: Tensor
    normals: Tensor
    vertices: Tensor | None = None
    faces: Tensor | None = None
    name: str = "object"

    def __post_init__(self) -> None:
        label = "object" if self.name == "object" else f"object {self.name}"
        if self.points.dim() != 2 or self.points.shape[-1] != 3:
            raise ValueError(
                f"{label}: points must be (P, 3) with P >= {MIN_OBJECT_POINTS}, got shape {tuple(self.points.shape)}"
            )
        if len(self.points) < MIN_OBJECT_POINTS:
            raise ValueError(
                f"{label}: {len(self.points)} surface points, shape {tuple(self.points.shape)}; "
                f"at least {MIN_OBJECT_POINTS} are needed, (P, 3) with P >= {MIN_OBJECT_POINTS} (the object "
                f"encoder samples {MIN_OBJECT_POINTS} centres from them; the models are trained with 2048). "
                "Sample more points from the object's surface, e.g. GraspObject.from_mesh(mesh, num_points=2048)"
            )
        if self.normals.shape != self.points.shape:
            raise ValueError(
                f"{label}: normals must be {tuple(self.points.shape)} like the points, got {tuple(self.normals.shape)}"
            )
        for what, x in (("points", self.points), ("normals", self.normals)):
            bad = _non_finite_rows(x)
            if len(bad):
                raise ValueError(f"{label}: {_describe_rows(bad, len(x), what)}")

    @property
    def centroid(self) -> Tensor:
        """``(3,)`` the mean of the surface points."""
        return self.points.mean(0)

    @classmethod
    def from_points(
        cls, points, normals, pose=None, name: str = "object", units: str = "m", up: str = "z"
    ) -> GraspObject:
        """From ``points (P, 3)`` and ``normals (P, 3)`` (numpy or torch, optionally ``(1, P, 3)``)
        in ``units`` with ``up`` as the up axis (:func:`file_frame`), then moved by ``pose``
        (``(4, 4)`` or ``(R, t)``: ``x_world = R x + t``) when given.

        Raises:
            ValueError: fewer than :data:`MIN_OBJECT_POINTS` (512) points, shapes that differ,
                NaN or inf (the count and the first indices), unknown ``units`` or ``up``.
        """
        frame = file_frame(units, up)
        p, n = as_tensor(points, "object points"), as_tensor(normals, "object normals")
        if p.dim() == 3 and p.shape[0] == 1:
            p = p[0]
        if n.dim() == 3 and n.shape[0] == 1:
            n = n[0]
        if units != "m" or up != "z":
            m = torch.from_numpy(frame).to(p.dtype)
            p, n = p @ m[:3, :3].T, n @ m[:3, :3].T  # a scale does not change a normal's direction
        if pose is not None:
            m = _pose_matrix(pose).to(p.dtype)
            p, n = p @ m[:3, :3].T + m[:3, 3], n @ m[:3, :3].T
        return cls(p, torch.nn.functional.normalize(n, dim=-1), name=name)

    @classmethod
    def from_mesh(
        cls,
        mesh,
        num_points: int = 2048,
        seed: int = 0,
        pose=None,
        position=None,
        name: str | None = None,
        units: str = "m",
        up: str = "z",
    ) -> GraspObject:
        """From a mesh file (anything trimesh reads) or a :class:`trimesh.Trimesh`.

        The mesh is first brought from its file's frame into the world's (``units``, ``up``:
        :func:`file_frame`), then moved by ``pose``, then by ``position``.

        Args:
            mesh: path or mesh, in world coordinates (metres, z-up) unless ``units``, ``up``,
                ``pose``/``position`` say otherwise.
            num_points: surface samples P (area-weighted, seeded: the same mesh and seed give
                the same points); at least :data:`MIN_OBJECT_POINTS` (512).
            pose: ``(4, 4)`` or ``(R, t)`` applied to the mesh first.
            position: ``(3,)`` where the bottom centre of the (posed) mesh's bounding box goes,
                e.g. ``(0, 0, 0.8)`` stands it on a 0.8 m table at x = y = 0.
            units: the file's length unit, ``"m"`` (default), ``"cm"`` or ``"mm"``.
            up: the file's up axis, ``"z"`` (default) or ``"y"`` (turned z-up: x stays, y → z,
                z → −y).

        Raises:
            FileNotFoundError: no such file.
            ValueError: a file trimesh cannot read, a point cloud or a mesh without faces or
                area, NaN or inf vertices (their count and first indices), ``num_points`` below
                :data:`MIN_OBJECT_POINTS`, unknown ``units`` or ``up``.
        """
        import trimesh

        from graspgen.geometry.mesh import sample_surface

        if num_points < MIN_OBJECT_POINTS:
            raise ValueError(
                f"num_points must be >= {MIN_OBJECT_POINTS} (the object encoder samples {MIN_OBJECT_POINTS} centres "
                f"from the surface points; the models are trained with 2048), got {num_points}"
            )
        frame = file_frame(units, up)  # bad values are reported before the file is read
        label = name
        if isinstance(mesh, str | os.PathLike):
            path = Path(mesh)
            mesh = load_mesh(path)  # checked there
            label = label or path.stem
        elif isinstance(mesh, trimesh.Trimesh):
            check_mesh(mesh, f"object mesh {label}" if label else "object mesh (trimesh.Trimesh)")
        else:
            raise TypeError(
                f"object must be a mesh path, a trimesh.Trimesh or (points, normals), got {type(mesh).__name__}"
            )
        mesh = mesh.copy()
        if units != "m" or up != "z":
            mesh.apply_transform(frame)
        if pose is not None:
            mesh.apply_transform(_pose_matrix(pose).numpy())
        if position is not None:
            target = as_tensor(position, "object position", torch.float64).numpy()
            if target.shape != (3,):
                raise ValueError(f"object position must be (3,) x y z, got shape {target.shape}")
            lo, hi = mesh.bounds
            mesh.apply_translation(target - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]))
        points, normals = sample_surface(mesh, num_points, seed=seed)
        return cls(
            torch.from_numpy(points),
            torch.from_numpy(normals),
            torch.from_numpy(np.asarray(mesh.vertices, dtype=np.float32)),
            torch.from_numpy(np.asarray(mesh.faces, dtype=np.int64)),
            name=label or "object",
        )

    @classmethod
    def coerce(
        cls, obj, normals=None, pose=None, num_points: int = 2048, units: str = "m", up: str = "z"
    ) -> GraspObject:
        """Whatever :meth:`graspgen.GraspPipeline.generate` accepts as ``object`` → :class:`GraspObject`:
        a :class:`GraspObject`, a mesh path, a :class:`trimesh.Trimesh`, a ``(points, normals)``
        pair, or points with ``normals`` given separately; ``units`` and ``up`` as in
        :meth:`from_mesh` (not for a :class:`GraspObject`, which is already in the world)."""
        if isinstance(obj, GraspObject):
            if pose is not None:
                raise ValueError("object_pose cannot be combined with a GraspObject (it is already posed)")
            if units != "m" or up != "z":
                raise ValueError(
                    f"units={units!r} / up={up!r} cannot be combined with a GraspObject (it is already in the "
                    "world, metres, z-up); pass them to GraspObject.from_mesh instead"
                )
            return obj
        if isinstance(obj, tuple | list) and len(obj) == 2 and normals is None:
            return cls.from_points(obj[0], obj[1], pose=pose, units=units, up=up)
        if isinstance(obj, Tensor | np.ndarray):
            if normals is None:
                raise ValueError("object given as points: pass object_normals too (or a mesh)")
            return cls.from_points(obj, normals, pose=pose, units=units, up=up)
        return cls.from_mesh(obj, num_points=num_points, pose=pose, units=units, up=up)

    def grid_sdf(self, spacing: float = 0.002, cache: str | os.PathLike | None = None):
        """The object's :class:`~graspgen.geometry.grid_sdf.GridSDF` (fast, differentiable signed
        distance for fitting), built once per object and kept; with ``cache`` (an ``.npz`` path)
        read from there when present and written there after a build.

        Raises:
            ValueError: the object has no mesh (only points).
        """
        from graspgen.geometry.grid_sdf import GridSDF

        if self.vertices is None or self.faces is None:
            raise ValueError(f"object {self.name}: a grid SDF needs the object's mesh, not only its points")
        sdf = self.__dict__.get("_grid_sdf")
        if sdf is None:
            path = Path(cache) if cache is not None else None
            if path is not None and path.is_file():
                sdf = GridSDF.load(path)
            else:
                sdf = GridSDF.from_mesh(
                    (self.vertices.detach().cpu().numpy(), self.faces.detach().cpu().numpy()), spacing=spacing
                )
                if path is not None:
                    sdf.save(path)
            self.__dict__["_grid_sdf"] = sdf
        return sdf

    def to(self, *args, **kwargs) -> GraspObject:
        move = lambda t: None if t is None else t.to(*args, **kwargs)  # noqa: E731
        faces = None if self.faces is None else self.faces.to(device=self.points.to(*args, **kwargs).device)
        return GraspObject(move(self.points), move(self.normals), move(self.vertices), faces, self.name)
