"""Every DataModule reads the built-in synthetic caches unchanged (the ``synthetic_cache_dir`` fixture)."""

from __future__ import annotations

import numpy as np
import torch

from graspgen.data import (
    FramesDataModule,
    GraspMotionDataModule,
    GraspPoseDataModule,
    MotionCache,
    MotionClipsDataModule,
    open_cache,
)
from graspgen.geometry.frames import FloorTransform, forward_direction


def _any_batch(dm):
    dm.setup()
    for name in ("train", "val", "test"):
        if len(dm.datasets[name]):
            return name, next(
                iter({"train": dm.train_dataloader, "val": dm.val_dataloader, "test": dm.test_dataloader}[name]())
            )
    raise AssertionError("empty DataModule")


def test_all_synthetic_caches_open(synthetic_cache_dir):
    from pathlib import Path

    for kind in ("motion", "grasp_motion", "grasp_pose"):
        cache = open_cache(Path(synthetic_cache_dir) / kind)
        assert cache.manifest["kind"] == kind and cache.manifest["source"] == "synthetic"


def test_frames_and_clips(synthetic_cache_dir):
    _, batch = _any_batch(FramesDataModule(synthetic_cache_dir, batch_size=4))
    assert batch["markers"].shape[1:] == (143, 3) and batch["joints"].shape[1:] == (22, 3)
    torch.testing.assert_close(batch["joints"][:, 0, :2], torch.zeros(len(batch["joints"]), 2), atol=1e-5, rtol=0)
    name, batch = _any_batch(MotionClipsDataModule(synthetic_cache_dir, batch_size=3, stride=15))
    b = batch["joints"].shape[0]
    assert (
        batch["tokens"].shape == (b, 61, 23, 3)
        and batch["markers"].shape == (b, 61, 143, 3)
        and batch["foot_contact"].shape == (b, 61, 4)
    )
    fwd = forward_direction(batch["joints"][:, 0])
    torch.testing.assert_close(fwd[:, 1], torch.ones(b), atol=1e-5, rtol=0)
    # The stored transform takes clips back to the cache's world rows.
    cache = MotionCache.open(f"{synthetic_cache_dir}/motion")
    dm = MotionClipsDataModule(synthetic_cache_dir, batch_size=3, stride=15)
    dm.setup()
    ds = dm.datasets[name]
    k = min(3, len(ds))
    clip = ds.__getitems__(list(range(k)))
    rows = ds.index[:k][:, None] + np.arange(61)
    world = FloorTransform.from_yaw_translation(clip["yaw"], clip["translation"]).invert(clip["joints"])
    torch.testing.assert_close(world, torch.from_numpy(cache.joints[rows]), atol=1e-5, rtol=0)
    np.testing.assert_array_equal(clip["foot_contact"].numpy(), cache.foot_contact[rows])


def test_grasp_pose_and_grasp_motion(synthetic_cache_dir):
    _, batch = _any_batch(GraspPoseDataModule(synthetic_cache_dir, batch_size=4))
    b = batch["markers"].shape[0]
    assert batch["object_points"].shape == (b, 2048, 3) and batch["object_contact"].shape == (b, 2048)
    torch.testing.assert_close(batch["object_points"].mean(1)[:, :2], torch.zeros(b, 2), atol=1e-4, rtol=0)
    _, batch = _any_batch(GraspMotionDataModule(synthetic_cache_dir, batch_size=2))
    b = batch["joints"].shape[0]
    assert batch["start_joints"].shape == (b, 22, 3) and batch["end_markers"].shape == (b, 143, 3)
    assert batch["object_points"].shape == (b, 2048, 3) and batch["object_id"].shape == (b,)
