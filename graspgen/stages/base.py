"""The base class of the three Lightning stages: the train/val/test steps, logging, optimisers.

:class:`StageModule` is a LightningModule on :class:`graspgen.nn.stages.StageNet`, which holds
what building a stage needs (the injected parts, ``set_backbone``, ``check_part``; see
:mod:`graspgen.nn.stages.base` for which backbone a stage gets) without Lightning. Each stage
subclasses its net first and this class second, e.g. ``GraspPoseVAE(GraspPoseNet, StageModule)``:
the net's constructor builds the modules, and this class's :meth:`StageModule.save_parts` records
them with Lightning's ``save_hyperparameters``.
"""

from __future__ import annotations

import abc
import inspect
from collections.abc import Iterator, Mapping

import lightning as L
import torch
from torch import Tensor, nn

from graspgen.nn.pretrained import record_part_specs
from graspgen.nn.stages.base import LR_SCHEDULES, StageNet, cosine_warmup_factor, freeze_module

__all__ = ["freeze_module", "StageModule", "LR_SCHEDULES", "cosine_warmup_factor"]


class StageModule(L.LightningModule, StageNet, abc.ABC):
    """Base of the three Lightning stages: a :class:`~graspgen.nn.stages.StageNet` (the injected
    ``backbone``, optionally pretrained and frozen) with ``training_step``/``validation_step``/
    ``test_step`` around one :meth:`shared_step`, and optimisers over the trainable parameters only.

    A stage subclasses its net and this class (``class LiftUp(LiftUpNet, StageModule)``); the
    net's ``__init__`` calls :meth:`save_parts` first (here: Lightning's hyper-parameters, with
    each injected part saved as its spec), then ``set_backbone``; the stage implements
    :meth:`shared_step`. Lightning's ``hparams`` is the stage's (it comes before the net's in the
    method resolution order).
    """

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
