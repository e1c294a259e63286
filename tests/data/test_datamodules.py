"""The four DataModules: batch keys, shapes, frames and splits on caches of every kind."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from graspgen.data import (
    FramesDataModule,
    GraspMotionDataModule,
    GraspPoseCache,
    GraspPoseDataModule,
    MotionCache,
    MotionClipsDataModule,
)
from graspgen.data.cache import CacheFormatError
from graspgen.data.datamodules import clip_window_starts
from graspgen.geometry.frames import FloorTransform, forward_direction, from_pelvis_tokens


def _first(dm, stage="train"):
    dm.setup("fit")
    loader = {"train": dm.train_dataloader, "val": dm.val_dataloader, "test": dm.test_dataloader}[stage]()
    return next(iter(loader))


def _assert_facing_plus_y(joints_frame):
    """``joints_frame (B, 22, 3)`` has the pelvis at x = y = 0 and faces +y."""
    torch.testing.assert_close(joints_frame[:, 0, :2], torch.zeros_like(joints_frame[:, 0, :2]), atol=1e-5, rtol=0)
    fwd = forward_direction(joints_frame)
    torch.testing.assert_close(fwd, torch.tensor([0.0, 1.0, 0.0]).expand_as(fwd), atol=1e-5, rtol=0)


def test_clip_window_starts():
    starts = clip_window_starts(np.array([0, 100, 130]), np.array([100, 30, 25]), 25, 10)
    assert starts.tolist() == [0, 10, 20, 30, 40, 50, 60, 70, 100, 130]


def test_frames_datamodule(tiny_cache_root):
    dm = FramesDataModule(str(tiny_cache_root), batch_size=8)
    batch = _first(dm)
    assert set(batch) == {"markers", "joints"}
    assert batch["markers"].shape == (8, 143, 3) and batch["joints"].shape == (8, 22, 3)
    assert batch["markers"].dtype == torch.float32
    _assert_facing_plus_y(batch["joints"])
    cache = MotionCache.open(tiny_cache_root / "motion")
    train_frames = sum(s["length"] for s in cache.sequences if s["split"] == "train")
    assert len(dm.datasets["train"]) == train_frames and len(dm.datasets["val"]) == 65
    # z is kept and distances within a frame are preserved.
    row = int(dm.datasets["val"].index[0])
    sample = dm.datasets["val"][0]
    np.testing.assert_allclose(sample["joints"][:, 2].numpy(), cache.joints[row, :, 2], atol=1e-6)
    d_world = np.linalg.norm(cache.markers[row] - cache.joints[row, :1], axis=-1)
    d_canon = (sample["markers"] - sample["joints"][:1]).norm(dim=-1).numpy()
    np.testing.assert_allclose(d_canon, d_world, atol=1e-5)
    assert (
        len(FramesDataModule(str(tiny_cache_root / "motion"), batch_size=4, frame_stride=10)._dataset(("train",), True))
        == 9 + 7 + 4
    )


def test_motion_clips_undo_canonicalisation(tiny_cache_root):
    dm = MotionClipsDataModule(str(tiny_cache_root), batch_size=4, stride=5)
    batch = _first(dm, "train")
    b = batch["joints"].shape[0]
    assert batch["joints"].shape == (b, 61, 22, 3) and batch["tokens"].shape == (b, 61, 23, 3)
    assert batch["markers"].shape == (b, 61, 143, 3) and batch["foot_contact"].shape == (b, 61, 4)
    assert (
        batch["foot_contact"].dtype == torch.bool
        and batch["yaw"].shape == (b,)
        and batch["translation"].shape == (b, 3)
    )
    _assert_facing_plus_y(batch["joints"][:, 0])
    torch.testing.assert_close(from_pelvis_tokens(batch["tokens"]), batch["joints"], atol=1e-6, rtol=0)
    # The stored transform maps the clip back to the cache's world rows exactly.
    ds = dm.datasets["train"]
    cache = MotionCache.open(tiny_cache_root / "motion")
    rows = ds.index[:3]
    test_batch = ds.__getitems__([0, 1, 2])
    transform = FloorTransform.from_yaw_translation(test_batch["yaw"], test_batch["translation"])
    frames = rows[:, None] + np.arange(61)
    torch.testing.assert_close(
        transform.invert(test_batch["joints"]), torch.from_numpy(cache.joints[frames]), atol=2e-6, rtol=0
    )
    torch.testing.assert_close(
        transform.invert(test_batch["markers"]), torch.from_numpy(cache.markers[frames]), atol=2e-6, rtol=0
    )
    np.testing.assert_array_equal(test_batch["foot_contact"].numpy(), cache.foot_contact[frames])
    # Windows: the 90- and 70-frame train sequences at stride 5 (the 40-frame one is too short).
    assert len(dm.datasets["train"]) == 6 + 2 and len(dm.datasets["test"]) == 1


def _sequence_of_rows(cache: MotionCache, rows) -> set[str]:
    return {s["name"] for s in cache.sequences for r in rows if s["start"] <= r < s["start"] + s["length"]}


def test_empty_val_is_carved_from_train_never_test(tiny_cache_root, caplog):
    cache = MotionCache.open(tiny_cache_root / "motion")
    train_seqs = {s["name"] for s in cache.sequences if s["split"] == "train"}
    test_seqs = {s["name"] for s in cache.sequences if s["split"] == "test"}
    dm = FramesDataModule(str(tiny_cache_root), batch_size=2, val_splits=("nope",))
    with caplog.at_level("INFO", logger="graspgen.data.datamodules"):
        dm.setup("fit")
    assert "never on test" in caplog.text and "--val-subjects s8" in caplog.text and dm.val_carved_from_train
    val = _sequence_of_rows(cache, dm.datasets["val"].index)
    train = _sequence_of_rows(cache, dm.datasets["train"].index)
    # 10 % of 3 train sequences, at least one, taken whole: no sequence on both sides, none from test.
    assert len(val) == 1 and val <= train_seqs and not val & train and not val & test_seqs
    assert train | val == train_seqs
    assert len(dm.datasets["train"]) + len(dm.datasets["val"]) == sum(
        s["length"] for s in cache.sequences if s["split"] == "train"
    )
    assert _sequence_of_rows(cache, dm.datasets["test"].index) == test_seqs
    # Seeded: the same carve every time, whatever the fraction seed.
    again = FramesDataModule(str(tiny_cache_root), batch_size=2, val_splits=("nope",), fraction_seed=5)
    again.setup()
    np.testing.assert_array_equal(again.datasets["val"].index, dm.datasets["val"].index)
    # Clips: whole sequences too, so windows of one sequence never sit on both sides.
    clips = MotionClipsDataModule(str(tiny_cache_root), batch_size=2, val_splits=("nope",))
    clips.setup()
    assert not _sequence_of_rows(cache, clips.datasets["val"].index) & _sequence_of_rows(
        cache, clips.datasets["train"].index
    )
    assert not _sequence_of_rows(cache, clips.datasets["val"].index) & test_seqs
    # Grasp poses (the tiny cache has no val object): carved by source sequence, never the test object.
    pose = GraspPoseDataModule(str(tiny_cache_root), batch_size=2)
    pose.setup()
    gp = GraspPoseCache.open(tiny_cache_root / "grasp_pose")
    val_rows, train_rows = pose.datasets["val"].index, pose.datasets["train"].index
    assert len(val_rows) == 1 and len(train_rows) == 2 and pose.val_carved_from_train
    assert {gp.grasps[i]["split"] for i in val_rows} == {"train"}
    assert not {gp.grasps[i]["sequence"] for i in val_rows} & {gp.grasps[i]["sequence"] for i in train_rows}


def test_train_fraction_keeps_a_seeded_share_of_train(tiny_cache_root):
    cache = MotionCache.open(tiny_cache_root / "motion")
    full = FramesDataModule(str(tiny_cache_root), batch_size=2)
    full.setup()
    # 3 train sequences: 0.5 → 2 of them (rounded), whole; val and test untouched.
    half = FramesDataModule(str(tiny_cache_root), batch_size=2, train_fraction=0.5, fraction_seed=1)
    half.setup()
    kept = _sequence_of_rows(cache, half.datasets["train"].index)
    assert len(kept) == 2 and kept <= _sequence_of_rows(cache, full.datasets["train"].index)
    assert len(half.datasets["train"]) == sum(s["length"] for s in cache.sequences if s["name"] in kept)
    np.testing.assert_array_equal(half.datasets["val"].index, full.datasets["val"].index)
    np.testing.assert_array_equal(half.datasets["test"].index, full.datasets["test"].index)
    same = FramesDataModule(str(tiny_cache_root), batch_size=2, train_fraction=0.5, fraction_seed=1)
    same.setup()
    np.testing.assert_array_equal(same.datasets["train"].index, half.datasets["train"].index)
    chosen = set()
    for seed in range(8):
        dm = FramesDataModule(str(tiny_cache_root), batch_size=2, train_fraction=0.5, fraction_seed=seed)
        dm.setup()
        chosen.add(frozenset(_sequence_of_rows(cache, dm.datasets["train"].index)))
    assert len(chosen) > 1  # the seed matters
    # At least one unit; grasp poses by grasp; clips by clip.
    tiny = FramesDataModule(str(tiny_cache_root), batch_size=2, train_fraction=1e-6)
    tiny.setup()
    assert len(_sequence_of_rows(cache, tiny.datasets["train"].index)) == 1
    pose = GraspPoseDataModule(str(tiny_cache_root), batch_size=2, val_splits=("test",), train_fraction=0.4)
    pose.setup()
    assert len(pose.datasets["train"]) == 1  # round(0.4 · 3 train grasps)
    clips = GraspMotionDataModule(str(tiny_cache_root), batch_size=2, val_splits=("test",), train_fraction=0.5)
    clips.setup()
    assert len(clips.datasets["train"]) == 1 and len(clips.datasets["test"]) == 1


@pytest.mark.parametrize("cls", [FramesDataModule, MotionClipsDataModule, GraspPoseDataModule, GraspMotionDataModule])
def test_train_fraction_is_checked_and_typed_for_the_cli(tiny_cache_root, cls):
    import inspect

    params = inspect.signature(cls.__init__).parameters
    assert params["train_fraction"].default == 1.0 and params["train_fraction"].annotation in (float, "float")
    assert params["fraction_seed"].default == 0 and params["fraction_seed"].annotation in (int, "int")
    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match=r"train_fraction must be in \(0, 1\]"):
            cls(str(tiny_cache_root), batch_size=2, train_fraction=bad)
    dm = cls(str(tiny_cache_root), batch_size=2, train_fraction=0.5, fraction_seed=3)
    assert dm.hparams["train_fraction"] == 0.5 and dm.hparams["fraction_seed"] == 3


@pytest.mark.parametrize("cls", [FramesDataModule, MotionClipsDataModule, GraspPoseDataModule, GraspMotionDataModule])
def test_every_datamodule_lists_the_shared_arguments_in_its_signature(cls):
    """The shared arguments stand in each DataModule's own signature (LightningCLI and
    save_hyperparameters read it), typed as in the base class and with its defaults."""
    import inspect

    from graspgen.data.datamodules import _CacheDataModule

    own = inspect.signature(cls.__init__).parameters
    shared = list(inspect.signature(_CacheDataModule.__init__).parameters.values())[1:]
    for p in shared:
        assert p.name in own, f"{cls.__name__} does not list {p.name}"
        assert own[p.name].annotation == p.annotation and own[p.name].kind is p.kind
        assert p.default is inspect.Parameter.empty or own[p.name].default == p.default
    assert [n for n in own if n in {p.name for p in shared}] == [p.name for p in shared]  # in the base's order
    dm = cls("cache", train_splits=["a"], pin_memory=True, fraction_seed=4)
    assert dm.train_splits == ("a",) and dm.pin_memory and dm.fraction_seed == 4
    assert {p.name for p in shared} <= set(dm.hparams)


def test_object_sample_order_is_the_fps_order_of_the_posed_points(tiny_cache_root):
    from graspgen.nn.pointcloud import farthest_point_sample

    dm = GraspPoseDataModule(str(tiny_cache_root), batch_size=3, val_splits=("test",), sample_order_length=64)
    dm.setup()
    ds = dm.datasets["train"]
    assert ds.sample_orders is dm.datasets["test"].sample_orders  # computed once per DataModule
    assert ds.sample_orders.shape == (2, 64)  # (O, S): once per object
    for name in ("train", "test"):
        batch = dm.datasets[name].__getitems__(list(range(len(dm.datasets[name]))))
        order = batch["object_sample_order"]
        assert order.dtype == torch.int64 and order.shape == (len(batch["object_id"]), 64)
        ref = farthest_point_sample(batch["object_points"], 64)
        for o, r, pts in zip(order, ref, batch["object_points"]):
            if not torch.equal(o, r):  # a near-tie may flip: then the same point set
                torch.testing.assert_close(pts[o.sort().values], pts[r.sort().values])
    # The default S = 512, and 0 turns the key off.
    assert GraspPoseDataModule(str(tiny_cache_root), batch_size=2).sample_order_length == 512
    off = GraspPoseDataModule(str(tiny_cache_root), batch_size=2, sample_order_length=0)
    off.setup()
    assert "object_sample_order" not in off.datasets["train"][0]


def test_grasp_pose_datamodule(tiny_cache_root):
    dm = GraspPoseDataModule(str(tiny_cache_root), batch_size=2, frame="object", yaw_augmentation=False)
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert batch["markers"].shape == (2, 143, 3) and batch["marker_contact"].shape == (2, 143)
    assert batch["object_points"].shape == (2, 2048, 3) and batch["object_normals"].shape == (2, 2048, 3)
    assert batch["object_contact"].shape == (2, 2048) and batch["object_height"].shape == (2,)
    assert batch["marker_contact"].dtype == torch.float32 and batch["object_id"].dtype == torch.int64
    assert (batch["object_id"] == 0).all()  # train = the box only (held-out objects)
    centroid = batch["object_points"].mean(1)
    torch.testing.assert_close(centroid[:, :2], torch.zeros(2, 2), atol=1e-5, rtol=0)
    torch.testing.assert_close(centroid[:, 2], batch["object_height"])
    # Reference computed another way: pose the points and shift by the centroid.
    cache = GraspPoseCache.open(tiny_cache_root / "grasp_pose")
    g = int(dm.datasets["train"].index[0])
    sample = dm.datasets["train"][0]
    world = cache.object_points[0] @ cache.object_rotation[g].T + cache.object_transl[g]
    c = world.mean(0) * [1, 1, 0]
    np.testing.assert_allclose(sample["object_points"].numpy(), world - c, atol=1e-5)
    np.testing.assert_allclose(sample["markers"].numpy(), cache.markers[g] - c, atol=1e-5)
    np.testing.assert_allclose(
        sample["object_normals"].numpy(), cache.object_normals[0] @ cache.object_rotation[g].T, atol=1e-6
    )
    np.testing.assert_array_equal(sample["object_contact"].numpy() > 0.5, cache.object_contact[g])
    assert len(dm.datasets["test"]) == 3 and (dm.datasets["val"] is not None)


def test_grasp_pose_yaw_augmentation_is_a_rotation(tiny_cache_root):
    plain = GraspPoseDataModule(
        str(tiny_cache_root), batch_size=3, frame="object", yaw_augmentation=False, val_splits=("test",)
    )
    aug = GraspPoseDataModule(
        str(tiny_cache_root), batch_size=3, frame="object", yaw_augmentation=True, val_splits=("test",)
    )
    plain.setup(), aug.setup()
    a, b = plain.datasets["train"].__getitems__([0, 1, 2]), aug.datasets["train"].__getitems__([0, 1, 2])
    assert not torch.allclose(a["markers"], b["markers"], atol=1e-3)
    # Same heights and the same horizontal radius about the object axis; contacts unchanged.
    torch.testing.assert_close(a["markers"][..., 2], b["markers"][..., 2])
    torch.testing.assert_close(
        a["markers"][..., :2].norm(dim=-1), b["markers"][..., :2].norm(dim=-1), atol=1e-5, rtol=0
    )
    torch.testing.assert_close(a["object_contact"], b["object_contact"])
    # Validation batches are not augmented.
    torch.testing.assert_close(plain.datasets["test"][0]["markers"], aug.datasets["test"][0]["markers"])


@pytest.mark.parametrize("jitter", [0.0, 10.0])
def test_grasp_pose_approach_frame(tiny_cache_root, jitter):
    """The approach frame is the object frame turned so that the body centroid lies on −y."""
    plain = GraspPoseDataModule(
        str(tiny_cache_root), batch_size=3, frame="object", yaw_augmentation=False, val_splits=("test",)
    )
    approach = GraspPoseDataModule(str(tiny_cache_root), batch_size=3, approach_jitter=jitter, val_splits=("test",))
    assert approach.frame == "approach"  # the default
    plain.setup(), approach.setup()
    rows = [0, 1, 2]
    a, b = plain.datasets["train"].__getitems__(rows), approach.datasets["train"].__getitems__(rows)
    centroid = b["markers"].mean(1)
    angle = torch.rad2deg(torch.atan2(centroid[:, 0], -centroid[:, 1]))  # 0 when the body is at −y
    assert (centroid[:, 1] < 0).all() and (angle.abs() <= jitter + 1e-3).all()
    # a rotation about the vertical through the object centroid: heights and radii kept
    torch.testing.assert_close(a["markers"][..., 2], b["markers"][..., 2])
    torch.testing.assert_close(
        a["markers"][..., :2].norm(dim=-1), b["markers"][..., :2].norm(dim=-1), atol=1e-5, rtol=0
    )
    torch.testing.assert_close(b["object_points"].mean(1)[:, :2], torch.zeros(3, 2), atol=1e-5, rtol=0)
    # the returned transform maps world to the frame
    frame = FloorTransform.from_yaw_translation(b["frame_yaw"], b["frame_translation"])
    cache = GraspPoseCache.open(tiny_cache_root / "grasp_pose")
    world = torch.from_numpy(np.asarray(cache.markers[approach.datasets["train"].index[rows]]))
    torch.testing.assert_close(frame.apply(world), b["markers"], atol=1e-5, rtol=0)
    # evaluation batches are never jittered
    torch.testing.assert_close(
        approach.datasets["test"][0]["markers"][..., :2].mean(0)[0], torch.tensor(0.0), atol=1e-5, rtol=0
    )


def test_random_approach_frames_do_not_tell_where_the_recorded_body_stood(tiny_cache_root):
    """With ``approach_from="random"`` (the grasp table's condition) the object in the batch is the
    same whatever the recorded markers are, each row keeps its own direction whatever the batch,
    the directions are spread, and the returned transform still maps world to the frame."""
    from graspgen.data.datamodules import GraspPoseDataset

    path = tiny_cache_root / "grasp_pose"
    cache = GraspPoseCache.open(path)
    index = np.arange(len(cache.grasps), dtype=np.int64)
    ds = GraspPoseDataset(path, index, approach_from="random", direction_seed=3, sample_order_length=0)
    rows = index[:3]
    batch, _ = ds.fetch_with_frames(rows)
    # the recorded grasp on the other side of the object: the condition does not move
    moved = np.asarray(cache.markers).copy()
    moved[..., :2] = 2 * np.asarray(cache.object_transl)[:, None, :2] - moved[..., :2]
    flipped = GraspPoseDataset(path, index, approach_from="random", direction_seed=3, sample_order_length=0)
    flipped.cache.markers = moved
    again, _ = flipped.fetch_with_frames(rows)
    torch.testing.assert_close(again["object_points"], batch["object_points"])
    assert not torch.allclose(again["markers"], batch["markers"])
    # ... while the recorded body's direction (training) turns the object with it
    recorded = GraspPoseDataset(path, index, sample_order_length=0)
    recorded_flipped = GraspPoseDataset(path, index, sample_order_length=0)
    recorded_flipped.cache.markers = moved
    assert not torch.allclose(
        recorded.fetch_with_frames(rows)[0]["object_points"],
        recorded_flipped.fetch_with_frames(rows)[0]["object_points"],
    )
    # per row, not per batch; another seed, other directions
    alone, _ = ds.fetch_with_frames(rows[1:2])
    torch.testing.assert_close(alone["object_points"][0], batch["object_points"][1])
    other = GraspPoseDataset(path, index, approach_from="random", direction_seed=4, sample_order_length=0)
    assert not torch.allclose(other.fetch_with_frames(rows)[0]["frame_yaw"], batch["frame_yaw"])
    d = ds.random_directions(np.arange(400))
    torch.testing.assert_close(d.norm(dim=-1), torch.ones(400, dtype=d.dtype))
    assert d.mean(0).norm() < 0.15  # uniform on the circle
    frame = FloorTransform.from_yaw_translation(batch["frame_yaw"], batch["frame_translation"])
    world = torch.from_numpy(np.asarray(cache.markers[rows]))
    torch.testing.assert_close(frame.apply(world), batch["markers"], atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match="approach_from"):
        GraspPoseDataset(path, index, approach_from="recorded")


def test_grasp_motion_datamodule(tiny_cache_root):
    dm = GraspMotionDataModule(str(tiny_cache_root), batch_size=2, val_splits=("test",))
    batch = _first(dm)
    assert batch["joints"].shape == (2, 61, 22, 3) and batch["tokens"].shape == (2, 61, 23, 3)
    for key in ("start_joints", "end_joints"):
        assert batch[key].shape == (2, 22, 3)
    for key in ("start_markers", "end_markers"):
        assert batch[key].shape == (2, 143, 3)
    assert batch["object_points"].shape == (2, 2048, 3) and batch["object_id"].shape == (2,)
    torch.testing.assert_close(batch["end_markers"], batch["markers"][:, -1])
    assert dm.object_names == ["ball", "box"]
    # The object goes back to world exactly like the body.
    cache = MotionCache.open(tiny_cache_root / "grasp_motion")
    pose = GraspPoseCache.open(tiny_cache_root / "grasp_pose")
    s = dm.datasets["test"][0]
    transform = FloorTransform.from_yaw_translation(s["yaw"][None], s["translation"][None])
    row = cache.sequences[2]["start"] + 60
    world = pose.object_points[0] @ cache.object_rotation[row].T + cache.object_transl[row]
    torch.testing.assert_close(
        transform.invert(s["object_points"][None])[0], torch.from_numpy(world.astype(np.float32)), atol=2e-6, rtol=0
    )


def test_grasp_motion_objects_from_meshes(tiny_cache_root, tmp_path):
    import shutil

    for name in ("grasp_motion", "objects"):
        shutil.copytree(tiny_cache_root / name, tmp_path / name)
    dm = GraspMotionDataModule(str(tmp_path), batch_size=2)
    dm.setup()
    pose = GraspPoseCache.open(tiny_cache_root / "grasp_pose")
    # Sampling the mesh with the object's seed gives the same points as the grasp_pose cache.
    np.testing.assert_allclose(dm.objects().points[1], pose.object_points[0], atol=1e-6)
    (tmp_path / "objects" / "ball.ply").unlink()
    with pytest.raises(CacheFormatError, match="ball.ply is missing"):
        GraspMotionDataModule(str(tmp_path), batch_size=2).setup()


def test_object_table_holds_the_cached_points_and_normals(tiny_cache_root, tmp_path):
    """Both DataModules read one :class:`ObjectTable`: the grasp_pose cache's points and normals,
    or, for an object in no grasp_pose cache, one seeded sample of its mesh for both."""
    import shutil

    from graspgen.data.objects import ObjectTable, load_object_table

    pose = GraspPoseCache.open(tiny_cache_root / "grasp_pose")
    grasp_dm = GraspPoseDataModule(str(tiny_cache_root), batch_size=2, sample_order_length=16)
    grasp_dm.setup()
    table = grasp_dm.objects()
    assert isinstance(table, ObjectTable) and table.names == tuple(o["name"] for o in pose.objects)
    assert np.array_equal(table.points, pose.object_points) and np.array_equal(table.normals, pose.object_normals)
    assert all(ds.objects is table for ds in grasp_dm.datasets.values())
    assert np.array_equal(grasp_dm.sample_orders(), table.sample_orders(16))

    motion_dm = GraspMotionDataModule(str(tiny_cache_root), batch_size=2)
    motion_dm.setup()
    motion = motion_dm.objects()
    assert motion.names == ("ball", "box") and motion_dm.object_names == ["ball", "box"]
    for i, name in enumerate(motion.names):
        j = table.names.index(name)
        assert np.array_equal(motion.points[i], table.points[j]) and np.array_equal(motion.normals[i], table.normals[j])
        assert motion.meshes[i] == table.meshes[j]
    assert all(ds.objects is motion for ds in motion_dm.datasets.values())

    for name in ("grasp_motion", "objects"):
        shutil.copytree(tiny_cache_root / name, tmp_path / name)
    sampled = load_object_table(tmp_path / "grasp_motion", ["box", "ball", "box"])
    assert sampled.names == ("ball", "box") and sampled.meshes[0] == tmp_path / "objects" / "ball.ply"
    np.testing.assert_allclose(sampled.points[1], pose.object_points[0], atol=1e-6)
    np.testing.assert_allclose(sampled.normals[1], pose.object_normals[0], atol=1e-6)


def test_batches_come_with_the_frames_and_poses_that_made_them(tiny_cache_root):
    dm = GraspPoseDataModule(str(tiny_cache_root), batch_size=2, sample_order_length=0)
    dm.setup()
    ds = dm.datasets["test"]
    cache = GraspPoseCache.open(tiny_cache_root / "grasp_pose")
    batch, frames = ds.fetch_with_frames(ds.index)
    # the batch's markers back in the object's mesh frame: Rᵀ(world − t)
    world = torch.from_numpy(np.asarray(cache.markers[ds.index]))
    rot = torch.from_numpy(np.asarray(cache.object_rotation[ds.index]))
    transl = torch.from_numpy(np.asarray(cache.object_transl[ds.index]))
    torch.testing.assert_close(frames.to_mesh(batch["markers"]), (world - transl[:, None]) @ rot, atol=1e-5, rtol=0)

    dm = GraspMotionDataModule(str(tiny_cache_root), batch_size=2, val_splits=("test",))
    dm.setup()
    ds = dm.datasets["test"]
    batch, poses = ds.fetch_clips([0])
    motion = MotionCache.open(tiny_cache_root / "grasp_motion")
    (record,) = ds.clip_sequences([0])
    assert record == motion.sequences[2] and record["split"] == "test"
    grasp = record["start"] + int(record.get("grasp_frame", record["length"] - 1))
    rows = grasp - 60 + np.arange(61)
    assert torch.equal(poses.object_rotation[0], torch.from_numpy(np.asarray(motion.object_rotation[rows])))
    assert torch.equal(poses.object_translation[0], torch.from_numpy(np.asarray(motion.object_transl[rows])))
    for key, value in ds.__getitems__([0]).items():
        assert torch.equal(value, batch[key])
    torch.testing.assert_close(
        poses.canonical.rotation, FloorTransform.from_yaw_translation(batch["yaw"], batch["translation"]).rotation
    )


def test_wrong_kind_is_refused(tiny_cache_root):
    with pytest.raises(CacheFormatError, match="kind is 'motion', expected 'grasp_pose'"):
        GraspPoseDataModule(str(tiny_cache_root / "motion"), batch_size=2).setup()


def test_worker_processes(tiny_cache_root):
    dm = FramesDataModule(str(tiny_cache_root), batch_size=16, num_workers=1)
    dm.setup()
    batches = list(dm.val_dataloader())
    assert sum(b["joints"].shape[0] for b in batches) == 65
    assert math.isfinite(float(batches[0]["markers"].sum()))
