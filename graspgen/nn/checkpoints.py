"""Load a sub-module's weights (e.g. a pretrained ``backbone``) from a Lightning checkpoint."""

from __future__ import annotations

import os

import torch
from torch import Tensor, nn

__all__ = ["load_prefixed_state_dict", "load_backbone"]


def load_prefixed_state_dict(checkpoint_path: str | os.PathLike, prefix: str = "backbone.") -> dict[str, Tensor]:
    """The entries of a checkpoint's ``state_dict`` under ``prefix``, with the prefix removed.

    Loads with ``torch.load(..., weights_only=True)`` (no unpickling of arbitrary objects).

    Raises:
        FileNotFoundError: no such file.
        KeyError: the file has no ``state_dict`` or no key starts with ``prefix``.
    """
    path = os.fspath(checkpoint_path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"checkpoint {path!r} does not exist")
    checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    state = checkpoint.get("state_dict", checkpoint) if isinstance(checkpoint, dict) else None
    if not isinstance(state, dict):
        raise KeyError(f"checkpoint {path!r} holds no state_dict")
    selected = {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}
    if not selected:
        heads = sorted({k.split(".")[0] for k in state})
        raise KeyError(f"checkpoint {path!r} has no keys starting with {prefix!r}; top-level names: {heads}")
    return selected


def load_backbone(module: nn.Module, checkpoint_path: str | os.PathLike, prefix: str = "backbone.", strict: bool = True):
    """Copy the ``prefix`` weights of a checkpoint into ``module``; returns ``load_state_dict``'s
    result (missing / unexpected keys)."""
    return module.load_state_dict(load_prefixed_state_dict(checkpoint_path, prefix), strict=strict)
