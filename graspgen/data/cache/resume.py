"""``progress.json``: what a streaming writer has committed, so that an interrupted run resumes.

A writer commits a finished *source* (e.g. one AMASS file) after appending everything it gave;
the log then holds the byte length of every partial file, the source's hash and its status. A
writer opened again on the folder truncates its partial files to those lengths (dropping what was
appended after the last commit) and skips the committed sources, so the result is byte-identical
to an uninterrupted run.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from graspgen.data.cache.files import atomic_write_json
from graspgen.data.cache.format import CacheFormatError

__all__ = ["ResumeLog"]


class ResumeLog:
    """The ``progress.json`` of one cache folder.

    Args:
        out_dir: the cache folder.
        kind: the cache kind, recorded in the log.
        files: names of the writer's streamed arrays and record lists (the keys of :attr:`offsets`).
        resume: read the log an interrupted run left in ``out_dir``; otherwise start empty (the
            writer then rewrites its partial files from scratch).

    Attributes:
        resumed: whether an interrupted run's log was read.
        offsets: ``{file name: byte length}`` of the partial files at the last commit (empty: a new run).
        sources: ``{key: sha256}`` of the committed ``ok`` sources (the manifest's ``sources``).
        done: ``{key: {"status", "note"}}`` of every committed source, in commit order.

    Raises:
        CacheFormatError: the log found records another kind of cache or other files.
    """

    def __init__(self, out_dir: Path, kind: str, files: Iterable[str], resume: bool) -> None:
        self.path = Path(out_dir) / "progress.json"
        self.kind = kind
        log = self._read(set(files)) if resume and self.path.is_file() else {}
        self.resumed = bool(log)
        self.offsets: dict[str, int] = dict(log.get("offsets", {}))
        self.sources: dict[str, str] = dict(log.get("sources", {}))
        self.done: dict[str, dict] = dict(log.get("done", {}))

    def _read(self, files: set[str]) -> dict:
        log = json.loads(self.path.read_text())
        if log.get("kind") != self.kind or set(log.get("offsets", {})) != files:
            raise CacheFormatError(
                f"{self.path}: records a {log.get('kind')!r} cache with other files; remove it or pass resume=False"
            )
        return log

    def is_done(self, key: str) -> bool:
        return key in self.done

    def status(self, key: str) -> dict | None:
        """``{"status": ..., "note": ...}`` recorded for ``key``, or ``None``."""
        return self.done.get(key)

    def commit(self, key: str, offsets: dict[str, int], sha256: str | None, status: str, note: str | None) -> None:
        """Record ``key`` as finished with the partial files at ``offsets`` bytes (already on disk)."""
        if sha256 is not None and status == "ok":
            self.sources[key] = sha256
        self.done[key] = {"status": status, "note": note}
        self.offsets = dict(offsets)
        atomic_write_json(
            self.path, {"kind": self.kind, "offsets": self.offsets, "sources": self.sources, "done": self.done}
        )

    def remove(self) -> None:
        """Delete the log (the cache is finished: nothing to resume)."""
        if self.path.exists():
            self.path.unlink()
