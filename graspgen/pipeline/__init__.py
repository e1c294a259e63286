"""The three stages chained: :class:`GraspPipeline` → :class:`GraspMotion`."""

from graspgen.pipeline.pipeline import GraspMotion, GraspPipeline

__all__ = ["GraspMotion", "GraspPipeline"]
