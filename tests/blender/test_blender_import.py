"""A generated motion's .glb and .bvh imported by Blender itself (``make test-blender``): every
joint of every frame where the motion has it, in Blender's z-up world (no axis fix by hand)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from graspgen.body.joints import JOINT_NAMES
from graspgen.export import write_bvh, write_motion_glb
from tests.browser import generate_demo_motion, missing_tool

pytestmark = pytest.mark.blender

SCRIPT = Path(__file__).with_name("import_animation.py")


def test_blender_imports_the_glb_and_the_bvh_onto_the_joints(tmp_path):
    blender = shutil.which("blender")
    if blender is None:
        missing_tool("Blender is not installed: run `make test-blender` (apt-get install blender python3-numpy)")

    motion = generate_demo_motion(num_samples=1)
    glb, bvh = write_motion_glb(tmp_path / "m.glb", motion, 0), write_bvh(tmp_path / "m.bvh", motion, 0)
    out = tmp_path / "blender.json"
    run = subprocess.run(
        [blender, "-b", "--factory-startup", "--python", str(SCRIPT), "--", str(glb), str(bvh), str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert out.is_file(), run.stdout[-3000:] + run.stderr[-3000:]
    result = json.loads(out.read_text())
    joints = motion.joints[0].double().numpy()
    t = motion.num_frames
    # glTF keyframe i at i / fps lands on frame i; the BVH importer starts at frame 1.
    for kind, first in (("glb", 0), ("bvh", 1)):
        got = result[kind]
        assert got["frame_range"] == [first, first + t - 1], kind
        positions = np.array([[got["frames"][str(first + i)][n] for n in JOINT_NAMES] for i in range(t)])
        assert np.abs(positions - joints).max() < 1e-4, kind  # metres, graspgen's own world
    assert {"body", "object", "support"} <= set(result["glb"]["objects"])
