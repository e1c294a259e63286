"""The three generalized pretraining tasks (docs/conventions.md#reference-settings), one LightningModule each.

Each keeps its network in ``self.backbone`` so a stage loads it from the checkpoint by the
``backbone.`` prefix (:mod:`graspgen.nn.pretrained`).
"""

from __future__ import annotations

import torch
from torch import Tensor

from graspgen.body.joints import FOOT_JOINTS
from graspgen.body.markers import marker_body_frame, waist_marker_indices
from graspgen.geometry.frames import from_pelvis_tokens
from graspgen.nn.backbones import (
    LiftUpTransformer,
    MaskedMarkerTransformer,
    SpatioTemporalTransformer,
)
from graspgen.nn.losses import POINT_LOSSES, InfillingLoss, masked_l1, right_hand_marker_weights
from graspgen.nn.pretrained import build_module
from graspgen.pretrain.base import PretrainingModule, random_mask, require_keys

__all__ = ["MaskedMarkerPretraining", "MotionDenoisingPretraining", "LiftUpPretraining"]


def _randn_like(x: Tensor, generator: torch.Generator | None) -> Tensor:
    return torch.randn(x.shape, dtype=x.dtype, device=x.device, generator=generator)


class MaskedMarkerPretraining(PretrainingModule):
    """Generalized Spatial Transformer: recover hidden markers of one frame.

    Per frame ``round(mask_ratio·N)`` markers are replaced by the learnable mask token (never the
    six waist markers the body frame is read from); the loss is the
    L1 error on those markers (+ ``all_markers_weight`` × L1 on all markers; the paper's sum runs
    over all N, docs/stages.md). Every frame is first put in the marker body frame
    (:func:`graspgen.body.markers.marker_body_frame`: waist centre at x = y = 0, facing +y) read
    from visible markers only, so a hidden marker moves no visible input; it is exactly the frame
    the GraspPoseVAE's refiner uses the pretrained backbone in.

    Batch (``FramesDataModule``): ``markers (B, 143, 3)``.

    Logged terms: ``loss``, ``masked_l1``, ``all_l1`` (all markers), ``masked_error``
    (mean Euclidean error of the masked markers, metres).

    Args:
        backbone: the network (default: reference-size :class:`MaskedMarkerTransformer`).
        mask_ratio: fraction of markers hidden per frame (reference 0.15).
        input_noise_std: Gaussian noise (metres) added to the visible markers while training.
        all_markers_weight: weight of the L1 over all markers in the loss.
        lr, weight_decay, warmup_steps, eval_seed: see :class:`PretrainingModule`.
    """

    def __init__(
        self,
        backbone: MaskedMarkerTransformer | None = None,
        mask_ratio: float = 0.15,
        input_noise_std: float = 0.0,
        all_markers_weight: float = 0.0,
        lr: float = 1e-3,
        weight_decay: float = 1e-4,
        warmup_steps: int = 0,
        eval_seed: int = 0,
    ) -> None:
        super().__init__(lr, weight_decay, warmup_steps, eval_seed)
        self._set_backbone(backbone, MaskedMarkerTransformer)
        self.mask_ratio = mask_ratio
        self.input_noise_std = input_noise_std
        self.all_markers_weight = all_markers_weight

    def forward(self, markers: Tensor, mask: Tensor | None = None) -> Tensor:
        """``(B, N, 3)`` markers (marker body frame), ``(B, N)`` bool hidden mask → ``(B, N, 3)``."""
        return self.backbone(markers, mask)

    def canonical_markers(self, markers: Tensor, mask: Tensor | None = None) -> Tensor:
        """``(B, N, 3)`` → the same frames in the marker body frame (what the backbone sees), the
        frame read from the markers ``mask (B, N)`` (True = hidden) leaves visible."""
        visible = None if mask is None else ~mask
        return marker_body_frame(markers, self.backbone.marker_set, visible=visible).apply(markers)

    def compute_losses(self, batch, generator):
        require_keys(batch, {"markers": "(B, N, 3)"}, type(self).__name__)
        raw = batch["markers"]
        # The six waist markers that set the body frame are never hidden: a hidden marker then
        # moves no input, and the frame is exactly the one the VAE's refiner sees.
        never = waist_marker_indices(self.backbone.marker_set)
        mask = random_mask(raw.shape[:2], self.mask_ratio, raw.device, generator, never=never)
        markers = self.canonical_markers(raw, mask)
        inputs = markers
        if self.input_noise_std > 0 and self.training:
            inputs = markers + self.input_noise_std * _randn_like(markers, generator)
        pred = self.backbone(inputs, mask)
        masked = masked_l1(pred, markers, mask)
        all_l1 = masked_l1(pred, markers)
        with torch.no_grad():
            err = (pred - markers).norm(dim=-1)
            masked_error = (err * mask).sum() / mask.sum().clamp(min=1)
        loss = masked + self.all_markers_weight * all_l1
        return {"loss": loss, "masked_l1": masked, "all_l1": all_l1, "masked_error": masked_error}


class MotionDenoisingPretraining(PretrainingModule):
    """Generalized Spatio-Temporal Transformer (MotionBERT-style): recover clean clips.

    Input: pelvis-token clips ``(B, T, 23, 3)`` corrupted by Gaussian noise (``noise_std``,
    metres) and with ``round(frame_mask_ratio·T)`` frames per clip hidden: their tokens are the
    mask token, and a residual backbone (the default, as in
    :class:`~graspgen.stages.TemporalInfilling`) adds the linear interpolation of the nearest
    visible frames for them (:func:`graspgen.geometry.fill_masked_frames`): it learns to correct
    interpolated frames, the fine-tuning task.
    Loss: ``α·recon + β·vel + γ·accel + δ·pelvis + ζ·foot`` (:class:`graspgen.nn.losses.InfillingLoss`,
    differences along time) between the prediction and the clean clip.

    Batch (``MotionClipsDataModule``): ``tokens (B, T, 23, 3)``, ``foot_contact (B, T, 4)``
    (optional; without it the foot term is 0).

    Logged terms: ``loss``, ``recon``, ``vel``, ``accel``, ``pelvis``, ``foot``, ``mpjpe``
    (mean global joint error, metres) and ``masked_mpjpe`` (on the masked frames).

    Args:
        backbone: the network (default: reference-size :class:`SpatioTemporalTransformer`).
        noise_std: Gaussian noise on every token (metres).
        frame_mask_ratio: fraction of frames hidden per clip.
        loss: an :class:`~graspgen.nn.losses.InfillingLoss` for the backbone's ``num_tokens − 1``
            joints (default: the reference weights).
        lr, weight_decay, warmup_steps, eval_seed: see :class:`PretrainingModule`.
    """

    def __init__(
        self,
        backbone: SpatioTemporalTransformer | None = None,
        noise_std: float = 0.02,
        frame_mask_ratio: float = 0.15,
        loss: InfillingLoss | None = None,
        lr: float = 5e-4,
        weight_decay: float = 1e-4,
        warmup_steps: int = 0,
        eval_seed: int = 0,
    ) -> None:
        super().__init__(lr, weight_decay, warmup_steps, eval_seed)
        loss_fn = build_module(loss, InfillingLoss)
        self._set_backbone(backbone, SpatioTemporalTransformer, loss=loss_fn)
        if loss_fn.num_joints != self.backbone.num_tokens - 1:
            raise ValueError(
                f"MotionDenoisingPretraining: the loss is for {loss_fn.num_joints} joints, the backbone has "
                f"{self.backbone.num_tokens} tokens (joints + pelvis)"
            )
        self.loss_fn = loss_fn
        self.noise_std = noise_std
        self.frame_mask_ratio = frame_mask_ratio

    def forward(self, tokens: Tensor, frame_mask: Tensor | None = None) -> Tensor:
        """``(B, T, 23, 3)`` tokens, ``(B, T)`` bool hidden frames → ``(B, T, 23, 3)``."""
        return self.backbone(tokens, frame_mask)

    def compute_losses(self, batch, generator):
        require_keys(batch, {"tokens": "(B, T, 23, 3)"}, type(self).__name__)
        tokens = batch["tokens"]
        contact = batch.get("foot_contact")
        if contact is not None and contact.shape[-1] != len(FOOT_JOINTS):
            raise ValueError(f"foot_contact must be (B, T, {len(FOOT_JOINTS)}), got {tuple(contact.shape)}")
        frame_mask = random_mask(tokens.shape[:2], self.frame_mask_ratio, tokens.device, generator)
        noisy = tokens + self.noise_std * _randn_like(tokens, generator) if self.noise_std > 0 else tokens
        pred = self.backbone(noisy, frame_mask)
        terms = self.loss_fn(pred, tokens, contact).as_dict()
        with torch.no_grad():
            err = (from_pelvis_tokens(pred) - from_pelvis_tokens(tokens)).norm(dim=-1).mean(-1)  # (B, T)
            terms["mpjpe"] = err.mean()
            terms["masked_mpjpe"] = (err * frame_mask).sum() / frame_mask.sum().clamp(min=1)
        terms["loss"] = terms.pop("total")
        return terms


class LiftUpPretraining(PretrainingModule):
    """Generalized LiftUp Transformer: the 22 joints of a frame → its 143 markers.

    Loss: the paper's marker-weighted L1 (``loss="mse"``: squared error) with the right-hand
    markers × ``right_hand_weight`` (reference 3 in pretraining, 2 in fine-tuning).

    Batch (``FramesDataModule``): ``joints (B, 22, 3)``, ``markers (B, 143, 3)`` (clips
    ``(B, T, 22, 3)`` / ``(B, T, 143, 3)`` work too: every frame on its own).

    Logged terms: ``loss`` (= ``weighted_l1`` or ``weighted_mse``), ``mse``, ``marker_error`` and
    ``right_hand_error`` (mean Euclidean marker error, metres).

    Args:
        backbone: the network (default: reference-size :class:`LiftUpTransformer`).
        right_hand_weight: weight of the right-hand markers.
        joint_noise_std: Gaussian noise (metres) on the input joints while training.
        loss: ``"l1"`` (the paper's) or ``"mse"``.
        lr, weight_decay, warmup_steps, eval_seed: see :class:`PretrainingModule`.
    """

    def __init__(
        self,
        backbone: LiftUpTransformer | None = None,
        right_hand_weight: float = 3.0,
        joint_noise_std: float = 0.0,
        loss: str = "l1",
        lr: float = 1e-3,
        weight_decay: float = 1e-4,
        warmup_steps: int = 0,
        eval_seed: int = 0,
    ) -> None:
        super().__init__(lr, weight_decay, warmup_steps, eval_seed)
        if loss not in POINT_LOSSES:
            raise ValueError(f"loss must be one of {tuple(POINT_LOSSES)}, got {loss!r}")
        self.loss_name = loss
        self._set_backbone(backbone, LiftUpTransformer)
        marker_set = getattr(self.backbone, "marker_set", "f15_p22")
        weights = right_hand_marker_weights(marker_set, right_hand_weight)
        if weights.shape[0] != self.backbone.num_markers:
            raise ValueError(
                f"marker_set {marker_set!r} has {weights.shape[0]} markers, "
                f"the backbone predicts {self.backbone.num_markers}"
            )
        self.register_buffer("marker_weights", weights, persistent=False)
        self.register_buffer("right_hand", weights > 1, persistent=False)
        self.joint_noise_std = joint_noise_std

    def forward(self, joints: Tensor) -> Tensor:
        """``(B, 22, 3)`` → ``(B, 143, 3)``."""
        return self.backbone(joints)

    def compute_losses(self, batch, generator):
        require_keys(batch, {"joints": "(B, 22, 3)", "markers": "(B, 143, 3)"}, type(self).__name__)
        joints, markers = batch["joints"], batch["markers"]
        if self.joint_noise_std > 0 and self.training:
            joints = joints + self.joint_noise_std * _randn_like(joints, generator)
        pred = self.backbone(joints)
        if pred.shape != markers.shape:
            raise ValueError(
                f"markers must be {tuple(pred.shape)} for joints {tuple(joints.shape)}, got {tuple(markers.shape)}"
            )
        loss = POINT_LOSSES[self.loss_name](pred, markers, self.marker_weights)
        with torch.no_grad():
            err = (pred - markers).norm(dim=-1)
            terms = {
                "mse": ((pred - markers) ** 2).mean(),
                "marker_error": err.mean(),
                "right_hand_error": err[..., self.right_hand].mean(),
            }
        return {"loss": loss, f"weighted_{self.loss_name}": loss.detach(), **terms}
