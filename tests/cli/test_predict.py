"""``graspgen predict``: the DataModules' predict_dataloader and the .npz prediction writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from graspgen.cli.main import main
from graspgen.cli.predict import NpzPredictionWriter, prediction_arrays

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "examples" / "configs"
QUIET = [
    "--trainer.accelerator",
    "cpu",
    "--trainer.enable_progress_bar",
    "false",
    "--trainer.enable_model_summary",
    "false",
]


@pytest.fixture(scope="module")
def tiny_checkpoints(synthetic_cache_dir, tmp_path_factory) -> dict[str, str]:
    from tests.fixtures.stages import train_tiny_checkpoints

    return train_tiny_checkpoints(synthetic_cache_dir, tmp_path_factory.mktemp("predict_ckpts"), steps=1)


def _read(folder: Path) -> list[dict[str, np.ndarray]]:
    files = sorted(folder.glob("predictions_*.npz"), key=lambda p: int(p.stem.split("_")[-1]))
    out = []
    for f in files:
        with np.load(f, allow_pickle=False) as z:
            out.append({k: z[k] for k in z.files})
    return out


def test_predict_dataloader_is_the_test_split_in_order(synthetic_cache_dir):
    from graspgen.data import FramesDataModule

    dm = FramesDataModule(synthetic_cache_dir, batch_size=8)
    dm.setup("predict")
    loader = dm.predict_dataloader()
    assert loader.dataset is dm.datasets["test"]
    first = [b["joints"] for b in loader]
    again = [b["joints"] for b in dm.predict_dataloader()]
    assert len(first) > 0 and all(torch.equal(a, b) for a, b in zip(first, again, strict=True))
    assert sum(len(b) for b in first) == len(dm.datasets["test"])


def test_predict_liftup_with_the_example_config_writes_npz(tiny_checkpoints, synthetic_cache_dir, tmp_path):
    root = tmp_path / "run"
    main(["predict", "--config", str(CONFIGS / "stage_liftup_synthetic.yaml"),
          "--ckpt_path", tiny_checkpoints["liftup"],
          "--data.init_args.cache_dir", synthetic_cache_dir, "--data.init_args.batch_size", "32",
          "--trainer.default_root_dir", str(root), *QUIET])  # fmt: skip
    folder = root / "predictions"  # the default: <trainer.default_root_dir>/predictions
    batches = _read(folder)
    assert batches, f"no predictions in {folder}"
    assert [p.name for p in sorted(folder.iterdir())] == sorted(f"predictions_{i}.npz" for i in range(len(batches)))
    for b in batches:
        assert b["markers"].ndim == 3 and b["markers"].shape[1:] == (143, 3) and b["markers"].dtype == np.float32
        assert np.isfinite(b["markers"]).all()
    indices = np.concatenate([b["batch_indices"] for b in batches])
    np.testing.assert_array_equal(indices, np.arange(len(indices)))  # test split, not shuffled
    # the same numbers as the model gives on the same batch
    from graspgen.data import FramesDataModule
    from graspgen.stages import LiftUp, load_stage_checkpoint

    model = load_stage_checkpoint(LiftUp, tiny_checkpoints["liftup"])
    dm = FramesDataModule(synthetic_cache_dir, batch_size=32, frame_stride=2)
    batch = next(iter(dm.predict_dataloader()))
    with torch.no_grad():
        expected = model.predict_step(batch, 0).numpy()
    np.testing.assert_allclose(batches[0]["markers"], expected, atol=1e-5)


def test_predict_grasp_pose_and_infilling_to_an_output_dir(tiny_checkpoints, synthetic_cache_dir, tmp_path):
    for config, ckpt in (("stage_grasp_pose_synthetic.yaml", "pose"), ("stage_infilling_synthetic.yaml", "infill")):
        out = tmp_path / ckpt
        main(["predict", "--config", str(CONFIGS / config), "--ckpt_path", tiny_checkpoints[ckpt],
              "--data.init_args.cache_dir", synthetic_cache_dir, "--trainer.default_root_dir", str(tmp_path / "run"),
              "--predictions.output_dir", str(out), *QUIET])  # fmt: skip
        batches = _read(out)
        assert batches, ckpt
        b = batches[0]
        n = len(b["batch_indices"])
        if ckpt == "pose":  # GraspPoseOutput: its three tensors, one grasp per object
            assert b["markers"].shape == (n, 1, 143, 3)
            assert b["marker_contact"].shape == (n, 1, 143)
            assert b["object_contact"].shape[:2] == (n, 1)
            assert b["batch_frame_yaw"].shape == (n,) and b["batch_object_id"].dtype == np.int64
        else:
            assert b["joints"].shape[0] == n and b["joints"].shape[2:] == (22, 3)
            assert b["batch_yaw"].shape == (n,) and b["batch_translation"].shape == (n, 3)
    assert not (tmp_path / "run" / "predictions").exists()


def test_predict_option_only_on_predict(capsys):
    with pytest.raises(SystemExit):
        main(["predict", "--help"])
    assert "--predictions.output_dir" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    assert "--predictions." not in capsys.readouterr().out


def test_prediction_arrays_of_each_output_kind():
    from graspgen.stages.grasp_pose import GraspPoseOutput

    out = GraspPoseOutput(torch.zeros(2, 1, 143, 3), torch.zeros(2, 1, 143), torch.zeros(2, 1, 8))
    assert set(prediction_arrays(out)) == {"markers", "marker_contact", "object_contact"}
    assert set(prediction_arrays(torch.zeros(3), "joints")) == {"joints"}
    assert set(prediction_arrays((torch.zeros(1), {"a": torch.zeros(1), "name": "text"}))) == {"output_0", "output_1_a"}
    assert prediction_arrays(torch.zeros(2, dtype=torch.bfloat16))["prediction"].dtype == np.float32
    with pytest.raises(TypeError, match="no tensors"):
        prediction_arrays("text")


def test_writer_refuses_to_overwrite_when_told(tmp_path):
    class Trainer:
        default_root_dir = str(tmp_path)
        world_size, global_rank = 1, 0

    class Module(torch.nn.Module):
        pass

    writer = NpzPredictionWriter(overwrite=False)
    writer.write_on_batch_end(Trainer(), Module(), torch.ones(2, 3), [0, 1], {"object_id": torch.tensor([4, 5])}, 0, 0)
    with np.load(tmp_path / "predictions" / "predictions_0.npz", allow_pickle=False) as z:
        assert set(z.files) == {"prediction", "batch_indices", "batch_object_id"}
    with pytest.raises(FileExistsError, match="predictions_0.npz exists"):
        writer.write_on_batch_end(Trainer(), Module(), torch.ones(2, 3), [0, 1], {}, 0, 0)
    assert [p.name for p in (tmp_path / "predictions").iterdir()] == ["predictions_0.npz"]  # no temp files left


def test_predict_from_a_bundle_stage_checkpoint_and_a_mismatched_one(
    tiny_checkpoints, synthetic_cache_dir, tmp_path, capsys
):
    from graspgen.stages import LiftUp, load_stage_checkpoint, save_stage_checkpoint

    bundle_ckpt = tmp_path / "liftup.ckpt"  # as GraspPipeline.save writes it (graspgen_stage, no _class_path)
    save_stage_checkpoint(load_stage_checkpoint(LiftUp, tiny_checkpoints["liftup"]), bundle_ckpt)
    args = [
        "--data.init_args.cache_dir",
        synthetic_cache_dir,
        "--trainer.default_root_dir",
        str(tmp_path / "run"),
        *QUIET,
    ]
    main(["predict", "--config", str(CONFIGS / "stage_liftup_synthetic.yaml"), "--ckpt_path", str(bundle_ckpt), *args])
    assert _read(tmp_path / "run" / "predictions")[0]["markers"].shape[1:] == (143, 3)
    with pytest.raises(SystemExit) as e:
        main(
            [
                "predict",
                "--config",
                str(CONFIGS / "stage_infilling_synthetic.yaml"),
                "--ckpt_path",
                str(bundle_ckpt),
                *args,
            ]
        )
    assert e.value.code == 2
    assert "is a LiftUp checkpoint, but the model is graspgen.stages.TemporalInfilling" in capsys.readouterr().err
