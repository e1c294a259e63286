"""graspgen.pretrain — the three generalized pretraining tasks (docs/conventions.md#reference-settings).

- :class:`MaskedMarkerPretraining`: hidden-marker recovery per frame (``FramesDataModule``);
  backbone :class:`graspgen.nn.MaskedMarkerTransformer` → the GraspPoseVAE decoder.
- :class:`MotionDenoisingPretraining`: noisy / frame-masked clip recovery (``MotionClipsDataModule``);
  backbone :class:`graspgen.nn.SpatioTemporalTransformer` → TemporalInfilling.
- :class:`LiftUpPretraining`: joints → markers per frame (``FramesDataModule``);
  backbone :class:`graspgen.nn.LiftUpTransformer` → LiftUp.

Every module stores its network as ``self.backbone``; a stage loads ``backbone.*`` from the
checkpoint with :mod:`graspgen.nn.pretrained`. See docs/pretraining.md.
"""

from __future__ import annotations

from graspgen.pretrain.base import PretrainingModule, random_mask
from graspgen.pretrain.tasks import (
    LiftUpPretraining,
    MaskedMarkerPretraining,
    MotionDenoisingPretraining,
)

__all__ = [
    "PretrainingModule",
    "random_mask",
    "MaskedMarkerPretraining",
    "MotionDenoisingPretraining",
    "LiftUpPretraining",
]
