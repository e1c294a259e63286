"""``graspgen fit-body`` through ``run(parser.parse_args([...]))``: motion files and .npy input,
SMPL-X and procedural bodies, and the error path."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import torch
import trimesh

from graspgen.cli import fit_body
from graspgen.data.amass import read_amass
from graspgen.fitting.procedural_fit import fit_procedural  # noqa: F401  (import check)
from graspgen.pipeline.motion import GraspMotion
from tests.fitting.truth import true_motion


def _parse(argv):
    parser = argparse.ArgumentParser(prog="graspgen fit-body")
    fit_body.add_arguments(parser)
    return parser.parse_args(argv)


def _motion_file(path, markers, joints) -> str:
    k = markers.shape[0]
    t = markers.shape[1]
    box = trimesh.creation.box((0.06, 0.06, 0.06))
    box.apply_translation(markers[0, -1, 121:].mean(0).numpy() + np.array([0.0, 0.0, 0.2]))
    motion = GraspMotion(
        markers=markers, joints=joints, grasp_markers=markers[:, -1], grasp_joints=joints[:, -1],
        marker_contact=torch.zeros(k, 143), object_contact=torch.zeros(k, 64), object_points=torch.zeros(64, 3),
        start_joints=joints[:, 0], object_vertices=torch.tensor(box.vertices, dtype=torch.float32),
        object_faces=torch.tensor(box.faces), fps=30.0,
    )  # fmt: skip
    assert t == markers.shape[1]
    return str(motion.save(path))


def test_motion_file_to_amass_npz_and_meshes(smplx_model_dir, tmp_path, monkeypatch):
    import graspgen.fitting.smplx_fit as sf
    from graspgen.fitting import FitSchedule

    monkeypatch.setattr(sf, "FitSchedule", lambda: FitSchedule(body_iterations=10, full_iterations=40))
    _, markers, joints = true_motion(smplx_model_dir, t=3)
    path = _motion_file(tmp_path / "motion.npz", markers[None], joints[None])
    out = tmp_path / "out"
    assert fit_body.run(_parse([path, "--smplx-dir", smplx_model_dir, "--out", str(out), "--meshes", "--quiet"])) == 0
    params = read_amass(out / "sample_0.npz")
    assert params.num_frames == 3 and params.fps == 30.0
    assert sorted(p.name for p in (out / "sample_0").iterdir()) == [
        "frame_000.ply",
        "frame_001.ply",
        "frame_002.ply",
        "grasp.glb",
        "object.ply",
    ]
    assert (out / "fit.json").is_file()


def test_npy_without_smplx_fits_the_procedural_body(tmp_path):
    from graspgen.body.procedural import ProceduralBody

    body = ProceduralBody()
    out_body = body.forward_angles(body.neutral_angles(2))
    npy = tmp_path / "markers.npy"
    np.save(npy, out_body.markers.numpy())
    out = tmp_path / "out"
    assert fit_body.run(_parse([str(npy), "--out", str(out), "--quiet"])) == 0
    with np.load(out / "sample_0_procedural.npz", allow_pickle=False) as f:
        assert f["angles"].shape == (2, 52, 3)
    assert (out / "sample_0" / "frame_001.ply").is_file() and (out / "sample_0" / "grasp.glb").is_file()


def test_errors_print_and_return_2(smplx_model_dir, tmp_path, capsys):
    npy = tmp_path / "bad.npy"
    np.save(npy, np.zeros((4, 79, 3), dtype=np.float32))
    assert fit_body.run(_parse([str(npy), "--out", str(tmp_path / "o")])) == 2
    err = capsys.readouterr().err
    assert err.startswith("graspgen fit-body: error: ") and "(T, 143, 3)" in err and "bad.npy" in err
    good = tmp_path / "good.npy"
    np.save(good, np.zeros((2, 143, 3), dtype=np.float32))
    assert (
        fit_body.run(_parse([str(good), "--smplx-dir", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")])) == 2
    )
    assert "SMPLX_NEUTRAL.npz" in capsys.readouterr().err
    assert fit_body.run(_parse([str(tmp_path / "missing.npz"), "--out", str(tmp_path / "o")])) == 2
    assert "no such file" in capsys.readouterr().err
    nan = tmp_path / "nan.npy"
    np.save(nan, np.full((2, 143, 3), np.nan, dtype=np.float32))
    assert fit_body.run(_parse([str(nan), "--out", str(tmp_path / "o")])) == 2
    assert "NaN" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _parse(["x.npy"])  # --out is required
