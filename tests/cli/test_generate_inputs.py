"""``graspgen generate``'s messages name the folders the demo really writes."""

from __future__ import annotations

import re
from pathlib import Path

import trimesh

from graspgen.cli.main import main

REPO = Path(__file__).resolve().parents[2]


def test_the_no_models_message_names_the_demos_bundle(tmp_path, capsys):
    trimesh.creation.box(extents=(0.1, 0.06, 0.12)).export(tmp_path / "box.obj")
    assert main(["generate", "--object", str(tmp_path / "box.obj"), "--out", str(tmp_path / "out")]) == 2
    assert "demo_out/checkpoints" in capsys.readouterr().err


def test_every_demo_folder_the_cli_and_examples_name_is_one_the_demo_writes():
    """The CLI's messages and the examples once named demo_out/pipeline, which nothing writes."""
    from graspgen.synthetic.builder import build_objects

    # what `graspgen demo --out demo_out` writes (tests/demo/test_demo.py checks these files)
    writes = {"demo_out", "demo_out/checkpoints", "demo_out/data", "demo_out/data/motion", "demo_out/eval",
              "demo_out/eval/results.md", "demo_out/summary.json"}  # fmt: skip
    writes |= {f"demo_out/data/objects/{o.name}.ply" for o in build_objects(0, 1)}
    named = {}
    for path in [*(REPO / "graspgen" / "cli").glob("*.py"), *(REPO / "examples").glob("*.py")]:
        for found in re.findall(r"demo_out(?:/[\w.]+)*", path.read_text(encoding="utf-8")):
            named.setdefault(found.rstrip("."), path.name)
    assert "demo_out/checkpoints" in named
    unknown = {p: where for p, where in named.items() if p not in writes}
    assert not unknown, f"demo folders that the demo does not write: {unknown}"
