"""Streaming cache writers and memory-mapping readers (docs/cache-format.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from graspgen.body.markers import load_marker_set
from graspgen.data.cache import (
    CacheFormatError,
    GraspPoseCache,
    GraspPoseCacheWriter,
    MotionCache,
    MotionCacheWriter,
    open_cache,
)
from graspgen.data.labels import foot_contact_labels


def _sequence(rng, length):
    markers = rng.normal(size=(length, 143, 3)).astype(np.float32)
    joints = rng.normal(size=(length, 22, 3)).astype(np.float32)
    return markers, joints


def _write_motion(out, lengths, seed=0, stop_after=None, grasp=False):
    rng = np.random.default_rng(seed)
    w = MotionCacheWriter(out, source="synthetic", grasp_motion=grasp)
    for i, length in enumerate(lengths):
        markers, joints = _sequence(rng, length)
        key = f"file{i}"
        pose = {}
        if grasp:
            pose = {
                "object_transl": rng.normal(size=(length, 3)),
                "object_rotation": np.tile(np.eye(3), (length, 1, 1)),
            }
        if w.is_done(key):
            continue
        w.add_sequence(
            f"seq{i}",
            markers,
            joints,
            source=key,
            subject=f"s{i % 3 + 1}",
            gender="male",
            split="train" if i % 2 == 0 else "test",
            object="mug" if grasp else None,
            **pose,
        )
        w.commit(key, sha256=f"{i:064x}")
        if stop_after is not None and i + 1 == stop_after:
            w.close()
            return None
    return w.finish(extra={"seed": seed})


def test_motion_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    expected = [_sequence(rng, n) for n in (5, 1, 7)]
    out = _write_motion(tmp_path / "motion", (5, 1, 7))
    cache = MotionCache.open(out)
    assert cache.num_frames == 13 and cache.kind == "motion"
    assert isinstance(cache.markers, np.memmap)
    np.testing.assert_array_equal(cache.markers, np.concatenate([m for m, _ in expected]))
    np.testing.assert_array_equal(cache.joints, np.concatenate([j for _, j in expected]))
    assert [s["start"] for s in cache.sequences] == [0, 5, 6]
    assert cache.sequences[1]["split"] == "test" and cache.sequences[0]["subject"] == "s1"
    np.testing.assert_array_equal(cache.foot_contact[:5], foot_contact_labels(expected[0][0]))
    assert cache.manifest["sources"]["file2"] == f"{2:064x}" and cache.manifest["extra"] == {"seed": 0}
    assert not (out / "progress.json").exists() and not list(out.glob("*.partial"))
    # np.save of the same array gives the same data (our header is valid .npy).
    assert np.load(out / "markers.npy").shape == (13, 143, 3)
    starts, lengths = cache.starts_lengths(("test",))
    assert starts.tolist() == [5] and lengths.tolist() == [1]


def test_resume_is_byte_identical(tmp_path):
    full = _write_motion(tmp_path / "full", (4, 6, 3, 5), grasp=True)
    assert _write_motion(tmp_path / "part", (4, 6, 3, 5), stop_after=2, grasp=True) is None
    # An uncommitted sequence written after the last commit must be discarded on resume.
    w = MotionCacheWriter(tmp_path / "part", source="synthetic", grasp_motion=True)
    assert w.resumed and w.is_done("file1") and not w.is_done("file2")
    w.add_sequence(
        "garbage",
        *_sequence(np.random.default_rng(9), 3),
        object_transl=np.zeros((3, 3)),
        object_rotation=np.zeros((3, 3, 3)),
    )
    w.close()
    part = _write_motion(tmp_path / "part", (4, 6, 3, 5), grasp=True)
    for name in ("markers", "joints", "foot_contact", "object_transl", "object_rotation"):
        assert (full / f"{name}.npy").read_bytes() == (part / f"{name}.npy").read_bytes(), name
    assert (full / "sequences.json").read_bytes() == (part / "sequences.json").read_bytes()
    assert MotionCache.open(part).kind == "grasp_motion"


def test_finished_cache_is_not_overwritten(tmp_path):
    out = _write_motion(tmp_path / "m", (2,))
    with pytest.raises(FileExistsError, match="finished cache"):
        MotionCacheWriter(out, source="synthetic")
    MotionCacheWriter(out, source="synthetic", overwrite=True).finish()
    assert MotionCache.open(out).num_frames == 0


def test_writer_rejects_bad_shapes(tmp_path):
    w = MotionCacheWriter(tmp_path / "m", source="synthetic")
    with pytest.raises(CacheFormatError, match=r"markers must have shape \(L, 143, 3\)"):
        w.add_sequence("a", np.zeros((3, 140, 3)), np.zeros((3, 22, 3)))
    with pytest.raises(CacheFormatError, match=r"joints must have shape \(3, 22, 3\)"):
        w.add_sequence("a", np.zeros((3, 143, 3)), np.zeros((4, 22, 3)))
    bad = np.zeros((3, 143, 3))
    bad[1, 2, 0] = np.nan
    with pytest.raises(CacheFormatError, match="NaN"):
        w.add_sequence("a", bad, np.zeros((3, 22, 3)))
    with pytest.raises(CacheFormatError, match="grasp_motion=True"):
        w.add_sequence("a", np.zeros((3, 143, 3)), np.zeros((3, 22, 3)), object_transl=np.zeros((3, 3)))


def test_reader_errors_name_file_and_shape(tmp_path):
    out = _write_motion(tmp_path / "m", (3, 2))
    np.save(out / "joints.npy", np.zeros((5, 21, 3), np.float32))
    with pytest.raises(CacheFormatError, match=r"joints.npy: joints has shape \(5, 21, 3\), expected \(5, 22, 3\)"):
        MotionCache.open(out)
    (out / "joints.npy").unlink()
    with pytest.raises(CacheFormatError, match=r"joints.npy: missing"):
        MotionCache.open(out)
    with pytest.raises(CacheFormatError, match="kind is 'motion', expected 'grasp_pose'"):
        GraspPoseCache.open(out)
    (out / "manifest.json").unlink()
    with pytest.raises(CacheFormatError, match="manifest.json: missing"):
        open_cache(out)


def test_grasp_pose_round_trip_and_resume(tmp_path):
    rng = np.random.default_rng(1)
    objs = {
        n: (rng.normal(size=(2048, 3)).astype(np.float32), rng.normal(size=(2048, 3)).astype(np.float32))
        for n in ("mug", "apple")
    }
    grasps = [
        (rng.normal(size=(143, 3)), rng.normal(size=(22, 3)), rng.random(143) > 0.5, rng.random(2048) > 0.9)
        for _ in range(3)
    ]

    def write(out, stop=None):
        w = GraspPoseCacheWriter(out, source="grab")
        for i, name in enumerate(("mug", "apple", "mug")):
            if w.is_done(f"f{i}"):
                continue
            if name not in w.object_ids:
                w.add_object(
                    name, *objs[name], mesh_path=f"../objects/{name}.ply", split="test" if name == "mug" else "train"
                )
            m, j, mc, oc = grasps[i]
            w.add_grasp(m, j, mc, name, np.ones(3), np.eye(3), oc, sequence=f"s1/{name}_{i}", frame=i, subject="s1")
            w.commit(f"f{i}")
            if stop == i:
                w.close()
                return None
        return w.finish()

    full = write(tmp_path / "full")
    write(tmp_path / "part", stop=0)
    part = write(tmp_path / "part")
    for f in sorted(full.glob("*.npy")):
        assert f.read_bytes() == (part / f.name).read_bytes(), f.name
    cache = open_cache(part)
    assert isinstance(cache, GraspPoseCache) and cache.num_grasps == 3
    assert cache.object_id.tolist() == [0, 1, 0]
    np.testing.assert_array_equal(cache.object_points[1], objs["apple"][0])
    np.testing.assert_array_equal(cache.marker_contact[2], grasps[2][2])
    assert [g["split"] for g in cache.grasps] == ["test", "train", "test"]
    assert json.loads((part / "objects.json").read_text())[0]["mesh"] == "../objects/mug.ply"


def test_foot_contact_labels():
    ms = load_marker_set("f15_p22")
    t = 10
    markers = np.zeros((t, 143, 3))
    heel = ms.index("LHEL")
    # Left heel lifts and moves fast after frame 5; the others stay on the floor.
    markers[6:, heel, 2] = 0.3
    markers[5:, heel, 0] = np.arange(5) * 0.1  # 3 m/s at 30 fps
    rtoe = ms.index("RTOE")
    markers[:, rtoe, 0] = np.arange(t) * 0.005  # 0.15 m/s: slow enough
    labels = foot_contact_labels(markers, fps=30.0)
    assert labels.shape == (t, 4) and labels.dtype == bool
    assert labels[:5, 0].all() and not labels[5:, 0].any()
    assert labels[:, 1:].all()


def test_foot_contact_height_is_relative_to_the_clip_around_each_frame():
    # Climbing stairs over 8 s: standing still on a step 0.6 m up is still contact, because the
    # height threshold follows the lowest foot point of the 61 frames around each frame.
    t = 240
    markers = np.zeros((t, 143, 3))
    markers[:, :, 2] = np.repeat([0.0, 0.2, 0.4, 0.6], t // 4)[:, None]  # four steps, 60 frames each
    labels = foot_contact_labels(markers, fps=30.0)
    steps = np.arange(t) % 60
    calm = (steps > 30) & (steps < 50)  # the middle of each step, far from the jumps
    assert labels[calm].all()
    whole_sequence = foot_contact_labels(markers, fps=30.0, clip_length=t)  # the old rule
    assert not whole_sequence[-20:].any()
    # A clip of at most 61 frames is its own clip (GRAB): the same as the whole-sequence minimum.
    clip = markers[40:101]  # spans a step
    np.testing.assert_array_equal(foot_contact_labels(clip), foot_contact_labels(clip, clip_length=10**6))
    assert foot_contact_labels(clip)[:, 0].any()


def test_marker_set_sizes_agree_with_the_body_package():
    from graspgen.body.markers import MARKER_SETS
    from graspgen.data.cache import MARKER_SET_SIZES

    assert MARKER_SET_SIZES == {name: len(load_marker_set(name)) for name in MARKER_SETS}


def test_the_cache_package_loads_no_body_model():
    # The storage layer reads and writes caches without the body package (and torch); only the
    # default foot-contact labels (graspgen.data.labels) need it.
    import subprocess
    import sys

    code = (
        "import sys, graspgen.data.cache; "
        "print(sorted(m for m in sys.modules if m.startswith(('graspgen.body', 'torch'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
