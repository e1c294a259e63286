"""Every file graspgen reads that could hold a pickle refuses to unpickle it.

Each test writes a malicious payload — a pickle whose ``__reduce__`` makes a directory (the
marker) when it is unpickled — in the format and place a loader reads, calls the real loader and
checks that it raises and that the marker was not made. :func:`test_the_payloads_are_live`
shows that each payload does make its marker when it is unpickled (so a loader that let it
through would be caught).
"""

from __future__ import annotations

import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from graspgen.body.regressor import MarkerToJoints
from graspgen.data.regressor import REGRESSOR_FILE, JointRegressor, load_marker_to_joints
from graspgen.evaluate.common import EvaluationError, load_stage
from graspgen.geometry.grid_sdf import GRID_SDF_FORMAT, GridSDF
from graspgen.nn.pretrained import BackboneCheckpointError, read_backbone_state
from graspgen.pipeline import GraspPipeline
from graspgen.pipeline.pipeline import load_regressor
from graspgen.stages import GraspPoseVAE, LiftUp, StageCheckpointError, TemporalInfilling, load_stage_checkpoint
from tests.fixtures.stages import tiny_infilling, tiny_liftup, tiny_vae

STAGES = (GraspPoseVAE, TemporalInfilling, LiftUp)
TORCH_2_6 = tuple(int(p) for p in torch.__version__.split("+")[0].split(".")[:2]) >= (2, 6)


class Payload:
    """Unpickled, this runs ``os.mkdir(marker)``."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


# ---- the payloads, in each format ----------------------------------------------------------------


def torch_zip(path: Path, marker: Path) -> None:
    """A stage checkpoint (torch's zip format) whose hyperparameters hold the payload."""
    torch.save({"state_dict": {}, "hyper_parameters": {"dim": Payload(marker)}}, path)


def torch_legacy(path: Path, marker: Path) -> None:
    """The same in torch's legacy (non-zip) format."""
    torch.save(
        {"state_dict": {}, "hyper_parameters": {"dim": Payload(marker)}}, path, _use_new_zipfile_serialization=False
    )


def raw_pickle(path: Path, marker: Path) -> None:
    """A bare pickle under the file's name."""
    with open(path, "wb") as f:
        pickle.dump({"state_dict": Payload(marker)}, f, protocol=2)


def npy_object(path: Path, marker: Path) -> None:
    """A ``.npy`` of an object array (numpy pickles its items)."""
    with open(path, "wb") as f:
        np.save(f, np.array([Payload(marker)], dtype=object), allow_pickle=True)


def npz_object(path: Path, marker: Path) -> None:
    """A grid-SDF ``.npz`` with every key, ``values`` an object array."""
    with open(path, "wb") as f:
        np.savez(f, values=np.array([Payload(marker)], dtype=object), origin=np.zeros(3), spacing=np.asarray(0.01),
                 format=np.asarray(GRID_SDF_FORMAT))  # fmt: skip


def _unpickle_npz(path: Path) -> None:
    with np.load(path, allow_pickle=True) as data:
        data["values"]


UNSAFE = {  # how each payload would be read by a loader that allows pickles
    torch_zip: lambda p: torch.load(p, weights_only=False),
    torch_legacy: lambda p: torch.load(p, weights_only=False),
    raw_pickle: lambda p: pickle.loads(Path(p).read_bytes()),
    npy_object: lambda p: np.load(p, allow_pickle=True),
    npz_object: _unpickle_npz,
}
CHECKPOINTS = (torch_zip, torch_legacy, raw_pickle)
ARRAYS = (npy_object, raw_pickle)


@pytest.fixture
def marker(tmp_path) -> Path:
    path = tmp_path / "payload-ran"
    yield path
    if path.exists():
        path.rmdir()


def refused(marker: Path, error=Exception):
    """``pytest.raises(error)``, and the payload must not have run."""

    class _Check:
        def __enter__(self):
            self._raises = pytest.raises(error)
            return self._raises.__enter__()

        def __exit__(self, *exc):
            suppressed = self._raises.__exit__(*exc)
            assert not marker.exists(), "the payload ran: the loader unpickled it"
            return suppressed

    return _Check()


@pytest.mark.parametrize("write", list(UNSAFE), ids=lambda f: f.__name__)
def test_the_payloads_are_live(tmp_path, marker, write):
    path = tmp_path / "file"
    write(path, marker)
    assert not marker.exists()
    try:
        UNSAFE[write](path)
    except Exception:  # noqa: BLE001 - what the payload returns need not be a valid file
        pass
    assert marker.is_dir()


# ---- stage checkpoints -------------------------------------------------------------------------------


@pytest.mark.parametrize("stage_cls", STAGES, ids=lambda c: c.__name__)
@pytest.mark.parametrize("write", CHECKPOINTS, ids=lambda f: f.__name__)
def test_load_stage_checkpoint_refuses_pickles(tmp_path, marker, stage_cls, write):
    path = tmp_path / "stage.ckpt"
    write(path, marker)
    with refused(marker, StageCheckpointError):
        load_stage_checkpoint(stage_cls, path)
    with refused(marker, EvaluationError):  # graspgen evaluate's loader
        load_stage(stage_cls, path, "--pose-ckpt")


@pytest.mark.parametrize("write", CHECKPOINTS, ids=lambda f: f.__name__)
def test_load_from_checkpoint_with_weights_only_refuses_pickles(tmp_path, marker, write):
    """The documented call (docs/stages.md): ``Stage.load_from_checkpoint(path, weights_only=True)``."""
    path = tmp_path / "stage.ckpt"
    write(path, marker)
    with refused(marker, pickle.UnpicklingError):
        LiftUp.load_from_checkpoint(path, map_location="cpu", weights_only=True)


def test_load_from_checkpoint_by_default_refuses_pickles(tmp_path, marker):
    """Whatever torch's own default (weights_only=False before 2.6), a stage loads weights only."""
    path = tmp_path / "stage.ckpt"
    torch_zip(path, marker)
    with refused(marker, pickle.UnpicklingError):
        LiftUp.load_from_checkpoint(path, map_location="cpu")


@pytest.mark.parametrize("write", CHECKPOINTS, ids=lambda f: f.__name__)
def test_backbone_checkpoints_refuse_pickles(tmp_path, marker, write):
    path = tmp_path / "pretrain.ckpt"
    write(path, marker)
    with refused(marker, BackboneCheckpointError):
        read_backbone_state(path)
    with refused(marker, BackboneCheckpointError):  # a stage's backbone_ckpt
        tiny_liftup(backbone_ckpt=str(path))


@pytest.mark.parametrize("write", CHECKPOINTS, ids=lambda f: f.__name__)
def test_the_cli_ckpt_path_refuses_pickles(tmp_path, marker, write):
    from graspgen.cli.main import main

    path = tmp_path / "last.ckpt"
    write(path, marker)
    args = ["test", "--model", "tests.cli.toy.ToyRegression", "--data", "tests.cli.toy.ToyData",
            "--trainer.accelerator", "cpu", "--trainer.enable_progress_bar", "false",
            "--trainer.default_root_dir", str(tmp_path / "runs"), "--ckpt_path", str(path)]  # fmt: skip
    with refused(marker, pickle.UnpicklingError):
        main(args)


# ---- pipeline bundles ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    """A real (untrained) bundle, written by GraspPipeline.save."""
    torch.manual_seed(0)
    weights = torch.full((22, 143), 1.0 / 143)
    pipe = GraspPipeline(tiny_vae(), tiny_infilling(), tiny_liftup(), MarkerToJoints(weights))
    return pipe.save(tmp_path_factory.mktemp("bundle") / "pipeline")


def test_the_clean_bundle_loads(bundle):
    assert isinstance(GraspPipeline.load(bundle), GraspPipeline)


@pytest.mark.parametrize(
    "name, write",
    [
        ("grasp_pose.ckpt", torch_zip),
        ("infilling.ckpt", torch_legacy),
        ("liftup.ckpt", raw_pickle),
        ("liftup.ckpt", torch_zip),
        (REGRESSOR_FILE, npy_object),
        (REGRESSOR_FILE, raw_pickle),
    ],
)
def test_a_bundle_refuses_pickles_in_any_of_its_files(bundle, tmp_path, marker, name, write):
    d = shutil.copytree(bundle, tmp_path / "bundle")
    write(d / name, marker)
    with refused(marker, (StageCheckpointError, ValueError)):
        GraspPipeline.load(d)
    with refused(marker, (StageCheckpointError, ValueError)):
        GraspPipeline.from_checkpoints(
            d / "grasp_pose.ckpt", d / "infilling.ckpt", d / "liftup.ckpt", d / REGRESSOR_FILE
        )


# ---- the marker → joint regressor -------------------------------------------------------------------


@pytest.mark.parametrize("write", ARRAYS, ids=lambda f: f.__name__)
def test_joint_regressor_npy_refuses_pickles(tmp_path, marker, write):
    cache = tmp_path / "motion"
    cache.mkdir()
    write(cache / REGRESSOR_FILE, marker)
    with refused(marker, ValueError):
        JointRegressor.load(cache)
    with refused(marker, ValueError):
        load_marker_to_joints(cache)
    with refused(marker, ValueError):  # a cache or bundle folder, or the file itself
        load_regressor(cache)
    with refused(marker, ValueError):
        load_regressor(cache / REGRESSOR_FILE)


# ---- the grid SDF cache ------------------------------------------------------------------------------


@pytest.mark.parametrize("write", (npz_object, raw_pickle), ids=lambda f: f.__name__)
def test_grid_sdf_cache_refuses_pickles(tmp_path, marker, write):
    path = tmp_path / "box.sdf.npz"
    write(path, marker)
    with refused(marker, ValueError):
        GridSDF.cached(trimesh.creation.box(extents=(0.1, 0.1, 0.1)), path)
    with refused(marker, ValueError):
        GridSDF.load(path)
