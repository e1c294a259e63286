"""Saving stage checkpoints and loading them into the networks, without Lightning (``weights_only=True``).

A stage checkpoint is what ``graspgen fit`` writes (Lightning's format: ``state_dict`` and
``hyper_parameters``) or what :func:`graspgen.stages.save_stage_checkpoint` writes (the same two
keys, no optimiser state, plus ``graspgen_stage``: the stage's class name, ``"GraspPoseVAE"``,
``"TemporalInfilling"`` or ``"LiftUp"``). A stage and its net have the same constructor and the
same weights, so :func:`load_stage_net` rebuilds the net of either file;
:func:`graspgen.stages.load_stage_checkpoint` rebuilds the LightningModule.
:func:`save_stage_checkpoint` writes the file of a stage or of a net.
"""

from __future__ import annotations

import importlib.metadata
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from graspgen._files import atomic_torch_save
from graspgen.nn.stages.base import StageNet
from graspgen.nn.stages.grasp_pose import GraspPoseNet
from graspgen.nn.stages.infilling import InfillingNet
from graspgen.nn.stages.liftup import LiftUpNet

__all__ = [
    "StageCheckpointError",
    "STAGE_NETS",
    "lightning_version",
    "load_stage_net",
    "read_stage_checkpoint",
    "rebuild_stage",
    "save_stage_checkpoint",
    "stage_class_path",
]


class StageCheckpointError(ValueError):
    """A checkpoint that is not one of the expected stage."""


#: The stage names a checkpoint records (``graspgen_stage``) → the net they load into.
STAGE_NETS: Mapping[str, type] = {
    net.STAGE_CLASS.rpartition(".")[2]: net for net in (GraspPoseNet, InfillingNet, LiftUpNet)
}


def stage_class_path(module: nn.Module) -> str:
    """The import path of the class a checkpoint of ``module`` records: its own, except that a
    plain net records its stage's (``GraspPoseNet`` → ``graspgen.stages.grasp_pose.GraspPoseVAE``),
    so that a net and its stage write the same file."""
    cls = type(module)
    if cls in STAGE_NETS.values():
        return cls.STAGE_CLASS
    return f"{cls.__module__}.{cls.__qualname__}"


def lightning_version() -> str | None:
    """The installed Lightning's version, read without importing it (None if not installed)."""
    module = sys.modules.get("lightning")
    if module is not None:
        return module.__version__
    try:
        return importlib.metadata.version("lightning")
    except importlib.metadata.PackageNotFoundError:
        return None


def save_stage_checkpoint(module: nn.Module, path: str | os.PathLike) -> Path:
    """Write ``module``'s weights and constructor arguments to ``path`` atomically.

    ``module`` is a stage (a LightningModule with saved hyperparameters) or a stage's net; a net's
    file names its stage (``graspgen_stage``): the same file the stage writes.

    Raises:
        TypeError: ``module`` has no saved hyperparameters (not a graspgen stage or net, nor a
            LightningModule with ``save_hyperparameters``), so it could not be rebuilt from the file.
    """
    hparams = getattr(module, "hparams", None)
    if hparams is None or not (hasattr(module, "load_from_checkpoint") or isinstance(module, StageNet)):
        raise TypeError(
            f"cannot save a {type(module).__name__}: only graspgen stages and their nets, and LightningModules "
            "that call save_hyperparameters(), can be rebuilt from a checkpoint; save your own stage yourself"
        )
    ckpt = {
        "state_dict": {k: v.detach().cpu() for k, v in module.state_dict().items()},
        "hyper_parameters": dict(hparams),
        "graspgen_stage": stage_class_path(module).rpartition(".")[2],
    }
    version = lightning_version()
    if version is not None:  # what Lightning's load_from_checkpoint reads
        ckpt["pytorch-lightning_version"] = version
    return atomic_torch_save(ckpt, path)


def _stage_name(cls: type) -> str:
    return cls.STAGE_CLASS.rpartition(".")[2] if cls in STAGE_NETS.values() else cls.__name__


def read_stage_checkpoint(path: str | os.PathLike, name: str, map_location: Any = "cpu") -> dict:
    """The checkpoint dict at ``path`` (``torch.load(..., weights_only=True)``); ``name`` (the
    expected stage) words the errors.

    Raises:
        FileNotFoundError: no such file.
        StageCheckpointError: not a checkpoint, or one without a ``state_dict``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{name} checkpoint not found: {path}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:
        raise StageCheckpointError(f"{path}: not a loadable checkpoint ({type(e).__name__}: {e})") from e
    if not isinstance(ckpt, dict) or "state_dict" not in ckpt:
        raise StageCheckpointError(f"{path}: not a stage checkpoint (no 'state_dict' key)")
    return ckpt


def rebuild_stage(cls: type, name: str, path: str | os.PathLike, ckpt: Mapping, map_location: Any = "cpu") -> nn.Module:
    """A ``cls`` built from ``ckpt``'s hyperparameters with its weights loaded strictly, in eval
    mode on ``map_location``; ``name`` is the stage name the errors use.

    Raises:
        StageCheckpointError: the hyperparameters or the weights do not fit ``cls``.
    """
    path = Path(path)
    hparams = {k: v for k, v in (ckpt.get("hyper_parameters") or {}).items() if not k.startswith("_")}
    try:
        module = cls(**hparams)
    except (TypeError, ValueError) as e:
        raise StageCheckpointError(
            f"{path}: its hyperparameters do not build a {name} ({e}); is it a checkpoint of another stage?"
        ) from e
    try:
        result = module.load_state_dict(ckpt["state_dict"], strict=False)
    except RuntimeError as e:  # shape mismatches
        raise StageCheckpointError(f"{path}: weights do not fit {name}: {e}") from e
    if result.missing_keys or result.unexpected_keys:
        raise StageCheckpointError(
            f"{path}: weights do not match {name} (missing {result.missing_keys[:3]}, "
            f"unexpected {result.unexpected_keys[:3]}); is it a checkpoint of another stage?"
        )
    return module.to(map_location).eval()


def load_stage_net(
    path: str | os.PathLike, map_location: str | torch.device = "cpu", expected: type | str | None = None
) -> nn.Module:
    """Rebuild the net of a stage checkpoint (:class:`~graspgen.nn.stages.GraspPoseNet`,
    :class:`~graspgen.nn.stages.InfillingNet` or :class:`~graspgen.nn.stages.LiftUpNet`), in eval
    mode on ``map_location``, without importing Lightning.

    Args:
        path: a checkpoint of ``graspgen fit`` or of :func:`graspgen.stages.save_stage_checkpoint`.
        expected: the stage the file must hold: a net class or its stage's name
            (``"GraspPoseVAE"``, ``"TemporalInfilling"``, ``"LiftUp"``). Needed for the checkpoints
            of ``graspgen fit``, which do not record their stage; optional otherwise.

    Raises:
        FileNotFoundError: no such file.
        StageCheckpointError: not a checkpoint, a checkpoint of another stage (its class name or
            hyperparameters do not fit ``expected``), weights that do not match, or a checkpoint
            that does not say which stage it holds and no ``expected``.
    """
    if expected is None:
        wanted = None
    elif isinstance(expected, str):
        if expected not in STAGE_NETS:
            raise ValueError(f"expected must be one of {tuple(STAGE_NETS)} or a net class, got {expected!r}")
        wanted = expected
    elif expected in STAGE_NETS.values():
        wanted = _stage_name(expected)
    else:
        raise ValueError(f"expected must be one of {tuple(STAGE_NETS)} or a net class, got {expected!r}")
    ckpt = read_stage_checkpoint(path, wanted or "stage", map_location)
    saved = ckpt.get("graspgen_stage")
    if saved is not None and wanted is not None and saved != wanted:
        raise StageCheckpointError(f"{path}: a {saved} checkpoint, expected {wanted}")
    name = wanted or saved
    if name is None:
        raise StageCheckpointError(
            f"{path}: the checkpoint does not say which stage it holds (a `graspgen fit` checkpoint); "
            f"pass expected= one of {', '.join(STAGE_NETS)}"
        )
    if name not in STAGE_NETS:
        raise StageCheckpointError(
            f"{path}: a {name} checkpoint, not one of {', '.join(STAGE_NETS)}; load it with its own class"
        )
    return rebuild_stage(STAGE_NETS[name], name, path, ckpt, map_location)
