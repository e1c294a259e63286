"""``graspgen export``: a generated motion file as glb / bvh / npz-amass, read back by independent
readers (pygltflib, bvhio, numpy), and bad input refused with exit status 2."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest
import torch
import trimesh

from graspgen.body.joints import JOINT_NAMES
from graspgen.cli.main import main
from graspgen.export.bvh import Y_UP
from graspgen.pipeline import GraspMotion
from tests.export.test_bvh import read_world


@pytest.fixture(scope="module")
def generated(tiny_bundle, tmp_path_factory):
    """``graspgen generate`` with the tiny bundle: K = 2 motions of the procedural body."""
    out = tmp_path_factory.mktemp("generated")
    mug = out / "mug.obj"
    trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16).export(mug)
    code = main(["generate", "--object", str(mug), "--object-position", "0", "0", "0.8", "--checkpoints",
                 str(tiny_bundle), "--num-samples", "2", "--oversample", "2", "--seed", "1", "--no-pictures",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    return out / "motion.npz"


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("graspgen export: error: "), err
    return err[-1]


def test_glb_holds_the_animated_body_object_and_table(generated, tmp_path, capsys):
    out = tmp_path / "motion.glb"
    assert main(["export", str(generated), "--format", "glb", "--out", str(out), "--sample", "1"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    motion = GraspMotion.load(generated)
    gltf = pygltflib.GLTF2.load(str(out))
    names = {n.name for n in gltf.nodes}
    assert {"body", "object", "support", "pelvis", "right_wrist"} <= names
    (animation,) = gltf.animations
    times = gltf.accessors[animation.samplers[0].input]
    assert times.count == motion.num_frames
    assert times.max[0] == pytest.approx((motion.num_frames - 1) / motion.fps, rel=1e-6)
    bare = tmp_path / "bare.glb"
    assert main(["export", str(generated), "--format", "glb", "--out", str(bare), "--no-object", "--no-table"]) == 0
    assert not {"object", "support"} & {n.name for n in pygltflib.GLTF2.load(str(bare)).nodes}


@pytest.mark.parametrize("up, scale", [("y", 1.0), ("z", 100.0)])
def test_bvh_of_every_sample_reads_back_onto_the_joints(generated, tmp_path, up, scale):
    out = tmp_path / "motion.bvh"
    code = main(["export", str(generated), "--format", "bvh", "--out", str(out), "--sample", "all",
                 "--up", up, "--scale", str(scale)])  # fmt: skip
    assert code == 0
    motion = GraspMotion.load(generated)
    for k in range(motion.num_samples):
        world = read_world(tmp_path / f"motion_sample{k}.bvh")
        got = np.stack([world[name] for name in JOINT_NAMES], axis=1) / scale
        expected = motion.joints[k].double().numpy() @ (Y_UP.T if up == "y" else np.eye(3))
        assert np.abs(got - expected).max() < 1e-3  # the bar: 1 mm


def test_npz_amass_needs_smplx_then_fits_it(generated, tmp_path, smplx_model_dir, capsys):
    out = tmp_path / "motion.npz"
    assert main(["export", str(generated), "--format", "npz-amass", "--out", str(out)]) == 2
    assert "--smplx-dir" in _error(capsys) and not out.exists()
    code = main(["export", str(generated), "--format", "npz-amass", "--out", str(out), "--smplx-dir", smplx_model_dir])
    assert code == 0
    arrays = np.load(out, allow_pickle=False)
    frames = GraspMotion.load(generated).num_frames
    assert arrays["poses"].shape == (frames, 165) and arrays["trans"].shape == (frames, 3)
    assert str(arrays["surface_model_type"]) == "smplx" and float(arrays["mocap_frame_rate"]) == 30.0


def test_an_smplx_motion_exports_its_own_parameters_and_skeleton(generated, tmp_path, smplx_model_dir):
    """A motion with SMPL-X parameters: npz-amass copies them; its BVH needs the model's rest skeleton."""
    motion = GraspMotion.load(generated)
    k, t = motion.num_samples, motion.num_frames
    g = torch.Generator().manual_seed(0)
    motion.body_model = "smplx"
    motion.body_params = {
        "betas": torch.randn(k, 10, generator=g) * 0.5,
        "global_orient": torch.randn(k, t, 3, generator=g) * 0.2,
        "body_pose": torch.randn(k, t, 63, generator=g) * 0.2,
        "left_hand_pose": torch.zeros(k, t, 45),
        "right_hand_pose": torch.zeros(k, t, 45),
        "jaw_pose": torch.zeros(k, t, 3),
        "transl": torch.randn(k, t, 3, generator=g) * 0.1,
    }
    path = motion.save(tmp_path / "smplx_motion.npz")
    amass = tmp_path / "amass.npz"
    assert main(["export", str(path), "--format", "npz-amass", "--out", str(amass), "--sample", "1"]) == 0
    arrays = np.load(amass, allow_pickle=False)
    np.testing.assert_allclose(arrays["pose_body"], motion.body_params["body_pose"][1].numpy(), atol=1e-6)
    np.testing.assert_allclose(arrays["trans"], motion.body_params["transl"][1].numpy(), atol=1e-6)
    bvh = tmp_path / "smplx.bvh"
    assert main(["export", str(path), "--format", "bvh", "--out", str(bvh)]) == 2
    assert main(["export", str(path), "--format", "bvh", "--out", str(bvh), "--smplx-dir", smplx_model_dir]) == 0
    assert len(read_world(bvh)) == 22


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["--format", "glb", "--out", "x.bvh"], "a glb file ends in .glb"),
        (["--format", "bvh", "--out", "x.bvh", "--sample", "2"], "--sample 2 out of range"),
        (["--format", "bvh", "--out", "x.bvh", "--sample", "first"], "expected a sample number or 'all'"),
        (["--format", "bvh", "--out", "x.bvh", "--scale", "0"], "--scale must be > 0"),
    ],
)
def test_bad_options_exit_2_and_say_why(generated, tmp_path, capsys, argv, expected):
    argv = [a if a not in ("x.bvh",) else str(tmp_path / a) for a in argv]
    assert main(["export", str(generated), *argv]) == 2
    assert expected in _error(capsys)
    assert not list(tmp_path.iterdir())


def test_bad_files_exit_2(tmp_path, capsys):
    assert main(["export", str(tmp_path / "none.npz"), "--format", "glb", "--out", str(tmp_path / "a.glb")]) == 2
    assert "no such file" in _error(capsys)
    text = tmp_path / "motion.npz"
    text.write_text("not a zip")
    assert main(["export", str(text), "--format", "glb", "--out", str(tmp_path / "a.glb")]) == 2
    assert "not an .npz motion file" in _error(capsys)
    markers_only = tmp_path / "markers.npz"
    motion = GraspMotion(
        markers=torch.zeros(1, 3, 143, 3), joints=torch.zeros(1, 3, 22, 3), grasp_markers=torch.zeros(1, 143, 3),
        grasp_joints=torch.zeros(1, 22, 3), marker_contact=torch.zeros(1, 143), object_contact=torch.zeros(1, 4),
        object_points=torch.zeros(4, 3), start_joints=torch.zeros(22, 3),
    )  # fmt: skip
    motion.save(markers_only)
    for fmt, suffix in (("glb", ".glb"), ("bvh", ".bvh")):
        assert main(["export", str(markers_only), "--format", fmt, "--out", str(tmp_path / f"m{suffix}")]) == 2
        assert "sample 0" in _error(capsys)
