"""LightningDataModules over the caches of ``docs/cache-format.md``.

Every DataModule reads any cache of its kind (``graspgen preprocess amass|grab`` or the synthetic
generator). ``cache_dir`` may be the cache folder itself (holding ``manifest.json``) or a cache root
holding ``motion/``, ``grasp_motion/``, ``grasp_pose/``.

Batches are dicts of tensors, fetched a whole batch at a time: the datasets implement
``__getitems__`` so the DataLoader asks for all indices of a batch at once and every array is read
with one fancy index into its memory map (no per-sample Python loop, no per-sample file access).

Splits come from the ``split`` field the preprocessor wrote per sequence / grasp (docs/conventions.md#dataset-formats:
GRAB motion s1–s8 train / s9–s10 test; AMASS train / val sub-datasets; grasp poses hold out
objects; ``"holdout"`` grasps, a train object's grasps by a test subject, are selected by no
default) and are selected with ``train_splits``, ``val_splits``, ``test_splits``. Validation never
uses the test splits: when the ``val_splits`` select nothing, a seeded 10 % (at least one) of the
train sequences (whole sequences, so no sequence is on both sides; for grasp poses whole source
sequences of grasps) is carved out of train for validation, with a warning. ``train_fraction``
keeps a seeded random fraction of the train split (data-efficiency experiments).
"""

from __future__ import annotations

import abc
import inspect
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from lightning.pytorch import LightningDataModule
from torch import Tensor
from torch.utils.data import DataLoader, Dataset, default_collate

from graspgen.data.cache import (
    CacheFormatError,
    GraspPoseCache,
    MotionCache,
    read_manifest,
)
from graspgen.data.objects import ObjectTable, load_object_table, object_sample_orders
from graspgen.geometry.frames import (
    FloorTransform,
    approach_frame,
    canonicalize_motion,
    object_frame,
    to_pelvis_tokens,
)

_log = logging.getLogger(__name__)

__all__ = [
    "FramesDataModule",
    "MotionClipsDataModule",
    "GraspPoseDataModule",
    "GraspMotionDataModule",
    "FramesDataset",
    "MotionClipsDataset",
    "GraspPoseDataset",
    "GraspMotionDataset",
    "GraspFrames",
    "ClipPoses",
    "resolve_cache_dir",
    "clip_window_starts",
    "object_sample_orders",
]


def resolve_cache_dir(cache_dir: str | os.PathLike, kinds: tuple[str, ...]) -> Path:
    """The folder of a cache of one of ``kinds``: ``cache_dir`` itself or ``cache_dir/<kind>``.

    Raises:
        CacheFormatError: neither holds a finished cache of those kinds.
    """
    root = Path(cache_dir)
    if (root / "manifest.json").is_file():
        read_manifest(root, kinds)  # raises on a wrong kind
        return root
    for kind in kinds:
        if (root / kind / "manifest.json").is_file():
            return root / kind
    raise CacheFormatError(
        f"{root}: no finished cache of kind {' or '.join(kinds)} "
        f"(looked for {root}/manifest.json and {root}/<kind>/manifest.json)"
    )


def clip_window_starts(starts: np.ndarray, lengths: np.ndarray, clip_length: int, stride: int) -> np.ndarray:
    """First rows of every ``clip_length`` window taken every ``stride`` frames inside each sequence.

    Args:
        starts, lengths: ``(S,)`` sequence start rows and lengths.

    Returns:
        ``(W,)`` int64 window start rows; sequences shorter than ``clip_length`` give none.
    """
    if stride < 1:
        raise ValueError(f"stride must be ≥ 1, got {stride}")
    counts = np.maximum((lengths - clip_length) // stride + 1, 0)
    if counts.sum() == 0:
        return np.zeros(0, dtype=np.int64)
    seq = np.repeat(np.arange(len(starts)), counts)
    first = np.cumsum(counts) - counts
    offset = (np.arange(counts.sum()) - first[seq]) * stride
    return (starts[seq] + offset).astype(np.int64)


def _collate(data):
    """Batches from ``__getitems__`` are already dicts of batched tensors."""
    return data if isinstance(data, dict) else default_collate(data)


def _t(a: np.ndarray) -> Tensor:
    return torch.from_numpy(np.ascontiguousarray(a))


class _BatchedDataset(Dataset, abc.ABC):
    """Map-style dataset over index rows of a cache, fetched a batch at a time.

    The memory maps are opened lazily in each process (they are not pickled to workers).
    """

    def __init__(self, cache_path: Path, index: np.ndarray, train: bool = False) -> None:
        self.cache_path = Path(cache_path)
        self.index = np.asarray(index, dtype=np.int64)
        self.train = train
        self._cache = None

    @abc.abstractmethod
    def _open(self):
        """The opened cache this dataset reads."""

    @property
    def cache(self):
        if self._cache is None:
            self._cache = self._open()
        return self._cache

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_cache"] = None
        return state

    def __len__(self) -> int:
        return len(self.index)

    def __getitems__(self, indices) -> dict[str, Tensor]:
        return self.fetch(self.index[np.asarray(indices, dtype=np.int64)])

    def __getitem__(self, i: int) -> dict[str, Tensor]:
        return {k: v[0] for k, v in self.fetch(self.index[[int(i)]]).items()}

    @abc.abstractmethod
    def fetch(self, rows: np.ndarray) -> dict[str, Tensor]:
        """The batch of cache rows ``rows (B,)``."""


class FramesDataset(_BatchedDataset):
    """Single frames of a motion cache, each in its own canonical frame.

    Batch: ``markers (B, 143, 3)``, ``joints (B, 22, 3)`` with the pelvis at x = y = 0, facing +y,
    z kept.
    """

    def _open(self) -> MotionCache:
        return MotionCache.open(self.cache_path)

    def fetch(self, rows: np.ndarray) -> dict[str, Tensor]:
        c = self.cache
        joints = _t(c.joints[rows])[:, None]  # (B, 1, 22, 3)
        canon, transform = canonicalize_motion(joints)
        markers = transform.apply(_t(c.markers[rows]))
        return {"markers": markers, "joints": canon[:, 0]}


def _clip_batch(c: MotionCache, rows: np.ndarray, clip_length: int) -> tuple[dict[str, Tensor], FloorTransform]:
    """Canonical clips starting at ``rows (B,)``; see :class:`MotionClipsDataset`."""
    frames = (rows[:, None] + np.arange(clip_length)).reshape(-1)
    b = len(rows)
    joints = _t(c.joints[frames]).reshape(b, clip_length, -1, 3)
    markers = _t(c.markers[frames]).reshape(b, clip_length, -1, 3)
    contact = _t(c.foot_contact[frames]).reshape(b, clip_length, 4)
    canon, transform = canonicalize_motion(joints)
    batch = {
        "joints": canon,
        "tokens": to_pelvis_tokens(canon),
        "markers": transform.apply(markers),
        "foot_contact": contact,
        "yaw": transform.yaw,
        "translation": transform.translation,
    }
    return batch, transform


class MotionClipsDataset(_BatchedDataset):
    """``clip_length``-frame windows of a motion cache in the canonical motion frame.

    Batch: ``joints (B, T, 22, 3)``, ``tokens (B, T, 23, 3)`` (pelvis-token layout),
    ``markers (B, T, 143, 3)``, ``foot_contact (B, T, 4)`` bool (joints 7, 8, 10, 11),
    ``yaw (B,)`` and ``translation (B, 3)``: the :class:`FloorTransform` that canonicalised the
    clip (``FloorTransform.from_yaw_translation(yaw, translation).invert`` gives world back).
    """

    def __init__(self, cache_path: Path, index: np.ndarray, clip_length: int = 61, train: bool = False) -> None:
        super().__init__(cache_path, index, train)
        self.clip_length = clip_length

    def _open(self) -> MotionCache:
        return MotionCache.open(self.cache_path)

    def fetch(self, rows: np.ndarray) -> dict[str, Tensor]:
        return _clip_batch(self.cache, rows, self.clip_length)[0]


@dataclass
class ClipPoses:
    """Where a batch of B grasp_motion clips of T frames lies in the world.

    Attributes:
        canonical: the :class:`FloorTransform` world → each clip's canonical frame (B), as the
            batch's ``yaw`` and ``translation`` give it (``from_yaw_translation``: within ~1e-7 of
            the one that canonicalised the clips, and the same bit for bit as any reader of those
            keys builds).
        object_rotation: ``(B, T, 3, 3)`` the object's pose in every frame, mesh → world
            (``world = R @ v + t``, docs/cache-format.md).
        object_translation: ``(B, T, 3)`` metres.
    """

    canonical: FloorTransform
    object_rotation: Tensor
    object_translation: Tensor


class GraspMotionDataset(MotionClipsDataset):
    """Clips of a grasp_motion cache ending at the grasp, with their end poses and the object.

    Batch: the :class:`MotionClipsDataset` keys plus ``start_joints``, ``end_joints (B, 22, 3)``,
    ``start_markers``, ``end_markers (B, 143, 3)`` (canonical), ``object_points (B, P, 3)``: the
    object's surface points posed at the grasp (last) frame, in the clip's canonical frame, and
    ``object_id (B,)``: the row of the object table.

    Args:
        object_of_row: ``(W,)`` object-table row of each clip (parallel to ``index``).
        objects: the :class:`ObjectTable` (points ``(O, P, 3)`` in the object mesh frame).
        sequence_of_row: ``(W,)`` the ``sequences.json`` index each clip was cut from (parallel to
            ``index``; :meth:`clip_sequences`), or ``None`` when unknown.
    """

    def __init__(
        self,
        cache_path: Path,
        index: np.ndarray,
        object_of_row: np.ndarray,
        objects: ObjectTable,
        clip_length: int = 61,
        train: bool = False,
        sequence_of_row: np.ndarray | None = None,
    ) -> None:
        super().__init__(cache_path, index, clip_length, train)
        self.object_of_row = np.asarray(object_of_row, dtype=np.int64)
        self.objects = objects
        self.sequence_of_row = None if sequence_of_row is None else np.asarray(sequence_of_row, dtype=np.int64)

    def __getitems__(self, indices) -> dict[str, Tensor]:
        return self.fetch_clips(indices)[0]

    def __getitem__(self, i: int) -> dict[str, Tensor]:
        return {k: v[0] for k, v in self.__getitems__([int(i)]).items()}

    def fetch_clips(self, indices) -> tuple[dict[str, Tensor], ClipPoses]:
        """The batch of clips ``indices (B,)`` (positions in this dataset, as ``__getitems__``) and
        their :class:`ClipPoses`: the canonical frames and the object's pose in all T frames, so a
        caller can take any point of the clip back to the world or into the object's mesh frame."""
        indices = np.asarray(indices, dtype=np.int64)
        rows, object_ids = self.index[indices], self.object_of_row[indices]
        c = self.cache
        batch, transform = _clip_batch(c, rows, self.clip_length)
        b, t = len(rows), self.clip_length
        frames = (rows[:, None] + np.arange(t)).reshape(-1)
        rot = _t(c.object_rotation[frames]).reshape(b, t, 3, 3)
        transl = _t(c.object_transl[frames]).reshape(b, t, 3)
        # the grasp (last) frame's pose places the object's points (contiguous: the same matmul as one frame read alone)
        last_rot, last_transl = rot[:, -1].contiguous(), transl[:, -1].contiguous()
        points = _t(self.objects.points[object_ids]) @ last_rot.transpose(1, 2) + last_transl[:, None]
        batch.update(
            start_joints=batch["joints"][:, 0],
            end_joints=batch["joints"][:, -1],
            start_markers=batch["markers"][:, 0],
            end_markers=batch["markers"][:, -1],
            object_points=transform.apply(points),
            object_id=_t(object_ids),
        )
        canonical = FloorTransform.from_yaw_translation(batch["yaw"], batch["translation"])
        return batch, ClipPoses(canonical, rot, transl)

    def clip_sequences(self, indices) -> list[dict]:
        """The ``sequences.json`` records the clips ``indices`` were cut from (each clip is the
        ``clip_length`` frames ending at its sequence's grasp frame).

        Raises:
            ValueError: the dataset was made without ``sequence_of_row``.
        """
        if self.sequence_of_row is None:
            raise ValueError("this GraspMotionDataset was made without sequence_of_row")
        seqs = self.cache.sequences
        return [seqs[int(s)] for s in self.sequence_of_row[np.asarray(indices, dtype=np.int64)]]


GRASP_FRAMES = ("approach", "object")
APPROACH_SOURCES = ("grasp", "random")  # where the approach frame's body direction comes from


@dataclass
class GraspFrames:
    """Where a batch of B grasps of a :class:`GraspPoseDataset` lies in the world.

    Attributes:
        frame: the :class:`FloorTransform` world → the grasp frame of the batch (B) the dataset
            built (jitter and yaw augmentation included), as the batch's ``frame_yaw`` and
            ``frame_translation`` give it (``from_yaw_translation``: within ~1e-7 of the built one,
            and the same bit for bit as any reader of those keys builds).
        object_rotation: ``(B, 3, 3)`` the object's pose of each grasp, mesh → world.
        object_translation: ``(B, 3)`` metres.
    """

    frame: FloorTransform
    object_rotation: Tensor
    object_translation: Tensor

    def to_mesh(self, points: Tensor) -> Tensor:
        """Points ``(B, M, 3)`` of the batch's grasp frame → the object's mesh frame
        ``Rᵀ(world − t)``, ``(B, M, 3)`` (metres)."""
        return (self.frame.invert(points) - self.object_translation[:, None]) @ self.object_rotation


class GraspPoseDataset(_BatchedDataset):
    """Grasps of a grasp_pose cache in the grasp frame the model learns in.

    The object's points are posed with the grasp's object pose. Two frames, both with the posed
    points' centroid at x = y = 0 (z kept):

    - ``"approach"`` (default): turned about the vertical so that the body centroid → object
      centroid direction is +y (:func:`graspgen.geometry.approach_frame`); the body always
      stands at −y. In training the turn is jittered by a uniform ``±approach_jitter`` degrees.
      A pipeline turns the object into the approach frame of its *start pose* before sampling,
      so the sampled body stands on the side of the object that faces the start. With
      ``approach_from="random"`` the direction is not the recorded body's but a uniformly random
      one, seeded per cache row (``direction_seed``): the evaluation's condition is then the
      object alone, and never tells a model the side the recorded person stood on.
    - ``"object"``: the world orientation kept; with ``yaw_augmentation`` a uniform random yaw
      in training (the paper's protocol; a VAE whose latent does not carry the yaw then decodes
      the yaw-average of a body, docs/stages.md).

    Batch: ``markers (B, 143, 3)``, ``marker_contact (B, 143)`` float, ``object_points (B, P, 3)``,
    ``object_normals (B, P, 3)``, ``object_contact (B, P)`` float, ``object_height (B,)`` (centroid z),
    ``object_id (B,)`` int64, ``frame_yaw (B,)`` and ``frame_translation (B, 3)`` (the
    :class:`~graspgen.geometry.FloorTransform` from world to this frame), and with
    ``sample_order_length`` S > 0 ``object_sample_order (B, S)`` int64: the farthest-point-sampling
    order of the object's points (indices into P), computed once per object when the dataset is
    made (:func:`object_sample_orders`); FPS depends only on distances, so it is the order of the
    posed, framed points too.

    Args:
        sample_order_length: S (0: no ``object_sample_order`` key).
        sample_orders: ``(O, S)`` precomputed orders (e.g. shared by the train/val/test datasets of
            one DataModule); computed from :attr:`objects` when ``None``.
        objects: the cache's :class:`ObjectTable` (e.g. shared by one DataModule's datasets); read
            from the cache when ``None``.
        approach_from: ``"grasp"`` (the recorded grasp's body centroid; training) or ``"random"``
            (a random horizontal direction per row; evaluation), ``frame="approach"`` only.
        direction_seed: the seed of those random directions (row ``r`` always gets the same one).
    """

    def __init__(
        self,
        cache_path: Path,
        index: np.ndarray,
        train: bool = False,
        yaw_augmentation: bool = True,
        frame: str = "approach",
        approach_jitter: float = 10.0,
        sample_order_length: int = 512,
        sample_orders: np.ndarray | None = None,
        objects: ObjectTable | None = None,
        approach_from: str = "grasp",
        direction_seed: int = 0,
    ) -> None:
        super().__init__(cache_path, index, train)
        self._objects = objects
        if frame not in GRASP_FRAMES:
            raise ValueError(f"frame must be one of {GRASP_FRAMES}, got {frame!r}")
        if approach_from not in APPROACH_SOURCES:
            raise ValueError(f"approach_from must be one of {APPROACH_SOURCES}, got {approach_from!r}")
        self.approach_from = approach_from
        self.direction_seed = int(direction_seed)
        if sample_order_length < 0:
            raise ValueError(
                f"sample_order_length must be ≥ 0 (0 turns object_sample_order off), got {sample_order_length}"
            )
        self.yaw_augmentation = yaw_augmentation
        self.frame = frame
        self.approach_jitter = float(approach_jitter)
        self.sample_order_length = int(sample_order_length)
        self.sample_orders: np.ndarray | None = None
        if self.sample_order_length > 0:
            if sample_orders is None:
                sample_orders = self.objects.sample_orders(self.sample_order_length)
            sample_orders = np.asarray(sample_orders, dtype=np.int64)
            if sample_orders.ndim != 2:
                raise ValueError(f"sample_orders must have shape (O, S), got {sample_orders.shape}")
            self.sample_orders = sample_orders

    def _open(self) -> GraspPoseCache:
        return GraspPoseCache.open(self.cache_path)

    @property
    def objects(self) -> ObjectTable:
        """The cache's :class:`ObjectTable` (its points and normals pose every batch's object)."""
        if self._objects is None:
            self._objects = ObjectTable.from_grasp_pose_cache(self.cache)
        return self._objects

    def random_directions(self, rows: np.ndarray) -> Tensor:
        """``(B, 2)`` unit horizontal directions, one per cache row, the same for a row whatever
        the batch (seeded by ``direction_seed`` and the row)."""
        angles = [np.random.default_rng((self.direction_seed, int(r))).uniform(0, 2 * math.pi) for r in rows]
        a = torch.tensor(angles, dtype=torch.float64)
        return torch.stack([a.cos(), a.sin()], dim=-1)

    def grasp_frame(self, points: Tensor, markers: Tensor, rows: np.ndarray | None = None) -> FloorTransform:
        """World → this dataset's grasp frame for posed object ``points (B, P, 3)`` and grasp
        ``markers (B, 143, 3)`` (world) of cache ``rows (B,)`` (needed with ``approach_from="random"``)."""
        b = len(points)
        if self.frame == "approach":
            if self.approach_from == "random":
                if rows is None:
                    raise ValueError('approach_from="random" needs the cache rows of the batch')
                # a point 1 m from the centroid: the body's side of a random approach
                away = points.mean(dim=1).clone()
                away[:, :2] -= self.random_directions(rows).to(points.dtype)
                frame = approach_frame(points, away)
            else:
                frame = approach_frame(points, markers.mean(dim=1))
            if self.train and self.approach_jitter > 0:
                jitter = (torch.rand(b, dtype=points.dtype) * 2 - 1) * math.radians(self.approach_jitter)
                frame = FloorTransform.from_yaw_translation(frame.yaw + jitter, frame.translation)
            return frame
        frame = object_frame(points)
        if self.train and self.yaw_augmentation:
            yaw = torch.rand(b, dtype=points.dtype) * (2 * math.pi)
            frame = FloorTransform.from_yaw_translation(yaw, frame.translation)
        return frame

    def fetch(self, rows: np.ndarray) -> dict[str, Tensor]:
        return self.fetch_with_frames(rows)[0]

    def fetch_with_frames(self, rows: np.ndarray) -> tuple[dict[str, Tensor], GraspFrames]:
        """The batch of cache rows ``rows (B,)`` and its :class:`GraspFrames` (the grasp frame the
        batch was put in and the object poses), e.g. to measure batch points against the mesh."""
        c = self.cache
        oid = np.asarray(c.object_id[rows])
        rot = _t(c.object_rotation[rows])
        transl = _t(c.object_transl[rows])
        points = _t(self.objects.points[oid]) @ rot.transpose(1, 2) + transl[:, None]
        normals = _t(self.objects.normals[oid]) @ rot.transpose(1, 2)
        markers = _t(c.markers[rows])
        frame = self.grasp_frame(points, markers, rows)
        batch = {
            "markers": frame.apply(markers),
            "marker_contact": _t(c.marker_contact[rows]).float(),
            "object_points": frame.apply(points),
            "object_normals": normals @ frame.rotation.transpose(1, 2),
            "object_contact": _t(c.object_contact[rows]).float(),
            "object_height": points.mean(dim=1)[:, 2],
            "object_id": _t(oid),
            "frame_yaw": frame.yaw,
            "frame_translation": frame.translation,
            **({"object_sample_order": _t(self.sample_orders[oid])} if self.sample_orders is not None else {}),
        }
        recorded = FloorTransform.from_yaw_translation(batch["frame_yaw"], batch["frame_translation"])
        return batch, GraspFrames(recorded, rot, transl)


# ----------------------------------------------------------------------------------------------
# DataModules


VAL_CARVE_FRACTION = 0.1  # share of the train sequences carved out for validation when val is empty
VAL_CARVE_SEED = 0  # fixed: the carved val split does not change with fraction_seed


def _seeded_subset(
    units: np.ndarray, fraction: float, seed: int, at_least: int = 1, at_most: int | None = None
) -> np.ndarray:
    """Sorted positions into ``units (U,)`` of a seeded random ``round(fraction · U)`` of them,
    clamped to ``[at_least, at_most]`` (and to U)."""
    n = len(units)
    k = min(max(int(fraction * n + 0.5), at_least), n if at_most is None else min(at_most, n))
    if k >= n:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=k, replace=False))


def _sequence_units(cache: MotionCache, splits: tuple[str, ...]) -> np.ndarray:
    """``(S,)`` int64 indices (into ``cache.sequences``, row order) of the sequences in ``splits``."""
    return np.array([i for i, s in enumerate(cache.sequences) if s["split"] in splits], dtype=np.int64)


def _starts_lengths(cache: MotionCache, units: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(S,)`` start rows and ``(S,)`` lengths of the sequences ``units``."""
    seqs = [cache.sequences[int(u)] for u in units]
    return np.array([s["start"] for s in seqs], dtype=np.int64), np.array([s["length"] for s in seqs], dtype=np.int64)


class _CacheDataModule(LightningDataModule, abc.ABC):
    """Split selection common to the DataModules.

    A subclass lists the *units* of some splits (:meth:`_select`: sequence indices for motion
    caches, grasp rows for grasp_pose) and makes a dataset of units (:meth:`_make`). On top:

    * validation never uses the test splits: when ``val_splits`` give an empty dataset, a seeded
      :data:`VAL_CARVE_FRACTION` (10 %, at least one) of the train groups (:meth:`_groups`: whole
      sequences) is moved from train to val, with a warning;
    * ``train_fraction`` keeps a seeded random fraction of the (remaining) train units (at least
      one); val and test are untouched.

    Raises:
        ValueError: ``train_fraction`` outside (0, 1].
    """

    kinds: tuple[str, ...] = ()

    def __init__(
        self,
        cache_dir: str,
        batch_size: int,
        num_workers: int = 0,
        train_splits: tuple[str, ...] = ("train",),
        val_splits: tuple[str, ...] = ("val",),
        test_splits: tuple[str, ...] = ("test",),
        pin_memory: bool = False,
        train_fraction: float = 1.0,
        fraction_seed: int = 0,
    ) -> None:
        super().__init__()
        if not (isinstance(train_fraction, (int, float)) and 0 < train_fraction <= 1):
            raise ValueError(
                f"train_fraction must be in (0, 1] (the share of the train split kept), got {train_fraction!r}"
            )
        self.cache_dir = cache_dir
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.train_splits = tuple(train_splits)
        self.val_splits = tuple(val_splits)
        self.test_splits = tuple(test_splits)
        self.pin_memory = pin_memory
        self.train_fraction = float(train_fraction)
        self.fraction_seed = int(fraction_seed)
        self.val_carved_from_train = False
        self.datasets: dict[str, Dataset] = {}

    @staticmethod
    def _base_args(init_locals: dict) -> dict:
        """The arguments of this class's ``__init__``, taken by name from ``locals()`` of a subclass
        ``__init__``. Each subclass lists them again in its own signature, typed and with its
        defaults, because LightningCLI and ``save_hyperparameters()`` read that signature (behind a
        ``**kwargs`` they would be gone from ``inspect.signature`` and from each class's own help
        text); here the list of names is written once."""
        names = list(inspect.signature(_CacheDataModule.__init__).parameters)[1:]
        return {name: init_locals[name] for name in names}

    @property
    def cache_path(self) -> Path:
        return resolve_cache_dir(self.cache_dir, self.kinds)

    @abc.abstractmethod
    def _select(self, splits: tuple[str, ...]) -> np.ndarray:
        """``(U,)`` int64 ids of the units (sequences or grasps) whose ``split`` is in ``splits``."""

    @abc.abstractmethod
    def _make(self, units: np.ndarray, train: bool) -> Dataset:
        """The dataset of the units ``units (U,)``."""

    def _groups(self, units: np.ndarray) -> np.ndarray:
        """``(U,)`` the group of each unit: validation is carved out of train by whole groups
        (default: each unit, i.e. each sequence, is its own group)."""
        return np.asarray(units)

    def _dataset(self, splits: tuple[str, ...], train: bool) -> Dataset:
        """The dataset of the sequences/grasps whose ``split`` is in ``splits`` (no fraction)."""
        return self._make(self._select(splits), train)

    def setup(self, stage: str | None = None) -> None:
        if self.datasets:
            return
        train_units = self._select(self.train_splits)
        val = self._dataset(self.val_splits, train=False)
        if len(val) == 0:
            groups = self._groups(train_units)
            names = np.unique(groups)
            if len(names) >= 2:
                picked = names[_seeded_subset(names, VAL_CARVE_FRACTION, VAL_CARVE_SEED, at_most=len(names) - 1)]
                in_val = np.isin(groups, picked)
                val = self._make(train_units[in_val], train=False)
                train_units = train_units[~in_val]
                self.val_carved_from_train = True
                _log.warning(
                    "%s: no samples in val splits %s; validating on %d of the %d train sequences (a seeded %d %%, "
                    "removed from training), never on test. Hold out a proper val split instead (GRAB: "
                    "`graspgen preprocess grab --val-subjects s8`, the default; AMASS: `--val-datasets`)",
                    self.cache_path, self.val_splits, len(picked), len(names), round(100 * VAL_CARVE_FRACTION),
                )  # fmt: skip
            else:
                _log.warning(
                    "%s: no samples in val splits %s and too few train sequences (%d) to carve a val split out of; "
                    "validation is empty (it never uses test)", self.cache_path, self.val_splits, len(names),
                )  # fmt: skip
        if self.train_fraction < 1 and len(train_units):
            train_units = train_units[_seeded_subset(train_units, self.train_fraction, self.fraction_seed)]
        self.datasets["train"] = self._make(train_units, train=True)
        self.datasets["val"] = val
        self.datasets["test"] = self._dataset(self.test_splits, train=False)

    def _loader(self, name: str, shuffle: bool) -> DataLoader:
        if not self.datasets:
            self.setup()
        return DataLoader(
            self.datasets[name],
            batch_size=self.batch_size,
            shuffle=shuffle,
            num_workers=self.num_workers,
            collate_fn=_collate,
            pin_memory=self.pin_memory,
            persistent_workers=self.num_workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)

    def predict_dataloader(self) -> DataLoader:
        """The test split, in order (``graspgen predict`` writes one file per batch)."""
        return self._loader("test", shuffle=False)


class FramesDataModule(_CacheDataModule):
    """Single frames (markers, joints) of a motion cache, for the spatial and lift-up tasks.

    Batch: ``markers (B, 143, 3)``, ``joints (B, 22, 3)``, each frame in its own canonical frame
    (pelvis at x = y = 0, facing +y, z kept).

    Args:
        cache_dir: a ``motion`` (or ``grasp_motion``) cache folder or a cache root.
        batch_size, num_workers: DataLoader settings.
        frame_stride: keep every ``frame_stride``-th frame of each sequence (neighbouring frames
            at 30 fps are nearly identical).
        train_splits, val_splits, test_splits: ``split`` values of the sequences of each stage
            (an empty val is carved out of train, never taken from test; see :class:`_CacheDataModule`).
        train_fraction: keep a seeded random fraction (0 < f ≤ 1) of the train sequences (at least
            one), e.g. 0.1 for fine-tuning on 10 % of the data; val and test are untouched.
        fraction_seed: the seed of that choice.
    """

    kinds = ("motion", "grasp_motion")

    def __init__(
        self,
        cache_dir: str,
        batch_size: int = 256,
        num_workers: int = 0,
        frame_stride: int = 1,
        train_splits: tuple[str, ...] = ("train",),
        val_splits: tuple[str, ...] = ("val",),
        test_splits: tuple[str, ...] = ("test",),
        pin_memory: bool = False,
        train_fraction: float = 1.0,
        fraction_seed: int = 0,
    ) -> None:
        super().__init__(**self._base_args(locals()))
        if frame_stride < 1:
            raise ValueError(f"frame_stride must be ≥ 1, got {frame_stride}")
        self.frame_stride = frame_stride
        self.save_hyperparameters()

    def _select(self, splits):
        return _sequence_units(MotionCache.open(self.cache_path), splits)

    def _make(self, units, train):
        path = self.cache_path
        starts, lengths = _starts_lengths(MotionCache.open(path), units)
        return FramesDataset(path, clip_window_starts(starts, lengths, 1, self.frame_stride), train=train)


class MotionClipsDataModule(_CacheDataModule):
    """``clip_length``-frame windows (T = 61 at 30 fps) of a motion cache, canonical motion frame.

    Batch: ``joints (B, 61, 22, 3)``, ``tokens (B, 61, 23, 3)``, ``markers (B, 61, 143, 3)``,
    ``foot_contact (B, 61, 4)`` bool, ``yaw (B,)``, ``translation (B, 3)`` (see
    :class:`MotionClipsDataset`).

    Args:
        cache_dir: a ``motion`` (or ``grasp_motion``) cache folder or a cache root.
        stride: frames between consecutive training windows of a sequence.
        eval_stride: the same for validation and test.
        clip_length: T.
        train_fraction: keep a seeded random fraction (0 < f ≤ 1) of the train sequences (whole
            sequences, all their windows; at least one), e.g. 0.1 for fine-tuning on 10 % of the data;
            val and test are untouched.
        fraction_seed: the seed of that choice.
    """

    kinds = ("motion", "grasp_motion")

    def __init__(
        self,
        cache_dir: str,
        batch_size: int = 64,
        num_workers: int = 0,
        clip_length: int = 61,
        stride: int = 10,
        eval_stride: int = 30,
        train_splits: tuple[str, ...] = ("train",),
        val_splits: tuple[str, ...] = ("val",),
        test_splits: tuple[str, ...] = ("test",),
        pin_memory: bool = False,
        train_fraction: float = 1.0,
        fraction_seed: int = 0,
    ) -> None:
        super().__init__(**self._base_args(locals()))
        self.clip_length, self.stride, self.eval_stride = clip_length, stride, eval_stride
        self.save_hyperparameters()

    def _select(self, splits):
        return _sequence_units(MotionCache.open(self.cache_path), splits)

    def _make(self, units, train):
        path = self.cache_path
        starts, lengths = _starts_lengths(MotionCache.open(path), units)
        index = clip_window_starts(starts, lengths, self.clip_length, self.stride if train else self.eval_stride)
        return MotionClipsDataset(path, index, self.clip_length, train=train)


class GraspPoseDataModule(_CacheDataModule):
    """Grasp poses in the object frame, with contacts and the object's points and normals.

    Batch: ``markers (B, 143, 3)``, ``marker_contact (B, 143)``, ``object_points (B, 2048, 3)``,
    ``object_normals (B, 2048, 3)``, ``object_contact (B, 2048)``, ``object_height (B,)``,
    ``object_id (B,)``, ``object_sample_order (B, S)`` (see :class:`GraspPoseDataset`). The split
    of a grasp is its object's split (held-out objects), or ``"holdout"`` for a train object's grasp
    by a motion-test subject (no default split selects it).

    Args:
        cache_dir: a ``grasp_pose`` cache folder or a cache root.
        frame: ``"approach"`` (body centroid → object along +y; the default) or ``"object"``
            (world orientation); see :class:`GraspPoseDataset`. The GraspPoseVAE's
            ``grasp_frame`` must be the same (checked when training starts).
        yaw_augmentation: random yaw about the object's vertical axis in training batches
            (``frame="object"`` only).
        approach_jitter: degrees of uniform yaw jitter of the approach frame in training.
        train_fraction: keep a seeded random fraction (0 < f ≤ 1) of the train grasps (at least
            one), e.g. 0.1 for fine-tuning on 10 % of the data; val and test are untouched.
        fraction_seed: the seed of that choice.
        sample_order_length: S of the ``object_sample_order`` key (farthest-point order of each
            object's points, computed once per object at setup, ~30 ms each); 0 turns it off.
    """

    kinds = ("grasp_pose",)

    def __init__(
        self,
        cache_dir: str,
        batch_size: int = 64,
        num_workers: int = 0,
        frame: str = "approach",
        yaw_augmentation: bool = True,
        approach_jitter: float = 10.0,
        train_splits: tuple[str, ...] = ("train",),
        val_splits: tuple[str, ...] = ("val",),
        test_splits: tuple[str, ...] = ("test",),
        pin_memory: bool = False,
        train_fraction: float = 1.0,
        fraction_seed: int = 0,
        sample_order_length: int = 512,
    ) -> None:
        super().__init__(**self._base_args(locals()))
        if frame not in GRASP_FRAMES:
            raise ValueError(f"frame must be one of {GRASP_FRAMES}, got {frame!r}")
        self.frame = frame
        self.yaw_augmentation = yaw_augmentation
        self.approach_jitter = approach_jitter
        if sample_order_length < 0:
            raise ValueError(
                f"sample_order_length must be ≥ 0 (0 turns object_sample_order off), got {sample_order_length}"
            )
        self.sample_order_length = int(sample_order_length)
        self._objects: ObjectTable | None = None
        self._sample_orders: np.ndarray | None = None
        self.save_hyperparameters()

    def _select(self, splits):
        cache = GraspPoseCache.open(self.cache_path)
        split_of_grasp = np.array([g["split"] for g in cache.grasps])
        return (
            np.flatnonzero(np.isin(split_of_grasp, list(splits))).astype(np.int64)
            if len(split_of_grasp)
            else np.zeros(0, np.int64)
        )

    def _groups(self, units):
        """The source sequence of each grasp: neighbouring grasp frames of one sequence are nearly the
        same pose, so a carved val split takes whole sequences (a grasp without one is its own)."""
        grasps = GraspPoseCache.open(self.cache_path).grasps
        return np.array([grasps[i].get("sequence") or f"#grasp{i}" for i in units], dtype=object).astype(str)

    def objects(self) -> ObjectTable:
        """The cache's :class:`ObjectTable` (names, points and normals ``(O, 2048, 3)``), read once and
        shared by the train/val/test datasets."""
        if self._objects is None:
            self._objects = ObjectTable.from_grasp_pose_cache(GraspPoseCache.open(self.cache_path))
        return self._objects

    def sample_orders(self) -> np.ndarray | None:
        """``(O, S)`` farthest-point order of every object's points (:func:`object_sample_orders`),
        computed once and shared by the train/val/test datasets; ``None`` when ``sample_order_length`` is 0."""
        if self.sample_order_length == 0:
            return None
        if self._sample_orders is None:
            self._sample_orders = self.objects().sample_orders(self.sample_order_length)
        return self._sample_orders

    def _make(self, units, train):
        return GraspPoseDataset(
            self.cache_path, units, train=train, yaw_augmentation=self.yaw_augmentation, frame=self.frame,
            approach_jitter=self.approach_jitter, sample_order_length=self.sample_order_length,
            sample_orders=self.sample_orders(), objects=self.objects(),
        )  # fmt: skip


class GraspMotionDataModule(_CacheDataModule):
    """Clips of a grasp_motion cache that end at the grasp, with start/end poses and the object.

    Batch: the :class:`MotionClipsDataModule` keys plus ``start_joints``, ``end_joints (B, 22, 3)``,
    ``start_markers``, ``end_markers (B, 143, 3)``, ``object_points (B, 2048, 3)`` in the clip's
    canonical frame and ``object_id (B,)`` (row of :attr:`object_names`, the names of :meth:`objects`). Each clip is the
    ``clip_length`` frames ending at its ``grasp_frame`` (default: its last frame).

    Args:
        cache_dir: a ``grasp_motion`` cache folder or a cache root.
        objects_cache: grasp_pose cache holding the object points and normals (default: sibling
            ``grasp_pose``, else the meshes in sibling ``objects/``; :func:`graspgen.data.objects.load_object_table`).
        train_fraction: keep a seeded random fraction (0 < f ≤ 1) of the train clips (at least
            one), e.g. 0.1 for fine-tuning on 10 % of the data; val and test are untouched.
        fraction_seed: the seed of that choice.
    """

    kinds = ("grasp_motion",)

    def __init__(
        self,
        cache_dir: str,
        batch_size: int = 64,
        num_workers: int = 0,
        clip_length: int = 61,
        objects_cache: str | None = None,
        train_splits: tuple[str, ...] = ("train",),
        val_splits: tuple[str, ...] = ("val",),
        test_splits: tuple[str, ...] = ("test",),
        pin_memory: bool = False,
        train_fraction: float = 1.0,
        fraction_seed: int = 0,
    ) -> None:
        super().__init__(**self._base_args(locals()))
        self.clip_length = clip_length
        self.objects_cache = objects_cache
        self._objects: ObjectTable | None = None
        self.save_hyperparameters()

    @property
    def object_names(self) -> list[str]:
        """The object table's names (empty before :meth:`setup`)."""
        return list(self._objects.names) if self._objects is not None else []

    def objects(self) -> ObjectTable:
        """The :class:`ObjectTable` of the cache's objects (sorted by name; :func:`load_object_table`
        from ``objects_cache``), read once and shared by the train/val/test datasets."""
        if self._objects is None:
            cache = MotionCache.open(self.cache_path, kinds=("grasp_motion",))
            self._objects = load_object_table(
                self.cache_path, [s.get("object", "") for s in cache.sequences], self.objects_cache
            )
        return self._objects

    def _select(self, splits):
        return _sequence_units(MotionCache.open(self.cache_path, kinds=("grasp_motion",)), splits)

    def _make(self, units, train):
        path = self.cache_path
        cache = MotionCache.open(path, kinds=("grasp_motion",))
        table = self.objects()
        ids = {n: i for i, n in enumerate(table.names)}
        rows, objects, sequences = [], [], []
        for u in units:
            s = cache.sequences[int(u)]
            end = s["start"] + int(s.get("grasp_frame", s["length"] - 1))
            if end - self.clip_length + 1 < s["start"]:
                continue  # shorter than a clip before the grasp
            rows.append(end - self.clip_length + 1)
            objects.append(ids[s.get("object", "")])
            sequences.append(int(u))
        return GraspMotionDataset(
            path,
            np.array(rows, np.int64),
            np.array(objects, np.int64),
            table,
            self.clip_length,
            train=train,
            sequence_of_row=np.array(sequences, np.int64),
        )
