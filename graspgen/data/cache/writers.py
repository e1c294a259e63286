"""The streaming cache writers (see :mod:`graspgen.data.cache`).

:class:`CacheWriter` holds what every kind shares (the partial files, the resume log, the
manifest); :class:`MotionCacheWriter` and :class:`GraspPoseCacheWriter` check and append one
sequence or one grasp at a time.
"""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

import graspgen
from graspgen.data.cache.files import JsonlAppender, NpyAppender, atomic_write_json
from graspgen.data.cache.format import (
    FORMAT_VERSION,
    KINDS,
    NUM_JOINTS,
    NUM_MARKERS,
    NUM_OBJECT_POINTS,
    SPLITS,
    CacheFormatError,
)
from graspgen.data.cache.resume import ResumeLog

__all__ = ["CacheWriter", "MotionCacheWriter", "GraspPoseCacheWriter"]


class CacheWriter:
    """Common machinery of the streaming writers (see :mod:`graspgen.data.cache`).

    Args:
        out_dir: the cache folder (e.g. ``<root>/motion``); created if needed.
        kind: ``"motion"``, ``"grasp_motion"`` or ``"grasp_pose"``.
        source: ``"amass"``, ``"grab"`` or ``"synthetic"``.
        arrays: ``{name: (row shape, dtype)}`` of the streamed arrays.
        records: names of the streamed record lists (``"sequences"`` → ``sequences.json``).
        marker_set: marker set name written to the manifest.
        fps: frame rate written to the manifest.
        resume: continue an interrupted run found in ``out_dir`` (``progress.json``); otherwise any
            partial files there are discarded.
        overwrite: replace a finished cache (one with ``manifest.json``) instead of raising.

    Raises:
        FileExistsError: ``out_dir`` already holds a finished cache and ``overwrite`` is false.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike,
        kind: str,
        source: str,
        arrays: dict[str, tuple[tuple[int, ...], Any]],
        records: tuple[str, ...],
        marker_set: str = "f15_p22",
        fps: float = 30.0,
        resume: bool = True,
        overwrite: bool = False,
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown cache kind {kind!r}; expected one of {KINDS}")
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.kind, self.source, self.marker_set, self.fps = kind, source, marker_set, float(fps)
        self._unfinish(overwrite)
        self._progress = ResumeLog(self.out_dir, kind, [*arrays, *records], resume)
        offsets = self._progress.offsets
        self._arrays = {
            name: NpyAppender(self.out_dir / f"{name}.npy", tail, dtype, offsets.get(name))
            for name, (tail, dtype) in arrays.items()
        }
        self._records = {name: JsonlAppender(self.out_dir / f"{name}.json", offsets.get(name)) for name in records}
        self._finished = False

    def _unfinish(self, overwrite: bool) -> None:
        """Remove the manifest of a finished cache in ``out_dir`` (only with ``overwrite``)."""
        manifest = self.out_dir / "manifest.json"
        if not manifest.exists():
            return
        if not overwrite:
            raise FileExistsError(
                f"{self.out_dir} already holds a finished cache ({manifest}); pass overwrite=True to replace it"
            )
        manifest.unlink()

    # -- resume bookkeeping
    @property
    def resumed(self) -> bool:
        """Whether this writer continues an interrupted run."""
        return self._progress.resumed

    def is_done(self, key: str) -> bool:
        """Whether source ``key`` was committed (by this run or the interrupted one being resumed)."""
        return self._progress.is_done(key)

    def done_status(self, key: str) -> dict | None:
        """What :meth:`commit` recorded for ``key`` (``{"status": ..., "note": ...}``) or ``None``."""
        return self._progress.status(key)

    @property
    def committed(self) -> dict[str, dict]:
        """All committed sources in commit order: ``{key: {"status", "note"}}``."""
        return dict(self._progress.done)

    def commit(self, key: str, sha256: str | None = None, status: str = "ok", note: str | None = None) -> None:
        """Record source ``key`` as finished: flush every partial file and write ``progress.json``.

        Args:
            key: the source's name (relative path), as later passed to :meth:`is_done`.
            sha256: the source file's hash for the manifest's ``sources`` (``None``: not listed).
            status: ``"ok"`` or ``"skipped"`` (a broken or motion-less file; ``note`` says why).
        """
        offsets = {name: a.flush() for name, a in self._arrays.items()}
        offsets.update({name: r.flush() for name, r in self._records.items()})
        self._progress.commit(key, offsets, sha256, status, note)

    # -- appending
    def _append(self, arrays: dict[str, np.ndarray], records: dict[str, dict]) -> None:
        if self._finished:
            raise RuntimeError(f"{self.out_dir}: writer already finished")
        for name, rows in arrays.items():
            self._arrays[name].append(rows, name)
        for name, rec in records.items():
            self._records[name].append(rec)

    @property
    def num_rows(self) -> int:
        """Rows written so far to the per-frame (or per-grasp) arrays."""
        return next(iter(self._arrays.values())).rows

    # -- finishing
    def _row_groups(self) -> tuple[tuple[str, ...], ...]:
        """Groups of arrays that must end with the same row count (here: all arrays)."""
        return (tuple(self._arrays),)

    def _check_rows(self, names: tuple[str, ...]) -> None:
        rows = {n: self._arrays[n].rows for n in names}
        if len(set(rows.values())) > 1:
            raise CacheFormatError(f"{self.out_dir}: arrays have different row counts {rows}")

    def _manifest(self, num_frames: int, extra: dict | None, sources: dict | None) -> dict:
        return {
            "format_version": FORMAT_VERSION,
            "kind": self.kind,
            "source": self.source,
            "marker_set": self.marker_set,
            "fps": self.fps,
            "num_frames": int(num_frames),
            "graspgen_version": graspgen.__version__,
            "sources": dict(self._progress.sources) if sources is None else sources,
            "created": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "extra": dict(extra or {}),
        }

    def finish(self, extra: dict | None = None, sources: dict | None = None) -> Path:
        """Finalise the cache: headers, renames, ``manifest.json`` last; remove ``progress.json``.

        Args:
            extra: free-form manifest entry (seed, sizes, notes, skipped files, ...).
            sources: overrides the manifest's ``sources`` (default: the hashes given to :meth:`commit`).

        Returns:
            The cache folder.
        """
        for names in self._row_groups():
            self._check_rows(names)
        num_frames = self.num_rows
        for appender in (*self._arrays.values(), *self._records.values()):
            appender.finish()
        self._finished = True
        atomic_write_json(self.out_dir / "manifest.json", self._manifest(num_frames, extra, sources))
        self._progress.remove()
        return self.out_dir

    def close(self) -> None:
        """Close the partial files without finishing (an interrupted run; resumable)."""
        for appender in (*self._arrays.values(), *self._records.values()):
            appender.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_split(split: str, where: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"{where}: split must be one of {SPLITS}, got {split!r}")


def _motion_arrays(name: str, markers: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``markers (L, 143, 3)`` and ``joints (L, 22, 3)`` of sequence ``name``, checked (L ≥ 1, finite)."""
    markers = np.asarray(markers)
    joints = np.asarray(joints)
    length = markers.shape[0] if markers.ndim == 3 else -1
    if markers.ndim != 3 or markers.shape[1:] != (NUM_MARKERS, 3) or length < 1:
        raise CacheFormatError(
            f"sequence {name!r}: markers must have shape (L, {NUM_MARKERS}, 3) with L ≥ 1, got {markers.shape}"
        )
    if joints.shape != (length, NUM_JOINTS, 3):
        raise CacheFormatError(
            f"sequence {name!r}: joints must have shape ({length}, {NUM_JOINTS}, 3), got {joints.shape}"
        )
    if not (np.isfinite(markers).all() and np.isfinite(joints).all()):
        raise CacheFormatError(f"sequence {name!r}: markers/joints contain NaN or inf")
    return markers, joints


def _object_pose_arrays(name: str, length: int, transl: Any, rotation: Any) -> dict[str, np.ndarray]:
    """``object_transl (L, 3)`` and ``object_rotation (L, 3, 3)`` of grasp_motion clip ``name``, checked."""
    if transl is None or rotation is None:
        raise CacheFormatError(
            f"sequence {name!r}: a grasp_motion cache needs object_transl (L, 3) and object_rotation (L, 3, 3)"
        )
    transl, rotation = np.asarray(transl), np.asarray(rotation)
    if transl.shape != (length, 3):
        raise CacheFormatError(f"sequence {name!r}: object_transl must have shape ({length}, 3), got {transl.shape}")
    if rotation.shape != (length, 3, 3):
        raise CacheFormatError(
            f"sequence {name!r}: object_rotation must have shape ({length}, 3, 3), got {rotation.shape}"
        )
    return {"object_transl": transl, "object_rotation": rotation}


class MotionCacheWriter(CacheWriter):
    """Writer of a ``motion`` (``grasp_motion=False``) or ``grasp_motion`` cache.

    Args:
        out_dir: the cache folder.
        source: ``"amass"``, ``"grab"`` or ``"synthetic"``.
        grasp_motion: write kind ``grasp_motion`` (object pose per frame, ``object`` per clip).
        fps: frame rate of the sequences (30).
        resume, overwrite, marker_set: see :class:`CacheWriter`.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike,
        source: str,
        grasp_motion: bool = False,
        fps: float = 30.0,
        marker_set: str = "f15_p22",
        resume: bool = True,
        overwrite: bool = False,
    ) -> None:
        arrays: dict[str, tuple[tuple[int, ...], Any]] = {
            "markers": ((NUM_MARKERS, 3), np.float32),
            "joints": ((NUM_JOINTS, 3), np.float32),
            "foot_contact": ((4,), np.bool_),
        }
        if grasp_motion:
            arrays["object_transl"] = ((3,), np.float32)
            arrays["object_rotation"] = ((3, 3), np.float32)
        super().__init__(
            out_dir,
            "grasp_motion" if grasp_motion else "motion",
            source,
            arrays,
            ("sequences",),
            marker_set=marker_set,
            fps=fps,
            resume=resume,
            overwrite=overwrite,
        )
        self.grasp_motion = grasp_motion

    def add_sequence(
        self,
        name: str,
        markers: np.ndarray,
        joints: np.ndarray,
        foot_contact: np.ndarray | None = None,
        object_transl: np.ndarray | None = None,
        object_rotation: np.ndarray | None = None,
        *,
        source: str = "",
        subject: str = "",
        gender: str = "neutral",
        split: str = "train",
        **meta: Any,
    ) -> dict:
        """Append one sequence (or one grasp_motion clip).

        Args:
            name: unique sequence name, e.g. ``"s1/mug_drink_1"``.
            markers: ``(L, 143, 3)`` world markers at the cache fps.
            joints: ``(L, 22, 3)`` world joints.
            foot_contact: ``(L, 4)`` bool; computed with :func:`graspgen.data.labels.foot_contact_labels`
                when omitted.
            object_transl: ``(L, 3)`` (grasp_motion only, required there).
            object_rotation: ``(L, 3, 3)`` column-convention R (grasp_motion only, required there).
            source, subject, gender, split: the ``sequences.json`` fields.
            **meta: further JSON-serialisable fields (``object``, ``grasp_frame``, ...).

        Returns:
            The ``sequences.json`` record written.
        """
        markers, joints = _motion_arrays(name, markers, joints)
        length = markers.shape[0]
        if foot_contact is None:
            # Imported here: the labels load the marker set (the body package, and torch), which a
            # caller that brings its own labels, and every reader, need not load.
            from graspgen.data.labels import foot_contact_labels

            foot_contact = foot_contact_labels(markers, fps=self.fps, marker_set=self.marker_set)
        foot_contact = np.asarray(foot_contact)
        if foot_contact.shape != (length, 4):
            raise CacheFormatError(
                f"sequence {name!r}: foot_contact must have shape ({length}, 4), got {foot_contact.shape}"
            )
        _check_split(split, f"sequence {name!r}")
        arrays = {"markers": markers, "joints": joints, "foot_contact": foot_contact.astype(bool)}
        if self.grasp_motion:
            arrays.update(_object_pose_arrays(name, length, object_transl, object_rotation))
        elif object_transl is not None or object_rotation is not None:
            raise CacheFormatError(
                f"sequence {name!r}: object pose given to a plain motion cache (use grasp_motion=True)"
            )
        record = {
            "name": name,
            "source": source,
            "start": self.num_rows,
            "length": int(length),
            "subject": subject,
            "gender": gender,
            "split": split,
            **meta,
        }
        self._append(arrays, {"sequences": record})
        return record


# The per-grasp arrays of a grasp_pose cache (one row per grasp); object_points and object_normals
# have one row per object.
_GRASP_ARRAYS = (
    "markers",
    "joints",
    "marker_contact",
    "object_id",
    "object_transl",
    "object_rotation",
    "object_contact",
)


class GraspPoseCacheWriter(CacheWriter):
    """Writer of a ``grasp_pose`` cache.

    Objects are added once with :meth:`add_object` (which returns their id, the row of
    ``object_points.npy``); grasps reference them by id or name.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike,
        source: str,
        marker_set: str = "f15_p22",
        resume: bool = True,
        overwrite: bool = False,
        num_points: int = NUM_OBJECT_POINTS,
    ) -> None:
        self.num_points = num_points
        super().__init__(
            out_dir,
            "grasp_pose",
            source,
            {
                "markers": ((NUM_MARKERS, 3), np.float32),
                "joints": ((NUM_JOINTS, 3), np.float32),
                "marker_contact": ((NUM_MARKERS,), np.bool_),
                "object_id": ((), np.int64),
                "object_transl": ((3,), np.float32),
                "object_rotation": ((3, 3), np.float32),
                "object_contact": ((num_points,), np.bool_),
                "object_points": ((num_points, 3), np.float32),
                "object_normals": ((num_points, 3), np.float32),
            },
            ("objects", "grasps"),
            marker_set=marker_set,
            fps=30.0,
            resume=resume,
            overwrite=overwrite,
        )
        committed_objects = self._records["objects"].records()
        self._object_ids = {rec["name"]: i for i, rec in enumerate(committed_objects)}
        self._object_names = [rec["name"] for rec in committed_objects]  # by id
        self._object_splits = [rec["split"] for rec in committed_objects]

    @property
    def num_rows(self) -> int:
        """Grasps written so far."""
        return self._arrays["markers"].rows

    @property
    def object_ids(self) -> dict[str, int]:
        """``{object name: id}`` of the objects added so far."""
        return dict(self._object_ids)

    def add_object(
        self, name: str, points: np.ndarray, normals: np.ndarray, mesh_path: str, split: str, **meta: Any
    ) -> int:
        """Add an object (once) and return its id.

        Args:
            name: object name (unique).
            points: ``(2048, 3)`` surface samples in the object's mesh frame.
            normals: ``(2048, 3)`` unit outward normals.
            mesh_path: mesh path, relative to the cache folder (e.g. ``"../objects/mug.ply"``).
            split: ``"train"``, ``"val"`` or ``"test"`` (grasp-pose splits hold out objects).
        """
        if name in self._object_ids:
            raise ValueError(f"object {name!r} already added (id {self._object_ids[name]})")
        p = (self.num_points, 3)
        if np.shape(points) != p or np.shape(normals) != p:
            raise CacheFormatError(
                f"object {name!r}: points and normals must have shape {p}, "
                f"got {np.shape(points)} and {np.shape(normals)}"
            )
        _check_split(split, f"object {name!r}")
        self._append(
            {},
            {"objects": {"name": name, "mesh": str(mesh_path), "split": split, **meta}},
        )
        self._arrays["object_points"].append(np.asarray(points)[None], "points")
        self._arrays["object_normals"].append(np.asarray(normals)[None], "normals")
        self._object_ids[name] = len(self._object_ids)
        self._object_names.append(name)
        self._object_splits.append(split)
        return self._object_ids[name]

    def _object_id(self, ref: int | str) -> int:
        """The id of an added object given by id or name."""
        if isinstance(ref, str):
            if ref not in self._object_ids:
                raise KeyError(f"object {ref!r} not added; call add_object first")
            return self._object_ids[ref]
        oid = int(ref)
        if not 0 <= oid < len(self._object_names):
            raise KeyError(f"object id {oid} not added; {len(self._object_names)} objects so far")
        return oid

    def add_grasp(
        self,
        markers: np.ndarray,
        joints: np.ndarray,
        marker_contact: np.ndarray,
        object: int | str,  # noqa: A002 - the cache's field name
        object_transl: np.ndarray,
        object_rotation: np.ndarray,
        object_contact: np.ndarray,
        *,
        sequence: str = "",
        frame: int = 0,
        subject: str = "",
        split: str | None = None,
        **meta: Any,
    ) -> dict:
        """Append one grasp.

        Args:
            markers: ``(143, 3)`` world markers.
            joints: ``(22, 3)`` world joints.
            marker_contact: ``(143,)`` bool.
            object: object id or name (added before with :meth:`add_object`).
            object_transl: ``(3,)``; object_rotation: ``(3, 3)`` column convention.
            object_contact: ``(2048,)`` bool, at that object's surface points.
            sequence, frame, subject: the ``grasps.json`` fields.
            split: defaults to the object's split.

        Returns:
            The ``grasps.json`` record written.
        """
        oid = self._object_id(object)
        shapes = {
            "markers": (markers, (NUM_MARKERS, 3)),
            "joints": (joints, (NUM_JOINTS, 3)),
            "marker_contact": (marker_contact, (NUM_MARKERS,)),
            "object_transl": (object_transl, (3,)),
            "object_rotation": (object_rotation, (3, 3)),
            "object_contact": (object_contact, (self.num_points,)),
        }
        arrays = {}
        for key, (value, shape) in shapes.items():
            value = np.asarray(value)
            if value.shape != shape:
                raise CacheFormatError(
                    f"grasp {sequence!r} frame {frame}: {key} must have shape {shape}, got {value.shape}"
                )
            if value.dtype.kind == "f" and not np.isfinite(value).all():
                raise CacheFormatError(f"grasp {sequence!r} frame {frame}: {key} contains NaN or inf")
            arrays[key] = value[None]
        arrays["object_id"] = np.array([oid], dtype=np.int64)
        if split is None:
            split = self._object_splits[oid]
        _check_split(split, f"grasp {sequence!r}")
        record = {
            "sequence": sequence,
            "frame": int(frame),
            "subject": subject,
            "object": self._object_names[oid],
            "split": split,
            **meta,
        }
        self._append(arrays, {"grasps": record})
        return record

    def _row_groups(self) -> tuple[tuple[str, ...], ...]:
        return (_GRASP_ARRAYS, ("object_points", "object_normals"))
