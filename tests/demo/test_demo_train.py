import json
import math

import numpy as np
import torch

from graspgen.body.markers import load_marker_set
from graspgen.cli.demo_train import DemoSettings, run_demo
from graspgen.pipeline import GraspObject, GraspPipeline

CAN_RADIUS = 0.035  # graspgen.cli.demo_train._four_sides: a can r = 3.5 cm, h = 14 cm on a 0.8 m table


def _can_distance(points: torch.Tensor, can: GraspObject) -> torch.Tensor:
    """``(..., 3)`` → ``(...)``: the exact signed distance to the can's cylinder (its axis and
    height from the mesh's vertices), negative inside."""
    v = can.vertices.double()
    axis, low, high = (v.amin(0)[:2] + v.amax(0)[:2]) / 2, v[:, 2].min(), v[:, 2].max()
    p = points.double()
    radial = (p[..., :2] - axis).norm(dim=-1) - CAN_RADIUS
    axial = (p[..., 2] - (low + high) / 2).abs() - (high - low) / 2
    outside = torch.stack([radial.clamp_min(0), axial.clamp_min(0)], -1).norm(dim=-1)
    return outside + torch.maximum(radial, axial).clamp_max(0)


def test_demo_end_to_end_on_tiny_data_and_resumes(tmp_path, capsys, monkeypatch):
    # what the demo generates towards the can, seen on its way out of the pipeline
    cans: list[tuple[GraspObject, torch.Tensor, object]] = []
    generate = GraspPipeline.generate

    def spy(self, obj, start_pose, *args, **kwargs):
        motion = generate(self, obj, start_pose, *args, **kwargs)
        if isinstance(obj, GraspObject) and obj.name == "can":
            cans.append((obj, start_pose, motion))
        return motion

    monkeypatch.setattr(GraspPipeline, "generate", spy)
    settings = DemoSettings(size="tiny", pose_steps=2, infill_steps=2, liftup_steps=2, batch_size=4,
                            num_samples=2, eval_num_samples=2, num_clips=1, eval_limit=1, video=False)  # fmt: skip
    summary = run_demo(tmp_path, seed=0, settings=settings, progress=False)
    for name in ("summary.json", "eval/results.json", "eval/results.md", "checkpoints/grasp_pose.ckpt",
                 "checkpoints/infilling.ckpt", "checkpoints/liftup.ckpt",
                 "data/motion/joint_regressor.npy"):  # fmt: skip
        assert (tmp_path / name).is_file(), name
    assert summary["rendered"] and all((tmp_path / f).is_file() for f in summary["rendered"])
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert results["grasp_pose"] is not None and results["motion"] is not None
    first = capsys.readouterr().out
    assert "## Grasp pose" in first and "## Motion" in first

    # The can from four sides. What holds whatever the (here two-step) models: each grasp is
    # turned to stand on the side of its start (placement), and each motion ends exactly in its
    # grasp, so the reported final hand distance is that grasp's. How close the hand gets is not
    # guaranteed: the refinement keeps the body where the sampled grasp stands it (here 0.35-1.1
    # m from the can, out of the arm's reach), so no bound on it is asserted here.
    four = summary["four_sides"]
    assert json.loads((tmp_path / "summary.json").read_text())["four_sides"] == four
    sides = four["sides"]
    assert [side["angle_deg"] for side in sides] == [0.0, 90.0, 180.0, 270.0] and len(cans) == 4
    hand = load_marker_set().right_hand
    for side, (can, start, motion) in zip(sides, cans):
        a = math.radians(side["angle_deg"])
        want = torch.tensor([math.cos(a), math.sin(a)], dtype=torch.float64)  # the side, from the can
        centre = can.centroid[:2].double()
        torch.testing.assert_close(start[0, :2].double() - centre, want, atol=1e-5, rtol=0)  # 1 m away
        k = settings.num_samples
        for key in ("placement_error_deg", "final_hand_distance_cm", "lowest_foot_marker_cm", "failed_checks"):
            assert len(side[key]) == k, key
        # placement: every grasp pelvis (and the body with it) on the start's side, to round-off
        to_grasp = motion.grasp_joints[:, 0, :2].double() - centre
        error = torch.rad2deg(torch.atan2(to_grasp[:, 1], to_grasp[:, 0]) - a)
        error = torch.remainder(error + 180, 360) - 180
        assert error.abs().max() < 0.01, (side["angle_deg"], error)
        assert max(side["placement_error_deg"]) <= 0.05  # the report's arccos of float32 cosines
        assert (to_grasp.norm(dim=-1) > CAN_RADIUS).all()  # standing outside the can
        # the motion ends in its grasp; the reported distance is its right hand's, to the can
        torch.testing.assert_close(motion.markers[:, -1], motion.grasp_markers, atol=1e-5, rtol=0)
        d = _can_distance(motion.markers[:, -1, hand], can)  # (K, hand markers)
        assert (d > -0.003).all()  # no right-hand marker inside (to the point cloud's accuracy)
        np.testing.assert_allclose(side["final_hand_distance_cm"], d.abs().amin(dim=1) * 100, atol=0.25)
    hands = [h for side in sides for h in side["final_hand_distance_cm"]]
    assert four["median_final_hand_distance_cm"] == float(np.median(hands))

    # A second run reuses the data and the checkpoints and gives the same numbers.
    again = run_demo(tmp_path, seed=0, settings=settings, progress=False)
    assert "reusing" in capsys.readouterr().out
    assert again["evaluation"] == summary["evaluation"]
    assert again["four_sides"] == summary["four_sides"]
