"""Stage 2's network, InfillingNet: from a start pose and a grasp pose to a 61-frame motion
(docs/conventions.md#reference-settings). :class:`graspgen.stages.TemporalInfilling` is the
LightningModule that trains it; this module needs no Lightning.

The start and end joints are put in the motion canonical frame (start pelvis at x = y = 0,
start facing +y), linearly interpolated over ``T`` frames, written in the pelvis-token layout
``(T, J + 1, 3)`` (token 0 = pelvis trajectory, tokens 1..J = joints − pelvis), and refined by
:class:`graspgen.nn.backbones.SpatioTemporalTransformer` (optionally initialised from a
``MotionDenoisingPretraining`` checkpoint). The refinement is a residual that is pinned to zero
at the first and last frames, so the motion starts and ends exactly at the given poses.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from graspgen.body.joints import NUM_JOINTS
from graspgen.geometry.frames import canonicalize_motion, from_pelvis_tokens, to_pelvis_tokens
from graspgen.geometry.interpolation import linear_interpolation
from graspgen.nn.backbones import SpatioTemporalTransformer
from graspgen.nn.losses import InfillingLoss
from graspgen.nn.pretrained import build_module
from graspgen.nn.stages.base import StageNet

__all__ = ["InfillingNet"]


class InfillingNet(StageNet):
    """Refines the linear interpolation between two poses into a motion (see the module docstring).

    The network of :class:`graspgen.stages.TemporalInfilling`, which has the same constructor (the
    training arguments are recorded here too, so one checkpoint rebuilds either).

    Args:
        num_frames: ``T`` (61 = 2 s at 30 fps).
        backbone: the refining network, any module mapping ``(B, T, 23, 3)`` pelvis-token clips
            (+ an optional ``(B, T)`` hidden-frame mask) to the same shape. Default: with
            ``backbone_ckpt``, the pretraining run's backbone rebuilt from the checkpoint; else a
            reference-size :class:`~graspgen.nn.backbones.SpatioTemporalTransformer` (128, 5, 8,
            residual). A residual backbone (``SpatioTemporalTransformer(residual=True)``, the
            default for this stage and for pretraining, so scratch and pretrained runs differ
            only in initialisation) returns its input plus a correction.
        loss: an :class:`~graspgen.nn.losses.InfillingLoss` (default: the reference weights).
        lr, weight_decay: AdamW (fine-tuning reference 3e-5, 1e-4; from scratch use ~1e-4..1e-3).
        lr_schedule, warmup_fraction: ``"constant"`` or ``"cosine"`` (warm-up, then cosine decay
            to 0 over the run; see :meth:`graspgen.stages.StageModule.optimizer_with_schedule`).
        backbone_ckpt: a ``MotionDenoisingPretraining`` checkpoint whose ``backbone.*`` weights
            initialise the backbone (strict; not saved as a hyperparameter).
        freeze_backbone: keep the backbone fixed (then nothing is trainable).
        zero_init_head: when no checkpoint is loaded and the backbone is residual, zero its
            output layer so that an untrained model returns exactly the linear interpolation.
    """

    _PARTS = ("backbone", "loss")
    STAGE_CLASS = "graspgen.stages.infilling.TemporalInfilling"  # the LightningModule that trains it

    def __init__(
        self,
        num_frames: int = 61,
        backbone: nn.Module | None = None,
        loss: InfillingLoss | None = None,
        lr: float = 3e-5,
        weight_decay: float = 1e-4,
        lr_schedule: str = "constant",
        warmup_fraction: float = 0.05,
        backbone_ckpt: str | None = None,
        freeze_backbone: bool = False,
        zero_init_head: bool = True,
    ) -> None:
        super().__init__()
        if num_frames < 3:
            raise ValueError(f"num_frames must be >= 3, got {num_frames}")
        self.check_schedule(lr_schedule)
        self.loss_fn = build_module(loss, InfillingLoss)
        self.check_part("loss", self.loss_fn, num_joints=NUM_JOINTS)
        self.save_parts(loss=self.loss_fn)
        self.num_frames = num_frames
        # Either way the stage applies backbone(x) − x as a correction, pinned at the ends.
        self.set_backbone(
            backbone,
            lambda: SpatioTemporalTransformer(max_frames=num_frames),
            backbone_ckpt,
            freeze_backbone,
            expected=SpatioTemporalTransformer,
        )
        self.check_part("backbone", self.backbone, num_tokens=NUM_JOINTS + 1, in_dim=3, out_dim=3)
        if getattr(self.backbone, "max_frames", num_frames) < num_frames:
            raise ValueError(
                f"TemporalInfilling(num_frames={num_frames}): the backbone has max_frames={self.backbone.max_frames}"
            )
        if backbone_ckpt is None and zero_init_head and getattr(self.backbone, "residual", False):
            torch.nn.init.zeros_(self.backbone.head.weight)
            torch.nn.init.zeros_(self.backbone.head.bias)
        inner = torch.ones(num_frames)
        inner[0] = inner[-1] = 0.0  # the ends are given, never changed
        self.register_buffer("inner_frames", inner.view(1, num_frames, 1, 1), persistent=False)
        self._build_metrics()  # the Lightning stage's, none here

    # ---- model ----------------------------------------------------------------------------
    def interpolate_tokens(self, start_joints: Tensor, end_joints: Tensor) -> Tensor:
        """Canonical ``start``/``end`` joints ``(B, 22, 3)`` → the linear interpolation in the
        pelvis-token layout ``(B, T, 23, 3)``."""
        return to_pelvis_tokens(linear_interpolation(start_joints, end_joints, self.num_frames))

    def forward(self, tokens: Tensor) -> Tensor:
        """Refine pelvis-token clips ``(B, T, 23, 3)`` → ``(B, T, 23, 3)``; frames 0 and T−1
        are returned unchanged."""
        if tokens.dim() != 4 or tokens.shape[1:] != (self.num_frames, NUM_JOINTS + 1, 3):
            raise ValueError(f"tokens must be (B, {self.num_frames}, {NUM_JOINTS + 1}, 3), got {tuple(tokens.shape)}")
        correction = self.backbone(tokens) - tokens
        return tokens + correction * self.inner_frames

    def infill_canonical(self, start_joints: Tensor, end_joints: Tensor) -> Tensor:
        """Canonical-frame ``(B, 22, 3)`` start/end → canonical joints ``(B, T, 22, 3)``."""
        return from_pelvis_tokens(self(self.interpolate_tokens(start_joints, end_joints)))

    def infill(self, start_joints: Tensor, end_joints: Tensor) -> Tensor:
        """World start and end poses → the world motion between them.

        Args:
            start_joints: ``(B, 22, 3)`` world joints of the first frame.
            end_joints: ``(B, 22, 3)`` world joints of the last frame (the grasp).

        Returns:
            ``(B, T, 22, 3)`` world joints; frame 0 equals ``start_joints`` and frame T−1
            equals ``end_joints`` exactly.
        """
        if (
            start_joints.shape != end_joints.shape
            or start_joints.dim() != 3
            or start_joints.shape[1:] != (NUM_JOINTS, 3)
        ):
            raise ValueError(
                f"start_joints and end_joints must both be (B, {NUM_JOINTS}, 3), got "
                f"{tuple(start_joints.shape)} and {tuple(end_joints.shape)}"
            )
        pair, transform = canonicalize_motion(torch.stack([start_joints, end_joints], dim=1))
        motion = transform.invert(self.infill_canonical(pair[:, 0], pair[:, 1]))
        # Undo the float round-off of canonicalise → restore at the given frames.
        return torch.cat([start_joints[:, None], motion[:, 1:-1], end_joints[:, None]], dim=1)
