"""Tiny stage models and hand-made batches for the stage tests (small dims, fast on one core)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh

from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

TINY_VAE = dict(
    dim=16,
    num_heads=2,
    encoder_depth=1,
    decoder_depth=1,
    object_centers=(32, 8),
    object_neighbors=8,
    refiner_dim=16,
    refiner_depth=1,
    refiner_heads=2,
)
TINY_INFILLING = dict(dim=16, depth=1, num_heads=2)
TINY_LIFTUP = dict(dim=16, depth=1, num_heads=2, decoder_depth=1)


def tiny_vae(**kw) -> GraspPoseVAE:
    return GraspPoseVAE(**{**TINY_VAE, **kw})


def tiny_infilling(**kw) -> TemporalInfilling:
    return TemporalInfilling(**{**TINY_INFILLING, **kw})


def tiny_liftup(**kw) -> LiftUp:
    return LiftUp(**{**TINY_LIFTUP, **kw})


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


@pytest.fixture(scope="session")
def stage_cache_dir(request, tmp_path_factory) -> str:
    """A cache root with ``motion/``, ``grasp_motion/``, ``grasp_pose/``, ``objects/``: the shared
    tiny synthetic cache when its fixture exists, else the data tests' tiny hand-made caches."""
    try:
        return str(request.getfixturevalue("synthetic_cache_dir"))
    except pytest.FixtureLookupError:
        pass
    from tests.data.conftest import write_tiny_caches

    root = tmp_path_factory.mktemp("stage_cache")
    write_tiny_caches(root)
    return str(root)


def _yaw_matrices(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.zeros(yaw.shape + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1], m[..., 2, 2] = c, -s, s, c, 1.0
    return m


def write_approach_cache(root, seed: int = 0, counts=(("train", 24), ("val", 6), ("test", 4))) -> None:
    """A small ``grasp_motion`` cache of approach-like clips that differ systematically from the
    linear interpolation of their end poses: eased timing, a turn interpolated in angle, a reach
    whose wrist arcs upward, a pelvis bob. (A stand-in until the synthetic approach motions exist.)"""
    from graspgen.data.cache import MotionCacheWriter

    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, 61)
    ease = s * s * (3 - 2 * s)
    objects = root / "objects"
    objects.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box((0.08, 0.08, 0.16)).export(objects / "box.ply")
    writer = MotionCacheWriter(root / "grasp_motion", source="synthetic", grasp_motion=True)
    offsets = rng.normal(scale=0.04, size=(143, 3))
    i = 0
    for split, count in counts:
        for _ in range(count):
            body = rng.normal(scale=0.12, size=(22, 3)) + [0.0, 0.0, 0.9]
            body[0] = [0.0, 0.0, 0.95]
            body[1], body[2] = [-0.1, 0.0, 0.9], [0.1, 0.0, 0.9]
            reach = np.zeros((22, 3))
            reach[21] = [0.1, rng.uniform(0.25, 0.45), rng.uniform(0.1, 0.3)]
            reach[19] = reach[21] * 0.5
            yaw0 = rng.uniform(-np.pi, np.pi)
            yaw = yaw0 + ease * rng.uniform(-0.6, 0.6)
            start = np.append(rng.uniform(-1.0, 1.0, 2), 0.0)
            heading = np.array([-np.sin(yaw0), np.cos(yaw0), 0.0])
            end = start + heading * rng.uniform(0.5, 1.2)
            local = body[None] + ease[:, None, None] * reach[None]
            local[:, 21, 2] += 0.15 * np.sin(np.pi * s)  # the wrist arcs up on its way
            local[:, :, 2] += 0.02 * np.sin(4 * np.pi * s)[:, None]  # gait bob
            rot = _yaw_matrices(yaw)
            place = start[None] + ease[:, None] * (end - start)[None]
            joints = np.einsum("tij,tnj->tni", rot, local) + place[:, None]
            markers = np.einsum("tij,tnj->tni", rot, local[:, np.arange(143) % 22] + offsets) + place[:, None]
            obj_t = np.tile(joints[-1, 21] + [0.0, 0.0, -0.05], (61, 1))
            writer.add_sequence(
                f"approach{i}", markers.astype(np.float32), joints.astype(np.float32),
                object_transl=obj_t.astype(np.float32), object_rotation=np.tile(np.eye(3, dtype=np.float32), (61, 1, 1)),
                source=f"approach{i}", subject=f"s{i % 8 + 1}", split=split, object="box", grasp_frame=60,
            )
            i += 1
    writer.finish()


@pytest.fixture(scope="session")
def approach_cache_dir(request, tmp_path_factory) -> str:
    """A cache root whose ``grasp_motion/`` clips an infiller can learn: the shared tiny synthetic
    cache when its fixture exists, else :func:`write_approach_cache`."""
    try:
        return str(request.getfixturevalue("synthetic_cache_dir"))
    except pytest.FixtureLookupError:
        pass
    root = tmp_path_factory.mktemp("approach_cache")
    write_approach_cache(root)
    return str(root)
