"""Mesh files of fitted bodies: per-frame ``.ply`` and a ``.glb`` scene (trimesh), written atomically."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from graspgen._files import atomic_write_bytes

__all__ = ["write_mesh", "write_frame_meshes", "write_scene_glb"]


def _np(x, dtype) -> np.ndarray:
    return np.asarray(x.detach().cpu().numpy() if hasattr(x, "detach") else x, dtype=dtype)


def _check(vertices, faces, what: str) -> tuple[np.ndarray, np.ndarray]:
    v, f = _np(vertices, np.float64), _np(faces, np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{what}: vertices must be (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or (len(f) and (f.min() < 0 or f.max() >= len(v))):
        raise ValueError(f"{what}: faces must be (F, 3) indices into {len(v)} vertices, got {f.shape}")
    return v, f


def write_mesh(path: str | os.PathLike, vertices, faces) -> Path:
    """One ``.ply``/``.obj``/``.glb`` (by suffix) of ``vertices (V, 3)`` and ``faces (F, 3)``."""
    path = Path(path)
    v, f = _check(vertices, faces, str(path))
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    return atomic_write_bytes(path, mesh.export(file_type=path.suffix.lstrip(".").lower()))


def write_frame_meshes(
    folder: str | os.PathLike, vertices, faces, object_vertices=None, object_faces=None, frames=None
) -> list[Path]:
    """``<folder>/frame_<t>.ply`` for the body of each frame, and ``<folder>/object.ply`` (the
    object is static in the world frame) when an object mesh is given.

    Args:
        vertices: ``(T, V, 3)``; faces ``(F, 3)``; object_vertices ``(V_o, 3)``, object_faces ``(F_o, 3)``.
        frames: the frame numbers used in the names (default ``0..T-1``).
    """
    folder = Path(folder)
    v = _np(vertices, np.float64)
    if v.ndim != 3 or v.shape[-1] != 3:
        raise ValueError(f"{folder}: vertices must be (T, V, 3), got {v.shape}")
    frames = list(range(len(v))) if frames is None else list(frames)
    width = max(3, len(str(max(frames) if frames else 0)))
    out = [write_mesh(folder / f"frame_{t:0{width}d}.ply", v[i], faces) for i, t in enumerate(frames)]
    if object_vertices is not None and object_faces is not None:
        out.append(write_mesh(folder / "object.ply", object_vertices, object_faces))
    return out


# graspgen's z-up world → glTF's y-up: (x, y, z) ↦ (x, z, −y); glTF importers (Blender) undo it.
_Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def write_scene_glb(
    path: str | os.PathLike, body_vertices, body_faces, object_vertices=None, object_faces=None, y_up: bool = True
) -> Path:
    """A ``.glb`` scene with the body (grey) and, when given, the object (orange).

    Args:
        body_vertices: ``(V, 3)``; body_faces ``(F, 3)``; object_vertices ``(V_o, 3)``; object_faces ``(F_o, 3)``.
        y_up: store the vertices in glTF's y-up convention (``(x, y, z) ↦ (x, z, −y)``), so that
            glTF importers such as Blender's show the z-up world upright; ``False`` writes them as given.
    """
    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise ValueError(f"{path}: a scene file ends in .glb")
    v, f = _check(body_vertices, body_faces, f"{path} (body)")
    rot = _Z_UP_TO_Y_UP if y_up else np.eye(3)
    v = v @ rot.T
    scene = trimesh.Scene()
    body = trimesh.Trimesh(vertices=v, faces=f, process=False)
    body.visual.face_colors = np.array([200, 200, 200, 255], dtype=np.uint8)
    scene.add_geometry(body, node_name="body", geom_name="body")
    if object_vertices is not None and object_faces is not None:
        ov, of = _check(object_vertices, object_faces, f"{path} (object)")
        ov = ov @ rot.T
        obj = trimesh.Trimesh(vertices=ov, faces=of, process=False)
        obj.visual.face_colors = np.array([230, 140, 40, 255], dtype=np.uint8)
        scene.add_geometry(obj, node_name="object", geom_name="object")
    return atomic_write_bytes(path, scene.export(file_type="glb"))
