"""The 22 SMPL-X body joints shared by every stage (docs/conventions.md)."""

from __future__ import annotations

import torch
from torch import Tensor

from graspgen.geometry.frames import forward_direction

__all__ = [
    "JOINT_NAMES",
    "JOINT_PARENTS",
    "NUM_JOINTS",
    "FOOT_JOINTS",
    "LEG_JOINTS",
    "joint_index",
    "body_forward",
]

JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
)
NUM_JOINTS = len(JOINT_NAMES)

# SMPL-X kinematic tree restricted to the body joints; -1 marks the root.
JOINT_PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)

# Ankles and feet: the joints that touch the floor.
FOOT_JOINTS: tuple[int, ...] = (7, 8, 10, 11)
# Hips, knees, ankles and feet only (an earlier implementation put elbows and wrists here).
LEG_JOINTS: tuple[int, ...] = (1, 2, 4, 5, 7, 8, 10, 11)


def joint_index(name: str) -> int:
    """Index of a joint by name, e.g. ``joint_index("right_wrist") == 21``.

    >>> joint_index("right_wrist"), JOINT_NAMES[JOINT_PARENTS[joint_index("right_wrist")]]
    (21, 'right_elbow')
    """
    try:
        return JOINT_NAMES.index(name)
    except ValueError:
        raise KeyError(f"unknown joint {name!r}; known: {list(JOINT_NAMES)}") from None


def body_forward(joints: Tensor) -> Tensor:
    """Forward direction of bodies given as ``(..., 22, 3)`` joints → ``(..., 3)``.

    ``normalise(z × (right_hip − left_hip))`` on the floor plane: a body facing +y has its
    right hip at +x.

    Any leading shape, e.g. clips ``(B, T, 22, 3)`` → ``(B, T, 3)``:

    >>> import torch
    >>> joints = torch.zeros(2, 61, 22, 3)
    >>> joints[..., joint_index("left_hip"), 0], joints[..., joint_index("right_hip"), 0] = -0.1, 0.1
    >>> body_forward(joints).shape, body_forward(joints)[0, 0]
    (torch.Size([2, 61, 3]), tensor([0., 1., 0.]))
    """
    if joints.shape[-2] < 3:
        raise ValueError(f"expected (..., 22, 3) joints, got {tuple(joints.shape)}")
    return forward_direction(joints)


def parents_tensor() -> Tensor:
    """``(22,)`` parent indices as a LongTensor."""
    return torch.tensor(JOINT_PARENTS, dtype=torch.long)
