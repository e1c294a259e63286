"""Fit body models to marker sequences: SMPL-X (:func:`fit_smplx`, the user's model files) and
graspgen's built-in procedural body (:func:`fit_procedural`, no files needed). docs/bodies.md
describes the terms, their weights, the prior and the measured accuracy and speed."""

from graspgen.fitting.prior import GaussianPosePrior, joint_limit_penalty
from graspgen.fitting.procedural_fit import ProceduralFit, fit_procedural
from graspgen.fitting.smplx_fit import (
    BodyFit,
    FitSchedule,
    FitWeights,
    MarkerInputError,
    check_markers,
    fit_smplx,
)

__all__ = [
    "BodyFit",
    "FitSchedule",
    "FitWeights",
    "GaussianPosePrior",
    "MarkerInputError",
    "ProceduralFit",
    "check_markers",
    "fit_procedural",
    "fit_smplx",
    "joint_limit_penalty",
]
