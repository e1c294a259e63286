"""``graspgen train-default`` on the tiny recipe: a bundle that loads, bit-for-bit repeatable, and a
run that resumes where it stopped."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch

from graspgen.models.training import RECIPES, train_default
from graspgen.pipeline import GraspPipeline
from graspgen.pipeline.bundle import sha256_files

STAGES = ("grasp_pose.ckpt", "infilling.ckpt", "liftup.ckpt")


def same_weights(a, b, name: str) -> bool:
    """The tensors of two stage checkpoints are equal (the files' bytes are not compared: torch.save
    names its archive after the (temporary) file)."""
    sa = torch.load(a / name, weights_only=True)["state_dict"]
    sb = torch.load(b / name, weights_only=True)["state_dict"]
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


@pytest.fixture(scope="module")
def first_run(tmp_path_factory, synthetic_cache_dir):
    out = tmp_path_factory.mktemp("train_default_a")
    shutil.copytree(synthetic_cache_dir, out / "data")  # the tiny build, seed 0: what the recipe builds
    for name in ("joint_regressor.npy", "joint_regressor.json"):
        (out / "data" / "motion" / name).unlink(missing_ok=True)
    return out, train_default(out, "tiny", progress=False)


def test_the_bundle_loads_and_records_the_run(first_run):
    out, bundle = first_run
    pipe = GraspPipeline.load(bundle)
    manifest = json.loads((bundle / "manifest.json").read_text())
    made = manifest["default_model"]
    assert made["recipe"]["name"] == "tiny" and made["steps"]["finetune/liftup"] == 4
    assert made["parameters"]["liftup"] == sum(p.numel() for p in pipe.liftup.parameters())
    assert manifest["sha256"] == sha256_files(bundle, exclude=("manifest.json",))
    assert "evaluation.md" in manifest["sha256"]
    log = (out / "train.log").read_text()
    assert "finetune liftup: step 4/4" in log and "ETA all" in log
    assert not (out / "work").exists() or not any((out / "work").iterdir())  # resume files are removed


def test_a_second_run_repeats_the_weights_bit_for_bit_and_resumes(first_run, tmp_path):
    out_a, bundle_a = first_run
    out_b = tmp_path / "b"
    shutil.copytree(out_a / "data", out_b / "data")
    for name in ("joint_regressor.npy", "joint_regressor.json"):
        (out_b / "data" / "motion" / name).unlink(missing_ok=True)
    bundle_b = train_default(out_b, "tiny", progress=False)
    assert all(same_weights(bundle_a, bundle_b, name) for name in STAGES)
    assert np.array_equal(np.load(bundle_a / "joint_regressor.npy"), np.load(bundle_b / "joint_regressor.npy"))
    # a run stopped before LiftUp's fine-tuning (its checkpoint and the bundle gone) trains only that
    (out_b / "checkpoints" / "liftup.ckpt").unlink()
    shutil.rmtree(bundle_b)
    before = (out_b / "train.log").read_text()
    bundle_c = train_default(out_b, "tiny", progress=False)
    new_lines = (out_b / "train.log").read_text()[len(before) :]
    assert "finetune grasp_pose: done" in new_lines and "finetune infilling: done" in new_lines
    assert "finetune liftup: 4 steps" in new_lines
    assert same_weights(bundle_a, bundle_c, "liftup.ckpt")


def test_a_folder_started_with_another_recipe_is_refused(first_run):
    out, _ = first_run
    other = dataclasses.replace(RECIPES["tiny"], seed=1)
    with pytest.raises(ValueError, match=r"another recipe \(differs in seed\)"):
        train_default(out, other, progress=False)


def test_an_unknown_recipe_is_named(tmp_path):
    with pytest.raises(ValueError, match=r"unknown recipe 'huge'.*cpu"):
        train_default(tmp_path, "huge")
