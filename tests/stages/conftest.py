"""Tiny stage models and hand-made batches for the stage tests (small dims, fast on one core)."""

from __future__ import annotations

import math

import pytest
import torch

from tests.fixtures.stages import (  # noqa: F401  (the tests import them from here)
    TINY_INFILLING_BACKBONE,
    TINY_LIFTUP_BACKBONE,
    TINY_OBJECT_ENCODER,
    TINY_REFINER,
    TINY_VAE,
    tiny_infilling,
    tiny_liftup,
    tiny_vae,
)


def sphere_points(batch: int, count: int = 2048, radius: float = 0.05, seed: int = 0):
    """Points on a sphere (centroid at the origin) and their outward normals, ``(B, P, 3)`` each."""
    g = torch.Generator().manual_seed(seed)
    normals = torch.nn.functional.normalize(torch.randn(batch, count, 3, generator=g), dim=-1)
    return normals * radius, normals


def standing_joints(batch: int, seed: int = 0) -> torch.Tensor:
    """Plausible-ish world joints ``(B, 22, 3)``: random bodies with hips across x (facing +y),
    then a random yaw and floor position each."""
    g = torch.Generator().manual_seed(seed)
    body = torch.randn(batch, 22, 3, generator=g) * 0.15 + torch.tensor([0.0, 0.0, 0.9])
    body[:, 1] = torch.tensor([-0.1, 0.0, 0.9])
    body[:, 2] = torch.tensor([0.1, 0.0, 0.9])
    yaw = torch.rand(batch, generator=g) * 2 * math.pi
    c, s = yaw.cos(), yaw.sin()
    rot = torch.zeros(batch, 3, 3)
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    shift = torch.randn(batch, 1, 3, generator=g) * torch.tensor([2.0, 2.0, 0.0])
    return body @ rot.transpose(1, 2) + shift


@pytest.fixture
def grasp_batch() -> dict[str, torch.Tensor]:
    """A GraspPoseDataModule-like batch of 2 grasps (object frame)."""
    g = torch.Generator().manual_seed(1)
    points, normals = sphere_points(2)
    # one random "body" 0.5 m in front of the object, the second grasp from a side (yaw 90°)
    body = torch.randn(143, 3, generator=g) * 0.3 + torch.tensor([0.0, -0.5, 0.0])
    body[121:143] = points[0, :22] * 1.1  # right palm near the object
    rot = torch.tensor([[[1.0, 0, 0], [0, 1, 0], [0, 0, 1]], [[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]])
    markers = body @ rot.transpose(1, 2)
    marker_contact = torch.zeros(2, 143)
    marker_contact[:, 121:143] = 1.0
    object_contact = (points[..., 1] < -0.03).float()
    return dict(
        markers=markers,
        marker_contact=marker_contact,
        object_points=points,
        object_normals=normals,
        object_contact=object_contact,
        object_height=torch.tensor([0.8, 1.0]),
    )
