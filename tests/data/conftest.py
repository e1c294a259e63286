"""Fixtures of the data tests: tiny caches written with the cache writers.

The AMASS/GRAB fixture-file writers live in :mod:`tests.data.real_formats`.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspgen.data.cache import GraspPoseCacheWriter, MotionCacheWriter, object_seed
from graspgen.geometry.mesh import sample_surface


def _yaw_matrix(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.zeros(yaw.shape + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1], m[..., 2, 2] = c, -s, s, c, 1.0
    return m


def random_motion(rng: np.random.Generator, length: int) -> tuple[np.ndarray, np.ndarray]:
    """A rigid random body turning and walking: ``markers (L, 143, 3)``, ``joints (L, 22, 3)``."""
    joints0 = rng.normal(scale=0.2, size=(22, 3)) + [0, 0, 0.9]
    joints0[1], joints0[2] = [-0.1, 0.0, 0.9], [0.1, 0.0, 0.9]  # hips: faces +y at yaw 0
    markers0 = rng.normal(scale=0.3, size=(143, 3)) + [0, 0, 0.9]
    yaw = rng.uniform(-np.pi, np.pi) + np.linspace(0, 1, length)
    transl = rng.uniform(-2, 2, size=3) * [1, 1, 0] + np.linspace(0, 1, length)[:, None] * [0.5, 0.3, 0.0]
    rot = _yaw_matrix(yaw)
    joints = np.einsum("lij,nj->lni", rot, joints0) + transl[:, None]
    markers = np.einsum("lij,nj->lni", rot, markers0) + transl[:, None]
    return markers.astype(np.float32), joints.astype(np.float32)


def write_tiny_caches(root, seed: int = 0) -> None:
    """``root/{motion,grasp_motion,grasp_pose,objects}`` with a few sequences, clips and grasps."""
    rng = np.random.default_rng(seed)
    w = MotionCacheWriter(root / "motion", source="synthetic")
    for i, (length, split) in enumerate(((90, "train"), (70, "train"), (40, "train"), (65, "val"), (80, "test"))):
        w.add_sequence(f"seq{i}", *random_motion(rng, length), source=f"f{i}", subject=f"s{i + 1}", split=split)
    w.finish()

    (root / "objects").mkdir(parents=True, exist_ok=True)
    meshes = {"box": trimesh.creation.box((0.1, 0.2, 0.3)), "ball": trimesh.creation.icosphere(2, 0.05)}
    for name, mesh in meshes.items():
        mesh.export(root / "objects" / f"{name}.ply")

    w = MotionCacheWriter(root / "grasp_motion", source="synthetic", grasp_motion=True)
    for i, (obj, split) in enumerate((("box", "train"), ("ball", "train"), ("box", "test"))):
        markers, joints = random_motion(rng, 61)
        rot = np.tile(_yaw_matrix(np.array(rng.uniform(-3, 3))), (61, 1, 1))
        transl = np.tile(rng.uniform(-1, 1, 3) + [0, 0, 0.8], (61, 1))
        w.add_sequence(
            f"clip{i}",
            markers,
            joints,
            object_transl=transl,
            object_rotation=rot,
            split=split,
            object=obj,
            grasp_frame=60,
            subject=f"s{i + 1}",
        )
    w.finish()

    w = GraspPoseCacheWriter(root / "grasp_pose", source="synthetic")
    for name, split in (("box", "train"), ("ball", "test")):
        points, normals = sample_surface(meshes[name], 2048, seed=object_seed(name))
        w.add_object(name, points, normals, mesh_path=f"../objects/{name}.ply", split=split)
    for i in range(6):
        obj = ("box", "ball")[i % 2]
        rot = _yaw_matrix(np.array(rng.uniform(-3, 3)))
        w.add_grasp(
            rng.normal(size=(143, 3)) + [0, 0, 1],
            rng.normal(size=(22, 3)),
            rng.random(143) > 0.8,
            obj,
            rng.uniform(-1, 1, 3) + [0, 0, 0.8],
            rot,
            rng.random(2048) > 0.9,
            sequence=f"seq{i}",
            frame=i,
        )
    w.finish()


@pytest.fixture(scope="session")
def tiny_cache_root(tmp_path_factory):
    """A cache root written by :func:`write_tiny_caches` (shared, read-only)."""
    root = tmp_path_factory.mktemp("tiny_caches")
    write_tiny_caches(root)
    return root


# ----------------------------------------------------------------------------------------------
# AMASS / GRAB fixture files in the real formats, and their preprocessed caches


@pytest.fixture(scope="session")
def amass_root(tmp_path_factory):
    """A tiny AMASS tree (see :func:`tests.data.real_formats.write_amass_tree`)."""
    from tests.data.real_formats import write_amass_tree

    root = tmp_path_factory.mktemp("amass")
    write_amass_tree(root)
    return root


@pytest.fixture(scope="session")
def amass_cache(amass_root, smplx_model_dir, tmp_path_factory):
    """``(cache root, summary)`` of ``preprocess_amass`` on :func:`amass_root` (read-only)."""
    from graspgen.data.preprocess import preprocess_amass

    out = tmp_path_factory.mktemp("amass_cache")
    summary = preprocess_amass(amass_root, smplx_model_dir, out, progress=False, log=lambda s: None)
    return out, summary


@pytest.fixture(scope="session")
def grab_root(smplx_model_dir, tmp_path_factory):
    """A tiny GRAB root: s1/mug (male, train subject, test object), s2/box (female, train object)
    and s9/box (male, test subject)."""
    from tests.data.real_formats import write_grab_sequence

    root = tmp_path_factory.mktemp("grab")
    write_grab_sequence(root, smplx_model_dir, "s1", "mug", gender="male", seed=0)
    write_grab_sequence(root, smplx_model_dir, "s2", "box", gender="female", seed=1)
    write_grab_sequence(
        root, smplx_model_dir, "s9", "box", gender="male", seed=2, num_frames=280, grasp_start=230, lift_start=235
    )
    return root


@pytest.fixture(scope="session")
def grab_cache(grab_root, smplx_model_dir, tmp_path_factory):
    """``(cache root, summary)`` of ``preprocess_grab`` on :func:`grab_root` (read-only)."""
    from graspgen.data.preprocess import preprocess_grab

    out = tmp_path_factory.mktemp("grab_cache")
    summary = preprocess_grab(grab_root, smplx_model_dir, out, progress=False, log=lambda s: None)
    return out, summary
