"""The three pipeline stages (docs/architecture.md, docs/conventions.md#reference-settings), each a LightningModule
that trains alone.

- :class:`GraspPoseVAE` — object points → whole-body grasp poses (``sample``);
- :class:`TemporalInfilling` — start and grasp joints → a 61-frame motion (``infill``);
- :class:`LiftUp` — per-frame 22 joints → 143 markers (``lift``).

Each is built from injected parts (``backbone``, ``loss``, ...; :mod:`graspgen.stages.base`) and
can start from a pretraining checkpoint (``backbone_ckpt``, loaded by
:mod:`graspgen.nn.pretrained`). See ``docs/stages.md``.

Each stage is its network from :mod:`graspgen.nn.stages` (``GraspPoseNet``, ``InfillingNet``,
``LiftUpNet``: the constructor and the model methods, no Lightning) plus training; generation
loads the nets alone (:func:`graspgen.nn.stages.load_stage_net`).
"""

from graspgen.nn.pretrained import BackboneCheckpointError, load_backbone, read_backbone_state
from graspgen.stages.base import StageModule, freeze_module
from graspgen.stages.checkpoints import (
    StageCheckpointError,
    load_stage_checkpoint,
    save_stage_checkpoint,
)
from graspgen.stages.grasp_pose import GraspPoseOutput, GraspPoseVAE
from graspgen.stages.infilling import TemporalInfilling
from graspgen.stages.liftup import LiftUp

__all__ = [
    "BackboneCheckpointError",
    "GraspPoseOutput",
    "GraspPoseVAE",
    "LiftUp",
    "StageCheckpointError",
    "StageModule",
    "TemporalInfilling",
    "freeze_module",
    "load_backbone",
    "load_stage_checkpoint",
    "read_backbone_state",
    "save_stage_checkpoint",
]
