"""File helpers of the cache writers: atomic writes (re-exported from :mod:`graspgen._files`), hashes
and the appenders of the partial files.

An array streams into ``<name>.npy.partial`` (:class:`NpyAppender`: a fixed-size ``.npy`` header,
rewritten with the final row count when finished), a record list into ``<name>.jsonl.partial``
(:class:`JsonlAppender`: one JSON record a line, written out as a JSON list when finished). Both
reopen a partial file truncated to the byte length a resumed run recorded in ``progress.json``.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import BinaryIO

import numpy as np

from graspgen._files import atomic_write_json, atomic_write_text
from graspgen.data.cache.format import CacheFormatError

__all__ = [
    "HEADER_BYTES",
    "JsonlAppender",
    "NpyAppender",
    "atomic_write_json",
    "atomic_write_text",
    "file_sha256",
    "npy_header",
]

HEADER_BYTES = 256  # fixed .npy header size, so the header can be rewritten in place


def file_sha256(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def npy_header(dtype: np.dtype, shape: tuple[int, ...]) -> bytes:
    """A version-1.0 ``.npy`` header padded to exactly :data:`HEADER_BYTES` bytes."""
    d = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": tuple(int(s) for s in shape)}
    text = repr(d)
    body_len = HEADER_BYTES - 10  # magic (6) + version (2) + header length (2)
    if len(text) + 1 > body_len:
        raise ValueError(f"npy header for shape {shape} does not fit in {HEADER_BYTES} bytes")
    text = text + " " * (body_len - len(text) - 1) + "\n"
    return b"\x93NUMPY\x01\x00" + body_len.to_bytes(2, "little") + text.encode("latin1")


def _reopen(partial: Path, resume_bytes: int) -> BinaryIO:
    """``partial`` opened for appending after its first ``resume_bytes`` bytes (the rest is dropped:
    written after the last commit)."""
    if not partial.is_file() or partial.stat().st_size < resume_bytes:
        raise CacheFormatError(
            f"{partial}: cannot resume, file is missing or shorter than the {resume_bytes} bytes "
            "recorded in progress.json"
        )
    f = open(partial, "r+b")
    f.truncate(resume_bytes)
    f.seek(resume_bytes)
    return f


def _sync(f: BinaryIO) -> int:
    """Flush ``f`` to disk; its length in bytes."""
    f.flush()
    os.fsync(f.fileno())
    return f.tell()


class NpyAppender:
    """Rows of shape ``tail`` and dtype ``dtype`` appended to ``<path>.partial``.

    Args:
        path: the final ``<name>.npy``.
        tail: the shape of one row.
        dtype: stored little-endian.
        resume_bytes: continue the partial file truncated to this length (``None``: start afresh).
    """

    def __init__(self, path: Path, tail: tuple[int, ...], dtype: np.dtype, resume_bytes: int | None) -> None:
        self.path = path
        self.partial = path.with_name(path.name + ".partial")
        self.tail = tuple(tail)
        self.dtype = np.dtype(dtype).newbyteorder("<") if np.dtype(dtype).itemsize > 1 else np.dtype(dtype)
        self.row_bytes = int(np.prod(self.tail, dtype=np.int64)) * self.dtype.itemsize
        if resume_bytes is None:
            self._file = open(self.partial, "wb")
            self._file.write(npy_header(self.dtype, (0, *self.tail)))
        else:
            self._file = _reopen(self.partial, resume_bytes)
        self.rows = (self._file.tell() - HEADER_BYTES) // self.row_bytes

    def append(self, rows: np.ndarray, key: str) -> None:
        rows = np.asarray(rows)
        if rows.shape[1:] != self.tail:
            raise CacheFormatError(
                f"{self.path.name}: {key} must have shape (L, {', '.join(map(str, self.tail))}), got {rows.shape}"
            )
        self._file.write(np.ascontiguousarray(rows, dtype=self.dtype).tobytes())
        self.rows += rows.shape[0]

    def flush(self) -> int:
        """Flush to disk; the partial file's length in bytes (what ``progress.json`` records)."""
        return _sync(self._file)

    def finish(self) -> None:
        """Rewrite the header with the final row count and rename the file into place."""
        self._file.seek(0)
        self._file.write(npy_header(self.dtype, (self.rows, *self.tail)))
        _sync(self._file)
        self._file.close()
        os.replace(self.partial, self.path)

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


class JsonlAppender:
    """JSON records appended one per line to ``<path>.jsonl.partial``; ``finish`` writes a JSON list.

    Args:
        path: the final ``<name>.json``.
        resume_bytes: continue the partial file truncated to this length (``None``: start afresh).
    """

    def __init__(self, path: Path, resume_bytes: int | None) -> None:
        self.path = path
        self.partial = path.with_name(path.stem + ".jsonl.partial")
        self._file = open(self.partial, "wb") if resume_bytes is None else _reopen(self.partial, resume_bytes)
        self.count = self._count_lines()

    def _count_lines(self) -> int:
        self._file.flush()
        with open(self.partial, "rb") as f:
            return sum(1 for _ in f)

    def records(self) -> list[dict]:
        """The records appended so far (those of a resumed run included)."""
        self._file.flush()
        with open(self.partial, "rb") as f:
            return [json.loads(line) for line in f]

    def append(self, record: dict) -> None:
        self._file.write((json.dumps(record, sort_keys=False) + "\n").encode("utf-8"))
        self.count += 1

    def flush(self) -> int:
        """Flush to disk; the partial file's length in bytes (what ``progress.json`` records)."""
        return _sync(self._file)

    def finish(self) -> None:
        """Write the records as ``<name>.json`` and remove the partial file."""
        records = self.records()
        self._file.close()
        atomic_write_json(self.path, records)
        os.remove(self.partial)

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
