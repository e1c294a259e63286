"""The stage networks of ``graspgen.nn.stages``: Lightning-free loading, the same results as the
LightningModules that subclass them, and the hyper-parameters both record."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lightning.fabric.utilities.data import AttributeDict

from graspgen.nn.stages import (
    GraspPoseNet,
    InfillingNet,
    LiftUpNet,
    StageCheckpointError,
    StageNet,
    load_stage_net,
)
from graspgen.nn.stages.base import HParams
from graspgen.stages import (
    GraspPoseVAE,
    LiftUp,
    TemporalInfilling,
    load_stage_checkpoint,
    save_stage_checkpoint,
)
from graspgen.stages import StageCheckpointError as StagesCheckpointError
from tests.fixtures.stages import tiny_infilling, tiny_liftup, tiny_vae

REPO = Path(__file__).resolve().parents[2]
PAIRS = [(GraspPoseVAE, GraspPoseNet), (TemporalInfilling, InfillingNet), (LiftUp, LiftUpNet)]
FILES = {GraspPoseNet: "grasp_pose.ckpt", InfillingNet: "infilling.ckpt", LiftUpNet: "liftup.ckpt"}
TINY = {GraspPoseNet: tiny_vae, InfillingNet: tiny_infilling, LiftUpNet: tiny_liftup}


def _object(batch: int = 2, count: int = 256):
    g = torch.Generator().manual_seed(0)
    normals = torch.nn.functional.normalize(torch.randn(batch, count, 3, generator=g), dim=-1)
    return normals * 0.05, normals, torch.tensor([0.8, 1.0])[:batch]


def _joints(batch: int = 2):
    from tests.stages.conftest import standing_joints

    return standing_joints(batch, seed=3)


# ---- generation without Lightning ----------------------------------------------------------


def test_loading_a_bundle_and_generating_imports_neither_lightning_nor_the_stages(tiny_bundle):
    """`GraspPipeline.load` rebuilds the nets; before, it imported Lightning (seconds of start-up).
    The nets build no torchmetrics either (the Lightning stages do), and generating uses no
    torch.optim optimiser (each imports torch._dynamo, ~2 s, on its first call)."""
    code = (
        "import sys, warnings, torch, trimesh\n"
        "from graspgen.pipeline import GraspObject, GraspPipeline\n"
        f"pipe = GraspPipeline.load({str(tiny_bundle)!r})\n"
        "box = trimesh.creation.box((0.06, 0.06, 0.1))\n"
        "obj = GraspObject.from_mesh(box, num_points=512, position=(1.0, 0.5, 0.8))\n"
        "start, _ = pipe.standing_start(obj, 1.0, -90.0)\n"
        "with warnings.catch_warnings():\n"
        "    warnings.simplefilter('ignore')\n"
        "    motion = pipe.generate(obj, start, 1, oversample=1, generator=torch.Generator().manual_seed(0))\n"
        "print(tuple(motion.joints.shape), type(pipe.pose).__name__, type(pipe.infill).__name__,"
        " type(pipe.liftup).__name__)\n"
        "heavy = ('lightning', 'torchmetrics', 'graspgen.stages', 'torch._dynamo')\n"
        "print(sorted(m for m in sys.modules if m in heavy or m.partition('.')[0] in heavy\n"
        "             or m.startswith(('graspgen.stages', 'torch._dynamo'))))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    shape, modules = result.stdout.strip().splitlines()[-2:]
    assert shape == "(1, 61, 22, 3) GraspPoseNet InfillingNet LiftUpNet"
    assert modules == "[]"


# ---- the same results as the LightningModules --------------------------------------------------


@pytest.mark.parametrize("stage_cls, net_cls", PAIRS)
def test_a_net_loaded_from_a_checkpoint_is_its_stage_loaded_from_the_same_file(tiny_bundle, stage_cls, net_cls):
    path = tiny_bundle / FILES[net_cls]
    net = load_stage_net(path, expected=net_cls)
    stage = load_stage_checkpoint(stage_cls, path)
    assert type(net) is net_cls and not net.training
    assert net.hparams == stage.hparams
    assert list(net.state_dict()) == list(stage.state_dict())
    assert all(torch.equal(v, stage.state_dict()[k]) for k, v in net.state_dict().items())
    with torch.no_grad():
        if net_cls is GraspPoseNet:
            a, b = (m.sample(*_object(), 3, torch.Generator().manual_seed(7)) for m in (net, stage))
            for field in ("markers", "marker_contact", "object_contact"):
                assert torch.equal(getattr(a, field), getattr(b, field))
        elif net_cls is InfillingNet:
            start, end = _joints(), _joints() + torch.tensor([0.5, 0.2, 0.0])
            assert torch.equal(net.infill(start, end), stage.infill(start, end))
        else:
            joints = _joints(2)[:, None].expand(-1, 4, -1, -1)
            assert torch.equal(net.lift(joints), stage.lift(joints))


def test_load_stage_net_reads_the_stage_from_the_file_when_not_told(tiny_bundle):
    assert [type(load_stage_net(tiny_bundle / name)) for name in FILES.values()] == list(FILES)
    assert type(load_stage_net(tiny_bundle / "liftup.ckpt", expected="LiftUp")) is LiftUpNet


def test_a_lightning_fit_checkpoint_loads_as_a_net(tiny_bundle, tmp_path):
    """`graspgen fit` checkpoints hold no `graspgen_stage`: the caller's expected stage decides."""
    ckpt = torch.load(tiny_bundle / "liftup.ckpt", weights_only=True)
    del ckpt["graspgen_stage"]
    torch.save(ckpt, tmp_path / "last.ckpt")
    net = load_stage_net(tmp_path / "last.ckpt", expected=LiftUpNet)
    assert type(net) is LiftUpNet
    with pytest.raises(StageCheckpointError, match=r"last\.ckpt: the checkpoint does not say which stage"):
        load_stage_net(tmp_path / "last.ckpt")
    with pytest.raises(StageCheckpointError, match=r"last\.ckpt: its hyperparameters do not build a GraspPoseVAE"):
        load_stage_net(tmp_path / "last.ckpt", expected=GraspPoseNet)


# ---- wrong files -------------------------------------------------------------------------------


def test_a_checkpoint_of_another_stage_is_refused_naming_the_file(tiny_bundle, tmp_path):
    assert StageCheckpointError is StagesCheckpointError  # one class, re-exported by graspgen.stages
    path = tiny_bundle / "liftup.ckpt"
    with pytest.raises(StageCheckpointError, match=f"{path}: a LiftUp checkpoint, expected GraspPoseVAE"):
        load_stage_net(path, expected=GraspPoseNet)
    with pytest.raises(FileNotFoundError, match="InfillingNet|TemporalInfilling"):
        load_stage_net(tmp_path / "none.ckpt", expected=InfillingNet)
    (tmp_path / "junk.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(StageCheckpointError, match=r"junk\.ckpt: not a loadable checkpoint"):
        load_stage_net(tmp_path / "junk.ckpt")
    torch.save({"state_dict": {}, "graspgen_stage": "MyStage"}, tmp_path / "mine.ckpt")
    with pytest.raises(StageCheckpointError, match=r"mine\.ckpt: a MyStage checkpoint, not one of"):
        load_stage_net(tmp_path / "mine.ckpt")
    with pytest.raises(ValueError, match="expected must be one of"):
        load_stage_net(path, expected=LiftUp)  # a net class or a stage name, not the LightningModule


# ---- the class layout: a stage is its net plus training ----------------------------------------


@pytest.mark.parametrize("stage_cls, net_cls", PAIRS)
def test_a_stage_is_its_net_with_lightnings_hparams_first(stage_cls, net_cls):
    import lightning as L

    from graspgen.stages import StageModule

    mro = stage_cls.__mro__
    assert mro[:4] == (stage_cls, net_cls, StageModule, L.LightningModule)
    assert mro.index(StageNet) > mro.index(L.LightningModule)
    assert "__init__" not in vars(stage_cls)  # the net's constructor is the whole configuration
    stage = TINY[net_cls]()
    assert isinstance(stage, net_cls) and isinstance(stage, StageNet)
    assert type(stage.hparams) is AttributeDict and stage._hparams_name == "kwargs"  # save_hyperparameters ran
    assert type(net_cls(**stage.hparams).hparams) is HParams


@pytest.mark.parametrize("stage_cls, net_cls", PAIRS)
def test_the_same_arguments_and_seed_give_the_same_hparams_and_weights(stage_cls, net_cls):
    kw = dict(TINY[net_cls]().hparams)  # parts as their specs
    torch.manual_seed(3)
    stage = stage_cls(**kw)
    torch.manual_seed(3)
    net = net_cls(**kw)
    assert dict(stage.hparams) == dict(net.hparams) == kw
    assert list(stage.state_dict()) == list(net.state_dict())
    assert all(torch.equal(v, net.state_dict()[k]) for k, v in stage.state_dict().items())
    # the same modules in the same order, but the stage's evaluation metrics (built last, no weights)
    assert [n for n, _ in stage.named_modules() if n.partition(".")[0] != "metrics"] == [
        n for n, _ in net.named_modules()
    ]
    assert "metrics" in dict(stage.named_children()) and not hasattr(net, "metrics")


def test_the_default_stages_record_every_argument_but_the_checkpoint_path():
    vae = GraspPoseVAE(lr=1e-3, backbone_ckpt=None)
    net = GraspPoseNet(lr=1e-3)
    assert vae.hparams == net.hparams
    assert net.hparams.lr == 1e-3 and "backbone_ckpt" not in net.hparams
    assert net.hparams["backbone"]["class_path"] == "graspgen.nn.backbones.MaskedMarkerTransformer"


def test_a_frozen_backbone_stays_in_eval_mode_in_a_net():
    net = LiftUpNet(freeze_backbone=True).train()
    assert net.training and not net.backbone.training


# ---- saving a net: the file of its stage -------------------------------------------------------


def test_a_pipeline_of_nets_saves_the_same_bundle_format(tiny_bundle, tmp_path):
    from graspgen.pipeline import GraspPipeline

    pipe = GraspPipeline.load(tiny_bundle)
    out = pipe.save(tmp_path / "again")
    manifest = json.loads((out / "manifest.json").read_text())
    before = json.loads((tiny_bundle / "manifest.json").read_text())
    assert manifest["stages"] == before["stages"]
    assert manifest["stages"]["pose"]["class"] == "graspgen.stages.grasp_pose.GraspPoseVAE"
    assert manifest["versions"]["lightning"] == before["versions"]["lightning"]
    for name in FILES.values():
        ckpt = torch.load(out / name, weights_only=True)
        old = torch.load(tiny_bundle / name, weights_only=True)
        assert set(ckpt) == set(old) and ckpt["graspgen_stage"] == old["graspgen_stage"]
        assert ckpt["hyper_parameters"] == old["hyper_parameters"]
        assert all(torch.equal(v, old["state_dict"][k]) for k, v in ckpt["state_dict"].items())
    # and Lightning reads it as its own
    stage = LiftUp.load_from_checkpoint(out / "liftup.ckpt")
    assert isinstance(stage, LiftUp)


def test_a_plain_module_still_cannot_be_saved(tmp_path):
    with pytest.raises(TypeError, match="cannot save a Linear"):
        save_stage_checkpoint(torch.nn.Linear(2, 2), tmp_path / "x.ckpt")
