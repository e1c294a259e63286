"""AMASS-layout export read back by graspgen's own AMASS reader, and the mesh files."""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from graspgen.data.amass import pose_markers, read_amass
from graspgen.export import amass_arrays, save_amass_npz, write_frame_meshes, write_scene_glb
from tests.fitting.truth import NUM_FRAMES, cached_fit, marker_model


def test_amass_npz_reads_back_to_the_input_markers(smplx_model_dir, tmp_path):
    _, markers, _, fit = cached_fit(smplx_model_dir)
    path = save_amass_npz(tmp_path / "sample_0.npz", fit, 0)
    with np.load(path, allow_pickle=False) as f:
        keys = set(f.files)
        assert {"poses", "trans", "betas", "gender", "mocap_frame_rate", "surface_model_type", "num_betas",
                "root_orient", "pose_body", "pose_hand", "pose_jaw", "pose_eye"} <= keys  # fmt: skip
        assert f["poses"].shape == (NUM_FRAMES, 165) and f["trans"].shape == (NUM_FRAMES, 3)
        assert f["pose_hand"].shape == (NUM_FRAMES, 90) and f["pose_eye"].shape == (NUM_FRAMES, 6)
        assert str(f["gender"]) == "neutral" and str(f["surface_model_type"]) == "smplx"
        assert float(f["mocap_frame_rate"]) == 30.0 and int(f["num_betas"]) == 10
        assert f["gender"].dtype.kind == "U"
        np.testing.assert_allclose(f["poses"][:, 75:120], f["pose_hand"][:, :45])
    params = read_amass(path)
    assert params.fps == 30.0 and params.num_frames == NUM_FRAMES
    read_markers, _ = pose_markers(marker_model(smplx_model_dir, params.gender), params)
    error = np.linalg.norm(read_markers - markers.numpy(), axis=-1)
    assert error.mean() <= 0.01 and error.max() <= 0.05
    # Exactly the fit's own markers (float32 round trip).
    np.testing.assert_allclose(read_markers, fit.markers[0].numpy(), atol=1e-4)


def test_poses_split_keys_agree(smplx_model_dir):
    _, _, _, fit = cached_fit(smplx_model_dir)
    a = amass_arrays(fit, 0)
    np.testing.assert_array_equal(a["poses"][:, :3], a["root_orient"])
    np.testing.assert_array_equal(a["poses"][:, 3:66], a["pose_body"])
    np.testing.assert_array_equal(a["poses"][:, 66:69], a["pose_jaw"])
    np.testing.assert_array_equal(a["poses"][:, 120:], a["pose_hand"][:, 45:])


def test_ply_per_frame_and_glb_scene(smplx_model_dir, tmp_path):
    _, _, _, fit = cached_fit(smplx_model_dir)
    verts = fit.vertices(0, frames=[0, 1])
    obj = trimesh.creation.box((0.1, 0.1, 0.1))
    paths = write_frame_meshes(tmp_path / "sample_0", verts, fit.faces, obj.vertices, obj.faces, frames=[0, 1])
    assert [p.name for p in paths] == ["frame_000.ply", "frame_001.ply", "object.ply"]
    back = trimesh.load(paths[0], process=False)
    np.testing.assert_allclose(back.vertices, verts[0].numpy(), atol=1e-5)
    assert len(back.faces) == len(fit.faces)
    glb = write_scene_glb(tmp_path / "grasp.glb", verts[1], fit.faces, obj.vertices, obj.faces)
    scene = trimesh.load(glb)
    assert isinstance(scene, trimesh.Scene) and len(scene.geometry) == 2
    body = scene.geometry["body"]  # y-up in the file: (x, y, z) -> (x, z, -y)
    np.testing.assert_allclose(body.vertices[:, 1], verts[1, :, 2].numpy(), atol=1e-5)
    np.testing.assert_allclose(body.vertices[:, 2], -verts[1, :, 1].numpy(), atol=1e-5)
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_mesh_errors_name_the_file(tmp_path):
    import pytest

    with pytest.raises(ValueError, match=r"vertices must be \(T, V, 3\)"):
        write_frame_meshes(tmp_path / "x", torch.zeros(5, 3), np.zeros((1, 3), dtype=int))
    with pytest.raises(ValueError, match=r"grasp\.ply: a scene file ends in \.glb"):
        write_scene_glb(tmp_path / "grasp.ply", np.zeros((3, 3)), np.array([[0, 1, 2]]))
