"""The base class of the three stage networks: construction from injected parts, no Lightning.

A stage is built from parts (``backbone``, ``loss``, ...), each given as a module, as a spec
``{"class_path": ..., "init_args": {...}}`` (what LightningCLI configs and saved checkpoints
hold), or left ``None`` for the reference default. Building and loading backbones lives in
:mod:`graspgen.nn.pretrained`; this module only decides *which* backbone a stage gets:

- ``backbone`` given: that module, and with ``backbone_ckpt`` its weights are loaded strictly;
- only ``backbone_ckpt``: the pretraining run's backbone, rebuilt from the checkpoint's own spec;
- neither: the stage's default.

:class:`StageNet` is what generation needs (:func:`graspgen.nn.stages.load_stage_net` rebuilds
one from a checkpoint without importing Lightning); the LightningModules of
:mod:`graspgen.stages` subclass the nets and add training (``graspgen.stages.base.StageModule``).
"""

from __future__ import annotations

import inspect
import math
import types
from collections.abc import Callable, Mapping
from typing import Any

from torch import nn

from graspgen.nn.pretrained import backbone_from_checkpoint, build_module, load_backbone, record_part_specs

__all__ = ["HParams", "StageNet", "LR_SCHEDULES", "cosine_warmup_factor", "freeze_module", "init_arguments"]

LR_SCHEDULES = ("constant", "cosine")


def cosine_warmup_factor(step: int, total_steps: int, warmup_fraction: float = 0.05) -> float:
    """The learning-rate factor at optimiser ``step``: a linear warm-up over the first
    ``warmup_fraction`` of ``total_steps``, then a cosine decay to 0 at ``total_steps``.

    >>> [round(cosine_warmup_factor(s, total_steps=10, warmup_fraction=0.2), 3) for s in (0, 1, 2, 6, 10)]
    [0.5, 1.0, 1.0, 0.5, 0.0]
    """
    warmup = max(1, int(round(warmup_fraction * total_steps)))
    if step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total_steps - warmup))
    return 0.5 * (1.0 + math.cos(math.pi * progress))


def freeze_module(module: nn.Module) -> None:
    """Stop gradients into ``module`` and put it in eval mode (no dropout)."""
    for p in module.parameters():
        p.requires_grad_(False)
    module.eval()


class HParams(dict):
    """A dict whose keys read as attributes (``hparams.lr``), like Lightning's ``AttributeDict``.

    >>> hp = HParams(lr=0.1)
    >>> hp.lr, hp["lr"]
    (0.1, 0.1)
    """

    def __getattr__(self, key: str) -> Any:
        try:
            return self[key]
        except KeyError as e:
            raise AttributeError(f"no hyperparameter {key!r}") from e

    def __setattr__(self, key: str, value: Any) -> None:
        self[key] = value

    def __delattr__(self, key: str) -> None:
        del self[key]


def _frame_init_arguments(frame: types.FrameType, obj: object) -> dict[str, Any] | None:
    """The arguments of ``obj``'s ``__init__`` running in ``frame`` (as its locals hold them now),
    or None when ``frame`` is not such a call (a class's ``__init__`` that uses ``super()`` has
    ``__class__`` among its locals)."""
    if frame.f_code.co_name != "__init__":
        return None
    local_vars = frame.f_locals
    cls = local_vars.get("__class__")
    if not isinstance(cls, type):
        return None
    params = list(inspect.signature(cls.__init__).parameters.values())
    if not params or local_vars.get(params[0].name) is not obj:
        return None
    args: dict[str, Any] = {}
    for p in params[1:]:
        if p.kind is inspect.Parameter.VAR_POSITIONAL:
            continue
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            args.update(local_vars.get(p.name) or {})
        elif p.name in local_vars:
            args[p.name] = local_vars[p.name]
    return args


def init_arguments(obj: object, frame: types.FrameType | None) -> dict[str, Any]:
    """The constructor arguments of ``obj``, collected from the ``__init__`` calls of ``obj`` on
    the stack from ``frame`` outwards, the way Lightning's ``save_hyperparameters`` collects them:
    frames before the first such call are skipped, and a subclass's arguments override its base
    class's."""
    found = []
    while frame is not None:
        args = _frame_init_arguments(frame, obj)
        if args is None:
            if found:
                break
        else:
            found.append(args)
        frame = frame.f_back
    merged: dict[str, Any] = {}
    for args in found:  # innermost (base class) first, so the most derived call wins
        merged.update(args)
    return merged


class StageNet(nn.Module):
    """Base of the three stage networks: an injected ``backbone`` (optionally pretrained and
    frozen) and the constructor arguments as :attr:`hparams`.

    A subclass calls :meth:`save_parts` first in its ``__init__`` (hyper-parameters, with each
    injected part saved as its spec), then :meth:`set_backbone`. The Lightning stages
    (:mod:`graspgen.stages`) subclass the nets; there Lightning's ``hparams`` and
    ``save_hyperparameters`` take the place of this class's.
    """

    backbone: nn.Module
    freeze_backbone: bool = False
    _PARTS: tuple[str, ...] = ("backbone",)  # constructor arguments that are modules

    @property
    def hparams(self) -> HParams:
        """The constructor arguments (parts as their specs), what a checkpoint saves to rebuild
        this net."""
        if "_hparams" not in self.__dict__:
            self.__dict__["_hparams"] = HParams()
        return self.__dict__["_hparams"]

    # ---- construction ---------------------------------------------------------------------
    def save_parts(self, **parts: nn.Module) -> None:
        """Record the calling ``__init__``'s arguments as :attr:`hparams`, without the checkpoint
        path (a fine-tuned stage already holds the backbone weights and must reload on another
        machine) and with every injected part saved as its spec
        (:func:`graspgen.nn.pretrained.module_spec`), so that a checkpoint rebuilds the same modules."""
        ignore = {"backbone_ckpt", *self._PARTS}
        args = init_arguments(self, inspect.currentframe().f_back)
        self.__dict__["_hparams"] = HParams({k: v for k, v in args.items() if k not in ignore})
        record_part_specs(self, **parts)

    def set_backbone(
        self,
        backbone: nn.Module | Mapping | None,
        default: Callable[[], nn.Module],
        backbone_ckpt: str | None,
        freeze_backbone: bool,
        expected: type | None = None,
        **overrides: Any,
    ) -> nn.Module:
        """Set ``self.backbone`` (see the module docstring for which one) and freeze it if asked;
        its spec is saved as the ``backbone`` hyper-parameter. A backbone rebuilt from
        ``backbone_ckpt`` alone must be an ``expected`` (the default's class) and gets the
        ``overrides`` (settings no weight depends on, e.g. ``dropout``).

        Raises:
            graspgen.nn.pretrained.BackboneCheckpointError: the checkpoint does not fit.
        """
        if backbone is None and backbone_ckpt is not None:
            self.backbone = backbone_from_checkpoint(backbone_ckpt, expected=expected, **overrides)
        else:
            self.backbone = build_module(backbone, default)
            if backbone_ckpt is not None:
                load_backbone(self.backbone, backbone_ckpt)
        record_part_specs(self, backbone=self.backbone)
        self.freeze_backbone = bool(freeze_backbone)
        if self.freeze_backbone:
            freeze_module(self.backbone)
        return self.backbone

    def check_part(self, name: str, part: nn.Module, **expected: Any) -> None:
        """Raise a clear error if ``part``'s ``config`` (when it has one) disagrees with what this
        stage needs, e.g. ``check_part("backbone", b, num_tokens=23)``."""
        config = getattr(part, "config", None)
        if not isinstance(config, Mapping):
            return
        # a key the config lacks is not checked: a user's own module may name its settings otherwise
        wrong = [f"{k}={config[k]!r} (needs {v!r})" for k, v in expected.items() if k in config and config[k] != v]
        if wrong:
            raise ValueError(f"{type(self).__name__}: the {name} {type(part).__name__} has " + ", ".join(wrong))

    def _build_metrics(self) -> None:
        """Called last in the constructor: the Lightning stage builds its evaluation metrics
        (torchmetrics, as ``self.metrics``) here. A net only generates, so it has none and never
        imports torchmetrics; metrics hold no weights, so a net and its stage have the same
        ``state_dict``."""

    @staticmethod
    def check_schedule(lr_schedule: str) -> None:
        if lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}, got {lr_schedule!r}")

    def train(self, mode: bool = True) -> StageNet:  # keep a frozen backbone in eval mode
        super().train(mode)
        if self.freeze_backbone:
            self.backbone.eval()
        return self
