"""The base class the three stages share, and loading of their pretrained backbones.

The loader itself lives in :mod:`graspgen.nn.checkpoints` (strict, ``weights_only=True``, errors
that name the file and keys); it is re-exported here.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import lightning as L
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
]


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
