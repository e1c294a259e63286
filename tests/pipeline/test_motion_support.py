"""The support (table, shelf) in motion files: saved and loaded only when present, checked on
load (file and key named), moved by ``.to()``; files without it, older ones too, still load."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from graspgen.geometry.support import BoxSupport
from graspgen.pipeline.motion import MOTION_FORMAT, GraspMotion, MotionFileError

TABLE = BoxSupport((0.4, 0.6), height=0.8, yaw=0.3)


def _motion(support: bool, k: int = 2, t: int = 5) -> GraspMotion:
    g = torch.Generator().manual_seed(0)
    markers, joints = torch.randn(k, t, 143, 3, generator=g), torch.randn(k, t, 22, 3, generator=g)
    extra = {}
    if support:
        extra = {"support_vertices": TABLE.vertices, "support_faces": TABLE.faces}
    return GraspMotion(
        markers=markers, joints=joints, grasp_markers=markers[:, -1], grasp_joints=joints[:, -1],
        marker_contact=torch.rand(k, 143, generator=g), object_contact=torch.rand(k, 16, generator=g),
        object_points=torch.randn(16, 3, generator=g), start_joints=joints[0, 0],
        metadata={"support": TABLE.to_dict() if support else None}, **extra,
    )  # fmt: skip


def test_round_trip_with_a_support(tmp_path):
    motion = _motion(support=True)
    path = motion.save(tmp_path / "m.npz")
    with np.load(path, allow_pickle=False) as f:
        assert f["support_vertices"].shape == (8, 3) and f["support_vertices"].dtype == np.float32
        assert f["support_faces"].shape == (12, 3) and f["support_faces"].dtype == np.int64
        assert str(f["format"]) == MOTION_FORMAT == "graspgen-motion/1"
    back = GraspMotion.load(path)
    torch.testing.assert_close(back.support_vertices, TABLE.vertices)
    assert torch.equal(back.support_faces, TABLE.faces) and back.support_faces.dtype == torch.int64
    assert back.metadata["support"] == TABLE.to_dict()
    torch.testing.assert_close(back.markers, motion.markers)


def test_round_trip_without_a_support_and_an_older_file(tmp_path):
    path = _motion(support=False).save(tmp_path / "m.npz")
    with np.load(path, allow_pickle=False) as f:
        assert not {"support_vertices", "support_faces"} & set(f.files)
        old = {k: f[k] for k in f.files}
    back = GraspMotion.load(path)
    assert back.support_vertices is None and back.support_faces is None
    # A file written before supports existed (no such keys, no metadata entry) loads the same.
    old["metadata"] = np.asarray("{}")
    np.savez(tmp_path / "old.npz", **old)
    back = GraspMotion.load(tmp_path / "old.npz")
    assert back.support_vertices is None and back.metadata == {}


def _rewrite(tmp_path, name: str, **changes) -> str:
    path = _motion(support=True).save(tmp_path / "good.npz")
    with np.load(path, allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    for key, value in changes.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    out = tmp_path / name
    np.savez(out, **data)
    return str(out)


def test_bad_support_arrays_are_refused_naming_the_file_and_key(tmp_path):
    path = _rewrite(tmp_path, "flat.npz", support_vertices=np.zeros((8, 2), np.float32))
    with pytest.raises(MotionFileError, match=r"flat\.npz: key 'support_vertices' has shape \(8, 2\)"):
        GraspMotion.load(path)
    path = _rewrite(tmp_path, "faces.npz", support_faces=np.zeros((12, 4), np.int64))
    with pytest.raises(MotionFileError, match=r"faces\.npz: key 'support_faces' has shape \(12, 4\)"):
        GraspMotion.load(path)
    path = _rewrite(tmp_path, "float_faces.npz", support_faces=np.zeros((12, 3), np.float32))
    with pytest.raises(MotionFileError, match=r"float_faces\.npz: key 'support_faces'.*integers"):
        GraspMotion.load(path)
    path = _rewrite(tmp_path, "range.npz", support_faces=np.full((12, 3), 8, np.int64))
    with pytest.raises(MotionFileError, match=r"range\.npz: key 'support_faces' indexes vertices \[8, 8\]"):
        GraspMotion.load(path)
    path = _rewrite(tmp_path, "half.npz", support_faces=None)
    with pytest.raises(MotionFileError, match=r"half\.npz: key 'support_vertices' without 'support_faces'"):
        GraspMotion.load(path)


def test_save_refuses_half_a_support_and_to_moves_it(tmp_path):
    motion = _motion(support=True)
    motion.support_faces = None
    with pytest.raises(ValueError, match="support_vertices and support_faces go together"):
        motion.save(tmp_path / "m.npz")
    moved = _motion(support=True).to(torch.float64)
    assert moved.support_vertices.dtype == torch.float64 and moved.markers.dtype == torch.float64
    assert moved.support_faces.dtype == torch.int64  # indices keep their type
    assert _motion(support=False).to(torch.float64).support_vertices is None
