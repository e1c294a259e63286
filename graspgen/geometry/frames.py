"""Body and object frames shared by every module (docs/conventions.md).

World is z-up with the floor at z = 0. A *rigid floor transform* here is a rotation about
z followed by a horizontal translation; it never moves points vertically, so the floor stays
at z = 0 in every frame we use.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from graspgen.geometry.rotations import rotation_about_z

__all__ = [
    "FloorTransform",
    "forward_direction",
    "canonicalize_motion",
    "object_frame",
    "approach_frame",
    "body_frame",
    "to_pelvis_tokens",
    "from_pelvis_tokens",
    "LEFT_HIP",
    "RIGHT_HIP",
    "PELVIS",
]

PELVIS, LEFT_HIP, RIGHT_HIP = 0, 1, 2


def forward_direction(joints: Tensor) -> Tensor:
    """Facing direction of bodies on the floor plane.

    ``f = normalise(z × (right_hip − left_hip))`` with its z component removed; a body facing
    +y has its right hip at +x.

    Args:
        joints: ``(..., J, 3)`` with the SMPL-X body joint order (left hip 1, right hip 2).

    Returns:
        ``(..., 3)`` unit vectors with zero z.

    Pelvis, left hip at −x, right hip at +x: the body faces +y.

    >>> import torch
    >>> forward_direction(torch.tensor([[0.0, 0.0, 0.9], [-0.1, 0.0, 0.9], [0.1, 0.0, 0.9]]))
    tensor([0., 1., 0.])
    """
    across = joints[..., RIGHT_HIP, :] - joints[..., LEFT_HIP, :]
    up = torch.zeros_like(across)
    up[..., 2] = 1.0
    f = torch.cross(up, across, dim=-1)
    f = torch.cat([f[..., :2], torch.zeros_like(f[..., 2:])], dim=-1)
    return torch.nn.functional.normalize(f, dim=-1, eps=1e-8)


@dataclass
class FloorTransform:
    """``x_local = R @ (x_world − t)`` with ``R`` a rotation about z and ``t = (tx, ty, 0)``.

    Attributes:
        rotation: ``(B, 3, 3)``.
        translation: ``(B, 3)``, z component zero.

    The z of the translation is dropped, so heights never change; :meth:`invert` undoes :meth:`apply`:

    >>> import math, torch
    >>> T = FloorTransform.from_yaw_translation(torch.tensor([math.pi / 2]), torch.tensor([[1.0, 0.0, 5.0]]))
    >>> T.translation
    tensor([[1., 0., 0.]])
    >>> p = torch.tensor([[[2.0, 0.0, 0.5]]])
    >>> T.apply(p)[..., 2], T.invert(T.apply(p))
    (tensor([[0.5000]]), tensor([[[2.0000, 0.0000, 0.5000]]]))
    """

    rotation: Tensor
    translation: Tensor

    def apply(self, points: Tensor) -> Tensor:
        """World → local. ``points (B, ..., 3)`` → same shape."""
        b = points.shape[0]
        flat = points.reshape(b, -1, 3) - self.translation[:, None, :]
        return (flat @ self.rotation.transpose(1, 2)).reshape(points.shape)

    def invert(self, points: Tensor) -> Tensor:
        """Local → world, the exact inverse of :meth:`apply`."""
        b = points.shape[0]
        flat = points.reshape(b, -1, 3) @ self.rotation
        return (flat + self.translation[:, None, :]).reshape(points.shape)

    @property
    def yaw(self) -> Tensor:
        """``(B,)`` the rotation angle about z in radians."""
        return torch.atan2(self.rotation[:, 1, 0], self.rotation[:, 0, 0])

    @classmethod
    def from_yaw_translation(cls, yaw: Tensor, translation: Tensor) -> FloorTransform:
        """Build from ``yaw (B,)`` and ``translation (B, 3)`` (its z is dropped)."""
        t = translation.clone()
        t[:, 2] = 0.0
        return cls(rotation=rotation_about_z(yaw), translation=t)

    def to(self, *args, **kwargs) -> FloorTransform:
        return FloorTransform(self.rotation.to(*args, **kwargs), self.translation.to(*args, **kwargs))


def canonicalize_motion(joints: Tensor, frame: int = 0) -> tuple[Tensor, FloorTransform]:
    """Put motions in the canonical motion frame.

    The pelvis of frame ``frame`` goes to x = y = 0 (z unchanged) and that frame's forward
    direction becomes +y.

    Args:
        joints: ``(B, T, J, 3)`` world joints.
        frame: the reference frame index.

    Returns:
        ``(canonical joints (B, T, J, 3), transform)``; apply ``transform`` to any other
        points of the same motions (markers, object) and ``transform.invert`` to go back.

    A one-frame body at (2, 3) facing +x (left hip at +y): its pelvis goes above the origin and its
    right hip to +x of the left one (it now faces +y), a turn of pi/2:

    >>> import torch
    >>> joints = torch.tensor([[[[2.0, 3.0, 0.9], [2.0, 3.1, 0.9], [2.0, 2.9, 0.9]]]])  # (B, T, J, 3)
    >>> canonical, transform = canonicalize_motion(joints)
    >>> canonical[0, 0, 0], (canonical[0, 0, 2] - canonical[0, 0, 1]).round(decimals=4), transform.yaw
    (tensor([0.0000, 0.0000, 0.9000]), tensor([0.2000, 0.0000, 0.0000]), tensor([1.5708]))
    """
    ref = joints[:, frame]
    transform = body_frame(ref[:, PELVIS], ref[:, LEFT_HIP], ref[:, RIGHT_HIP])
    return transform.apply(joints), transform


def body_frame(origin: Tensor, left: Tensor, right: Tensor) -> FloorTransform:
    """The body-canonical frame of bodies given by a root point and a left and a right point.

    ``origin`` goes to x = y = 0 (z unchanged) and the body faces +y: the horizontal direction
    ``z × (right − left)`` becomes +y. :func:`canonicalize_motion` is this frame with the pelvis
    and hip joints; the grasp refiner uses it with waist markers
    (:func:`graspgen.body.markers.marker_body_frame`).

    Args:
        origin, left, right: ``(B, 3)`` world points.

    Returns:
        The :class:`FloorTransform` world → body frame.

    A body facing +x (left at +y, right at −y) is turned by +pi/2:

    >>> import torch
    >>> origin, left, right = torch.tensor([[[2.0, 3.0, 0.9]], [[2.0, 3.1, 0.9]], [[2.0, 2.9, 0.9]]])
    >>> frame = body_frame(origin, left, right)
    >>> frame.yaw, frame.translation
    (tensor([1.5708]), tensor([[2., 3., 0.]]))
    """
    fwd = forward_direction(torch.stack([origin, left, right], dim=-2))
    heading = torch.atan2(fwd[:, 1], fwd[:, 0])
    return FloorTransform.from_yaw_translation(torch.pi / 2 - heading, origin)


def object_frame(object_points: Tensor) -> FloorTransform:
    """The grasp frame: the object centroid at x = y = 0, z and orientation unchanged.

    Args:
        object_points: ``(B, P, 3)`` object surface points in world coordinates.

    Returns:
        A :class:`FloorTransform` with identity rotation. The object height is
        ``object_points.mean(1)[:, 2]``, which the transform leaves unchanged.

    >>> import torch
    >>> points = torch.tensor([[[1.0, 2.0, 0.0], [3.0, 2.0, 1.0]]])
    >>> object_frame(points).apply(points)
    tensor([[[-1.,  0.,  0.],
             [ 1.,  0.,  1.]]])
    """
    centroid = object_points.mean(dim=1)
    zero_yaw = torch.zeros(object_points.shape[0], dtype=object_points.dtype, device=object_points.device)
    return FloorTransform.from_yaw_translation(zero_yaw, centroid)


def approach_frame(object_points: Tensor, toward: Tensor) -> FloorTransform:
    """The approach frame: the object frame turned so that the body approaches along +y.

    The object centroid goes to x = y = 0 (z unchanged) and the horizontal direction from
    ``toward`` (a body's centroid, or the pelvis of the pose the body starts from) to the object
    centroid becomes +y: the body stands at −y, facing the object. Where ``toward`` lies
    (almost) above the centroid, the yaw is 0 (the plain :func:`object_frame`).

    Args:
        object_points: ``(B, P, 3)`` object surface points, world.
        toward: ``(B, 3)`` the point the body is at, world.

    Returns:
        A :class:`FloorTransform`; its ``apply`` maps world to the approach frame.

    A body 2 m to the −x side of the object ends up 2 m to its −y side, facing +y:

    >>> import torch
    >>> points = torch.tensor([[[1.0, 2.0, 0.0], [3.0, 2.0, 1.0]]])  # centroid (2, 2, 0.5)
    >>> body = torch.tensor([[0.0, 2.0, 0.0]])
    >>> approach_frame(points, body).apply(body[:, None]).round(decimals=4)
    tensor([[[ 0., -2.,  0.]]])
    """
    centroid = object_points.mean(dim=1)
    d = centroid[:, :2] - toward[:, :2]
    heading = torch.atan2(d[:, 1], d[:, 0])
    yaw = torch.where(d.norm(dim=-1) > 1e-6, torch.pi / 2 - heading, torch.zeros_like(heading))
    return FloorTransform.from_yaw_translation(yaw, centroid)


def to_pelvis_tokens(joints: Tensor) -> Tensor:
    """Infilling layout: token 0 = pelvis position, tokens 1..J = joints − pelvis.

    Args:
        joints: ``(B, T, J, 3)`` (canonical frame).

    Returns:
        ``(B, T, J + 1, 3)``.

    >>> import torch
    >>> joints = torch.tensor([[[[1.0, 2.0, 0.9], [1.0, 2.5, 0.4]]]])  # pelvis and one more joint
    >>> tokens = to_pelvis_tokens(joints)
    >>> tokens
    tensor([[[[ 1.0000,  2.0000,  0.9000],
              [ 0.0000,  0.0000,  0.0000],
              [ 0.0000,  0.5000, -0.5000]]]])
    >>> torch.equal(from_pelvis_tokens(tokens), joints)
    True
    """
    pelvis = joints[..., PELVIS : PELVIS + 1, :]
    return torch.cat([pelvis, joints - pelvis], dim=-2)


def from_pelvis_tokens(tokens: Tensor) -> Tensor:
    """Inverse of :func:`to_pelvis_tokens`: ``(B, T, J + 1, 3)`` → ``(B, T, J, 3)``."""
    return tokens[..., 1:, :] + tokens[..., :1, :]
