"""The four roles of :class:`graspgen.GraspPipeline`, as structural types.

Any object with the right method fills a role — a graspgen stage, a baseline, your own model —
without subclassing anything (``isinstance(x, MotionInfiller)`` checks the method is there).
``examples/swap_stage.py`` plugs in a minimum-jerk infiller.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch
from torch import Tensor

__all__ = ["GraspSampler", "MotionInfiller", "MarkerLifter", "MarkerRegressor"]


@runtime_checkable
class GraspSampler(Protocol):
    """Grasp poses for objects, like :meth:`graspgen.stages.GraspPoseVAE.sample`.

    ``grasp_frame`` (optional attribute, default ``"object"``) says how the object is presented:
    ``"approach"`` — turned so that the start pose lies at −y (the body approaches along +y);
    ``"object"`` — only translated to x = y = 0.
    """

    def sample(
        self,
        object_points: Tensor,
        object_normals: Tensor,
        object_height: Tensor,
        num_samples: int = 1,
        generator: torch.Generator | None = None,
    ):
        """``(B, P, 3)`` points and normals (grasp frame), ``(B,)`` centroid heights → an object
        with ``markers (B, K, 143, 3)``, ``marker_contact (B, K, 143)`` and
        ``object_contact (B, K, P)`` probabilities."""


@runtime_checkable
class MotionInfiller(Protocol):
    """World start and end joints ``(B, 22, 3)`` → world motion ``(B, T, 22, 3)`` whose first
    and last frames are the given poses (like :meth:`graspgen.stages.TemporalInfilling.infill`)."""

    def infill(self, start_joints: Tensor, end_joints: Tensor) -> Tensor: ...


@runtime_checkable
class MarkerLifter(Protocol):
    """World joints ``(B, T, 22, 3)`` → world markers ``(B, T, 143, 3)``, frame by frame (like
    :meth:`graspgen.stages.LiftUp.lift`)."""

    def lift(self, joints: Tensor) -> Tensor: ...


@runtime_checkable
class MarkerRegressor(Protocol):
    """Markers ``(B, 143, 3)`` → joints ``(B, 22, 3)`` (like
    :class:`graspgen.body.regressor.MarkerToJoints`). It must commute with rotations about the
    vertical and horizontal translations (a linear map whose rows sum to one does)."""

    def __call__(self, markers: Tensor) -> Tensor: ...
