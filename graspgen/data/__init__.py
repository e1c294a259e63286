"""Readers of the real datasets, streaming caches and LightningDataModules (docs/cache-format.md)."""

from graspgen.data.cache import (
    CacheFormatError,
    GraspPoseCache,
    GraspPoseCacheWriter,
    MotionCache,
    MotionCacheWriter,
    file_sha256,
    foot_contact_labels,
    open_cache,
    read_manifest,
)
from graspgen.data.datamodules import (
    FramesDataModule,
    GraspMotionDataModule,
    GraspPoseDataModule,
    MotionClipsDataModule,
)

__all__ = [
    "FramesDataModule",
    "GraspMotionDataModule",
    "GraspPoseDataModule",
    "MotionClipsDataModule",
    "CacheFormatError",
    "GraspPoseCache",
    "GraspPoseCacheWriter",
    "MotionCache",
    "MotionCacheWriter",
    "file_sha256",
    "foot_contact_labels",
    "open_cache",
    "read_manifest",
]
