"""The object table: every object's name, surface points and normals, and its mesh file.

One table serves the DataModules (:class:`graspgen.data.GraspPoseDataModule`,
:class:`graspgen.data.GraspMotionDataModule`) and the evaluation harness, so a grasp, a clip and
the metrics all see the same points and normals. The points and their normals come from where
they were sampled together: a ``grasp_pose`` cache (``object_points.npy``,
``object_normals.npy``, docs/cache-format.md), or, for an object in no such cache, one seeded
sample of its mesh (the seed of :func:`graspgen.data.cache.object_seed`, so the same points the
cache would hold).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspgen.data.cache import CacheFormatError, GraspPoseCache, object_seed

__all__ = ["ObjectTable", "load_object_table", "object_sample_orders"]


@dataclass(frozen=True, eq=False)
class ObjectTable:
    """Objects in table order (the ``object_id`` of the batches indexes it).

    Attributes:
        names: ``(O,)`` object names.
        points: ``(O, P, 3)`` float32 surface points in each object's mesh frame, metres.
        normals: ``(O, P, 3)`` float32 unit outward normals of those points (mesh frame).
        meshes: ``(O,)`` each object's mesh file (the one its points were sampled from; it may be
            missing on disk, e.g. a cache copied without ``objects/``).
    """

    names: tuple[str, ...]
    points: np.ndarray
    normals: np.ndarray
    meshes: tuple[Path, ...]

    def __post_init__(self) -> None:
        o = len(self.names)
        if self.points.shape[:1] != (o,) or self.normals.shape != self.points.shape or len(self.meshes) != o:
            raise ValueError(
                f"object table of {o} names needs points and normals (O, P, 3) and O meshes, got "
                f"{self.points.shape}, {self.normals.shape} and {len(self.meshes)}"
            )

    def __len__(self) -> int:
        return len(self.names)

    @classmethod
    def from_grasp_pose_cache(cls, cache: GraspPoseCache) -> ObjectTable:
        """All objects of an opened ``grasp_pose`` cache, in ``objects.json`` order (read into memory:
        2048 points and normals are 48 KiB an object)."""
        return cls(
            names=tuple(o["name"] for o in cache.objects),
            points=np.array(cache.object_points, dtype=np.float32),
            normals=np.array(cache.object_normals, dtype=np.float32),
            meshes=tuple(_mesh_path(cache.path, o) for o in cache.objects),
        )

    def sample_orders(self, num_samples: int) -> np.ndarray:
        """``(O, min(S, P))`` int64 farthest-point-sampling order of every object's points
        (:func:`object_sample_orders` with S = ``num_samples``)."""
        return object_sample_orders(self.points, num_samples)


def _mesh_path(pose_dir: Path, record: dict) -> Path:
    """The mesh file of an ``objects.json`` record: its ``mesh`` (relative to the cache folder),
    else ``../objects/<name>.ply``."""
    return pose_dir / (record.get("mesh") or f"../objects/{record['name']}.ply")


def load_object_table(
    cache_path: Path, names: list[str], objects_cache: str | None = None, num_points: int = 2048
) -> ObjectTable:
    """The table of the named objects (sorted by name, duplicates dropped) of a motion cache.

    An object's points, normals and mesh come from the grasp_pose cache ``objects_cache`` (default:
    the sibling ``../grasp_pose`` of ``cache_path``) when it holds the object; otherwise its mesh
    ``../objects/<name>.ply`` is sampled once, with the object's seed, for points and normals.

    Returns:
        An :class:`ObjectTable` with ``points``/``normals (O, P, 3)``, P = ``num_points`` for sampled
        objects (the cache's P otherwise).

    Raises:
        CacheFormatError: an object is in no grasp_pose cache and its mesh is missing.
    """
    cache_path = Path(cache_path)
    names = sorted(set(names))
    found: dict[str, tuple[np.ndarray, np.ndarray, Path]] = {}
    pose_dir = Path(objects_cache) if objects_cache else cache_path.parent / "grasp_pose"
    if (pose_dir / "manifest.json").is_file():
        pose = GraspPoseCache.open(pose_dir)
        for i, o in enumerate(pose.objects):
            if o["name"] in names:
                found[o["name"]] = (
                    np.asarray(pose.object_points[i]),
                    np.asarray(pose.object_normals[i]),
                    _mesh_path(pose_dir, o),
                )
    missing = [n for n in names if n not in found]
    if missing:
        import trimesh

        from graspgen.geometry.mesh import sample_surface

        for name in missing:
            mesh_path = cache_path.parent / "objects" / f"{name}.ply"
            if not mesh_path.is_file():
                raise CacheFormatError(
                    f"{cache_path}: object {name!r} is in no grasp_pose cache ({pose_dir}) "
                    f"and its mesh {mesh_path} is missing"
                )
            mesh = trimesh.load(mesh_path, force="mesh", process=False)
            points, normals = sample_surface(mesh, num_points, seed=object_seed(name))
            found[name] = (points, normals, mesh_path)
    if not names:
        empty = np.zeros((0, num_points, 3), np.float32)
        return ObjectTable((), empty, empty.copy(), ())
    return ObjectTable(
        names=tuple(names),
        points=np.stack([found[n][0] for n in names]).astype(np.float32),
        normals=np.stack([found[n][1] for n in names]).astype(np.float32),
        meshes=tuple(found[n][2] for n in names),
    )


def object_sample_orders(object_points: np.ndarray, num_samples: int) -> np.ndarray:
    """Farthest-point-sampling order of every object's points, once per object.

    Args:
        object_points: ``(O, P, 3)`` points in the object mesh frame (e.g. :attr:`ObjectTable.points`).
        num_samples: S (S ≥ P gives every point in order, as
            :func:`graspgen.geometry.sampling.farthest_point_sample` does).

    Returns:
        ``(O, min(S, P))`` int64 indices into P (about 30 ms per object at S = 512, P = 2048).
    """
    import torch

    from graspgen.geometry.sampling import farthest_point_sample

    points = torch.from_numpy(np.array(object_points, dtype=np.float32))  # a copy: the cache is read-only
    if len(points) == 0:
        return np.zeros((0, min(num_samples, points.shape[1] if points.ndim == 3 else 0)), np.int64)
    return farthest_point_sample(points, num_samples).numpy().astype(np.int64)
