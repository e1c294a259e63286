"""Stage 3, LiftUp: the LightningModule that trains :class:`graspgen.nn.stages.LiftUpNet`
(per-frame 22 body joints → the 143 markers; the model is described in
:mod:`graspgen.nn.stages.liftup`, docs/conventions.md#reference-settings).

It adds training to the net: the weighted point loss, the train/val/test steps with the marker
ADE metrics, ``predict_step`` and the optimiser. Its constructor is the net's.
"""

from __future__ import annotations

from torch import Tensor, nn

from graspgen.metrics import ADE
from graspgen.nn.stages.liftup import LiftUpNet
from graspgen.stages.base import StageModule

__all__ = ["LiftUp"]


class LiftUp(LiftUpNet, StageModule):
    """Joints → markers, frame by frame: :class:`~graspgen.nn.stages.LiftUpNet` as a LightningModule.

    The constructor and its arguments are the net's (see it, and for ``lift``). Trains on
    ``FramesDataModule`` batches (``joints (B, 22, 3)``, ``markers (B, 143, 3)``) or on clip
    batches (``joints (B, T, 22, 3)``, ``markers (B, T, 143, 3)``).

    Loss: the weighted L1 ``Σ_i w_i |m̂_i − m_i|₁ / (3·Σ w)`` the paper's text names ("an L1 loss
    similar to the Generalized Spatial Transformer"), while its equation writes the weighted squared
    error ``1/N Σ_i w_i ‖m_i − m̂_i‖²`` (``loss="mse"``: that error, normalised by ``3·Σ w``; docs/stages.md)
    with the right-hand markers weighted ``right_hand_weight`` (2 in fine-tuning,
    docs/conventions.md#reference-settings). Validation and test also log the
    marker ADE (``ade``, metres) and the right-hand marker ADE (``ade_right_hand``).
    """

    def _build_metrics(self) -> None:  # last in the constructor
        # marker ADE over all markers and over the right hand (sum-reduced: exact over batches/DDP)
        self.metrics = nn.ModuleDict(
            {f"{stage}_{name}": ADE() for stage in ("val", "test") for name in ("ade", "ade_right_hand")}
        )

    # ---- training -------------------------------------------------------------------------
    def compute_losses(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """``{"loss", "weighted_<l1|mse>"}`` for a batch with ``joints`` and ``markers``."""
        pred = self(batch["joints"])
        loss = self.point_loss(pred, batch["markers"], self.marker_weights)
        return {"loss": loss, f"weighted_{self.hparams.loss}": loss.detach(), "_pred": pred}

    def shared_step(self, batch: dict[str, Tensor], stage: str, batch_idx: int = 0) -> Tensor:
        terms = self.compute_losses(batch)
        pred = terms.pop("_pred").detach()
        size = batch["joints"].shape[0]
        self.log_terms(stage, terms, size)
        if stage != "train":
            target = batch["markers"]
            if pred.dim() == 3:  # frames (B, N, 3) → (B, 1, N, 3) for the metric
                pred, target = pred[:, None], target[:, None]
            for name, index in (("ade", slice(None)), ("ade_right_hand", self.right_hand)):
                metric = self.metrics[f"{stage}_{name}"]
                metric.update(pred[:, :, index], target[:, :, index])
                self.log(f"{stage}/{name}", metric, on_step=False, on_epoch=True, batch_size=size)
        return terms["loss"]

    def predict_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        """Markers ``(B, [T,] 143, 3)`` for the batch's canonical-frame ``joints``."""
        return self(batch["joints"])
