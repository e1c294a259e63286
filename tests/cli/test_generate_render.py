"""``graspgen generate`` and ``graspgen render`` on a tiny bundle (two-step models)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from graspgen.cli.main import main
from graspgen.pipeline import GraspMotion

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mug(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("meshes") / "mug.obj"
    trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16).export(path)
    return path


@pytest.fixture(scope="module")
def generated(tiny_bundle, mug, tmp_path_factory) -> Path:
    """One `graspgen generate` run with the built-in standing start (K = 2, with the video)."""
    out = tmp_path_factory.mktemp("generated")
    code = main(["generate", "--object", str(mug), "--object-position", "0.3", "0.2", "0.8",
                 "--checkpoints", str(tiny_bundle), "--start-distance", "1.2", "--start-angle", "90",
                 "--num-samples", "2", "--seed", "3", "--video", "--out", str(out)])  # fmt: skip
    assert code == 0
    return out


def _generate(bundle: Path, mesh: Path, out: Path, *extra: str) -> int:
    return main(["generate", "--object", str(mesh), "--object-position", "0", "0", "0.8", "--checkpoints", str(bundle),
                 "--num-samples", "2", "--oversample", "2", "--no-video", "--out", str(out), *extra])  # fmt: skip


def test_generate_writes_motion_pictures_and_video(generated, mug, capsys):
    for name in ("motion.npz", "motion.png", "grasps.png", "motion.mp4"):
        assert (generated / name).is_file() and (generated / name).stat().st_size > 0, name
    motion = GraspMotion.load(generated / "motion.npz")
    k, t = 2, motion.num_frames
    assert motion.markers.shape == (k, t, 143, 3) and motion.joints.shape == (k, t, 22, 3)
    assert motion.grasp_markers.shape == (k, 143, 3) and motion.marker_contact.shape == (k, 143)
    assert motion.object_points.shape == (2048, 3) and motion.object_vertices is not None
    # the mesh was moved: bottom centre of its bounding box at (0.3, 0.2, 0.8)
    lo, hi = motion.object_vertices.amin(0), motion.object_vertices.amax(0)
    assert torch.allclose(
        torch.stack([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]), torch.tensor([0.3, 0.2, 0.8]), atol=1e-5
    )
    # the standing start 1.2 m from the object centroid at +90 degrees (on its +y side)
    centroid = motion.object_points.mean(0)
    pelvis = motion.joints[0, 0, 0]
    assert abs(float((pelvis[:2] - centroid[:2]).norm()) - 1.2) < 0.05
    assert float(pelvis[1] - centroid[1]) > 1.1
    assert motion.metadata["command"]["standing_start"] == {"distance": 1.2, "angle_deg": 90.0}
    assert motion.metadata["settings"]["seed"] == 3 and len(motion.metadata["plausibility"]) == 2


def test_generate_prints_a_summary_per_sample(tiny_bundle, mug, tmp_path, capsys):
    assert _generate(tiny_bundle, mug, tmp_path / "out", "--no-pictures") == 0
    out = capsys.readouterr().out
    for k in range(2):
        line = next(x for x in out.splitlines() if x.strip().startswith(f"sample {k}:"))
        assert "score" in line and "final hand–object distance" in line and " cm" in line
        assert "fails:" in line or "all plausibility checks pass" in line
    assert not (tmp_path / "out" / "motion.png").exists()


@pytest.mark.parametrize("kind", ["joints", "markers"])
def test_start_pose_file_is_the_first_frame(tiny_bundle, mug, tmp_path, kind):
    from graspgen.pipeline import GraspObject, GraspPipeline

    pipe = GraspPipeline.load(tiny_bundle)
    obj = GraspObject.from_mesh(mug, position=(0, 0, 0.8))
    joints, markers = pipe.standing_start(obj, distance=0.9, angle_deg=200.0)
    start = (joints if kind == "joints" else markers).numpy().astype(np.float64)
    np.save(tmp_path / "start.npy", start)
    assert _generate(tiny_bundle, mug, tmp_path / "out", "--start-pose", str(tmp_path / "start.npy")) == 0
    motion = GraspMotion.load(tmp_path / "out" / "motion.npz")
    assert (tmp_path / "out" / "motion.png").is_file() and (tmp_path / "out" / "grasps.png").is_file()
    assert not (tmp_path / "out" / "motion.mp4").exists()
    # the motion starts in the procedural body fitted to the start pose (the default body path)
    if kind == "joints":
        expected = torch.from_numpy(start).float().expand(2, -1, -1)
        assert (motion.joints[:, 0] - expected).norm(dim=-1).max() < 0.005
        assert torch.allclose(motion.start_joints, expected[0], atol=1e-6)  # the pose as given
    else:  # markers: its joints are their regressed joints
        assert (motion.markers[:, 0] - torch.from_numpy(start).float()).norm(dim=-1).max() < 0.01
        regressed = pipe.marker_to_joints(torch.from_numpy(start).float()[None])[0]
        assert torch.allclose(motion.start_joints, regressed, atol=1e-5)
    assert motion.metadata["command"]["start_pose"] == str(tmp_path / "start.npy")


def test_generate_from_separate_checkpoints(tiny_bundle, mug, tmp_path):
    code = main(["generate", "--object", str(mug), "--pose-ckpt", str(tiny_bundle / "grasp_pose.ckpt"),
                 "--infill-ckpt", str(tiny_bundle / "infilling.ckpt"),
                 "--liftup-ckpt", str(tiny_bundle / "liftup.ckpt"),
                 "--regressor", str(tiny_bundle), "--object-position", "0", "0", "0.8",
                 "--num-samples", "1", "--oversample", "1", "--placement", "sampled", "--no-pictures",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    motion = GraspMotion.load(tmp_path / "motion.npz")
    assert motion.num_samples == 1 and motion.metadata["settings"]["placement"] == "sampled"


def test_checkpoints_folder_without_regressor_needs_one(tiny_bundle, mug, tmp_path, capsys):
    folder = tmp_path / "ckpts"  # the demo's layout: the three checkpoints only
    folder.mkdir()
    for name in ("grasp_pose.ckpt", "infilling.ckpt", "liftup.ckpt"):
        (folder / name).write_bytes((tiny_bundle / name).read_bytes())
    assert _generate(folder, mug, tmp_path / "a", "--no-pictures") == 2
    assert "--regressor" in capsys.readouterr().err
    assert (
        _generate(folder, mug, tmp_path / "b", "--no-pictures", "--regressor", str(tiny_bundle / "joint_regressor.npy"))
        == 0
    )
    assert (tmp_path / "b" / "motion.npz").is_file()


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    np.save(tmp_path / "short.npy", np.zeros((21, 3)))
    np.save(tmp_path / "pickled.npy", np.array([{"joints": 1}], dtype=object), allow_pickle=True)
    np.save(tmp_path / "nan.npy", np.full((22, 3), np.nan))
    (tmp_path / "empty.obj").write_text("# no vertices, no faces\n")
    return {
        "missing mesh": (["--object", str(tmp_path / "nope.obj")], "nope.obj: no such mesh file"),
        "empty mesh": (["--object", str(tmp_path / "empty.obj")], "empty mesh"),
        "21 joints": (["--start-pose", str(tmp_path / "short.npy")], "shape (21, 3)"),
        "pickled start": (["--start-pose", str(tmp_path / "pickled.npy")], "refusing to read pickled data"),
        "missing start": (["--start-pose", str(tmp_path / "nope.npy")], "nope.npy: no such file"),
        "nan start": (["--start-pose", str(tmp_path / "nan.npy")], "NaN"),
        "start pose and distance": (
            ["--start-pose", str(tmp_path / "short.npy"), "--start-distance", "2"],
            "cannot be combined",
        ),
        "zero samples": (["--num-samples", "0"], "--num-samples must be >= 1"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing mesh",
        "empty mesh",
        "21 joints",
        "pickled start",
        "missing start",
        "nan start",
        "start pose and distance",
        "zero samples",
    ],
)
def test_bad_inputs_exit_2_naming_the_problem(case, tiny_bundle, mug, tmp_path, capsys):
    args, message = _bad_inputs(tmp_path)[case]
    base = [
        "generate",
        "--object",
        str(mug),
        "--checkpoints",
        str(tiny_bundle),
        "--no-video",
        "--out",
        str(tmp_path / "out"),
    ]
    assert main([*base, *args]) == 2  # later --object / --num-samples override the earlier
    err = capsys.readouterr().err
    assert err.startswith("graspgen generate: error: ") and message in err, err
    assert not (tmp_path / "out" / "motion.npz").exists()


def test_missing_models_exit_2(mug, tmp_path, capsys):
    assert (
        main(["generate", "--object", str(mug), "--checkpoints", str(tmp_path / "none"), "--out", str(tmp_path)]) == 2
    )
    assert "no such folder" in capsys.readouterr().err
    assert main(["generate", "--object", str(mug), "--pose-ckpt", "a.ckpt", "--out", str(tmp_path)]) == 2
    assert "missing --infill-ckpt, --liftup-ckpt" in capsys.readouterr().err


@pytest.mark.parametrize("suffix", [".png", ".gif"])
def test_render_picture_and_video(generated, tmp_path, suffix, capsys):
    out = tmp_path / f"sample1{suffix}"
    assert main(["render", str(generated / "motion.npz"), "--out", str(out), "--sample", "1", "--no-progress"]) == 0
    assert out.is_file() and out.stat().st_size > 0
    assert "sample 1 of 2" in capsys.readouterr().out


def test_render_bad_inputs_exit_2(generated, tmp_path, capsys):
    npz = str(generated / "motion.npz")
    cases = [
        (["render", npz, "--out", str(tmp_path / "x.png"), "--sample", "2"], "--sample 2 out of range"),
        (["render", npz, "--out", str(tmp_path / "x.png"), "--sample", "-1"], "out of range"),
        (["render", npz, "--out", str(tmp_path / "x.jpg")], "unsupported file type"),
        (["render", str(tmp_path / "none.npz"), "--out", str(tmp_path / "x.png")], "no such motion file"),
        (["render", str(generated / "motion.png"), "--out", str(tmp_path / "x.png")], "not an .npz motion file"),
    ]
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    cases.append((["render", str(tmp_path / "other.npz"), "--out", str(tmp_path / "x.png")], "key 'format'"))
    for args, message in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("graspgen render: error: ") and message in err, (args, err)
    assert not (tmp_path / "x.png").exists()


def test_generate_with_a_fitted_procedural_body_and_render_it(tiny_bundle, mug, tmp_path):
    out = tmp_path / "body"
    assert main(["generate", "--object", str(mug), "--object-position", "0", "0", "0.8",
                 "--checkpoints", str(tiny_bundle), "--num-samples", "1", "--oversample", "1", "--no-video",
                 "--body", "procedural", "--out", str(out)]) == 0  # fmt: skip
    motion = GraspMotion.load(out / "motion.npz")
    assert motion.body_model == "procedural" and motion.body_vertices is None  # rebuilt from its parameters
    assert set(motion.body_params) == {"angles", "transl", "betas"} and motion.body_params["angles"].shape == (
        1,
        61,
        52,
        3,
    )
    surface = motion.sample(0)
    assert (
        surface["body_vertices"].shape[0] == 61 and int(surface["body_faces"].max()) < surface["body_vertices"].shape[1]
    )
    assert main(["render", str(out / "motion.npz"), "--out", str(tmp_path / "surface.png")]) == 0
    assert (tmp_path / "surface.png").stat().st_size > 0


def test_console_entry_point_runs_generate(tiny_bundle, mug, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg", "WANDB_MODE": "disabled"}
    result = subprocess.run(
        [sys.executable, "-m", "graspgen.cli.main", "generate", "--object", str(mug),
         "--object-position", "0", "0", "0.8", "--checkpoints", str(tiny_bundle),
         "--num-samples", "2", "--oversample", "1", "--no-video", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert "sample 1:" in result.stdout
    assert GraspMotion.load(tmp_path / "out" / "motion.npz").num_samples == 2
    assert (tmp_path / "out" / "grasps.png").is_file()
