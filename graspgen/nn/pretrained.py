"""Building backbones and loading their pretrained weights: the one place of the hand-off.

A pretraining LightningModule (``graspgen.pretrain``) keeps its transferable network in a
``backbone`` attribute, so its checkpoint's ``state_dict`` holds the backbone weights under the
``backbone.`` prefix, and its hyper-parameters hold the backbone as a *spec*
``{"class_path": ..., "init_args": {...}}`` (:func:`module_spec`). A stage either

- gets a backbone module and copies those weights into it with :func:`load_backbone`, or
- rebuilds the pretraining run's backbone from the checkpoint alone with
  :func:`backbone_from_checkpoint` (sizes and settings from the spec, weights from the state),

from the checkpoint *file*, never by importing the pretraining module (docs/architecture.md).
Files are read with ``torch.load(..., weights_only=True)``; a spec may only name a class in
``graspgen.nn`` (:func:`build_module`).

Loading is strict: the checkpoint must hold exactly the backbone's keys with the same shapes, and
the settings it records must agree with the backbone's ``config`` (``residual``,
``center_on_pelvis``, ...: what no weight shape shows), so a checkpoint of the wrong task, of other
sizes or of another marker set fails loudly with a :class:`BackboneCheckpointError` that names
the file and the offending keys.
"""

from __future__ import annotations

import importlib
import os
import pickle
import warnings
from collections.abc import Callable, Mapping

import torch
from torch import Tensor, nn

__all__ = [
    "BACKBONE_PREFIX",
    "BackboneCheckpointError",
    "init_config",
    "module_spec",
    "build_module",
    "record_part_specs",
    "read_backbone_state",
    "saved_backbone_config",
    "saved_backbone_spec",
    "load_backbone",
    "backbone_from_checkpoint",
]

BACKBONE_PREFIX = "backbone."
_LISTED = 8  # key names quoted per category in an error message
_FREE_SETTINGS = frozenset({"dropout"})  # constructor arguments a fine-tune may change
# A checkpoint's hyper-parameters may name a module class; only these packages are trusted.
_TRUSTED_PACKAGES = ("graspgen.nn.",)


class BackboneCheckpointError(ValueError):
    """A pretraining checkpoint does not fit the backbone it should initialise.

    The message names the checkpoint path and the missing, unexpected or mis-shaped keys.
    """


def init_config(local_vars: dict) -> dict:
    """A module's constructor arguments (its ``config``), from ``locals()`` at the top of its
    ``__init__``; :func:`module_spec` saves them so that checkpoints rebuild the same module."""
    return {k: v for k, v in local_vars.items() if k not in ("self", "__class__")}


def module_spec(module: nn.Module) -> dict | None:
    """``{"class_path", "init_args"}`` of a module with a ``config`` dict (None otherwise): what a
    LightningModule saves in its hyper-parameters for an injected part.

    >>> from graspgen.nn.losses import InfillingLoss
    >>> module_spec(InfillingLoss(zeta=0.0))["class_path"]
    'graspgen.nn.losses.InfillingLoss'
    """
    config = getattr(module, "config", None)
    if not isinstance(config, Mapping):
        return None
    cls = type(module)
    return {"class_path": f"{cls.__module__}.{cls.__qualname__}", "init_args": dict(config)}


def record_part_specs(owner: nn.Module, **parts: nn.Module) -> None:
    """Save each injected part as its spec in ``owner.hparams`` (a LightningModule's
    hyper-parameters), so that ``load_from_checkpoint`` rebuilds the same modules; a part without
    a ``config`` cannot be saved so and gets a warning that says how to load such checkpoints."""
    for name, part in parts.items():
        spec = module_spec(part)
        if spec is not None:
            owner.hparams[name] = spec
            continue
        cls = type(owner).__name__
        warnings.warn(
            f"{cls}: the {name} {type(part).__name__} has no `config` dict, so checkpoints of this module "
            f"cannot rebuild it; load them with `{cls}.load_from_checkpoint(path, {name}=<the same module>)`, "
            "or give the module a `config` of its constructor arguments",
            stacklevel=3,
        )


def build_module(module: nn.Module | Mapping | None, default: Callable[[], nn.Module]) -> nn.Module:
    """The part a LightningModule was given: a module as is, ``None`` → ``default()``, or a spec
    dict ``{"class_path": ..., "init_args": {...}}`` (what :func:`module_spec` saved, so
    ``load_from_checkpoint`` rebuilds the same sizes). A spec may only name a class in
    ``graspgen.nn``: checkpoints are data, never a way to run other code.

    Raises:
        ValueError: the spec names a class outside ``graspgen.nn`` or not an ``nn.Module``.
        TypeError: ``module`` is none of the three.
    """
    if module is None:
        return default()
    if isinstance(module, nn.Module):
        return module
    if isinstance(module, Mapping) and "class_path" in module:
        path = str(module["class_path"])
        if not path.startswith(_TRUSTED_PACKAGES):
            raise ValueError(f"class_path {path!r} is not in {_TRUSTED_PACKAGES}")
        module_name, _, name = path.rpartition(".")
        cls = getattr(importlib.import_module(module_name), name, None)
        if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
            raise ValueError(f"class_path {path!r} is not an nn.Module class")
        return cls(**dict(module.get("init_args") or {}))
    raise TypeError(f"expected an nn.Module, a class_path dict or None, got {type(module).__name__}")


def _quote(keys: list[str]) -> str:
    shown = ", ".join(keys[:_LISTED])
    return shown + (f", ... ({len(keys) - _LISTED} more)" if len(keys) > _LISTED else "")


def _read_checkpoint(path: str) -> Mapping:
    if not os.path.isfile(path):
        raise FileNotFoundError(f"backbone checkpoint not found: {path}")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError) as error:
        raise BackboneCheckpointError(
            f"cannot read backbone checkpoint {path} with torch.load(weights_only=True): {error}"
        ) from error
    if not isinstance(checkpoint, Mapping):
        raise BackboneCheckpointError(
            f"backbone checkpoint {path} holds a {type(checkpoint).__name__}, expected a state dict "
            "or a Lightning checkpoint with a 'state_dict' entry"
        )
    return checkpoint


def _prefixed(checkpoint: Mapping, path: str, prefix: str) -> dict[str, Tensor]:
    state = checkpoint["state_dict"] if isinstance(checkpoint.get("state_dict"), Mapping) else checkpoint
    found = {k[len(prefix) :]: v for k, v in state.items() if isinstance(k, str) and k.startswith(prefix)}
    if not found:
        raise BackboneCheckpointError(
            f"backbone checkpoint {path} has no '{prefix}*' keys "
            f"(it has e.g. {_quote(sorted(map(str, state))[:_LISTED])}); "
            "pass the checkpoint of the matching graspgen.pretrain task"
        )
    return found


def read_backbone_state(path: str | os.PathLike, prefix: str = BACKBONE_PREFIX) -> dict[str, Tensor]:
    """Read the ``prefix``-ed tensors of a checkpoint, with the prefix removed.

    Accepts a Lightning checkpoint (``{"state_dict": {...}, ...}``) or a plain state dict.
    Loads with ``torch.load(..., weights_only=True)``: nothing but tensors and plain containers
    is unpickled.

    Args:
        path: checkpoint file.
        prefix: key prefix of the backbone (``"backbone."``).

    Returns:
        ``{name: tensor}`` with ``prefix`` stripped.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        BackboneCheckpointError: the file cannot be read safely or holds no ``prefix`` keys.
    """
    path = os.fspath(path)
    return _prefixed(_read_checkpoint(path), path, prefix)


def saved_backbone_config(checkpoint: Mapping) -> dict | None:
    """The backbone's constructor arguments a ``graspgen.pretrain`` checkpoint saved
    (``hyper_parameters["backbone"]["init_args"]``), or None."""
    hparams = checkpoint.get("hyper_parameters")
    backbone = hparams.get("backbone") if isinstance(hparams, Mapping) else None
    init_args = backbone.get("init_args") if isinstance(backbone, Mapping) else None
    return dict(init_args) if isinstance(init_args, Mapping) else None


def load_backbone(backbone: nn.Module, path: str | os.PathLike, prefix: str = BACKBONE_PREFIX) -> None:
    """Copy the ``prefix``-ed weights of checkpoint ``path`` into ``backbone``, strictly.

    Every parameter and persistent buffer of ``backbone`` must be in the checkpoint with the same
    shape, and the checkpoint must hold no other ``prefix`` keys. When the checkpoint records the
    backbone's constructor arguments (pretraining checkpoints do) and the backbone has a
    ``config`` dict, the settings that no weight shape reveals must agree too (e.g.
    ``residual``, ``center_on_pelvis``); only ``dropout`` may differ.

    Args:
        backbone: the module to initialise (in place).
        path: pretraining checkpoint (see :func:`read_backbone_state`).
        prefix: key prefix (``"backbone."``).

    Raises:
        FileNotFoundError: no such file.
        BackboneCheckpointError: missing / unexpected / mis-shaped keys or disagreeing settings
            (all named, with the path).
    """
    path = os.fspath(path)
    checkpoint = _read_checkpoint(path)
    state = _prefixed(checkpoint, path, prefix)
    expected = backbone.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    mismatched = sorted(
        f"{k} (checkpoint {tuple(state[k].shape)}, model {tuple(expected[k].shape)})"
        for k in set(state) & set(expected)
        if tuple(state[k].shape) != tuple(expected[k].shape)
    )
    saved = saved_backbone_config(checkpoint)
    ours = getattr(backbone, "config", None)
    settings = []
    if saved is not None and isinstance(ours, Mapping):
        settings = sorted(
            f"{k} (checkpoint {saved[k]!r}, model {ours[k]!r})"
            for k in set(saved) & set(ours) - _FREE_SETTINGS
            if _normalised(saved[k]) != _normalised(ours[k])
        )
    if missing or unexpected or mismatched or settings:
        parts = []
        if missing:
            parts.append(f"missing keys: {_quote([prefix + k for k in missing])}")
        if unexpected:
            parts.append(f"unexpected keys: {_quote([prefix + k for k in unexpected])}")
        if mismatched:
            parts.append(f"shape mismatches: {_quote([prefix + k for k in mismatched])}")
        if settings:
            parts.append(f"setting mismatches: {_quote(settings)}")
        raise BackboneCheckpointError(
            f"backbone checkpoint {path} does not fit {type(backbone).__name__}: "
            + "; ".join(parts)
            + ". Build the stage with the same backbone sizes and settings as the pretraining run."
        )
    backbone.load_state_dict(state, strict=True)


def _normalised(value):
    return list(value) if isinstance(value, tuple) else value


def saved_backbone_spec(checkpoint: Mapping) -> dict | None:
    """The ``{"class_path", "init_args"}`` spec of the backbone a checkpoint saved, or None."""
    hparams = checkpoint.get("hyper_parameters")
    spec = hparams.get("backbone") if isinstance(hparams, Mapping) else None
    return dict(spec) if isinstance(spec, Mapping) and "class_path" in spec else None


def backbone_from_checkpoint(
    path: str | os.PathLike, prefix: str = BACKBONE_PREFIX, expected: type | None = None, **overrides
) -> nn.Module:
    """Rebuild the backbone a pretraining checkpoint was trained with and load its weights.

    The class and constructor arguments come from the checkpoint's hyper-parameters (the spec
    every ``graspgen.pretrain`` task saves), so a stage fine-tuned from ``path`` needs no sizes
    repeated. ``overrides`` change constructor arguments that no weight depends on (``dropout``).
    ``expected`` (a class) refuses the checkpoint of another task before anything is built.

    Raises:
        FileNotFoundError: no such file.
        BackboneCheckpointError: the checkpoint records no backbone spec (e.g. a plain state
            dict: build the backbone yourself and use :func:`load_backbone`), a backbone that is not
            an ``expected``, an override of a setting other than ``dropout``, or weights that do
            not fit.
    """
    path = os.fspath(path)
    spec = saved_backbone_spec(_read_checkpoint(path))
    if spec is None:
        raise BackboneCheckpointError(
            f"backbone checkpoint {path} records no backbone class (hyper_parameters['backbone']); "
            "pass the backbone module yourself (its weights are then loaded strictly)"
        )
    fixed = sorted(set(overrides) - _FREE_SETTINGS)
    if fixed:
        raise BackboneCheckpointError(
            f"backbone checkpoint {path}: only {sorted(_FREE_SETTINGS)} may be overridden, got {fixed}"
        )
    spec["init_args"] = {**dict(spec.get("init_args") or {}), **overrides}
    try:
        backbone = build_module(spec, default=lambda: None)
    except (TypeError, ValueError) as error:
        raise BackboneCheckpointError(f"backbone checkpoint {path}: cannot rebuild its backbone: {error}") from error
    if expected is not None and not isinstance(backbone, expected):
        raise BackboneCheckpointError(
            f"backbone checkpoint {path} holds a {type(backbone).__name__} ({spec['class_path']}), expected a "
            f"{expected.__name__}: pass the checkpoint of the matching graspgen.pretrain task"
        )
    load_backbone(backbone, path, prefix)
    return backbone
