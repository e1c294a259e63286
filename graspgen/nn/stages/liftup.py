"""Stage 3's network, LiftUpNet: per-frame 22 body joints → the 143 markers
(docs/conventions.md#reference-settings). :class:`graspgen.stages.LiftUp` is the LightningModule
that trains it; this module needs no Lightning.

The network is :class:`graspgen.nn.backbones.LiftUpTransformer` (learnable marker queries
cross-attending to the encoded joints of one frame), optionally initialised from a
``LiftUpPretraining`` checkpoint. It works in a frame's own canonical frame (pelvis at x = y = 0,
facing +y, z kept) — exactly what ``FramesDataModule`` yields — and :meth:`LiftUpNet.lift` puts
world-coordinate joints into that frame and the markers back, so the result does not depend on
where the body stands or which way it faces.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from graspgen.body.joints import NUM_JOINTS
from graspgen.geometry.frames import canonicalize_motion
from graspgen.nn.backbones import LiftUpTransformer
from graspgen.nn.losses import POINT_LOSSES, right_hand_marker_weights
from graspgen.nn.stages.base import StageNet

__all__ = ["LiftUpNet"]


class LiftUpNet(StageNet):
    """Joints → markers, frame by frame (see the module docstring).

    The network of :class:`graspgen.stages.LiftUp`, which has the same constructor (the training
    arguments are recorded here too, so one checkpoint rebuilds either).

    Args:
        backbone: the network, any module mapping canonical joints ``(B, 22, 3)`` to markers
            ``(B, N, 3)`` with a ``num_markers`` attribute and, for the loss weights, the
            ``marker_set`` it predicts (``"f15_p22"`` when absent). Default: with
            ``backbone_ckpt``, the pretraining run's backbone rebuilt from the checkpoint; else a
            :class:`~graspgen.nn.backbones.LiftUpTransformer` (64, 6 + 2 layers, 4 heads,
            markers relative to the pelvis).
        right_hand_weight: loss weight of the 37 right-hand markers.
        loss: ``"l1"`` (the default, the paper's text) or ``"mse"`` (its equation).
        lr, weight_decay: AdamW.
        lr_schedule: ``"constant"`` or ``"cosine"`` (linear warm-up over ``warmup_fraction`` of
            the run, then cosine decay to 0 over ``max_steps``; on the small synthetic data
            1,800 steps reach 2.3 cm marker ADE with it against 4.1 cm without).
        backbone_ckpt: a ``LiftUpPretraining`` checkpoint whose ``backbone.*`` weights initialise
            the network (strict: sizes and settings such as ``center_on_pelvis`` must agree; not
            saved as a hyperparameter).
        freeze_backbone: train nothing of the backbone (then nothing is trainable: use it to
            evaluate a pretrained backbone as a stage).
    """

    STAGE_CLASS = "graspgen.stages.liftup.LiftUp"  # the LightningModule that trains it

    def __init__(
        self,
        backbone: nn.Module | None = None,
        right_hand_weight: float = 2.0,
        loss: str = "l1",
        lr: float = 1e-4,
        weight_decay: float = 1e-4,
        lr_schedule: str = "constant",
        warmup_fraction: float = 0.05,
        backbone_ckpt: str | None = None,
        freeze_backbone: bool = False,
    ) -> None:
        super().__init__()
        self.check_schedule(lr_schedule)
        if loss not in POINT_LOSSES:
            raise ValueError(f"loss must be one of {tuple(POINT_LOSSES)}, got {loss!r}")
        self.save_parts()
        self.point_loss = POINT_LOSSES[loss]
        self.set_backbone(backbone, LiftUpTransformer, backbone_ckpt, freeze_backbone, expected=LiftUpTransformer)
        self.check_part("backbone", self.backbone, num_joints=NUM_JOINTS)
        self.num_markers = self.backbone.num_markers
        marker_set = getattr(self.backbone, "marker_set", "f15_p22")
        weights = right_hand_marker_weights(marker_set, right_hand_weight)
        if weights.shape[0] != self.num_markers:
            raise ValueError(
                f"LiftUp: marker_set {marker_set!r} has {weights.shape[0]} markers, "
                f"the backbone predicts {self.num_markers}"
            )
        self.register_buffer("marker_weights", weights, persistent=False)
        self.register_buffer("right_hand", torch.nonzero(self.marker_weights != 1.0).flatten(), persistent=False)
        self._build_metrics()  # the Lightning stage's, none here

    def forward(self, joints: Tensor) -> Tensor:
        """Canonical-frame joints ``(B, 22, 3)`` or ``(B, T, 22, 3)`` → markers
        ``(B, 143, 3)`` / ``(B, T, 143, 3)`` in the same frame."""
        return self.backbone(joints)

    def lift(self, joints: Tensor) -> Tensor:
        """World joints → world markers, every frame on its own.

        Each frame is canonicalised (its pelvis to x = y = 0, its forward to +y), lifted, and the
        markers are moved back with that frame's inverse transform.

        Args:
            joints: ``(B, T, 22, 3)`` (or ``(B, 22, 3)``) world coordinates.

        Returns:
            ``(B, T, 143, 3)`` (or ``(B, 143, 3)``) world markers.
        """
        if joints.dim() not in (3, 4) or joints.shape[-2:] != (NUM_JOINTS, 3):
            raise ValueError(
                f"joints must be (B, T, {NUM_JOINTS}, 3) or (B, {NUM_JOINTS}, 3), got {tuple(joints.shape)}"
            )
        lead = joints.shape[:-2]
        frames = joints.reshape(-1, 1, NUM_JOINTS, 3)
        canonical, transform = canonicalize_motion(frames)  # one transform per frame
        markers = self.backbone(canonical[:, 0])  # (B·T, 143, 3)
        return transform.invert(markers).reshape(*lead, self.num_markers, 3)
