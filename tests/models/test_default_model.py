"""The shipped default model: it loads, its files are the ones its manifest hashed, it records how
it was made, and it generates plausible motions for an object it never saw."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from graspgen.models import DEFAULT_BUNDLE, default_bundle_dir
from graspgen.pipeline import GraspObject, GraspPipeline
from graspgen.pipeline.bundle import BundleHashError, sha256_files

MAX_BUNDLE_BYTES = 25 * 2**20


@pytest.fixture(scope="module")
def manifest() -> dict:
    return json.loads((default_bundle_dir() / "manifest.json").read_text())


@pytest.fixture(scope="module")
def default_pipeline() -> GraspPipeline:
    return GraspPipeline.default()


def test_the_shipped_bundle_is_whole_and_small(manifest):
    files = {p.name for p in DEFAULT_BUNDLE.iterdir() if p.is_file()}
    # every file but the manifest is hashed, and nothing else lies there
    assert set(manifest["sha256"]) == files - {"manifest.json"}
    assert manifest["sha256"] == sha256_files(DEFAULT_BUNDLE, exclude=("manifest.json",))
    assert sum(p.stat().st_size for p in DEFAULT_BUNDLE.iterdir()) <= MAX_BUNDLE_BYTES


def test_the_manifest_says_how_the_model_was_made(manifest):
    made = manifest["default_model"]
    assert made["licensed_data"] is False and manifest["training_data"]["licensed_data"] is False
    assert made["code"]["graspgen"] and made["code"]["git_commit"]
    assert made["data"]["synthetic_size"] == made["recipe"]["sizes"]["data_size"]
    assert made["data"]["seed"] == made["recipe"]["seed"]
    for phase in ("finetune/grasp_pose", "finetune/infilling", "finetune/liftup"):
        assert made["steps"][phase] > 0 and made["wall_seconds"][phase] > 0
    assert set(made["parameters"]) == {"grasp_pose", "infilling", "liftup"}
    assert made["machine"]["cpus"] >= 1 and made["machine"]["torch"]
    assert made["evaluation"]["grasp_pose"] and made["evaluation"]["motion"]
    assert made["command"].startswith("graspgen train-default")


def test_the_default_pipeline_is_the_bundle_with_its_parameter_counts(default_pipeline, manifest):
    counts = manifest["default_model"]["parameters"]
    for role, stage in (("pose", "grasp_pose"), ("infill", "infilling"), ("liftup", "liftup")):
        assert sum(p.numel() for p in getattr(default_pipeline, role).parameters()) == counts[stage]
    assert default_pipeline.info["bundle"] == str(DEFAULT_BUNDLE)
    assert default_pipeline.reference is not None and default_pipeline.standing_body is not None


def test_a_bundle_whose_file_was_changed_is_refused(tmp_path):
    copy = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, copy)
    GraspPipeline.load(copy)  # the copy itself loads
    data = bytearray((copy / "liftup.ckpt").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (copy / "liftup.ckpt").write_bytes(bytes(data))
    with pytest.raises(BundleHashError, match=r"liftup\.ckpt.*sha256"):
        GraspPipeline.load(copy)


def test_a_bundle_missing_a_hashed_file_is_refused(tmp_path):
    copy = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, copy)
    (copy / "evaluation.md").unlink()
    with pytest.raises(BundleHashError, match=r"evaluation\.md: missing"):
        GraspPipeline.load(copy)


def test_it_generates_plausible_motions_for_an_object_it_never_saw(default_pipeline, tmp_path):
    from graspgen.cli.demo import demo_objects

    (path,) = demo_objects(tmp_path, kinds=("bottle",))
    obj = GraspObject.from_mesh(path, position=(0.0, 0.0, 0.8), name="bottle_demo")  # on a table
    _, start = default_pipeline.standing_start(obj, distance=1.0, angle_deg=30.0)
    motion = default_pipeline.generate(obj, start, 2, generator=torch.Generator().manual_seed(0), warn=False)
    assert motion.markers.shape == (2, 61, 143, 3) and torch.isfinite(motion.markers).all()
    reports = motion.metadata["plausibility"]
    assert [r["failed"] for r in reports] == [[], []]
    hand = np.array([r["final_hand_distance"] for r in reports])
    assert (hand < 0.02).all()


def test_the_demo_objects_are_not_training_objects(tmp_path, manifest):
    """The demo's objects come from another random stream than any synthetic build's: none has
    the vertices of a training object of its kind."""
    import trimesh

    from graspgen.cli.demo import demo_objects
    from graspgen.synthetic.builder import SIZES, build_objects

    recipe = manifest["default_model"]["recipe"]
    instances = SIZES[recipe["sizes"]["data_size"]].instances_per_kind
    training = {o.name: o.mesh() for o in build_objects(recipe["seed"], instances) if o.kind in ("mug", "box")}
    for path in demo_objects(tmp_path, kinds=("mug", "box")):
        demo = trimesh.load(path, process=False)
        same_kind = [m for name, m in training.items() if name.startswith(path.stem.split("_")[0])]
        assert same_kind and all(m.vertices.shape != demo.vertices.shape or not np.allclose(m.vertices, demo.vertices)
                                 for m in same_kind)  # fmt: skip
