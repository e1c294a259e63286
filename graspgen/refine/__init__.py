"""Refinement of generated motions and grasps on the procedural body (docs/pipeline.md).

- :mod:`graspgen.refine.steps`: footsteps for a generated motion (which foot, when, where) and
  the gait statistics of the training data;
- :mod:`graspgen.refine.motion`: one body from start to grasp, posed onto the generated joints
  and markers, with planted feet;
- :mod:`graspgen.refine.grasp`: sampled grasps refined on the body — the hand on the object and
  not in it, the feet on the floor.
"""

from graspgen.body.gait import GaitStatistics
from graspgen.refine.grasp import GraspRefinement, RefinedGrasps, refine_grasps, stand_on_floor
from graspgen.refine.motion import BodyMotion, compose_motion, legs_of, person_poses, settle_pose
from graspgen.refine.steps import StepPlan, count_steps, plan_steps

__all__ = [
    "BodyMotion",
    "GaitStatistics",
    "GraspRefinement",
    "RefinedGrasps",
    "StepPlan",
    "compose_motion",
    "count_steps",
    "legs_of",
    "person_poses",
    "plan_steps",
    "refine_grasps",
    "settle_pose",
    "stand_on_floor",
]
