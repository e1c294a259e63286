"""The three stages chained: :class:`GraspPipeline` → :class:`GraspMotion` (docs/pipeline.md)."""

from graspgen.pipeline.bundle import BundleError
from graspgen.pipeline.motion import GraspMotion, MotionFileError
from graspgen.pipeline.objects import GraspObject
from graspgen.pipeline.pipeline import GraspPipeline, PlausibilityWarning, load_regressor
from graspgen.pipeline.placement import RankingWeights
from graspgen.pipeline.protocols import GraspSampler, MarkerLifter, MarkerRegressor, MotionInfiller

__all__ = [
    "BundleError",
    "GraspMotion",
    "GraspObject",
    "GraspPipeline",
    "GraspSampler",
    "MarkerLifter",
    "MarkerRegressor",
    "MotionFileError",
    "MotionInfiller",
    "PlausibilityWarning",
    "RankingWeights",
    "load_regressor",
]
