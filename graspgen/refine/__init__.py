"""Refinement of generated motions and grasps on the procedural body (docs/pipeline.md).

- :mod:`graspgen.refine.steps`: footsteps for a generated motion (which foot, when, where) and
  the gait statistics of the training data;
- :mod:`graspgen.refine.motion`: one body from start to grasp, posed onto the generated joints
  and markers, with planted feet.
"""

from graspgen.body.gait import GaitStatistics
from graspgen.refine.motion import BodyMotion, compose_motion, legs_of, settle_pose
from graspgen.refine.steps import StepPlan, count_steps, plan_steps

__all__ = [
    "BodyMotion",
    "GaitStatistics",
    "StepPlan",
    "compose_motion",
    "count_steps",
    "legs_of",
    "plan_steps",
    "settle_pose",
]
