"""Body models, marker sets and the 22-joint skeleton.

Backends share :class:`BodyModel`/:class:`BodyOutput`: :class:`SMPLXBody` reads the user's
SMPL-X model files.
"""

from graspgen.body.fast_markers import MarkerSMPLX as MarkerSMPLX
from graspgen.body.joints import (
    FOOT_JOINTS,
    JOINT_NAMES,
    JOINT_PARENTS,
    LEG_JOINTS,
    NUM_JOINTS,
    body_forward,
    joint_index,
)
from graspgen.body.markers import BODY_PARTS, MARKER_SETS, MarkerSet, load_marker_set
from graspgen.body.model import BodyModel, BodyOutput
from graspgen.body.procedural import ProceduralBody as ProceduralBody, ProceduralOutput as ProceduralOutput
from graspgen.body.smplx_body import SMPLX_ENV_VAR, SMPLXBody, SMPLXModelNotFoundError, find_smplx_file

__all__ = [
    "BODY_PARTS",
    "BodyModel",
    "BodyOutput",
    "FOOT_JOINTS",
    "JOINT_NAMES",
    "JOINT_PARENTS",
    "LEG_JOINTS",
    "MARKER_SETS",
    "MarkerSet",
    "NUM_JOINTS",
    "SMPLXBody",
    "SMPLXModelNotFoundError",
    "SMPLX_ENV_VAR",
    "body_forward",
    "find_smplx_file",
    "joint_index",
    "load_marker_set",
]
