"""``graspgen generate`` checks every input before it loads a model (no bundle is needed here)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspgen.cli import generate
from graspgen.cli.main import main

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def no_models(monkeypatch):
    """Loading a model fails the test: every error below must come before it."""

    def refuse(*args, **kwargs):
        raise AssertionError("the models were loaded before the inputs were checked")

    monkeypatch.setattr(generate, "load_pipeline", refuse)
    from graspgen.pipeline import GraspPipeline

    monkeypatch.setattr(GraspPipeline, "load", refuse)
    monkeypatch.setattr(GraspPipeline, "from_checkpoints", refuse)


@pytest.fixture
def files(tmp_path) -> dict[str, Path]:
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.12))
    box.export(tmp_path / "box.obj")
    broken = box.copy()
    broken.vertices[[2, 5, 7]] = np.nan
    broken.export(tmp_path / "broken.obj")
    trimesh.PointCloud(np.random.rand(3, 3)).export(tmp_path / "cloud.ply")
    (tmp_path / "bundle").mkdir()  # a junk bundle folder: loading it would fail
    (tmp_path / "a_file").write_text("not a folder")
    np.save(tmp_path / "start.npy", np.zeros((22, 3), np.float32))
    return {p.name: p for p in tmp_path.iterdir()}


def _generate(files, *args: str) -> list[str]:
    base = {"--object": str(files["box.obj"]), "--checkpoints": str(files["bundle"]),
            "--out": str(files["bundle"].parent / "out")}  # fmt: skip
    given = dict(zip(args[::2], args[1::2], strict=False))
    return ["generate", *[x for k, v in {**base, **given}.items() for x in (k, v)]]


CASES = {  # {tmp}: the folder of the files fixture
    "missing mesh": (["--object", "{tmp}/nope.obj"], r"--object \S*nope\.obj: no such mesh file"),
    "mesh is a folder": (["--object", "{tmp}/bundle"], r"--object \S*bundle: a folder, not a mesh file"),
    "nan vertices": (
        ["--object", "{tmp}/broken.obj"],
        r"broken\.obj: 3 of 8 vertices are NaN or inf \(indices 2, 5, 7\)",
    ),
    "point cloud": (["--object", "{tmp}/cloud.ply"], r"cloud\.ply: a point cloud of 3 points .* P >= 512"),
    "few points": (["--num-points", "3"], r"--num-points must be >= 512 .*got 3"),
    "out is a file": (["--out", "{tmp}/a_file"], r"--out \S*a_file: exists and is not a folder"),
    "out under a file": (
        ["--out", "{tmp}/a_file/gen"],
        r"--out \S*a_file/gen: cannot create the folder: \S*a_file is a file",
    ),
    "nan distance": (["--start-distance", "nan"], r"--start-distance must be a finite number > 0 \(metres\), got nan"),
    "inf angle": (["--start-angle", "inf"], r"--start-angle must be a finite number of degrees, got inf"),
    "missing start": (["--start-pose", "{tmp}/nope.npy"], r"--start-pose \S*nope\.npy: no such file"),
    "missing bundle": (["--checkpoints", "{tmp}/nowhere"], r"--checkpoints \S*nowhere: no such folder"),
    "missing regressor": (["--regressor", "{tmp}/nope.npy"], r"--regressor \S*nope\.npy: no such file or folder"),
    "missing smplx dir": (
        ["--body", "smplx", "--smplx-dir", "{tmp}/nowhere"],
        r"--smplx-dir \S*nowhere: no such folder",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_inputs_are_reported_before_any_model_loads(case, files, no_models, capsys):
    args, message = CASES[case]
    args = [a.format(tmp=files["bundle"].parent) for a in args]
    assert main(_generate(files, *args)) == 2
    err = capsys.readouterr().err
    assert err.startswith("graspgen generate: error: ") and re.search(message, err), err
    assert "models were loaded" not in err


def test_separate_checkpoints_must_exist_before_loading(files, no_models, capsys):
    argv = ["generate", "--object", str(files["box.obj"]), "--out", str(files["bundle"].parent / "out"),
            "--pose-ckpt", str(files["start.npy"]), "--infill-ckpt", str(files["bundle"] / "none.ckpt"),
            "--liftup-ckpt", str(files["start.npy"]), "--regressor", str(files["start.npy"])]  # fmt: skip
    assert main(argv) == 2
    assert re.search(r"--infill-ckpt \S*none\.ckpt: no such checkpoint file", capsys.readouterr().err)


def test_the_output_folder_is_checked_before_the_models_load(files, no_models, capsys):
    """Before, an --out that cannot be created failed only after loading and generating."""
    assert main(_generate(files, "--out", str(files["a_file"] / "gen"))) == 2
    assert "cannot create the folder" in capsys.readouterr().err


def test_a_missing_mesh_is_reported_without_importing_torch(tmp_path):
    code = (
        "import sys; from graspgen.cli.main import main; "
        f"rc = main(['generate', '--object', {str(tmp_path / 'nope.obj')!r}, '--checkpoints', 'nowhere', "
        f"'--out', {str(tmp_path / 'out')!r}]); "
        "print('torch' in sys.modules, 'graspgen.pipeline' in sys.modules); sys.exit(rc)"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "nope.obj: no such mesh file" in result.stderr
    assert result.stdout.split() == ["False", "False"]  # reported in well under a second


def test_without_a_shipped_model_the_message_names_how_to_train_one(files, capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(generate, "_default_bundle", lambda: tmp_path / "no_default_model")
    assert main(["generate", "--object", str(files["box.obj"]), "--out", str(files["bundle"].parent / "out")]) == 2
    err = capsys.readouterr().err
    assert "no_default_model is missing" in err and "graspgen train-default" in err


def test_the_cli_finds_the_shipped_model_where_graspgen_models_has_it():
    from graspgen.models import DEFAULT_BUNDLE

    assert generate._default_bundle() == DEFAULT_BUNDLE


def test_every_demo_folder_the_cli_and_examples_name_is_one_the_demo_writes():
    """The CLI's messages and the examples once named demo_out/pipeline, which nothing writes."""
    from graspgen.synthetic.builder import build_objects

    # what `graspgen demo-train --out demo_train_out` writes (tests/demo/test_demo_train.py checks
    # these files) and what `graspgen demo --out demo_out` writes (tests/demo/test_demo.py)
    root = "demo_train_out"
    writes = {root, f"{root}/checkpoints", f"{root}/data", f"{root}/data/motion", f"{root}/eval",
              f"{root}/eval/results.md", f"{root}/summary.json", "demo_out", "demo_out/results.md",
              "demo_out/summary.json"}  # fmt: skip
    writes |= {f"{root}/data/objects/{o.name}.ply" for o in build_objects(0, 1)}
    named = {}
    for path in [*(REPO / "graspgen" / "cli").glob("*.py"), *(REPO / "examples").glob("*.py")]:
        for found in re.findall(r"demo(?:_train)?_out(?:/[\w.]+)*", path.read_text(encoding="utf-8")):
            named.setdefault(found.rstrip("."), path.name)
    assert f"{root}/checkpoints" in named
    unknown = {p: where for p, where in named.items() if p not in writes}
    assert not unknown, f"demo folders that the demo does not write: {unknown}"


def test_the_cli_minimum_is_the_objects():
    from graspgen.pipeline.objects import MIN_OBJECT_POINTS

    assert generate.MIN_OBJECT_POINTS == MIN_OBJECT_POINTS
