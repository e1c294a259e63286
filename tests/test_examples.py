"""The example scripts run as a user runs them (subprocesses) against a tiny bundle."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import torch

from graspgen.pipeline import GraspMotion

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"


def run_example(name: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg", "WANDB_MODE": "disabled"}
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, env=env, timeout=600
    )
    assert result.returncode == 0, f"{name} failed:\n{result.stdout[-2000:]}\n{result.stderr[-4000:]}"
    return result


def test_quickstart(tiny_bundle, tmp_path):
    out = tmp_path / "quickstart"
    result = run_example("quickstart.py", str(tiny_bundle), str(out))
    assert (out / "motion.png").is_file() and (out / "motion.png").stat().st_size > 0
    motion = GraspMotion.load(out / "motion.npz")
    assert motion.num_samples == 4 and motion.markers.shape[2:] == (143, 3)
    # the mug stands on the 0.8 m table; the start is 1.2 m away from it, on the floor
    assert abs(float(motion.object_vertices[:, 2].min()) - 0.8) < 1e-5
    centroid = motion.object_points.mean(0)
    assert abs(float((motion.start_joints[0, :2] - centroid[:2]).norm()) - 1.2) < 0.05
    for k in range(4):
        assert f"sample {k}: score" in result.stdout


def test_swap_stage(tiny_bundle, tmp_path):
    out = tmp_path / "swap"
    result = run_example("swap_stage.py", str(tiny_bundle), str(out))
    assert "same grasps: True" in result.stdout
    learned, swapped = GraspMotion.load(out / "learned.npz"), GraspMotion.load(out / "min_jerk.npz")
    assert (out / "learned.png").is_file() and (out / "min_jerk.png").is_file()
    assert learned.num_samples == swapped.num_samples == 4
    # the grasps are sampled before the infiller runs: identical for the same seed
    for key in ("grasp_markers", "grasp_joints", "marker_contact", "object_contact", "object_points"):
        assert torch.equal(getattr(learned, key), getattr(swapped, key)), key
    # the motions share their ends and differ in between
    assert torch.allclose(learned.joints[:, [0, -1]], swapped.joints[:, [0, -1]], atol=1e-5)
    assert float((learned.joints[:, 1:-1] - swapped.joints[:, 1:-1]).abs().max()) > 1e-3
    assert torch.allclose(learned.markers[:, -1], swapped.markers[:, -1], atol=1e-5)  # both end in the grasp
    # the body carries the minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵: its pelvis follows it on the floor
    t = swapped.num_frames
    tau = torch.linspace(0, 1, t)
    s = (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[None, :, None]
    start, end = swapped.joints[:, :1, 0, :2], swapped.joints[:, -1:, 0, :2]
    assert (swapped.joints[:, :, 0, :2] - (start + s * (end - start))).norm(dim=-1).max() < 0.02
    assert t == 61


def test_quickstart_explains_a_missing_bundle(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "quickstart.py"), str(tmp_path / "none"), str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert result.returncode == 2 and "graspgen demo" in result.stderr


def test_beyond_the_paper_examples(tmp_path):
    """The shelf, left-hand and far-start scripts with the shipped model: each motion ends with
    the hand on the object and no marker in the support."""
    shelf = run_example("shelf.py", str(tmp_path / "shelf"))
    assert "0 markers in the shelf" in shelf.stdout
    left = GraspMotion.load(tmp_path / "shelf" / "motion.npz")
    assert left.support_vertices is not None
    hand = run_example("left_hand.py", str(tmp_path / "left"))
    assert "left hand" in hand.stdout
    assert GraspMotion.load(tmp_path / "left" / "motion.npz").metadata["hand"] == "left"
    far = run_example("far_start.py", str(tmp_path / "far"))
    assert "0 markers in the table" in far.stdout
    motion = GraspMotion.load(tmp_path / "far" / "motion.npz")
    assert (motion.num_frames - 1) / motion.fps >= 4.0
    for name in ("shelf", "left", "far"):
        assert (tmp_path / name / "motion.png").stat().st_size > 0
