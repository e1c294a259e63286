"""Atomic file writes shared by every layer: a temp file in the target folder, then ``os.replace``,
so a reader never sees half a file and an interrupted write leaves nothing behind."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["atomic_write_npz"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_npz(
    path: str | os.PathLike, arrays: dict[str, np.ndarray], compressed: bool = True, what: str = "file"
) -> Path:
    """Write ``arrays`` as an ``.npz`` at ``path`` atomically, readable like any new file
    (``mkstemp`` alone would leave it 0600).

    Raises:
        ValueError: ``path`` does not end in ``.npz`` (``what`` names the kind of file).
    """
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"{path}: a {what} ends in .npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".npz")
    os.close(fd)
    try:
        (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path
