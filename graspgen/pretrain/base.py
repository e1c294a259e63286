"""What the three pretraining LightningModules share: optimiser, logging, deterministic eval masks."""

from __future__ import annotations

import abc
import inspect
from collections.abc import Callable, Mapping, Sequence

import torch
from lightning.pytorch import LightningModule
from torch import Tensor, nn

from graspgen.nn.pretrained import build_module, record_part_specs

__all__ = ["PretrainingModule", "random_mask"]


def random_mask(
    shape: tuple[int, ...],
    ratio: float,
    device: torch.device,
    generator: torch.Generator | None = None,
    never: Sequence[int] = (),
) -> Tensor:
    """Bool mask of ``shape (..., L)`` with exactly ``round(ratio·L)`` True entries per row
    (at least 1 when ``ratio > 0``), chosen uniformly at random among the positions not in
    ``never`` (positions that must stay visible)."""
    length = shape[-1]
    if not 0.0 <= ratio < 1.0:
        raise ValueError(f"mask ratio must be in [0, 1), got {ratio}")
    count = 0 if ratio == 0 else max(1, int(round(ratio * length)))
    if count > length - len(set(never)):
        raise ValueError(f"cannot hide {count} of {length} positions with {len(set(never))} never hidden")
    scores = torch.rand(shape, device=device, generator=generator)
    if len(never):
        scores[..., list(never)] = 2.0  # ranked after every random score in [0, 1)
    ranks = scores.argsort(dim=-1).argsort(dim=-1)
    return ranks < count


class PretrainingModule(LightningModule, abc.ABC):
    """Base of the pretraining tasks. Subclasses set ``self.backbone`` and implement
    :meth:`compute_losses` returning ``{"loss": total, <term>: value, ...}``.

    Logged: ``train/<term>`` per step and epoch, ``val/<term>`` and ``test/<term>`` per epoch
    (synchronised across DDP processes), where ``<term>`` includes ``loss``.

    Args:
        lr: AdamW learning rate.
        weight_decay: AdamW weight decay.
        warmup_steps: linear learning-rate warm-up from 0 over this many optimiser steps.
        eval_seed: seed of the masks and noise drawn in validation/test (the same every epoch,
            so ``val/loss`` curves are comparable).
    """

    def __init__(self, lr: float, weight_decay: float, warmup_steps: int, eval_seed: int) -> None:
        super().__init__()
        self.lr = lr
        self.weight_decay = weight_decay
        self.warmup_steps = warmup_steps
        self.eval_seed = eval_seed

    @abc.abstractmethod
    def compute_losses(self, batch: dict[str, Tensor], generator: torch.Generator | None) -> dict[str, Tensor]:
        """The loss terms of one batch: ``{"loss": ..., <term>: ...}`` (scalars)."""

    def _set_backbone(
        self, backbone: nn.Module | Mapping | None, default: Callable[[], nn.Module], **parts: nn.Module
    ) -> None:
        """Build ``self.backbone`` and save every init argument as a hyper-parameter, the backbone
        and the other injected ``parts`` (e.g. ``loss``) as their ``class_path`` / ``init_args``
        spec (never the module objects themselves)."""
        # the hyper-parameters are the arguments of the subclass __init__ that called us
        self.save_hyperparameters(ignore=["backbone", *parts], frame=inspect.currentframe().f_back)
        self.backbone = build_module(backbone, default)
        record_part_specs(self, backbone=self.backbone, **parts)

    def _eval_generator(self, batch_idx: int, device: torch.device) -> torch.Generator:
        generator = torch.Generator(device=device)
        generator.manual_seed(self.eval_seed * 1_000_003 + batch_idx + 1_000 * self.global_rank)
        return generator

    def _log_terms(self, stage: str, terms: dict[str, Tensor], batch_size: int) -> None:
        train = stage == "train"
        for name, value in terms.items():
            self.log(
                f"{stage}/{name}",
                value.detach(),
                on_step=train,
                on_epoch=True,
                prog_bar=name == "loss",
                batch_size=batch_size,
                sync_dist=not train,
            )

    def _batch_size(self, batch: dict[str, Tensor]) -> int:
        return int(next(iter(batch.values())).shape[0])

    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        terms = self.compute_losses(batch, None)
        self._log_terms("train", terms, self._batch_size(batch))
        return terms["loss"]

    def _eval_step(self, stage: str, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        device = next(iter(batch.values())).device
        terms = self.compute_losses(batch, self._eval_generator(batch_idx, device))
        self._log_terms(stage, terms, self._batch_size(batch))
        return terms["loss"]

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        return self._eval_step("val", batch, batch_idx)

    def test_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        return self._eval_step("test", batch, batch_idx)

    def configure_optimizers(self):
        optimizer = torch.optim.AdamW(self.parameters(), lr=self.lr, weight_decay=self.weight_decay)
        if self.warmup_steps <= 0:
            return optimizer
        warmup = self.warmup_steps
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: min(1.0, (step + 1) / warmup))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}


def require_keys(batch: dict[str, Tensor], shapes: dict[str, str], task: str) -> None:
    """Raise a clear KeyError if a batch lacks a key the task needs."""
    missing = [k for k in shapes if k not in batch]
    if missing:
        wanted = ", ".join(f"{k} {shapes[k]}" for k in shapes)
        raise KeyError(f"{task} needs batch keys {wanted}; missing {missing} (got {sorted(batch)})")
