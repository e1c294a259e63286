"""`graspgen fit` then `graspgen test` of every synthetic stage config on the tiny cache (tiny models),
from scratch and from a (tiny) pretraining checkpoint; the GRAB configs mirror the synthetic ones."""

from __future__ import annotations

import importlib
from pathlib import Path

import lightning as L
import pytest
import torch
import yaml
from torch.utils.data import DataLoader

from graspgen.cli.main import main
from graspgen.nn.backbones import (
    LiftUpTransformer,
    MaskedMarkerTransformer,
    SpatioTemporalTransformer,
)
from graspgen.pretrain import LiftUpPretraining, MaskedMarkerPretraining, MotionDenoisingPretraining

CONFIGS = Path(__file__).resolve().parents[2] / "examples" / "configs"
STAGES = ("grasp_pose", "infilling", "liftup")
CLASSES = {
    "grasp_pose": "graspgen.stages.GraspPoseVAE",
    "infilling": "graspgen.stages.TemporalInfilling",
    "liftup": "graspgen.stages.LiftUp",
}


def _model_args(**kw) -> list[str]:
    out = []
    for key, value in kw.items():
        out += [f"--model.init_args.{key}", str(value)]
    return out


_TINY_ENCODER = {"num_centers": "[32, 8]", "neighbors": 8, "dim": 16, "point_dim": 16, "global_dim": 16}
# sizes every config of the stage gets (the VAE's own blocks and its object encoder)
TINY = {
    "grasp_pose": _model_args(
        dim=16,
        num_heads=2,
        encoder_depth=1,
        decoder_depth=1,
        **{f"object_encoder.init_args.{k}": v for k, v in _TINY_ENCODER.items()},
    ),
    "infilling": [],
    "liftup": [],
}
# the backbone sizes of the scratch configs (a pretrained config takes its backbone from the checkpoint)
TINY_BACKBONE = {
    "grasp_pose": _model_args(
        **{"backbone.init_args.dim": 16, "backbone.init_args.depth": 1, "backbone.init_args.num_heads": 2}
    ),
    "infilling": _model_args(
        **{"backbone.init_args.dim": 16, "backbone.init_args.depth": 1, "backbone.init_args.num_heads": 2}
    ),
    "liftup": _model_args(
        **{
            "backbone.init_args.dim": 16,
            "backbone.init_args.depth": 1,
            "backbone.init_args.num_heads": 2,
            "backbone.init_args.decoder_depth": 1,
        }
    ),
}


def _pretraining_checkpoint(stage: str, path: Path) -> str:
    """A real Lightning checkpoint of the matching pretraining task with a tiny backbone."""
    if stage == "grasp_pose":
        module = MaskedMarkerPretraining(backbone=MaskedMarkerTransformer(dim=16, depth=1, num_heads=2))
        batch = {"markers": torch.randn(4, 143, 3) * 0.3}
    elif stage == "infilling":
        module = MotionDenoisingPretraining(backbone=SpatioTemporalTransformer(dim=16, depth=1, num_heads=2))
        batch = {"tokens": torch.randn(2, 61, 23, 3) * 0.2}
    else:
        module = LiftUpPretraining(backbone=LiftUpTransformer(dim=16, depth=1, num_heads=2, decoder_depth=1))
        batch = {"joints": torch.randn(4, 22, 3) * 0.3, "markers": torch.randn(4, 143, 3) * 0.3}
    trainer = L.Trainer(
        max_steps=1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        default_root_dir=path.parent,
        accelerator="cpu",
        devices=1,
        limit_val_batches=0,
    )
    trainer.fit(module, DataLoader([batch], batch_size=None))
    trainer.save_checkpoint(path)
    return str(path)


def _common(config: Path, cache_root: str, out: Path) -> list[str]:
    # the config's own cache folder, moved from cache/synthetic to the test cache root
    cache = yaml.safe_load(config.read_text())["data"]["init_args"]["cache_dir"]
    assert cache.startswith("cache/synthetic"), cache
    cache = cache_root + cache[len("cache/synthetic") :]
    return [
        "--config",
        str(config),
        "--data.init_args.cache_dir",
        cache,
        "--data.init_args.batch_size",
        "2",
        "--data.init_args.num_workers",
        "0",
        "--trainer.default_root_dir",
        str(out),
        "--trainer.accelerator",
        "cpu",
        "--trainer.devices",
        "1",
        "--trainer.enable_progress_bar",
        "false",
        "--trainer.enable_model_summary",
        "false",
        "--trainer.limit_val_batches",
        "1",
        "--trainer.limit_test_batches",
        "1",
    ]


def _header(tmp_path: Path) -> list[str]:
    metrics = sorted(tmp_path.rglob("metrics.csv"), key=lambda p: p.stat().st_mtime)
    return metrics[-1].read_text().splitlines()[0].split(",")


@pytest.mark.parametrize("pretrained", [False, True], ids=["scratch", "pretrained"])
@pytest.mark.parametrize("stage", STAGES)
def test_fit_then_test_synthetic_config(stage, pretrained, synthetic_cache_dir, tmp_path):
    name = f"stage_{stage}_synthetic" + ("_pretrained" if pretrained else "")
    args = _common(CONFIGS / f"{name}.yaml", synthetic_cache_dir, tmp_path / "run") + TINY[stage]
    if not pretrained:
        args += TINY_BACKBONE[stage]
    if pretrained:
        args += ["--model.init_args.backbone_ckpt", _pretraining_checkpoint(stage, tmp_path / "pre.ckpt")]
    ckpt_dir = tmp_path / "ckpt"
    main(
        [
            "fit",
            *args,
            "--checkpoint.dirpath",
            str(ckpt_dir),
            "--trainer.max_epochs",
            "1",
            "--trainer.limit_train_batches",
            "2",
            "--trainer.log_every_n_steps",
            "1",
        ]
    )
    last = ckpt_dir / "last.ckpt"
    assert last.is_file()
    checkpoint = torch.load(last, map_location="cpu", weights_only=True)
    assert "backbone_ckpt" not in checkpoint["hyper_parameters"]
    assert any(k.startswith("backbone.") for k in checkpoint["state_dict"])
    # the CLI's checkpoint also reloads in Python, safely, with the model's sizes
    cls = getattr(importlib.import_module("graspgen.stages"), CLASSES[stage].rsplit(".", 1)[1])
    reloaded = cls.load_from_checkpoint(last, map_location="cpu", weights_only=True)
    assert all(torch.equal(v, checkpoint["state_dict"][k]) for k, v in reloaded.state_dict().items())
    header = _header(tmp_path)
    assert "val/loss" in header and "train/loss_step" in header
    # test from the checkpoint, with the pretraining file gone (the stage checkpoint holds it all)
    test_args = list(args)
    if pretrained:
        Path(args[-1]).unlink()
        test_args = args[:-2]
    main(
        [
            "test",
            *test_args,  # the config's backbone_ckpt may be gone: --ckpt_path holds the weights
            "--checkpoint.dirpath",
            str(ckpt_dir),
            "--ckpt_path",
            str(last),
        ]
    )
    header = _header(tmp_path)
    assert "test/loss" in header
    expected = {
        "grasp_pose": ("test/marker_l1", "test/kl", "test/consistency_marker", "test/recon_ade", "test/apd"),
        "infilling": (
            "test/ade",
            "test/ade_linear",
            "test/foot",
            "test/foot_skating",
            "test/foot_skating_linear",
            "test/pskl_pred_to_gt",
            "test/pskl_gt_to_pred",
            "test/pskl_pred_to_gt_linear",
        ),
        "liftup": ("test/ade", "test/ade_right_hand"),
    }[stage]
    assert set(expected) <= set(header), header


@pytest.mark.parametrize("pretrained", [False, True], ids=["scratch", "pretrained"])
@pytest.mark.parametrize("stage", STAGES)
def test_grab_config_mirrors_the_synthetic_one(stage, pretrained):
    suffix = "_pretrained" if pretrained else ""
    grab = yaml.safe_load((CONFIGS / f"stage_{stage}_grab{suffix}.yaml").read_text())
    synthetic = yaml.safe_load((CONFIGS / f"stage_{stage}_synthetic{suffix}.yaml").read_text())
    assert grab["model"]["class_path"] == synthetic["model"]["class_path"] == CLASSES[stage]
    assert grab["data"]["class_path"] == synthetic["data"]["class_path"]
    assert grab["data"]["init_args"]["cache_dir"] == "cache/grab"  # GRAB writes grasp_motion/ + grasp_pose/ only
    g, s = dict(grab["model"]["init_args"]), dict(synthetic["model"]["init_args"])
    if pretrained:
        assert "amass" in g.pop("backbone_ckpt") and "synthetic" in s.pop("backbone_ckpt")
    else:
        assert "backbone_ckpt" not in g
    assert g == s  # same model on both data sources


@pytest.mark.parametrize("stage", STAGES)
def test_configs_build_the_pretraining_backbone(stage):
    """A *_pretrained config takes its backbone from the pretraining checkpoint it names (no sizes
    to repeat), and the scratch config builds exactly the pretraining config's backbone, so the
    two differ only in initialisation."""
    task = {"grasp_pose": "masked_marker", "infilling": "motion_denoising", "liftup": "liftup"}[stage]
    load = lambda name: yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())["model"]["init_args"]  # noqa: E731
    # (stage data, pretraining data, suffix): the reference configs and their CPU-sized twins
    for data, source, twin in (
        ("synthetic", "synthetic", ""),
        ("grab", "amass", ""),
        ("synthetic", "synthetic", "_cpu"),
    ):
        pretrained = load(f"stage_{stage}_{data}_pretrained{twin}")
        scratch = load(f"stage_{stage}_{data}{twin}")
        backbone = load(f"pretrain_{task}_{source}{twin}")["backbone"]
        assert pretrained["backbone_ckpt"] == f"runs/pretrain_{task}_{source}{twin}/checkpoints/last.ckpt"
        assert "backbone" not in pretrained, (stage, data, twin)
        assert scratch["backbone"]["class_path"] == backbone["class_path"]
        built = {k: v for k, v in scratch["backbone"]["init_args"].items() if k != "dropout"}
        assert built == {k: v for k, v in backbone["init_args"].items() if k != "dropout"}, (stage, data, twin)
