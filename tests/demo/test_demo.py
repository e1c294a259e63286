"""``graspgen demo``: the shipped model on objects it never saw — the files it writes and a
plausibility table whose numbers are the motions'."""

from __future__ import annotations

import json

import pytest

from graspgen.cli.main import main
from graspgen.pipeline import GraspMotion


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--kinds", "mug", "-k", "2", "--no-video"]) == 0
    return out


def test_the_demo_writes_every_scene(demo):
    summary = json.loads((demo / "summary.json").read_text())
    scenes = [r["scene"] for r in summary["scenes"]]
    assert scenes == ["mug_demo", "can_000deg", "can_090deg", "can_180deg", "can_270deg", "can_045deg_2.5m",
                      "can_200deg_5m", "can_000deg_left_hand"]  # fmt: skip
    for scene in scenes:
        assert (demo / f"{scene}.npz").is_file()
        assert (demo / f"{scene}_motion.png").stat().st_size > 0 and (demo / f"{scene}_grasps.png").is_file()
    assert (demo / "objects" / "mug_demo.ply").is_file()
    # the headline scene to look at in a browser and to take into Blender
    html, glb = (demo / "can_000deg.html").read_text(), (demo / "can_000deg.glb").read_bytes()
    assert "__VISER_EMBED_DATA__" in html and glb[:4] == b"glTF"
    assert {"can_000deg.html", "can_000deg.glb"} <= set(summary["rendered"])
    assert "the shipped default model" in summary["model"]


def test_the_table_is_the_motions_plausibility(demo):
    summary = json.loads((demo / "summary.json").read_text())
    row = summary["scenes"][2]  # the can from +y
    motion = GraspMotion.load(demo / f"{row['scene']}.npz")
    reports = motion.metadata["plausibility"]
    assert row["samples"] == motion.num_samples == 2
    assert row["failing"] == sum(bool(r["failed"]) for r in reports)
    hand = 100 * sum(r["final_hand_distance"] for r in reports) / 2
    assert row["final_hand_distance_cm"] == pytest.approx(hand)
    table = (demo / "results.md").read_text()
    assert f"| {row['scene']} | right | {motion.num_frames} | 2 | {row['failing']}" in table
    assert f"{row['final_hand_distance_cm']:.2f}" in table


def test_the_can_stands_on_its_table_and_far_starts_walk(demo):
    summary = json.loads((demo / "summary.json").read_text())
    rows = {r["scene"]: r for r in summary["scenes"]}
    far = GraspMotion.load(demo / "can_200deg_5m.npz")
    assert far.metadata["support"]["size"] == [1.2, 0.6] and far.support_vertices is not None
    assert (far.num_frames - 1) / far.fps >= 4.0 and "walk" in far.metadata
    assert rows["can_000deg_left_hand"]["hand"] == "left"
    assert all(r["support_markers_inside_max"] == 0 for name, r in rows.items() if name.startswith("can"))


def test_an_unknown_kind_is_named(tmp_path, capsys):
    with pytest.raises(ValueError, match=r"unknown object kinds \['teapot'\]"):
        main(["demo", "--out", str(tmp_path), "--kinds", "teapot"])
