"""Saving and loading whole stage checkpoints (``weights_only=True``, errors that name the file).

A stage checkpoint is what ``graspgen fit`` writes (Lightning's format: ``state_dict`` and
``hyper_parameters``) or what :func:`save_stage_checkpoint` writes (the same two keys, no
optimiser state, plus ``graspgen_stage``: the stage's class name). Both load with
:func:`load_stage_checkpoint` into a LightningModule and with
:func:`graspgen.nn.stages.load_stage_net` into the stage's net (no Lightning); neither unpickles
anything beyond tensors and plain data. :func:`save_stage_checkpoint` (which also saves a net) and
:class:`StageCheckpointError` live in :mod:`graspgen.nn.stages.checkpoints` and are re-exported here.
"""

from __future__ import annotations

import os

import torch
from torch import nn

from graspgen.nn.stages.checkpoints import (
    StageCheckpointError,
    read_stage_checkpoint,
    rebuild_stage,
    save_stage_checkpoint,
)

__all__ = ["StageCheckpointError", "save_stage_checkpoint", "load_stage_checkpoint"]


def load_stage_checkpoint(
    stage_cls: type, path: str | os.PathLike, map_location: str | torch.device = "cpu"
) -> nn.Module:
    """Rebuild a ``stage_cls`` from a checkpoint, in eval mode on ``map_location``.

    Raises:
        FileNotFoundError: no such file.
        StageCheckpointError: not a checkpoint, a checkpoint of another stage (its class name or
            hyperparameters do not fit ``stage_cls``), or weights that do not match.
    """
    ckpt = read_stage_checkpoint(path, stage_cls.__name__, map_location)
    saved = ckpt.get("graspgen_stage")
    if saved is not None and saved != stage_cls.__name__:
        raise StageCheckpointError(f"{path}: a {saved} checkpoint, expected {stage_cls.__name__}")
    return rebuild_stage(stage_cls, stage_cls.__name__, path, ckpt, map_location)
