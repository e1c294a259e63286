"""Saving and loading whole stage checkpoints (``weights_only=True``, errors that name the file).

A stage checkpoint is what ``graspgen fit`` writes (Lightning's format: ``state_dict`` and
``hyper_parameters``) or what :func:`save_stage_checkpoint` writes (the same two keys, no
optimiser state, plus ``graspgen_stage``: the class name). Both load with
:func:`load_stage_checkpoint`, which never unpickles anything beyond tensors and plain data.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from torch import nn

from graspgen._files import atomic_torch_save

__all__ = ["StageCheckpointError", "save_stage_checkpoint", "load_stage_checkpoint"]


class StageCheckpointError(ValueError):
    """A checkpoint that is not one of the expected stage."""


def save_stage_checkpoint(module: nn.Module, path: str | os.PathLike) -> Path:
    """Write ``module``'s weights and constructor arguments to ``path`` atomically.

    Raises:
        TypeError: ``module`` has no saved hyperparameters (not a graspgen stage / LightningModule
            with ``save_hyperparameters``), so it could not be rebuilt from the file.
    """
    import lightning

    hparams = getattr(module, "hparams", None)
    if hparams is None or not hasattr(module, "load_from_checkpoint"):
        raise TypeError(
            f"cannot save a {type(module).__name__}: only LightningModules that call save_hyperparameters() "
            "(every graspgen stage) can be rebuilt from a checkpoint; save your own stage yourself"
        )
    ckpt = {
        "state_dict": {k: v.detach().cpu() for k, v in module.state_dict().items()},
        "hyper_parameters": dict(hparams),
        "pytorch-lightning_version": lightning.__version__,
        "graspgen_stage": type(module).__name__,
    }
    return atomic_torch_save(ckpt, path)


def load_stage_checkpoint(
    stage_cls: type, path: str | os.PathLike, map_location: str | torch.device = "cpu"
) -> nn.Module:
    """Rebuild a ``stage_cls`` from a checkpoint, in eval mode on ``map_location``.

    Raises:
        FileNotFoundError: no such file.
        StageCheckpointError: not a checkpoint, a checkpoint of another stage (its class name or
            hyperparameters do not fit ``stage_cls``), or weights that do not match.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{stage_cls.__name__} checkpoint not found: {path}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:
        raise StageCheckpointError(f"{path}: not a loadable checkpoint ({type(e).__name__}: {e})") from e
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise StageCheckpointError(f"{path}: not a stage checkpoint (no 'state_dict' key)")
    saved = ckpt.get("graspgen_stage")
    if saved is not None and saved != stage_cls.__name__:
        raise StageCheckpointError(f"{path}: a {saved} checkpoint, expected {stage_cls.__name__}")
    hparams = {k: v for k, v in (ckpt.get("hyper_parameters") or {}).items() if not k.startswith("_")}
    try:
        module = stage_cls(**hparams)
    except (TypeError, ValueError) as e:
        raise StageCheckpointError(
            f"{path}: its hyperparameters do not build a {stage_cls.__name__} ({e}); "
            "is it a checkpoint of another stage?"
        ) from e
    try:
        result = module.load_state_dict(ckpt["state_dict"], strict=False)
    except RuntimeError as e:  # shape mismatches
        raise StageCheckpointError(f"{path}: weights do not fit {stage_cls.__name__}: {e}") from e
    if result.missing_keys or result.unexpected_keys:
        raise StageCheckpointError(
            f"{path}: weights do not match {stage_cls.__name__} (missing {result.missing_keys[:3]}, "
            f"unexpected {result.unexpected_keys[:3]}); is it a checkpoint of another stage?"
        )
    return module.to(map_location).eval()
