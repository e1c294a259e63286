"""Shared pieces of the evaluation harness: settings, errors, stage loading and the per-process
cache of the objects' MeshSDFs (used by both tables)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from torch import nn

__all__ = ["EvaluationError", "EvaluationSettings", "load_stage"]


class EvaluationError(ValueError):
    """Bad evaluation input (a checkpoint of the wrong kind, an empty test split, ...)."""


@dataclass
class EvaluationSettings:
    """How the harness runs.

    Attributes:
        num_samples: K grasps sampled per condition (grasp-pose table and the pipeline rows, whose
            ADE is the minimum over the K samples, as SAGA's best of 10; default 10).
        seed: seeds the sampling generator and the global RNG; same seed → same results.
        batch_size: conditions (grasps or clips) per forward pass.
        limit: evaluate only the first ``limit`` test items of each table (quick runs).
        device: where the stages run (``cpu``, ``cuda``, ``cuda:1``, ...).
        progress: tqdm bars over the test items.
        contact_threshold: metres (3 mm, docs/metrics.md).
        vae_train_splits: the grasp-pose splits the VAE has seen: trained on (train) or had its
            checkpoint chosen on (val); test clips whose end grasp is in one of them are left out of
            the pipeline rows (:mod:`graspgen.evaluate.leakage`).
    """

    num_samples: int = 10
    seed: int = 0
    batch_size: int = 8
    limit: int | None = None
    device: str = "cpu"
    progress: bool = True
    contact_threshold: float = 0.003
    vae_train_splits: tuple[str, ...] = ("train", "val")

    def __post_init__(self) -> None:
        self.vae_train_splits = tuple(self.vae_train_splits)
        if not self.vae_train_splits:
            raise EvaluationError(
                "vae_train_splits must name at least one split (the VAE's training split, e.g. train)"
            )
        if self.num_samples < 1:
            raise EvaluationError(f"num_samples must be >= 1, got {self.num_samples}")
        if self.batch_size < 1:
            raise EvaluationError(f"batch_size must be >= 1, got {self.batch_size}")
        if self.limit is not None and self.limit < 1:
            raise EvaluationError(f"limit must be >= 1, got {self.limit}")


def _float(x) -> float | None:
    """A JSON-safe float: NaN (e.g. PSKL with no varying series) becomes ``None``."""
    if x is None:
        return None
    v = float(x)
    return None if math.isnan(v) else v


def _bar(total: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="item", disable=not enabled, leave=False)


def load_stage(stage_cls: type, path: str | os.PathLike, flag: str, device: str = "cpu") -> nn.Module:
    """A ``stage_cls`` from a checkpoint (``torch.load(weights_only=True)``), eval mode, on ``device``.

    Raises:
        FileNotFoundError: ``path`` is not a file (the message names ``flag``).
        EvaluationError: the file is not a checkpoint of ``stage_cls``.
    """
    from graspgen.stages import StageCheckpointError, load_stage_checkpoint

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{flag} {p}: no such checkpoint file")
    try:
        module = load_stage_checkpoint(stage_cls, p, map_location=device)
    except StageCheckpointError as e:
        raise EvaluationError(f"{flag} {p}: not a loadable {stage_cls.__name__} checkpoint ({e})") from e
    return module.to(device).eval()


# Building a MeshSDF for a ~50k-face mesh takes seconds; repeated evaluations in one process
# (sweeps, tests) reuse it. Keyed by the file's path, size and mtime, so an edited mesh is rebuilt.
_SDF_CACHE: dict[tuple, nn.Module] = {}
_SDF_CACHE_SIZE = 32


def _mesh_sdf(mesh: Path, name: str, device: str):
    """The :class:`MeshSDF` of object ``name`` in its mesh frame, from its mesh file ``mesh`` (the
    :attr:`graspgen.data.objects.ObjectTable.meshes` entry its points were sampled from)."""
    import trimesh

    from graspgen.geometry.sdf import MeshSDF

    path = Path(mesh).resolve()
    if not path.is_file():
        raise EvaluationError(
            f"mesh of object {name!r} not found at {path} (the file its surface points were sampled from, as the "
            "grasp_pose cache's objects.json records it)"
        )
    stat = path.stat()
    key = (str(path), stat.st_size, stat.st_mtime_ns, str(device))
    if key not in _SDF_CACHE:
        if len(_SDF_CACHE) >= _SDF_CACHE_SIZE:
            _SDF_CACHE.pop(next(iter(_SDF_CACHE)))
        _SDF_CACHE[key] = MeshSDF.from_trimesh(trimesh.load(path, force="mesh", process=False)).to(device)
    return _SDF_CACHE[key]
