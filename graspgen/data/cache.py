"""Streaming writers and memory-mapping readers for the caches of ``docs/cache-format.md``.

Three cache kinds share one folder layout: ``motion`` and ``grasp_motion`` (per-frame arrays of
concatenated sequences) and ``grasp_pose`` (per-grasp arrays plus per-object point clouds).

Writing (all writers):

* every array is appended to ``<name>.npy.partial`` (a fixed-size ``.npy`` header that is rewritten
  with the final row count at the end), every record list (``sequences.json`` ...) to a
  ``<name>.jsonl.partial``; peak memory is one sequence/grasp, not the dataset;
* :meth:`commit` records a finished *source* (e.g. one AMASS file) in ``progress.json`` with the
  byte length of every partial file; a writer opened again on the same folder (``resume=True``)
  truncates the partial files back to the last commit and reports the committed sources through
  :meth:`is_done`, so the caller skips them and the result is byte-identical to an uninterrupted run;
* :meth:`finish` renames everything into place (``os.replace``) and writes ``manifest.json`` last.

Example::

    w = MotionCacheWriter("out/motion", source="amass")
    for path in files:
        if w.is_done(path):
            continue
        w.add_sequence("CMU/01/01_01", markers, joints, source=path, subject="01", gender="male", split="train")
        w.commit(path, sha256=file_sha256(path))
    w.finish(extra={"note": "..."})

Reading: :class:`MotionCache` (kinds ``motion`` and ``grasp_motion``) and :class:`GraspPoseCache`
memory-map the arrays and check every shape against the manifest; a malformed cache raises
:class:`CacheFormatError` naming the file, the key and the expected shape. :func:`open_cache`
picks the reader from the manifest.
"""

from __future__ import annotations

import hashlib
import json
import os
import zlib
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

import graspgen
from graspgen.body.markers import load_marker_set

__all__ = [
    "FORMAT_VERSION",
    "NUM_MARKERS",
    "NUM_JOINTS",
    "NUM_OBJECT_POINTS",
    "FOOT_CONTACT_MARKERS",
    "CacheFormatError",
    "CacheWriter",
    "MotionCacheWriter",
    "GraspPoseCacheWriter",
    "MotionCache",
    "GraspPoseCache",
    "open_cache",
    "read_manifest",
    "foot_contact_labels",
    "file_sha256",
    "object_seed",
    "atomic_write_text",
    "atomic_write_json",
]

FORMAT_VERSION = 1
NUM_MARKERS = 143
NUM_JOINTS = 22
NUM_OBJECT_POINTS = 2048
MOTION_KINDS = ("motion", "grasp_motion")
KINDS = ("motion", "grasp_motion", "grasp_pose")
# "holdout": written but selected by no default split (e.g. a train object's grasp by a motion-test
# subject, which is the end grasp of a test clip: kept out of the grasp VAE's training data).
HOLDOUT_SPLIT = "holdout"
SPLITS = ("train", "val", "test", HOLDOUT_SPLIT)
# Markers whose motion labels the contact of joints 7, 8, 10, 11 (left/right ankle, left/right foot).
FOOT_CONTACT_MARKERS = ("LHEL", "RHEL", "LTOE", "RTOE")
_HEADER_BYTES = 256  # fixed .npy header size, so the header can be rewritten in place


class CacheFormatError(ValueError):
    """A cache folder is missing a file, has the wrong kind, or an array has the wrong shape/dtype."""


# ----------------------------------------------------------------------------------------------
# small file helpers


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_json(path: str | os.PathLike, obj: Any, **dumps_kwargs: Any) -> None:
    """``json.dumps(obj, indent=1, **dumps_kwargs)`` written atomically."""
    atomic_write_text(path, json.dumps(obj, indent=1, sort_keys=False, **dumps_kwargs) + "\n")


def file_sha256(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def object_seed(name: str) -> int:
    """The surface-sampling seed of an object: CRC32 of its name, so an object always gets the same points."""
    return zlib.crc32(name.encode("utf-8"))


def _npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    """A version-1.0 ``.npy`` header padded to exactly ``_HEADER_BYTES`` bytes."""
    d = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": tuple(int(s) for s in shape)}
    text = repr(d)
    body_len = _HEADER_BYTES - 10  # magic (6) + version (2) + header length (2)
    if len(text) + 1 > body_len:
        raise ValueError(f"npy header for shape {shape} does not fit in {_HEADER_BYTES} bytes")
    text = text + " " * (body_len - len(text) - 1) + "\n"
    return b"\x93NUMPY\x01\x00" + body_len.to_bytes(2, "little") + text.encode("latin1")


class _NpyAppender:
    """Rows of shape ``tail`` and dtype ``dtype`` appended to ``<path>.partial``."""

    def __init__(self, path: Path, tail: tuple[int, ...], dtype: np.dtype, resume_bytes: int | None) -> None:
        self.path = path
        self.partial = path.with_name(path.name + ".partial")
        self.tail = tuple(tail)
        self.dtype = np.dtype(dtype).newbyteorder("<") if np.dtype(dtype).itemsize > 1 else np.dtype(dtype)
        self.row_bytes = int(np.prod(self.tail, dtype=np.int64)) * self.dtype.itemsize
        if resume_bytes is None:
            self._file = open(self.partial, "wb")
            self._file.write(_npy_header(self.dtype, (0, *self.tail)))
        else:
            if not self.partial.is_file() or self.partial.stat().st_size < resume_bytes:
                raise CacheFormatError(
                    f"{self.partial}: cannot resume, file is missing or shorter than the {resume_bytes} bytes recorded in progress.json"
                )
            self._file = open(self.partial, "r+b")
            self._file.truncate(resume_bytes)
            self._file.seek(resume_bytes)
        self.rows = (self._file.tell() - _HEADER_BYTES) // self.row_bytes

    def append(self, rows: np.ndarray, key: str) -> None:
        rows = np.asarray(rows)
        if rows.shape[1:] != self.tail:
            raise CacheFormatError(
                f"{self.path.name}: {key} must have shape (L, {', '.join(map(str, self.tail))}), got {rows.shape}"
            )
        self._file.write(np.ascontiguousarray(rows, dtype=self.dtype).tobytes())
        self.rows += rows.shape[0]

    def flush(self) -> int:
        self._file.flush()
        os.fsync(self._file.fileno())
        return self._file.tell()

    def finish(self) -> None:
        self._file.seek(0)
        self._file.write(_npy_header(self.dtype, (self.rows, *self.tail)))
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self.partial, self.path)

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


class _JsonlAppender:
    """JSON records appended one per line to ``<path>.jsonl.partial``; ``finish`` writes a JSON list."""

    def __init__(self, path: Path, resume_bytes: int | None) -> None:
        self.path = path
        self.partial = path.with_name(path.stem + ".jsonl.partial")
        if resume_bytes is None:
            self._file = open(self.partial, "wb")
        else:
            if not self.partial.is_file() or self.partial.stat().st_size < resume_bytes:
                raise CacheFormatError(
                    f"{self.partial}: cannot resume, file is missing or shorter than recorded in progress.json"
                )
            self._file = open(self.partial, "r+b")
            self._file.truncate(resume_bytes)
            self._file.seek(resume_bytes)
        self.count = self._count_lines()

    def _count_lines(self) -> int:
        self._file.flush()
        with open(self.partial, "rb") as f:
            return sum(1 for _ in f)

    def records(self) -> list[dict]:
        self._file.flush()
        with open(self.partial, "rb") as f:
            return [json.loads(line) for line in f]

    def append(self, record: dict) -> None:
        self._file.write((json.dumps(record, sort_keys=False) + "\n").encode("utf-8"))
        self.count += 1

    def flush(self) -> int:
        self._file.flush()
        os.fsync(self._file.fileno())
        return self._file.tell()

    def finish(self) -> None:
        records = self.records()
        self._file.close()
        atomic_write_json(self.path, records)
        os.remove(self.partial)

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


# ----------------------------------------------------------------------------------------------
# foot contact


def foot_contact_labels(
    markers: np.ndarray,
    fps: float = 30.0,
    speed_threshold: float = 0.22,
    height_margin: float = 0.10,
    marker_set: str = "f15_p22",
    clip_length: int = 61,
) -> np.ndarray:
    """Foot-contact labels of one sequence (docs/conventions.md#dataset-formats).

    A foot point is in contact when its speed is below ``speed_threshold`` (m/s) and its height
    is below the lowest foot-point height of its clip plus ``height_margin`` (m). A sequence of at
    most ``clip_length`` frames is one clip (GRAB's 2-s clips); in a longer one (AMASS) each
    frame's clip is the ``clip_length`` frames centred on it, so stairs and slopes keep their
    contacts. Speed at frame t
    is ``|x[t+1] − x[t]| · fps`` (the last frame repeats the previous one; a one-frame sequence has
    speed 0). The four points are the markers LHEL, RHEL, LTOE, RTOE, standing for joints 7, 8, 10,
    11 (left ankle, right ankle, left foot, right foot).

    Args:
        markers: ``(T, N, 3)`` world markers of one sequence (z-up).
        fps: frame rate of ``markers``.

    Returns:
        ``(T, 4)`` bool.
    """
    markers = np.asarray(markers, dtype=np.float64)
    if markers.ndim != 3 or markers.shape[-1] != 3:
        raise ValueError(f"markers must be (T, N, 3), got {markers.shape}")
    ms = load_marker_set(marker_set)
    feet = markers[:, [ms.index(n) for n in FOOT_CONTACT_MARKERS]]  # (T, 4, 3)
    t = feet.shape[0]
    if t > 1:
        step = np.linalg.norm(np.diff(feet, axis=0), axis=-1) * fps  # (T-1, 4)
        speed = np.concatenate([step, step[-1:]], axis=0)
    else:
        speed = np.zeros((t, 4))
    height = feet[..., 2]
    lowest = height.min(axis=1)  # (T,) over the four points
    if t <= clip_length:
        floor = np.full(t, lowest.min())
    else:
        from scipy.ndimage import minimum_filter1d

        floor = minimum_filter1d(lowest, size=clip_length, mode="nearest")
    return (speed < speed_threshold) & (height < floor[:, None] + height_margin)


# ----------------------------------------------------------------------------------------------
# writers


class CacheWriter:
    """Common machinery of the streaming writers (see the module docstring).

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
        manifest = self.out_dir / "manifest.json"
        if manifest.exists():
            if not overwrite:
                raise FileExistsError(
                    f"{self.out_dir} already holds a finished cache ({manifest}); pass overwrite=True to replace it"
                )
            manifest.unlink()
        progress_path = self.out_dir / "progress.json"
        progress = None
        if resume and progress_path.is_file():
            progress = json.loads(progress_path.read_text())
            if progress.get("kind") != kind or set(progress.get("offsets", {})) != set(arrays) | set(records):
                raise CacheFormatError(
                    f"{progress_path}: records a {progress.get('kind')!r} cache with other files; remove it or pass resume=False"
                )
        offsets = progress["offsets"] if progress else {}
        self._arrays = {
            name: _NpyAppender(self.out_dir / f"{name}.npy", tail, dtype, offsets.get(name))
            for name, (tail, dtype) in arrays.items()
        }
        self._records = {name: _JsonlAppender(self.out_dir / f"{name}.json", offsets.get(name)) for name in records}
        self._sources: dict[str, str] = dict(progress["sources"]) if progress else {}
        self._done: dict[str, dict] = dict(progress["done"]) if progress else {}
        self.resumed = progress is not None
        self._finished = False

    # -- resume bookkeeping
    def is_done(self, key: str) -> bool:
        """Whether source ``key`` was committed (by this run or the interrupted one being resumed)."""
        return key in self._done

    def done_status(self, key: str) -> dict | None:
        """What :meth:`commit` recorded for ``key`` (``{"status": ..., "note": ...}``) or ``None``."""
        return self._done.get(key)

    @property
    def committed(self) -> dict[str, dict]:
        """All committed sources in commit order: ``{key: {"status", "note"}}``."""
        return dict(self._done)

    def commit(self, key: str, sha256: str | None = None, status: str = "ok", note: str | None = None) -> None:
        """Record source ``key`` as finished: flush every partial file and write ``progress.json``.

        Args:
            key: the source's name (relative path), as later passed to :meth:`is_done`.
            sha256: the source file's hash for the manifest's ``sources`` (``None``: not listed).
            status: ``"ok"`` or ``"skipped"`` (a broken or motion-less file; ``note`` says why).
        """
        offsets = {name: a.flush() for name, a in self._arrays.items()}
        offsets.update({name: r.flush() for name, r in self._records.items()})
        if sha256 is not None and status == "ok":
            self._sources[key] = sha256
        self._done[key] = {"status": status, "note": note}
        atomic_write_json(
            self.out_dir / "progress.json",
            {"kind": self.kind, "offsets": offsets, "sources": self._sources, "done": self._done},
        )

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
            "sources": dict(self._sources) if sources is None else sources,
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
        self._check_rows(tuple(self._arrays))
        num_frames = self.num_rows
        for a in self._arrays.values():
            a.finish()
        for r in self._records.values():
            r.finish()
        self._finished = True
        atomic_write_json(self.out_dir / "manifest.json", self._manifest(num_frames, extra, sources))
        progress = self.out_dir / "progress.json"
        if progress.exists():
            progress.unlink()
        return self.out_dir

    def close(self) -> None:
        """Close the partial files without finishing (an interrupted run; resumable)."""
        for a in self._arrays.values():
            a.close()
        for r in self._records.values():
            r.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_split(split: str, where: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"{where}: split must be one of {SPLITS}, got {split!r}")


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
            foot_contact: ``(L, 4)`` bool; computed with :func:`foot_contact_labels` when omitted.
            object_transl: ``(L, 3)`` (grasp_motion only, required there).
            object_rotation: ``(L, 3, 3)`` column-convention R (grasp_motion only, required there).
            source, subject, gender, split: the ``sequences.json`` fields.
            **meta: further JSON-serialisable fields (``object``, ``grasp_frame``, ...).

        Returns:
            The ``sequences.json`` record written.
        """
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
        if foot_contact is None:
            foot_contact = foot_contact_labels(markers, fps=self.fps, marker_set=self.marker_set)
        foot_contact = np.asarray(foot_contact)
        if foot_contact.shape != (length, 4):
            raise CacheFormatError(
                f"sequence {name!r}: foot_contact must have shape ({length}, 4), got {foot_contact.shape}"
            )
        _check_split(split, f"sequence {name!r}")
        arrays = {"markers": markers, "joints": joints, "foot_contact": foot_contact.astype(bool)}
        if self.grasp_motion:
            if object_transl is None or object_rotation is None:
                raise CacheFormatError(
                    f"sequence {name!r}: a grasp_motion cache needs object_transl (L, 3) and object_rotation (L, 3, 3)"
                )
            object_transl, object_rotation = np.asarray(object_transl), np.asarray(object_rotation)
            if object_transl.shape != (length, 3):
                raise CacheFormatError(
                    f"sequence {name!r}: object_transl must have shape ({length}, 3), got {object_transl.shape}"
                )
            if object_rotation.shape != (length, 3, 3):
                raise CacheFormatError(
                    f"sequence {name!r}: object_rotation must have shape ({length}, 3, 3), got {object_rotation.shape}"
                )
            arrays["object_transl"] = object_transl
            arrays["object_rotation"] = object_rotation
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
        self._object_splits = [rec["split"] for rec in committed_objects]

    @property
    def num_rows(self) -> int:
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
                f"object {name!r}: points and normals must have shape {p}, got {np.shape(points)} and {np.shape(normals)}"
            )
        _check_split(split, f"object {name!r}")
        self._append(
            {},
            {"objects": {"name": name, "mesh": str(mesh_path), "split": split, **meta}},
        )
        self._arrays["object_points"].append(np.asarray(points)[None], "points")
        self._arrays["object_normals"].append(np.asarray(normals)[None], "normals")
        self._object_ids[name] = len(self._object_ids)
        self._object_splits.append(split)
        return self._object_ids[name]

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
        names = {i: n for n, i in self._object_ids.items()}
        if isinstance(object, str):
            if object not in self._object_ids:
                raise KeyError(f"object {object!r} not added; call add_object first")
            oid = self._object_ids[object]
        else:
            oid = int(object)
            if oid not in names:
                raise KeyError(f"object id {oid} not added; {len(names)} objects so far")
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
            "object": names[oid],
            "split": split,
            **meta,
        }
        self._append(arrays, {"grasps": record})
        return record

    def finish(self, extra: dict | None = None, sources: dict | None = None) -> Path:
        grasp_arrays = (
            "markers",
            "joints",
            "marker_contact",
            "object_id",
            "object_transl",
            "object_rotation",
            "object_contact",
        )
        self._check_rows(grasp_arrays)
        self._check_rows(("object_points", "object_normals"))
        num = self.num_rows
        for a in self._arrays.values():
            a.finish()
        for r in self._records.values():
            r.finish()
        self._finished = True
        atomic_write_json(self.out_dir / "manifest.json", self._manifest(num, extra, sources))
        progress = self.out_dir / "progress.json"
        if progress.exists():
            progress.unlink()
        return self.out_dir


# ----------------------------------------------------------------------------------------------
# readers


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
        n = len(load_marker_set(manifest["marker_set"]))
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
                    f"{d / 'sequences.json'}: sequence {s['name']!r} starts at {s['start']} with length {s['length']}, expected start {row}"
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
        n = len(load_marker_set(manifest["marker_set"]))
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
