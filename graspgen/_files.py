"""Atomic file writes shared by every layer: a temp file in the target folder, then ``os.replace``,
so a reader never sees half a file and an interrupted write leaves nothing behind.

:func:`atomic_path` is the one primitive; the ``atomic_write_*`` helpers and :func:`atomic_torch_save`
are built on it. This module imports only the standard library and numpy (torch lazily), so any
layer may use it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "atomic_path",
    "atomic_torch_save",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_npz",
    "atomic_write_text",
]


def _umask() -> int:
    """The process umask, read without changing it where ``/proc`` tells it (Linux ≥ 4.7); else
    set and restored at once."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, fsync: bool = False) -> Iterator[Path]:
    """A temporary path to write ``path``'s content to, moved onto ``path`` when the block succeeds.

    The temp file (``.<stem>-<random><suffix>``, created empty) lies in ``path``'s folder, which is
    created, and ends in ``path``'s suffix, for writers that pick the format from it (numpy's
    ``savez``, matplotlib, imageio, PIL). On success it gets the mode of a normally created file
    (``0o666 & ~umask``; ``mkstemp`` alone would leave it 0600), is flushed to disk if ``fsync``, and
    replaces ``path``; on any exception it is removed and the exception propagates, ``path``
    untouched.

    Example::

        with atomic_path("out/picture.png") as tmp:
            image.save(tmp)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # "-" before the random part, so that a target without a suffix gets a temp file without one
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        if fsync:
            _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`)."""
    path = Path(path)
    with atomic_path(path, fsync=fsync) as tmp:
        tmp.write_bytes(data)
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file, synced to disk, and ``os.replace``."""
    path = Path(path)
    with atomic_path(path, fsync=True) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    return path


def atomic_write_json(path: str | os.PathLike, obj: Any, **dumps_kwargs: Any) -> Path:
    """``json.dumps(obj, indent=1, **dumps_kwargs)`` and a newline, written atomically."""
    return atomic_write_text(path, json.dumps(obj, indent=1, sort_keys=False, **dumps_kwargs) + "\n")


def atomic_write_npz(
    path: str | os.PathLike, arrays: dict[str, np.ndarray], compressed: bool = True, what: str = "file"
) -> Path:
    """Write ``arrays`` as an ``.npz`` at ``path`` atomically, readable like any new file.

    Raises:
        ValueError: ``path`` does not end in ``.npz`` (``what`` names the kind of file).
    """
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"{path}: a {what} ends in .npz")
    with atomic_path(path) as tmp:  # ends in .npz, so numpy appends nothing
        (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
    return path


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save(obj, path)`` atomically (torch imported here, not by this module)."""
    import torch

    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
    return path
