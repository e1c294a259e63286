"""The networks of the three pipeline stages, without Lightning (docs/architecture.md, docs/stages.md).

- :class:`GraspPoseNet` — object points → whole-body grasp poses (``sample``);
- :class:`InfillingNet` — start and grasp joints → a 61-frame motion (``infill``);
- :class:`LiftUpNet` — per-frame 22 joints → 143 markers (``lift``).

Each is built from injected parts (``backbone``, ``loss``, ...; :mod:`graspgen.nn.stages.base`)
and has the whole constructor of its stage, the LightningModule of :mod:`graspgen.stages` that
trains it and subclasses it (``GraspPoseVAE``, ``TemporalInfilling``, ``LiftUp``), so one
checkpoint rebuilds either: :func:`load_stage_net` reads a stage checkpoint into its net without
importing Lightning (what :meth:`graspgen.GraspPipeline.load` does).
"""

from graspgen.nn.stages.base import StageNet
from graspgen.nn.stages.checkpoints import STAGE_NETS, StageCheckpointError, load_stage_net, stage_class_path
from graspgen.nn.stages.grasp_pose import GraspPoseDecoding, GraspPoseNet, GraspPoseOutput, ObjectContext
from graspgen.nn.stages.infilling import InfillingNet
from graspgen.nn.stages.liftup import LiftUpNet

__all__ = [
    "STAGE_NETS",
    "GraspPoseDecoding",
    "GraspPoseNet",
    "GraspPoseOutput",
    "InfillingNet",
    "LiftUpNet",
    "ObjectContext",
    "StageCheckpointError",
    "StageNet",
    "load_stage_net",
    "stage_class_path",
]
