"""Pretrained backbones: exact transfer, strict errors, freezing, and checkpoints that reload anywhere."""

from __future__ import annotations

import os

import lightning as L
import pytest
import torch
from torch.utils.data import DataLoader

from graspgen.nn.backbones import (
    LiftUpTransformer,
    MaskedMarkerTransformer,
    SpatioTemporalTransformer,
)
from graspgen.pretrain import LiftUpPretraining, MaskedMarkerPretraining, MotionDenoisingPretraining
from graspgen.stages import BackboneCheckpointError, GraspPoseVAE, LiftUp, TemporalInfilling
from tests.stages.conftest import (
    TINY_VAE,
    sphere_points,
    tiny_infilling,
    tiny_liftup,
    tiny_vae,
)

# (stage factory, pretraining module with the matching tiny backbone)
PAIRS = {
    "vae": (tiny_vae, lambda: MaskedMarkerPretraining(backbone=MaskedMarkerTransformer(dim=16, depth=1, num_heads=2))),
    "infilling": (
        tiny_infilling,
        lambda: MotionDenoisingPretraining(backbone=SpatioTemporalTransformer(dim=16, depth=1, num_heads=2)),
    ),
    "liftup": (
        tiny_liftup,
        lambda: LiftUpPretraining(backbone=LiftUpTransformer(dim=16, depth=1, num_heads=2, decoder_depth=1)),
    ),
}


def _save_pretraining(module: L.LightningModule, path) -> str:
    """A checkpoint laid out like Lightning's (``state_dict`` + ``hyper_parameters``), with
    weights moved away from their initial values."""
    with torch.no_grad():
        for p in module.parameters():
            p.add_(torch.randn_like(p) * 0.1)
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams)}, path)
    return str(path)


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_scratch_and_pretrained_stages_differ_only_in_initialisation(name, tmp_path):
    """Same parameter names and shapes, same buffers and hyperparameters: loading a pretrained
    backbone changes weights, never the architecture (e.g. infilling's residual)."""
    make_stage, make_pretraining = PAIRS[name]
    path = _save_pretraining(make_pretraining(), tmp_path / "pre.ckpt")
    scratch, pretrained = make_stage(), make_stage(backbone_ckpt=path)
    shapes = lambda m: {k: tuple(v.shape) for k, v in m.state_dict().items()}  # noqa: E731
    assert shapes(scratch) == shapes(pretrained)
    assert dict(scratch.hparams) == dict(pretrained.hparams)
    assert scratch.backbone.config == pretrained.backbone.config
    assert any(
        not torch.equal(a, b)
        for a, b in zip(scratch.backbone.state_dict().values(), pretrained.backbone.state_dict().values())
    )


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_backbone_weights_equal_the_pretraining_checkpoint(name, tmp_path):
    make_stage, make_pretraining = PAIRS[name]
    torch.manual_seed(1)
    pre = make_pretraining()
    path = _save_pretraining(pre, tmp_path / "pre.ckpt")
    torch.manual_seed(2)
    scratch = make_stage()
    stage = make_stage(backbone_ckpt=path)
    expected = pre.backbone.state_dict()
    got = stage.backbone.state_dict()
    assert set(got) == set(expected)
    for key in expected:
        assert torch.equal(got[key], expected[key]), key
    # ... and they are not what a fresh stage would have had
    assert any(not torch.equal(scratch.backbone.state_dict()[k], expected[k]) for k in expected)
    assert "backbone_ckpt" not in stage.hparams


@pytest.mark.parametrize("name", sorted(PAIRS))
def test_backbone_ckpt_alone_rebuilds_the_pretraining_backbone(name, tmp_path):
    """Without a backbone, a stage builds the one the checkpoint's spec names (its sizes and
    settings, e.g. the tiny dims here rather than the stage's reference default) and loads it."""
    make_stage, make_pretraining = PAIRS[name]
    pre = make_pretraining()
    path = _save_pretraining(pre, tmp_path / "pre.ckpt")
    stage_cls = type(make_stage())
    extra = dict(TINY_VAE, object_encoder=make_stage().object_encoder) if name == "vae" else {}
    stage = stage_cls(backbone_ckpt=path, **extra)
    assert type(stage.backbone) is type(pre.backbone)
    assert stage.backbone.config == pre.backbone.config
    for key, value in pre.backbone.state_dict().items():
        assert torch.equal(stage.backbone.state_dict()[key], value), key
    assert stage.hparams["backbone"] == pre.hparams["backbone"]


@pytest.mark.parametrize("name, other", [("infilling", "liftup"), ("liftup", "vae"), ("vae", "infilling")])
def test_backbone_ckpt_alone_refuses_another_tasks_checkpoint(name, other, tmp_path):
    path = _save_pretraining(PAIRS[other][1](), tmp_path / f"{other}.ckpt")
    stage_cls = type(PAIRS[name][0]())
    with pytest.raises(BackboneCheckpointError, match="expected a") as info:
        stage_cls(backbone_ckpt=path)
    assert path in str(info.value)


def test_rebuilt_refiner_takes_the_stages_dropout(tmp_path):
    pre = MaskedMarkerPretraining(backbone=MaskedMarkerTransformer(dim=16, depth=1, num_heads=2, dropout=0.3))
    path = _save_pretraining(pre, tmp_path / "mm.ckpt")
    vae = GraspPoseVAE(**TINY_VAE, dropout=0.1, object_encoder=tiny_vae().object_encoder, backbone_ckpt=path)
    assert vae.backbone.config["dropout"] == 0.1


def test_a_part_without_config_warns_that_checkpoints_cannot_rebuild_it():
    class Plain(torch.nn.Module):
        num_markers = 143

        def forward(self, joints):
            return joints.new_zeros(*joints.shape[:-2], 143, 3)

    with pytest.warns(UserWarning, match="no `config` dict"):
        LiftUp(backbone=Plain())


def test_backbone_ckpt_alone_needs_a_recorded_backbone(tmp_path):
    path = tmp_path / "plain.ckpt"
    state = PAIRS["liftup"][1]().state_dict()
    torch.save({"state_dict": state}, path)  # weights, but no hyper_parameters
    with pytest.raises(BackboneCheckpointError, match="records no backbone class"):
        LiftUp(backbone_ckpt=str(path))
    loaded = tiny_liftup(backbone_ckpt=str(path)).backbone.state_dict()  # given the backbone, it loads
    for key, value in state.items():
        assert torch.equal(loaded[key.removeprefix("backbone.")], value), key


def test_wrong_task_checkpoint_names_keys_and_path(tmp_path):
    path = _save_pretraining(PAIRS["liftup"][1](), tmp_path / "liftup.ckpt")
    with pytest.raises(BackboneCheckpointError) as info:
        tiny_infilling(backbone_ckpt=path)
    message = str(info.value)
    assert path in message
    assert "missing keys: backbone." in message and "unexpected keys: backbone." in message
    assert "backbone.frame_embedding.table" in message  # one the infilling backbone needs


def test_wrong_sizes_name_the_mismatched_keys(tmp_path):
    pre = MotionDenoisingPretraining(backbone=SpatioTemporalTransformer(dim=32, depth=1, num_heads=2))
    path = _save_pretraining(pre, tmp_path / "big.ckpt")
    with pytest.raises(BackboneCheckpointError, match=r"shape mismatches: backbone\.\S+ \(checkpoint \(") as info:
        tiny_infilling(backbone_ckpt=path)
    assert path in str(info.value)


def test_settings_no_weight_reveals_must_match(tmp_path):
    """A backbone pretrained without the residual would be misread by a residual stage backbone,
    although every weight shape fits."""
    pre = MotionDenoisingPretraining(backbone=SpatioTemporalTransformer(dim=16, depth=1, num_heads=2, residual=False))
    path = _save_pretraining(pre, tmp_path / "pre.ckpt")
    with pytest.raises(BackboneCheckpointError, match=r"setting mismatches: residual \(checkpoint False, model True\)"):
        tiny_infilling(backbone_ckpt=path)
    # dropout may differ in a fine-tune
    assert tiny_infilling(backbone_ckpt=path, backbone_residual=False, dropout=0.1).backbone.config["dropout"] == 0.1


def test_checkpoint_without_backbone_keys(tmp_path):
    path = tmp_path / "other.ckpt"
    torch.save({"state_dict": {"net.weight": torch.zeros(2)}}, path)
    with pytest.raises(BackboneCheckpointError, match="no 'backbone.\\*' keys"):
        tiny_liftup(backbone_ckpt=str(path))


def test_missing_checkpoint_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere.ckpt"):
        tiny_liftup(backbone_ckpt=str(tmp_path / "nowhere.ckpt"))


class _Payload:
    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_unsafe_checkpoint_is_refused_without_running_code(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {"backbone.x": torch.zeros(1)}, "payload": _Payload(str(marker))}, path)
    with pytest.raises(BackboneCheckpointError, match="weights_only"):
        tiny_liftup(backbone_ckpt=str(path))
    assert not marker.exists()


def test_freeze_backbone(tmp_path):
    path = _save_pretraining(PAIRS["infilling"][1](), tmp_path / "pre.ckpt")
    model = tiny_infilling(backbone_ckpt=path, freeze_backbone=True)
    assert all(not p.requires_grad for p in model.backbone.parameters())
    model.train()
    assert model.training and not model.backbone.training
    # VAE: only the refiner is frozen, everything else still trains
    vae_path = _save_pretraining(PAIRS["vae"][1](), tmp_path / "mm.ckpt")
    vae = tiny_vae(backbone_ckpt=vae_path, freeze_backbone=True)
    before = {k: v.clone() for k, v in vae.backbone.state_dict().items()}
    opt = vae.configure_optimizers()["optimizer"]
    trainable = {id(p) for group in opt.param_groups for p in group["params"]}
    assert not any(id(p) in trainable for p in vae.backbone.parameters())
    assert any(id(p) in trainable for p in vae.object_encoder.parameters())
    points, normals = sphere_points(2)
    batch = dict(
        markers=torch.randn(2, 143, 3) * 0.3,
        marker_contact=torch.zeros(2, 143),
        object_points=points,
        object_normals=normals,
        object_contact=torch.zeros(2, 2048),
        object_height=torch.ones(2),
    )
    for _ in range(2):
        opt.zero_grad()
        vae.compute_losses(batch)["loss"].backward()
        opt.step()
    for k, v in vae.backbone.state_dict().items():
        assert torch.equal(v, before[k]), k


def _grasp_batches():
    points, normals = sphere_points(2)
    return [
        dict(
            markers=torch.randn(2, 143, 3) * 0.3,
            marker_contact=(torch.rand(2, 143) < 0.2).float(),
            object_points=points,
            object_normals=normals,
            object_contact=(torch.rand(2, 2048) < 0.2).float(),
            object_height=torch.ones(2),
        )
    ]


def _clip_batches():
    joints = torch.randn(2, 61, 22, 3) * 0.2
    return [dict(joints=joints, foot_contact=torch.zeros(2, 61, 4, dtype=torch.bool))]


def _frame_batches():
    return [dict(joints=torch.randn(4, 22, 3) * 0.3, markers=torch.randn(4, 143, 3) * 0.3)]


@pytest.mark.parametrize(
    "cls, pair, batches",
    [
        (GraspPoseVAE, "vae", _grasp_batches),
        (TemporalInfilling, "infilling", _clip_batches),
        (LiftUp, "liftup", _frame_batches),
    ],
    ids=["vae", "infilling", "liftup"],
)
def test_fine_tuned_checkpoint_reloads_with_weights_only_and_without_the_pretraining_file(cls, pair, batches, tmp_path):
    make_stage, make_pretraining = PAIRS[pair]
    pre_path = _save_pretraining(make_pretraining(), tmp_path / "pre.ckpt")
    model = make_stage(backbone_ckpt=pre_path)
    trainer = L.Trainer(
        max_steps=2,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        default_root_dir=tmp_path,
        limit_val_batches=1,
    )
    data = batches()
    trainer.fit(model, DataLoader(data, batch_size=None), DataLoader(data, batch_size=None))
    ckpt = tmp_path / "stage.ckpt"
    trainer.save_checkpoint(ckpt)
    os.remove(pre_path)  # the fine-tuned checkpoint must not need it
    raw = torch.load(ckpt, map_location="cpu", weights_only=True)
    assert "backbone_ckpt" not in raw["hyper_parameters"]
    loaded = cls.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True)
    assert dict(loaded.hparams) == dict(model.hparams)
    for key, value in model.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value), key
