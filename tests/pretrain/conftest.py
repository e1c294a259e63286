"""Fixtures of the pretraining tests: the tiny synthetic cache, or a private stand-in."""

from __future__ import annotations

import numpy as np
import pytest

from graspgen.data.cache import MotionCacheWriter


def _walking_motion(rng: np.random.Generator, length: int) -> tuple[np.ndarray, np.ndarray]:
    """A rigid random body that walks and turns: ``markers (L, 143, 3)``, ``joints (L, 22, 3)``."""
    joints0 = rng.normal(scale=0.2, size=(22, 3)) + [0.0, 0.0, 0.9]
    joints0[1], joints0[2] = [-0.1, 0.0, 0.9], [0.1, 0.0, 0.9]  # hips: facing +y at yaw 0
    markers0 = joints0[np.arange(143) % 22] + rng.normal(scale=0.05, size=(143, 3))
    yaw = rng.uniform(-np.pi, np.pi) + np.linspace(0.0, 1.0, length)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.zeros((length, 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    transl = np.linspace(0.0, 1.0, length)[:, None] * [0.6, 0.3, 0.0]
    joints = np.einsum("lij,nj->lni", rot, joints0) + transl[:, None]
    markers = np.einsum("lij,nj->lni", rot, markers0) + transl[:, None]
    return markers.astype(np.float32), joints.astype(np.float32)


@pytest.fixture(scope="session")
def pretrain_cache_dir(request, tmp_path_factory) -> str:
    """A cache root holding ``motion/``: the shared ``synthetic_cache_dir`` when it exists,
    else a few walking sequences (train/val/test) written with the cache writer."""
    try:
        return str(request.getfixturevalue("synthetic_cache_dir"))
    except pytest.FixtureLookupError:
        pass
    root = tmp_path_factory.mktemp("pretrain_cache")
    rng = np.random.default_rng(0)
    writer = MotionCacheWriter(root / "motion", source="synthetic")
    for i, (length, split) in enumerate(((90, "train"), (80, "train"), (70, "val"), (70, "test"))):
        writer.add_sequence(
            f"walk{i}", *_walking_motion(rng, length), source=f"walk{i}", subject=f"s{i + 1}", split=split
        )
    writer.finish()
    return str(root)
