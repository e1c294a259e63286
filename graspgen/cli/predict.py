"""The prediction writer of ``graspgen predict``: one ``.npz`` per predict batch.

``graspgen predict --config <stage config> --ckpt_path X.ckpt`` runs the stage's ``predict_step``
on the DataModule's ``predict_dataloader`` (the test split, in order) and
:class:`NpzPredictionWriter` writes ``<output_dir>/predictions_<batch_idx>.npz`` for every batch,
``output_dir`` (``--predictions.output_dir``) defaulting to ``<trainer.default_root_dir>/predictions``.

What a file holds (numeric arrays only, readable with ``np.load(f, allow_pickle=False)``):

- the prediction: a tensor under a name given by the model (``GraspPoseVAE``: the fields of its
  ``GraspPoseOutput`` — ``markers (B, 1, 143, 3)``, ``marker_contact``, ``object_contact``;
  ``TemporalInfilling``: ``joints (B, T, 22, 3)``; ``LiftUp``: ``markers (B, [T,] 143, 3)``), a
  dict's / dataclass's tensors under their own names, a tuple's as ``output_<i>``;
- ``batch_indices (B,)``: the rows of the predict dataset, when Lightning tracks them;
- ``batch_<key>`` for each key of ``batch_keys`` that the batch has (default: the object id and
  the canonical-frame transform, so that the canonical predictions can be put back in the world).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from lightning.pytorch.callbacks import BasePredictionWriter

from graspgen._files import atomic_path

__all__ = ["NpzPredictionWriter", "prediction_arrays", "PREDICTION_NAMES"]

# The name of a bare-tensor prediction, by model class name.
PREDICTION_NAMES = {"LiftUp": "markers", "TemporalInfilling": "joints"}
DEFAULT_BATCH_KEYS = ("object_id", "yaw", "translation", "frame_yaw", "frame_translation")


def _numeric(value) -> np.ndarray | None:
    """A tensor / array / number → a numeric numpy array; ``None`` for anything else."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu()
        if value.dtype in (torch.bfloat16, torch.float16):
            value = value.float()
        return value.numpy()
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value
    if isinstance(value, bool | int | float):
        return np.asarray(value)
    return None


def prediction_arrays(prediction, default_name: str = "prediction") -> dict[str, np.ndarray]:
    """A ``predict_step`` output → ``{name: numeric array}``.

    Tensors are named ``default_name``; dicts and dataclasses give their tensor values under their
    own keys; tuples and lists ``output_<i>`` (nested values ``<outer>_<inner>``).

    Raises:
        TypeError: an output with nothing numeric in it.
    """
    arrays: dict[str, np.ndarray] = {}

    def add(name: str, value) -> None:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
        if isinstance(value, dict):
            for k, v in value.items():
                add(str(k) if name == default_name else f"{name}_{k}", v)
            return
        if isinstance(value, tuple | list):
            for i, v in enumerate(value):
                add(f"output_{i}" if name == default_name else f"{name}_{i}", v)
            return
        array = _numeric(value)
        if array is not None:
            arrays[name] = array

    add(default_name, prediction)
    if not arrays:
        raise TypeError(
            f"the predict_step output ({type(prediction).__name__}) holds no tensors or numeric arrays to write"
        )
    return arrays


class NpzPredictionWriter(BasePredictionWriter):
    """Write each predict batch's output to ``<output_dir>/predictions_<batch_idx>.npz`` (atomically).

    Args:
        output_dir: the folder (created); ``None``: ``<trainer.default_root_dir>/predictions``.
        batch_keys: batch entries to store too, as ``batch_<key>``, when the batch has them.
        overwrite: replace files of an earlier run; otherwise an existing file is an error.
    """

    def __init__(
        self, output_dir: str | None = None, batch_keys: Sequence[str] = DEFAULT_BATCH_KEYS, overwrite: bool = True
    ) -> None:
        super().__init__(write_interval="batch")
        self.output_dir = output_dir
        self.batch_keys = tuple(batch_keys)
        self.overwrite = overwrite
        self.written: list[Path] = []

    def resolve_dir(self, trainer) -> Path:
        return Path(self.output_dir) if self.output_dir is not None else Path(trainer.default_root_dir) / "predictions"

    def file_name(self, trainer, batch_idx: int, dataloader_idx: int) -> str:
        name = f"predictions_{batch_idx}" if dataloader_idx == 0 else f"predictions_{dataloader_idx}_{batch_idx}"
        if trainer.world_size > 1:
            name += f"_rank{trainer.global_rank}"
        return f"{name}.npz"

    def setup(self, trainer, pl_module, stage: str) -> None:
        super().setup(trainer, pl_module, stage)
        if stage == "predict":
            self.resolve_dir(trainer).mkdir(parents=True, exist_ok=True)
            self.written = []

    def write_on_batch_end(
        self, trainer, pl_module, prediction, batch_indices, batch, batch_idx: int, dataloader_idx: int
    ) -> None:
        arrays = prediction_arrays(prediction, PREDICTION_NAMES.get(type(pl_module).__name__, "prediction"))
        if batch_indices is not None and len(batch_indices) and "batch_indices" not in arrays:
            arrays["batch_indices"] = np.asarray(list(batch_indices), dtype=np.int64)
        if isinstance(batch, dict):
            for key in self.batch_keys:
                array = _numeric(batch.get(key))
                if array is not None:
                    arrays[f"batch_{key}"] = array
        path = self.resolve_dir(trainer) / self.file_name(trainer, batch_idx, dataloader_idx)
        if path.exists() and not self.overwrite:
            raise FileExistsError(
                f"{path} exists (from an earlier run?); "
                "pass --predictions.overwrite true or another --predictions.output_dir"
            )
        _atomic_savez(path, arrays)
        self.written.append(path)


def _atomic_savez(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez`` to a temp file next to ``path``, renamed into place (the usual permissions)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **arrays)
