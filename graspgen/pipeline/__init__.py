"""The three stages chained: :class:`GraspPipeline` → :class:`GraspMotion`; and the demo."""

from graspgen.pipeline.pipeline import GraspMotion, GraspPipeline

__all__ = ["GraspMotion", "GraspPipeline"]
