"""Body models, marker sets and the 22-joint skeleton.

Backends share :class:`BodyModel`/:class:`BodyOutput`: :class:`SMPLXBody` reads the user's
SMPL-X model files, :class:`MarkerSMPLX` is its marker-only fast path (same markers and joints,
~40× less work), and :class:`ProceduralBody` is the built-in body of the synthetic data.
:class:`MarkerToJoints` is the linear marker → joint map (fitted on a cache by
:mod:`graspgen.data.regressor`).
"""

from graspgen.body.fast_markers import MarkerSMPLX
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
from graspgen.body.procedural import ProceduralBody, ProceduralOutput
from graspgen.body.regressor import MarkerToJoints
from graspgen.body.smplx_body import (
    SMPLX_ENV_VAR,
    SMPLXBody,
    SMPLXModelNotFoundError,
    find_smplx_file,
)

__all__ = [
    "BODY_PARTS",
    "BodyModel",
    "BodyOutput",
    "FOOT_JOINTS",
    "JOINT_NAMES",
    "JOINT_PARENTS",
    "LEG_JOINTS",
    "MARKER_SETS",
    "MarkerSMPLX",
    "MarkerSet",
    "MarkerToJoints",
    "NUM_JOINTS",
    "ProceduralBody",
    "ProceduralOutput",
    "SMPLXBody",
    "SMPLXModelNotFoundError",
    "SMPLX_ENV_VAR",
    "body_forward",
    "find_smplx_file",
    "joint_index",
    "load_marker_set",
]
