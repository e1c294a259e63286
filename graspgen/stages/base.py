"""The base class of the three stages: the injected backbone, the train/val/test steps, optimisers.

A stage is built from parts (``backbone``, ``loss``, ...), each given as a module, as a spec
``{"class_path": ..., "init_args": {...}}`` (what LightningCLI configs and saved checkpoints
hold), or left ``None`` for the reference default. Building and loading backbones lives in
:mod:`graspgen.nn.pretrained`; this module only decides *which* backbone a stage gets:

- ``backbone`` given: that module, and with ``backbone_ckpt`` its weights are loaded strictly;
- only ``backbone_ckpt``: the pretraining run's backbone, rebuilt from the checkpoint's own spec;
- neither: the stage's default.
"""

from __future__ import annotations

import abc
import inspect
import math
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import lightning as L
import torch
from torch import Tensor, nn

from graspgen.nn.pretrained import backbone_from_checkpoint, build_module, load_backbone, record_part_specs

__all__ = ["freeze_module", "StageModule", "LR_SCHEDULES", "cosine_warmup_factor"]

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


class StageModule(L.LightningModule, abc.ABC):
    """Base of the three stages: an injected ``backbone`` (optionally pretrained and frozen),
    ``training_step``/``validation_step``/``test_step`` around one :meth:`shared_step`, and
    optimisers over the trainable parameters only.

    A subclass calls :meth:`save_parts` first in its ``__init__`` (hyper-parameters, with each
    injected part saved as its spec), then :meth:`set_backbone`, and implements
    :meth:`shared_step`.
    """

    backbone: nn.Module
    freeze_backbone: bool = False
    _PARTS: tuple[str, ...] = ("backbone",)  # constructor arguments that are modules

    @classmethod
    def load_from_checkpoint(cls, checkpoint_path, *args, weights_only: bool = True, **kwargs):
        """Lightning's ``load_from_checkpoint`` with ``weights_only=True`` by default: a checkpoint
        is never unpickled (with torch < 2.6, Lightning's own default would unpickle it). Pass
        ``weights_only=False`` only for a file you trust."""
        return super().load_from_checkpoint(checkpoint_path, *args, weights_only=weights_only, **kwargs)

    # ---- construction ---------------------------------------------------------------------
    def save_parts(self, **parts: nn.Module) -> None:
        """``save_hyperparameters`` of the calling ``__init__``, without the checkpoint path (a
        fine-tuned stage already holds the backbone weights and must reload on another machine)
        and with every injected part saved as its spec (:func:`graspgen.nn.pretrained.module_spec`),
        so that ``load_from_checkpoint`` rebuilds the same modules."""
        ignore = ["backbone_ckpt", *self._PARTS]
        self.save_hyperparameters(ignore=ignore, frame=inspect.currentframe().f_back)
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

    @staticmethod
    def check_schedule(lr_schedule: str) -> None:
        if lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}, got {lr_schedule!r}")

    def train(self, mode: bool = True) -> StageModule:  # keep a frozen backbone in eval mode
        super().train(mode)
        if self.freeze_backbone:
            self.backbone.eval()
        return self

    # ---- steps ----------------------------------------------------------------------------
    @abc.abstractmethod
    def shared_step(self, batch: dict[str, Tensor], stage: str, batch_idx: int) -> Tensor:
        """Loss terms and metrics of one batch in ``stage`` (``"train"``, ``"val"``, ``"test"``),
        logged; returns the loss."""

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        return self.shared_step(batch, "train", batch_idx)

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self.shared_step(batch, "val", batch_idx)

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        self.shared_step(batch, "test", batch_idx)

    def log_terms(self, stage: str, terms: Mapping[str, Tensor], batch_size: int) -> None:
        """Log ``{stage}/{name}`` for every term (``loss`` is the one the CLI monitors);
        validation/test values are averaged over DDP processes."""
        on_step = stage == "train"
        for name, value in terms.items():
            self.log(
                f"{stage}/{name}",
                value.detach() if isinstance(value, Tensor) else value,
                on_step=on_step,
                on_epoch=True,
                prog_bar=name == "loss",
                batch_size=batch_size,
                sync_dist=not on_step,
            )

    # ---- optimisation ---------------------------------------------------------------------
    def trainable_parameters(self) -> Iterator[nn.Parameter]:
        """Parameters that receive gradients (all but a frozen backbone's)."""
        return (p for p in self.parameters() if p.requires_grad)

    def optimizer_with_schedule(self, optimizer: torch.optim.Optimizer, schedule: str, warmup_fraction: float = 0.05):
        """What ``configure_optimizers`` returns for ``schedule``: ``"constant"`` (the optimiser
        alone) or ``"cosine"`` (:func:`cosine_warmup_factor` per step over the trainer's
        ``estimated_stepping_batches``, i.e. ``max_steps`` or ``max_epochs`` × batches)."""
        self.check_schedule(schedule)
        if schedule == "constant":
            return optimizer
        total = int(self.trainer.estimated_stepping_batches)
        scheduler = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda step: cosine_warmup_factor(step, total, warmup_fraction)
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}

    def configure_optimizers(self):
        """AdamW over the trainable parameters (``hparams.lr``, ``weight_decay``) with the
        ``lr_schedule`` of the hyper-parameters."""
        params = list(self.trainable_parameters())
        if not params:
            raise ValueError(
                f"{type(self).__name__}(freeze_backbone=True) has nothing to train: the backbone is the whole "
                "network. Use `graspgen test`/`validate` to evaluate it, or unfreeze it."
            )
        hp = self.hparams
        optimizer = torch.optim.AdamW(params, lr=hp.lr, weight_decay=hp.weight_decay)
        return self.optimizer_with_schedule(optimizer, hp.lr_schedule, hp.warmup_fraction)
