"""Mesh utilities: seeded surface sampling and signed distances.

Signed distance convention everywhere in graspgen: **negative inside** the mesh, positive
outside, in metres. (trimesh uses the opposite sign; :func:`signed_distance` flips it.)
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh
from torch import Tensor

__all__ = ["sample_surface", "signed_distance", "as_trimesh"]


def as_trimesh(mesh_or_vertices, faces=None) -> trimesh.Trimesh:
    """A :class:`trimesh.Trimesh` from a mesh, or from ``vertices (V, 3)`` and ``faces (F, 3)``.

    Tensors or arrays; the vertices are kept as given (no merging or reordering):

    >>> import torch
    >>> mesh = as_trimesh(torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), torch.tensor([[0, 1, 2]]))
    >>> mesh.vertices.shape, float(mesh.area)
    ((3, 3), 0.5)
    """
    if isinstance(mesh_or_vertices, trimesh.Trimesh):
        return mesh_or_vertices
    if faces is None:
        raise TypeError("pass a trimesh.Trimesh, or vertices and faces")
    v = np.asarray(mesh_or_vertices.detach().cpu() if isinstance(mesh_or_vertices, Tensor) else mesh_or_vertices)
    f = np.asarray(faces.detach().cpu() if isinstance(faces, Tensor) else faces)
    return trimesh.Trimesh(vertices=v, faces=f, process=False)


def sample_surface(mesh: trimesh.Trimesh, num_points: int = 2048, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted surface samples with the unit normals of their faces.

    The same mesh and seed always give the same points (docs/conventions.md).

    Args:
        mesh: a triangle mesh.
        num_points: P.
        seed: random seed.

    Returns:
        ``points (P, 3)`` and ``normals (P, 3)``, float32.

    Samples of the unit cube lie on its faces, and the seed fixes them:

    >>> import numpy as np, trimesh
    >>> box = trimesh.creation.box()  # the cube [-0.5, 0.5]^3
    >>> points, normals = sample_surface(box, num_points=4, seed=0)
    >>> points.shape, points.dtype, np.abs(points).max(axis=1).tolist()
    ((4, 3), dtype('float32'), [0.5, 0.5, 0.5, 0.5])
    >>> np.array_equal(points, sample_surface(box, num_points=4, seed=0)[0])
    True
    """
    if len(mesh.faces) == 0:
        raise ValueError("cannot sample the surface of a mesh with no faces")
    rng = np.random.default_rng(seed)
    areas = mesh.area_faces
    face = rng.choice(len(areas), size=num_points, p=areas / areas.sum())
    # Uniform barycentric coordinates by reflecting the unit square onto the triangle.
    u, v = rng.random(num_points), rng.random(num_points)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    tri = mesh.triangles[face]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    normals = mesh.face_normals[face]
    return points.astype(np.float32), normals.astype(np.float32)


def signed_distance(mesh: trimesh.Trimesh, points: np.ndarray | Tensor) -> np.ndarray | Tensor:
    """Exact signed distance from points to a mesh, negative inside (reference path, trimesh).

    Zero-area faces are dropped first: they do not change the surface, but trimesh's closest-point
    query returns 0 for points far from them. :class:`graspgen.geometry.sdf.MeshSDF` is the fast,
    differentiable path.

    Args:
        mesh: a watertight triangle mesh.
        points: ``(..., 3)`` numpy array or tensor.

    Returns:
        ``(...)`` distances in the input's type (a tensor keeps its dtype and device; no gradient).

    The centre of the unit cube is 0.5 m inside, a point 1 m above its top face 1 m outside:

    >>> import torch, trimesh
    >>> signed_distance(trimesh.creation.box(), torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 1.5]]))
    tensor([-0.5000,  1.0000])
    """
    is_tensor = isinstance(points, Tensor)
    arr = points.detach().cpu().numpy() if is_tensor else np.asarray(points)
    flat = arr.reshape(-1, 3).astype(np.float64)
    keep = mesh.nondegenerate_faces()
    if not keep.all():
        mesh = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces[keep], process=False)
    d = -trimesh.proximity.signed_distance(mesh, flat)
    d = d.reshape(arr.shape[:-1])
    if is_tensor:
        return torch.as_tensor(d, dtype=points.dtype, device=points.device)
    return d
