"""The base class the three stages share, and loading of their pretrained backbones.

The loader itself lives in :mod:`graspgen.nn.checkpoints` (strict, ``weights_only=True``, errors
that name the file and keys); it is re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping

import lightning as L
import torch
from torch import Tensor, nn

from graspgen.nn.checkpoints import (
    BACKBONE_PREFIX,
    BackboneCheckpointError,
    load_backbone,
    read_backbone_state,
    saved_backbone_config,
)

__all__ = [
    "BACKBONE_PREFIX",
    "BackboneCheckpointError",
    "read_backbone_state",
    "saved_backbone_config",
    "load_backbone",
    "freeze_module",
    "StageModule",
    "LR_SCHEDULES",
    "cosine_warmup_factor",
]

LR_SCHEDULES = ("constant", "cosine")


def cosine_warmup_factor(step: int, total_steps: int, warmup_fraction: float = 0.05) -> float:
    """The learning-rate factor at optimiser ``step``: a linear warm-up over the first
    ``warmup_fraction`` of ``total_steps``, then a cosine decay to 0 at ``total_steps``."""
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


class StageModule(L.LightningModule):
    """Base of the three stages: a ``backbone`` attribute, optional pretrained loading/freezing,
    and optimisers over the trainable parameters only.

    Subclasses build ``self.backbone`` and then call :meth:`setup_backbone`.
    """

    backbone: nn.Module
    freeze_backbone: bool = False

    def setup_backbone(self, backbone_ckpt: str | None, freeze_backbone: bool) -> None:
        """Load ``backbone_ckpt`` (if given) into ``self.backbone`` and freeze it if asked.

        The checkpoint path is deliberately not a saved hyperparameter: a fine-tuned stage
        checkpoint already holds the backbone weights and must reload on another machine.
        """
        if backbone_ckpt is not None:
            load_backbone(self.backbone, backbone_ckpt)
        self.freeze_backbone = bool(freeze_backbone)
        if self.freeze_backbone:
            freeze_module(self.backbone)

    def train(self, mode: bool = True) -> StageModule:  # keep a frozen backbone in eval mode
        super().train(mode)
        if self.freeze_backbone:
            self.backbone.eval()
        return self

    def trainable_parameters(self) -> Iterator[nn.Parameter]:
        """Parameters that receive gradients (all but a frozen backbone's)."""
        return (p for p in self.parameters() if p.requires_grad)

    def optimizer_with_schedule(self, optimizer: torch.optim.Optimizer, schedule: str, warmup_fraction: float = 0.05):
        """What ``configure_optimizers`` returns for ``schedule``: ``"constant"`` (the optimiser
        alone) or ``"cosine"`` (:func:`cosine_warmup_factor` per step over the trainer's
        ``estimated_stepping_batches``, i.e. ``max_steps`` or ``max_epochs`` × batches)."""
        if schedule not in LR_SCHEDULES:
            raise ValueError(f"lr_schedule must be one of {LR_SCHEDULES}, got {schedule!r}")
        if schedule == "constant":
            return optimizer
        total = int(self.trainer.estimated_stepping_batches)
        scheduler = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda step: cosine_warmup_factor(step, total, warmup_fraction)
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}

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
