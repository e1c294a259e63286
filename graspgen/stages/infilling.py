"""Stage 2, TemporalInfilling: the LightningModule that trains
:class:`graspgen.nn.stages.InfillingNet` (a start pose and a grasp pose → a 61-frame motion; the
model is described in :mod:`graspgen.nn.stages.infilling`, docs/conventions.md#reference-settings).

It adds training to the net: the loss (:class:`graspgen.nn.losses.InfillingLoss`), the
train/val/test steps with their metrics (ADE, foot skating, PSKL, each also of the linear
interpolation), ``predict_step`` and the optimiser. Its constructor is the net's.
"""

from __future__ import annotations

from torch import Tensor, nn

from graspgen.body.joints import FOOT_JOINTS, NUM_JOINTS
from graspgen.geometry.frames import from_pelvis_tokens, to_pelvis_tokens
from graspgen.metrics import ADE, PSKL, FootSkating
from graspgen.metrics import functional as MF
from graspgen.nn.stages.infilling import InfillingNet
from graspgen.stages.base import StageModule

__all__ = ["TemporalInfilling"]


class TemporalInfilling(InfillingNet, StageModule):
    """Start and end poses → a motion: :class:`~graspgen.nn.stages.InfillingNet` as a LightningModule.

    The constructor and its arguments are the net's (see it, and for ``infill``).

    Trains on ``GraspMotionDataModule`` batches (``joints (B, T, 22, 3)`` canonical, ``tokens``,
    ``start_joints``, ``end_joints``, ``foot_contact``) or on ``MotionClipsDataModule`` batches
    (the start and end poses are then the clip's first and last frames).

    Loss (:class:`graspgen.nn.losses.InfillingLoss`): ``α·recon + β·vel + γ·accel + δ·pelvis +
    ζ·foot`` on the pelvis-token clips, differences along time, pelvis token ×5 and leg joints ×2
    in the weighted terms. Validation and test also log the joint ADE of the model (``ade``) and
    of the linear interpolation it starts from (``ade_linear``), in metres.
    """

    def _build_metrics(self) -> None:  # last in the constructor
        # Evaluation metrics (graspgen.metrics, sum-reduced: exact over batches and DDP processes);
        # every metric of the model is computed for the linear interpolation in the same run.
        metrics = {}
        for stage in ("val", "test"):
            for source in ("", "_linear"):
                metrics[f"{stage}_ade{source}"] = ADE()
        for source in ("", "_linear"):
            metrics[f"test_foot_skating{source}"] = FootSkating()
            metrics[f"test_pskl{source}"] = PSKL(num_frames=self.num_frames, num_joints=NUM_JOINTS)
        self.metrics = nn.ModuleDict(metrics)

    # ---- training -------------------------------------------------------------------------
    def _endpoints(self, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        joints = batch["joints"]
        start = batch.get("start_joints", joints[:, 0])
        end = batch.get("end_joints", joints[:, -1])
        return start, end

    def compute_losses(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Loss terms for a clip batch (see the class docstring); ``"_pred"`` holds the refined
        tokens ``(B, T, 23, 3)`` and ``"_linear"`` the interpolation."""
        joints = batch["joints"]
        if joints.dim() != 4 or joints.shape[1:] != (self.num_frames, NUM_JOINTS, 3):
            raise ValueError(
                f"batch['joints'] must be (B, {self.num_frames}, {NUM_JOINTS}, 3), got {tuple(joints.shape)}"
            )
        target = batch["tokens"] if "tokens" in batch else to_pelvis_tokens(joints)
        linear = self.interpolate_tokens(*self._endpoints(batch))
        pred = self(linear)
        terms = self.loss_fn(pred, target, batch.get("foot_contact"))
        out = {"loss": terms.total}
        out.update({k: v.detach() for k, v in terms.as_dict().items() if k != "total"})
        out["_pred"], out["_linear"] = pred, linear
        return out

    def shared_step(self, batch: dict[str, Tensor], stage: str, batch_idx: int = 0) -> Tensor:
        terms = self.compute_losses(batch)
        pred, linear = terms.pop("_pred"), terms.pop("_linear")
        size = batch["joints"].shape[0]
        self.log_terms(stage, terms, size)
        if stage != "train":
            self._update_metrics(
                stage, batch["joints"], from_pelvis_tokens(pred.detach()), from_pelvis_tokens(linear), size
            )
        return terms["loss"]

    def _update_metrics(self, stage: str, target: Tensor, pred: Tensor, linear: Tensor, size: int) -> None:
        """``{stage}/ade`` and ``{stage}/ade_linear`` (metres); in test also foot skating of the
        foot joints (fraction; canonical z is world z; each joint's floor is its planted height
        in the recorded clip, so the ankles count) and PSKL-J of the joints (both directions), for
        the model and the linear interpolation."""
        feet = list(FOOT_JOINTS)
        planted = MF.planted_heights(target[:, :, feet]) if stage == "test" else None
        for source, joints in (("", pred), ("_linear", linear)):
            ade = self.metrics[f"{stage}_ade{source}"]
            ade.update(joints, target)
            self.log(f"{stage}/ade{source}", ade, on_step=False, on_epoch=True, batch_size=size)
            if stage == "test":
                skating = self.metrics[f"test_foot_skating{source}"]
                skating.update(joints[:, :, feet], planted)
                self.log(f"test/foot_skating{source}", skating, on_step=False, on_epoch=True, batch_size=size)
                self.metrics[f"test_pskl{source}"].update(joints, target)

    def on_test_epoch_end(self) -> None:
        for source in ("", "_linear"):
            metric = self.metrics[f"test_pskl{source}"]
            if int(metric.count) == 0:
                continue
            to_gt, from_gt = metric.compute()
            self.log(f"test/pskl_pred_to_gt{source}", to_gt.float())
            self.log(f"test/pskl_gt_to_pred{source}", from_gt.float())
            metric.reset()

    def predict_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        """Canonical joints ``(B, T, 22, 3)`` infilled between the batch's start and end poses."""
        return self.infill_canonical(*self._endpoints(batch))
