"""Fit body models to marker sequences: SMPL-X (:func:`fit_smplx`, the user's model files) and
graspgen's built-in procedural body (:func:`fit_procedural`, no files needed; :func:`solve_pose`
and :func:`fit_betas`, its closed-form pose and shape for whole batches of frames). docs/bodies.md
describes the terms, their weights, the prior and the measured accuracy and speed."""

from graspgen.fitting.prior import GaussianPosePrior, joint_limit_penalty
from graspgen.fitting.procedural_fit import ProceduralFit, fit_procedural
from graspgen.fitting.procedural_ik import ProceduralPose, fit_betas, solve_pose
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
    "ProceduralPose",
    "check_markers",
    "fit_betas",
    "fit_procedural",
    "fit_smplx",
    "joint_limit_penalty",
    "solve_pose",
]
