"""``GraspPipeline``: the three stages chained into whole-body grasping motions."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen.geometry.frames import object_frame

__all__ = ["GraspMotion", "GraspPipeline"]


@dataclass
class GraspMotion:
    """K generated grasping motions for one object and one start pose (world coordinates).

    Attributes:
        markers: ``(K, T, 143, 3)`` the lifted markers of every frame.
        joints: ``(K, T, 22, 3)`` the infilled joints.
        grasp_markers: ``(K, 143, 3)`` the grasp poses the motions end at (GraspPoseVAE output).
        grasp_joints: ``(K, 22, 3)`` their joints (marker→joint regressor).
        marker_contact: ``(K, 143)`` predicted marker contact probabilities at the grasp.
        object_contact: ``(K, P)`` predicted object-point contact probabilities.
        object_points: ``(P, 3)`` the object points the poses were generated for.
        start_joints: ``(22, 3)``.
        fps: frame rate of ``markers``/``joints``.
    """

    markers: Tensor
    joints: Tensor
    grasp_markers: Tensor
    grasp_joints: Tensor
    marker_contact: Tensor
    object_contact: Tensor
    object_points: Tensor
    start_joints: Tensor
    fps: float = 30.0
    metadata: dict = field(default_factory=dict)

    @property
    def num_samples(self) -> int:
        return self.markers.shape[0]

    @property
    def num_frames(self) -> int:
        return self.markers.shape[1]

    def to(self, *args, **kwargs) -> GraspMotion:
        moved = {k: v.to(*args, **kwargs) if isinstance(v, Tensor) else v for k, v in self.__dict__.items()}
        return GraspMotion(**moved)


class GraspPipeline(nn.Module):
    """Object + start pose → K whole-body grasping motions.

    1. ``pose.sample`` draws K grasp poses (143 markers) in the object frame (centroid at
       x = y = 0), which go back to the world;
    2. ``marker_to_joints`` turns them into 22 joints;
    3. ``infill.infill`` generates the T-frame joint motion from the start joints to each grasp;
    4. ``liftup.lift`` lifts every frame back to 143 markers.

    Any stage may be replaced by a module with the same method (``sample``, ``infill``, ``lift``,
    and a callable ``(B, 143, 3) → (B, 22, 3)`` for the regressor).

    Args:
        pose: a :class:`graspgen.stages.GraspPoseVAE` (or compatible).
        infill: a :class:`graspgen.stages.TemporalInfilling` (or compatible).
        liftup: a :class:`graspgen.stages.LiftUp` (or compatible).
        marker_to_joints: the marker→joint regressor.
    """

    def __init__(self, pose: nn.Module, infill: nn.Module, liftup: nn.Module, marker_to_joints: nn.Module) -> None:
        super().__init__()
        self.pose = pose
        self.infill = infill
        self.liftup = liftup
        self.marker_to_joints = marker_to_joints

    @classmethod
    def from_checkpoints(
        cls,
        pose_ckpt: str | os.PathLike,
        infill_ckpt: str | os.PathLike,
        liftup_ckpt: str | os.PathLike,
        regressor: str | os.PathLike,
        map_location: str | torch.device = "cpu",
    ) -> GraspPipeline:
        """Load the three stages from their checkpoints (``weights_only=True``) and the regressor.

        Args:
            pose_ckpt, infill_ckpt, liftup_ckpt: checkpoints of :class:`GraspPoseVAE`,
                :class:`TemporalInfilling` and :class:`LiftUp` (``graspgen fit`` or the demo).
            regressor: a cache folder holding ``joint_regressor.npy`` (every preprocessed or
                synthetic cache) or that ``.npy`` file itself.
        """
        from graspgen.data.regressor import JointRegressor, MarkerToJoints
        from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

        stages = []
        for stage_cls, path in ((GraspPoseVAE, pose_ckpt), (TemporalInfilling, infill_ckpt), (LiftUp, liftup_ckpt)):
            if not Path(path).is_file():
                raise FileNotFoundError(f"{stage_cls.__name__} checkpoint not found: {path}")
            stages.append(stage_cls.load_from_checkpoint(path, map_location=map_location, weights_only=True).eval())
        regressor = Path(regressor)
        weights = np.load(regressor, allow_pickle=False) if regressor.suffix == ".npy" else JointRegressor.load(regressor).weights
        return cls(*stages, MarkerToJoints(weights)).to(map_location).eval()

    @torch.no_grad()
    def generate(
        self,
        object_points: Tensor,
        object_normals: Tensor,
        start_joints: Tensor,
        num_samples: int = 4,
        generator: torch.Generator | None = None,
    ) -> GraspMotion:
        """Generate ``num_samples`` grasping motions.

        Args:
            object_points: ``(P, 3)`` object surface points, world (P = 2048 for the default models).
            object_normals: ``(P, 3)`` unit normals.
            start_joints: ``(22, 3)`` the start pose's joints, world, standing on the floor.
            num_samples: K.
            generator: for reproducible samples.

        Returns:
            :class:`GraspMotion`.
        """
        if object_points.dim() != 2 or object_points.shape[-1] != 3:
            raise ValueError(f"object_points must be (P, 3), got {tuple(object_points.shape)}")
        if object_normals.shape != object_points.shape:
            raise ValueError(f"object_normals must be {tuple(object_points.shape)} like object_points, got {tuple(object_normals.shape)}")
        if start_joints.shape != (22, 3):
            raise ValueError(f"start_joints must be (22, 3), got {tuple(start_joints.shape)}")
        device = next(self.parameters()).device
        points, normals, start = (x.to(device=device, dtype=torch.float32) for x in (object_points, object_normals, start_joints))
        k = num_samples

        frame = object_frame(points[None])
        local_points = frame.apply(points[None])
        height = points.mean(0)[2:3]
        grasp = self.pose.sample(local_points, normals[None], height, num_samples=k, generator=generator)
        grasp_markers = frame.invert(grasp.markers.reshape(1, -1, 3)).reshape(k, -1, 3)
        grasp_joints = self.marker_to_joints(grasp_markers)

        joints = self.infill.infill(start.expand(k, -1, -1), grasp_joints)
        markers = self.liftup.lift(joints)
        return GraspMotion(
            markers=markers,
            joints=joints,
            grasp_markers=grasp_markers,
            grasp_joints=grasp_joints,
            marker_contact=grasp.marker_contact.reshape(k, -1),
            object_contact=grasp.object_contact.reshape(k, -1),
            object_points=points,
            start_joints=start,
        )
