"""Stage 1, GraspPoseVAE: the LightningModule that trains
:class:`graspgen.nn.stages.GraspPoseNet` (whole-body grasp poses for an object; the architecture
is described in :mod:`graspgen.nn.stages.grasp_pose`, docs/conventions.md#reference-settings).

It adds training to the net: the losses (:class:`graspgen.nn.losses.GraspPoseLoss`, SAGA's terms:
hand-weighted L1 on the refined and the coarse markers, contact BCEs, annealed KL, and the
signed-distance consistency terms of :mod:`graspgen.geometry.surface`; injected as ``loss``), the
train/val/test steps with the diversity metric ``apd``, ``predict_step`` and the optimiser. Its
constructor is the net's.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from graspgen.metrics import APD
from graspgen.nn.stages.grasp_pose import GraspPoseDecoding, GraspPoseNet, GraspPoseOutput, ObjectContext
from graspgen.stages.base import StageModule

__all__ = [
    "GraspPoseOutput",
    "GraspPoseDecoding",
    "ObjectContext",
    "GraspPoseVAE",
]


class GraspPoseVAE(GraspPoseNet, StageModule):
    """Whole-body grasp poses: :class:`~graspgen.nn.stages.GraspPoseNet` as a LightningModule.

    The constructor and its arguments are the net's (see it, and for the model methods
    ``sample``, ``encode``, ``decode``).

    Trains on ``GraspPoseDataModule`` batches: ``markers (B, 143, 3)``, ``marker_contact (B, 143)``,
    ``object_points``/``object_normals (B, P, 3)``, ``object_contact (B, P)``, ``object_height (B,)``,
    all in the object frame.
    """

    def _build_metrics(self) -> None:  # last in the constructor
        self.metrics = nn.ModuleDict({"val_apd": APD(), "test_apd": APD()})  # sum-reduced (DDP-exact)

    def on_fit_start(self) -> None:
        frame = getattr(getattr(self.trainer, "datamodule", None), "frame", None)
        if frame is not None and frame != self.grasp_frame:
            raise ValueError(
                f"GraspPoseVAE(grasp_frame={self.grasp_frame!r}) is trained on GraspPoseDataModule(frame={frame!r}); "
                "set both to the same frame"
            )

    # ---- losses ---------------------------------------------------------------------------
    def kl_weight(self) -> float:
        """The KL weight at the current epoch (:meth:`graspgen.nn.losses.GraspPoseLoss.kl_weight`)."""
        return self.loss_fn.kl_weight(self.current_epoch)

    def compute_losses(self, batch: dict[str, Tensor], sample_posterior: bool = True) -> dict[str, Tensor]:
        """All loss terms for a ``GraspPoseDataModule`` batch; ``loss`` is their weighted sum."""
        markers = batch["markers"]
        points, normals = batch["object_points"], batch["object_normals"]
        marker_contact = batch["marker_contact"].to(markers.dtype)
        out, mu, logvar = self(
            markers, marker_contact, points, normals, batch["object_height"], sample_posterior,
            batch.get("object_sample_order"),
        )  # fmt: skip
        terms = self.loss_fn(
            out.markers, out.coarse_markers, out.marker_contact_logits, out.object_contact_logits, mu, logvar,
            markers, marker_contact, batch["object_contact"], points, normals, epoch=self.current_epoch,
        ).as_dict()  # fmt: skip
        loss = terms.pop("total")
        return {"loss": loss, **{k: v.detach() for k, v in terms.items()}, "_markers": out.markers.detach()}

    def shared_step(self, batch: dict[str, Tensor], stage: str, batch_idx: int = 0) -> Tensor:
        terms = self.compute_losses(batch, sample_posterior=stage == "train")
        pred = terms.pop("_markers")
        size = batch["markers"].shape[0]
        if stage != "train":
            terms["recon_ade"] = (pred - batch["markers"]).norm(dim=-1).mean()
        self.log_terms(stage, terms, size)
        k = self.hparams.eval_num_samples
        if stage != "train" and k >= 2:
            device = batch["markers"].device
            generator = torch.Generator(device=device).manual_seed(self.hparams.eval_seed * 1_000_003 + batch_idx)
            grasps = self.sample(
                batch["object_points"], batch["object_normals"], batch["object_height"], k, generator,
                batch.get("object_sample_order"),
            )  # fmt: skip
            apd = self.metrics[f"{stage}_apd"]
            apd.update(grasps.markers)
            self.log(f"{stage}/apd", apd, on_step=False, on_epoch=True, batch_size=size)
        return terms["loss"]

    def predict_step(self, batch: dict[str, Tensor], batch_idx: int) -> GraspPoseOutput:
        """One grasp per batch object (``K = 1``) from the prior."""
        return self.sample(
            batch["object_points"], batch["object_normals"], batch["object_height"], 1,
            object_sample_order=batch.get("object_sample_order"),
        )  # fmt: skip

    def configure_optimizers(self):
        hp = self.hparams
        optimizer = torch.optim.Adam(self.trainable_parameters(), lr=hp.lr, weight_decay=hp.weight_decay)
        scheduler = torch.optim.lr_scheduler.MultiStepLR(
            optimizer, milestones=[int(m) for m in hp.lr_milestones], gamma=hp.lr_gamma
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "epoch"}}
