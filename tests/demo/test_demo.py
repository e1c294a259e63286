import json

from graspgen.cli.demo import DemoSettings, run_demo


def test_demo_end_to_end_on_tiny_data_and_resumes(tmp_path, capsys):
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

    # A second run reuses the data and the checkpoints and gives the same numbers.
    again = run_demo(tmp_path, seed=0, settings=settings, progress=False)
    assert "reusing" in capsys.readouterr().out
    assert again["evaluation"] == summary["evaluation"]
