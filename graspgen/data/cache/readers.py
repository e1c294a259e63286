"""The memory-mapping cache readers (see :mod:`graspgen.data.cache`).

Every array is checked against the manifest (row count, marker count of its ``marker_set``) and a
malformed cache raises :class:`~graspgen.data.cache.format.CacheFormatError` naming the file, the
key and the expected shape.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspgen.data.cache.format import FORMAT_VERSION, MOTION_KINDS, NUM_JOINTS, CacheFormatError, marker_count

__all__ = ["read_manifest", "MotionCache", "GraspPoseCache", "open_cache"]


def read_manifest(cache_dir: str | os.PathLike, kinds: tuple[str, ...] | None = None) -> dict:
    """Read and check ``<cache_dir>/manifest.json``.

    Raises:
        CacheFormatError: no manifest (unfinished cache or wrong folder), wrong format version,
            or a kind not in ``kinds``.
    """
    path = Path(cache_dir) / "manifest.json"
    if not path.is_file():
        hint = (
            " (an unfinished cache: progress.json is there; rerun the preprocessor to resume)"
            if (Path(cache_dir) / "progress.json").exists()
            else ""
        )
        raise CacheFormatError(f"{path}: missing; {cache_dir} is not a finished graspgen cache{hint}")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise CacheFormatError(f"{path}: not valid JSON ({e})") from e
    for key in ("format_version", "kind", "num_frames", "marker_set", "fps"):
        if key not in manifest:
            raise CacheFormatError(f"{path}: key {key!r} missing")
    if manifest["format_version"] != FORMAT_VERSION:
        raise CacheFormatError(
            f"{path}: format_version {manifest['format_version']}, this graspgen reads version {FORMAT_VERSION}"
        )
    if kinds is not None and manifest["kind"] not in kinds:
        raise CacheFormatError(f"{path}: cache kind is {manifest['kind']!r}, expected {' or '.join(map(repr, kinds))}")
    return manifest


def _load_array(cache_dir: Path, name: str, shape: tuple, dtype: Any, mmap: bool = True) -> np.ndarray:
    """Memory-map ``<name>.npy`` and check its shape (``None`` entries are free) and dtype."""
    path = cache_dir / f"{name}.npy"
    if not path.is_file():
        raise CacheFormatError(f"{path}: missing (expected {name} with shape {_fmt_shape(shape)})")
    try:
        arr = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except ValueError as e:
        raise CacheFormatError(f"{path}: not a readable .npy array ({e})") from e
    ok = arr.ndim == len(shape) and all(s is None or a == s for a, s in zip(arr.shape, shape))
    if not ok:
        raise CacheFormatError(f"{path}: {name} has shape {arr.shape}, expected {_fmt_shape(shape)}")
    if arr.dtype != np.dtype(dtype):
        raise CacheFormatError(f"{path}: {name} has dtype {arr.dtype}, expected {np.dtype(dtype)}")
    return arr


def _fmt_shape(shape: tuple) -> str:
    return "(" + ", ".join("?" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


def _load_json_list(cache_dir: Path, name: str, required: tuple[str, ...]) -> list[dict]:
    path = cache_dir / name
    if not path.is_file():
        raise CacheFormatError(f"{path}: missing")
    try:
        items = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise CacheFormatError(f"{path}: not valid JSON ({e})") from e
    if not isinstance(items, list):
        raise CacheFormatError(f"{path}: expected a JSON list")
    for i, item in enumerate(items):
        missing = [k for k in required if k not in item]
        if missing:
            raise CacheFormatError(f"{path}: entry {i} lacks key(s) {missing}")
    return items


@dataclass
class MotionCache:
    """A memory-mapped ``motion`` or ``grasp_motion`` cache.

    Attributes:
        path: the cache folder.
        manifest: ``manifest.json``.
        sequences: ``sequences.json`` records in row order.
        markers: ``(F, 143, 3)`` float32 memmap, world.
        joints: ``(F, 22, 3)`` float32 memmap, world.
        foot_contact: ``(F, 4)`` bool memmap.
        object_transl: ``(F, 3)`` float32 (grasp_motion) or ``None``.
        object_rotation: ``(F, 3, 3)`` float32 (grasp_motion) or ``None``.
    """

    path: Path
    manifest: dict
    sequences: list[dict]
    markers: np.ndarray
    joints: np.ndarray
    foot_contact: np.ndarray
    object_transl: np.ndarray | None = None
    object_rotation: np.ndarray | None = None

    @classmethod
    def open(cls, cache_dir: str | os.PathLike, kinds: tuple[str, ...] = MOTION_KINDS) -> MotionCache:
        """Open and validate a cache folder; see :class:`CacheFormatError` for failures."""
        d = Path(cache_dir)
        manifest = read_manifest(d, kinds)
        f = int(manifest["num_frames"])
        n = marker_count(manifest["marker_set"])
        sequences = _load_json_list(d, "sequences.json", ("name", "start", "length", "split"))
        grasp = manifest["kind"] == "grasp_motion"
        cache = cls(
            path=d,
            manifest=manifest,
            sequences=sequences,
            markers=_load_array(d, "markers", (f, n, 3), np.float32),
            joints=_load_array(d, "joints", (f, NUM_JOINTS, 3), np.float32),
            foot_contact=_load_array(d, "foot_contact", (f, 4), np.bool_),
            object_transl=_load_array(d, "object_transl", (f, 3), np.float32) if grasp else None,
            object_rotation=_load_array(d, "object_rotation", (f, 3, 3), np.float32) if grasp else None,
        )
        row = 0
        for s in sequences:
            if s["start"] != row or s["length"] < 1:
                raise CacheFormatError(
                    f"{d / 'sequences.json'}: sequence {s['name']!r} starts at {s['start']} with length {s['length']}, "
                    f"expected start {row}"
                )
            row += s["length"]
        if row != f:
            raise CacheFormatError(f"{d / 'sequences.json'}: sequences cover {row} rows, manifest num_frames is {f}")
        return cache

    @property
    def kind(self) -> str:
        return self.manifest["kind"]

    @property
    def fps(self) -> float:
        return float(self.manifest["fps"])

    @property
    def num_frames(self) -> int:
        return int(self.manifest["num_frames"])

    def starts_lengths(self, splits: tuple[str, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(S,)`` start rows and ``(S,)`` lengths of the sequences in ``splits`` (all when ``None``)."""
        sel = [s for s in self.sequences if splits is None or s["split"] in splits]
        return (
            np.array([s["start"] for s in sel], dtype=np.int64),
            np.array([s["length"] for s in sel], dtype=np.int64),
        )


@dataclass
class GraspPoseCache:
    """A memory-mapped ``grasp_pose`` cache.

    Attributes:
        markers: ``(G, 143, 3)``; joints ``(G, 22, 3)``; marker_contact ``(G, 143)`` bool;
        object_id: ``(G,)`` int64; object_transl ``(G, 3)``; object_rotation ``(G, 3, 3)``;
        object_contact: ``(G, P)`` bool; object_points, object_normals: ``(O, P, 3)`` (P = 2048).
        objects, grasps: the JSON records.
    """

    path: Path
    manifest: dict
    objects: list[dict]
    grasps: list[dict]
    markers: np.ndarray
    joints: np.ndarray
    marker_contact: np.ndarray
    object_id: np.ndarray
    object_transl: np.ndarray
    object_rotation: np.ndarray
    object_contact: np.ndarray
    object_points: np.ndarray
    object_normals: np.ndarray

    @classmethod
    def open(cls, cache_dir: str | os.PathLike) -> GraspPoseCache:
        """Open and validate a grasp-pose cache folder."""
        d = Path(cache_dir)
        manifest = read_manifest(d, ("grasp_pose",))
        g = int(manifest["num_frames"])
        n = marker_count(manifest["marker_set"])
        objects = _load_json_list(d, "objects.json", ("name", "split"))
        grasps = _load_json_list(d, "grasps.json", ("object", "split"))
        o = len(objects)
        points = _load_array(d, "object_points", (o, None, 3), np.float32)
        p = points.shape[1]
        cache = cls(
            path=d,
            manifest=manifest,
            objects=objects,
            grasps=grasps,
            markers=_load_array(d, "markers", (g, n, 3), np.float32),
            joints=_load_array(d, "joints", (g, NUM_JOINTS, 3), np.float32),
            marker_contact=_load_array(d, "marker_contact", (g, n), np.bool_),
            object_id=_load_array(d, "object_id", (g,), np.int64),
            object_transl=_load_array(d, "object_transl", (g, 3), np.float32),
            object_rotation=_load_array(d, "object_rotation", (g, 3, 3), np.float32),
            object_contact=_load_array(d, "object_contact", (g, p), np.bool_),
            object_points=points,
            object_normals=_load_array(d, "object_normals", (o, p, 3), np.float32),
        )
        if len(grasps) != g:
            raise CacheFormatError(f"{d / 'grasps.json'}: {len(grasps)} entries, manifest num_frames is {g}")
        ids = np.asarray(cache.object_id)
        if g and (ids.min() < 0 or ids.max() >= o):
            raise CacheFormatError(
                f"{d / 'object_id.npy'}: object ids must lie in [0, {o}) (objects.json has {o} entries)"
            )
        return cache

    @property
    def num_grasps(self) -> int:
        return int(self.manifest["num_frames"])

    def object_split(self) -> np.ndarray:
        """``(O,)`` the split name of every object."""
        return np.array([o["split"] for o in self.objects])


def open_cache(cache_dir: str | os.PathLike) -> MotionCache | GraspPoseCache:
    """Open any cache folder with the reader its manifest asks for."""
    kind = read_manifest(cache_dir)["kind"]
    return GraspPoseCache.open(cache_dir) if kind == "grasp_pose" else MotionCache.open(cache_dir)
