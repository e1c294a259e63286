"""``graspgen generate`` on objects as users have them: meshes in centimetres, y-up meshes, objects
too large or too small, on the floor or too high — each told before any model loads (exit 2, one
line), or handled by --units / --up; and the options passed on to ``GraspPipeline.generate``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspgen.cli import generate
from graspgen.cli.main import main
from graspgen.pipeline.scene import supported_heights


class Reached(Exception):
    """Raised instead of loading the models: every check before them passed."""


@pytest.fixture
def stop_at_models(monkeypatch):
    def reached(*args, **kwargs):
        raise Reached

    monkeypatch.setattr(generate, "load_pipeline", reached)


def _shipped_supported() -> tuple[float, float]:
    manifest = json.loads((generate._default_bundle() / "manifest.json").read_text())
    return supported_heights(manifest["reference"]["object_height_range"])


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("user_meshes")
    # a mug-like cylinder written in centimetres (r 4 cm, 10 cm tall: 10 m as read), base at z = 0
    mug = trimesh.creation.cylinder(radius=4.0, height=10.0, sections=24)
    mug.apply_translation([0, 0, 5.0])
    y_up = trimesh.creation.box(extents=(0.08, 0.14, 0.06))  # stands on y = 0, 14 cm tall along y
    y_up.apply_translation([0, 0.07, 0])
    meshes = {
        "mug_cm.obj": mug,
        "y_up.obj": y_up,
        "cube_1m.obj": trimesh.creation.box(extents=(1.0, 1.0, 1.0)),
        "cube_1cm.obj": trimesh.creation.box(extents=(0.01, 0.01, 0.01)),
        "box.obj": trimesh.creation.box(extents=(0.1, 0.06, 0.12)),
        "big_box.obj": trimesh.creation.box(extents=(0.4, 0.3, 0.2)),
    }
    for name, mesh in meshes.items():
        mesh.export(d / name)
    return {name: d / name for name in meshes}


def _argv(meshes, tmp_path, name: str, *extra: str) -> list[str]:
    return ["generate", "--object", str(meshes[name]), "--out", str(tmp_path / "out"), *extra]


def _refused(argv, capsys) -> str:
    assert main(argv) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines and lines[-1].startswith("graspgen generate: error: "), lines  # one line, after any warnings
    assert all(line.startswith("graspgen generate: warning: ") for line in lines[:-1]), lines
    return lines[-1]


ON_TABLE = ("--object-position", "0", "0", "0.8")


def test_the_centimetre_mug_is_told_its_units_then_handled_by_them(meshes, tmp_path, stop_at_models, capsys):
    err = _refused(_argv(meshes, tmp_path, "mug_cm.obj", *ON_TABLE), capsys)
    assert "object mug_cm: largest side 10 m" in err and "7.0–27.1 cm" in err, err
    assert "looks like centimetres: pass --units cm" in err
    with pytest.raises(Reached):
        main(_argv(meshes, tmp_path, "mug_cm.obj", *ON_TABLE, "--units", "cm"))
    assert "error" not in capsys.readouterr().err


def test_the_y_up_mesh_is_told_to_pass_up_y_then_handled_by_it(meshes, tmp_path, stop_at_models, capsys):
    err = _refused(_argv(meshes, tmp_path, "y_up.obj"), capsys)
    assert "the object lies below the floor (lowest surface point z = -0.030 m" in err, err
    assert "it looks y-up" in err and "pass --up y" in err
    with pytest.raises(Reached):
        main(_argv(meshes, tmp_path, "y_up.obj", "--up", "y", *ON_TABLE))
    assert capsys.readouterr().err == ""
    # placed on a table as written, it lies on its side: a warning, not a refusal
    with pytest.raises(Reached):
        main(_argv(meshes, tmp_path, "y_up.obj", *ON_TABLE))
    err = capsys.readouterr().err
    assert err.startswith("graspgen generate: warning: object y_up: it looks y-up") and "--up y" in err, err


def test_the_metre_cube_and_the_centimetre_cube_are_refused(meshes, tmp_path, stop_at_models, capsys):
    err = _refused(_argv(meshes, tmp_path, "cube_1m.obj", *ON_TABLE), capsys)
    assert "largest side 1 m" in err and "more than 2.5× the largest training object" in err, err
    assert "looks like" not in err
    err = _refused(_argv(meshes, tmp_path, "cube_1cm.obj", *ON_TABLE), capsys)
    assert "largest side 0.01 m" in err and "smaller than 2.0 cm" in err, err


def test_a_large_object_within_the_limit_warns(meshes, tmp_path, stop_at_models, capsys):
    with pytest.raises(Reached):
        main(_argv(meshes, tmp_path, "big_box.obj", *ON_TABLE))
    err = capsys.readouterr().err
    assert err.startswith("graspgen generate: warning: object big_box: largest side 0.4 m"), err
    assert "larger than the training objects" in err


@pytest.mark.parametrize(("bottom", "centroid"), [("0", 0.06), ("1.54", 1.6)])
def test_objects_on_the_floor_and_at_1_6_m_are_refused_with_the_supported_range(
    bottom, centroid, meshes, tmp_path, stop_at_models, capsys
):
    err = _refused(_argv(meshes, tmp_path, "box.obj", "--object-position", "0", "0", bottom), capsys)
    lo, hi = _shipped_supported()
    assert f"object centroid height {centroid:.3f} m is outside the supported {lo:.3f}–{hi:.3f} m" in err, err
    assert "not supported yet" in err and ("floor" in err) == (centroid < 1)


def test_the_height_range_is_the_bundle_s(meshes, tmp_path, stop_at_models, capsys):
    """A bundle whose manifest says (1.05, 1.2): on a 0.8 m table (centroid 0.86 m) the box passes
    the shipped model's range but not this one's (0.90–1.35 m)."""
    bundle = tmp_path / "bundle"
    bundle.mkdir()
    (bundle / "manifest.json").write_text(json.dumps({"reference": {"object_height_range": [1.05, 1.2]}}))
    argv = _argv(meshes, tmp_path, "box.obj", *ON_TABLE, "--checkpoints", str(bundle))
    err = _refused(argv, capsys)
    assert "outside the supported 0.900–1.350 m" in err, err
    with pytest.raises(Reached):
        main(_argv(meshes, tmp_path, "box.obj", *ON_TABLE))


def test_a_start_pose_inside_the_object_is_refused_before_the_models(meshes, tmp_path, stop_at_models, capsys):
    from graspgen.pipeline.placement import soft_standing_body

    joints, markers = soft_standing_body()
    pelvis = float(joints[0, 2])
    np.save(tmp_path / "joints.npy", joints.numpy())
    np.save(tmp_path / "markers.npy", markers.numpy()[None])
    at_pelvis = ("--object-position", "0", "0", f"{pelvis - 0.06:.3f}")  # the box around the pelvis joint
    err = _refused(_argv(meshes, tmp_path, "box.obj", *at_pelvis, "--start-pose", str(tmp_path / "joints.npy")), capsys)
    assert "the start body stands inside the object box: 1 of 22 start joints" in err, err
    assert f"(--start-pose {tmp_path / 'joints.npy'})" in err
    # markers only (no joints before the models): a 40 cm box around the hips holds some of them
    argv = _argv(meshes, tmp_path, "big_box.obj", "--object-position", "0", "0", f"{pelvis - 0.1:.3f}",
                 "--start-pose", str(tmp_path / "markers.npy"))  # fmt: skip
    err = _refused(argv, capsys)
    assert re.search(r"stands inside the object big_box: \d+ of 143 start markers are more than 1\.0 cm", err), err
    away = ("--object-position", "1", "0", f"{pelvis - 0.06:.3f}")
    with pytest.raises(Reached):
        main(_argv(meshes, tmp_path, "box.obj", *away, "--start-pose", str(tmp_path / "joints.npy")))


def _args(*extra: str):
    import argparse

    parser = argparse.ArgumentParser()
    generate.add_arguments(parser)
    return parser.parse_args(["--object", "m.obj", "--out", "o", *extra])


def test_the_passed_options_are_parsed_and_checked():
    assert generate.table_support("auto") == "auto" and generate.table_support("none") is None
    assert generate.table_support("0.75") == 0.75
    with pytest.raises(generate.GenerateError, match=r"--table -1: a table height must be a finite number"):
        generate.table_support("-1")
    with pytest.raises(generate.GenerateError, match=r"--table nope\.obj: no such support mesh file"):
        generate.table_support("nope.obj")
    with pytest.raises(SystemExit):  # argparse: not both
        _args("--num-frames", "40", "--duration", "2")
    with pytest.raises(SystemExit):
        _args("--hand", "both")

    args = _args("--table", "0.7", "--hand", "left", "--duration", "2.5")
    assert generate.generation_options(args) == {"support": 0.7, "hand": "left", "num_frames": None, "duration": 2.5}
    assert generate.generation_options(_args()) == {"support": "auto", "hand": "right", "num_frames": None,
                                                    "duration": None}  # fmt: skip


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--num-frames", "1"], r"--num-frames must be >= 3 .*got 1"),
        (["--duration", "0"], r"--duration must be a finite number of seconds > 0, got 0"),
        (["--duration", "nan"], r"--duration must be a finite number of seconds > 0, got nan"),
        (["--table", "{tmp}/nope.stl"], r"--table \S*nope\.stl: no such support mesh file"),
    ],
)
def test_bad_passed_options_exit_2_before_the_mesh_is_read(extra, message, meshes, tmp_path, stop_at_models, capsys):
    extra = [e.format(tmp=tmp_path) for e in extra]
    err = _refused(_argv(meshes, tmp_path, "cube_1m.obj", *extra), capsys)  # the cube would be refused later
    assert re.search(message, err), err


def test_the_centimetre_mug_generates_with_units_cm(meshes, tmp_path, capsys):
    """The shipped model, K = 1: --units cm gives a 10 cm mug on the table."""
    from graspgen.pipeline import GraspMotion

    out = tmp_path / "out"
    argv = _argv(meshes, tmp_path, "mug_cm.obj", *ON_TABLE, "--units", "cm", "--num-samples", "1",
                 "--oversample", "1", "--no-pictures")  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    motion = GraspMotion.load(out / "motion.npz")
    v = motion.object_vertices
    assert float(v[:, 2].min()) == pytest.approx(0.8, abs=1e-5)
    assert float(v[:, 2].max() - v[:, 2].min()) == pytest.approx(0.10, abs=1e-5)
    assert motion.metadata["command"]["units"] == "cm" and motion.metadata["command"]["up"] == "z"


def test_a_table_height_the_object_does_not_stand_at_is_refused_before_the_models(
    meshes, tmp_path, stop_at_models, capsys
):
    err = _refused(_argv(meshes, tmp_path, "box.obj", *ON_TABLE, "--table", "0.5"), capsys)
    assert err.startswith("graspgen generate: error: --table 0.5:") and "0.5" in err, err
    with pytest.raises(Reached):  # the height it stands at passes, and so does a mesh
        main(_argv(meshes, tmp_path, "box.obj", *ON_TABLE, "--table", "0.8"))
    shelf = trimesh.creation.box(extents=(0.8, 0.3, 0.03))
    shelf.apply_translation((0.0, 0.0, 0.785))
    shelf.export(tmp_path / "shelf.obj")
    with pytest.raises(Reached):
        main(_argv(meshes, tmp_path, "box.obj", *ON_TABLE, "--table", str(tmp_path / "shelf.obj")))
