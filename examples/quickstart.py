"""Quickstart: a person walks up to a mug on a table and grasps it.

    python examples/quickstart.py [BUNDLE_DIR] [OUT_DIR]

BUNDLE_DIR is a pipeline bundle (``GraspPipeline.save``, e.g. ``demo_train_out/checkpoints`` of
``graspgen demo-train``); ``default`` (the default) is the model that ships with graspgen. Writes
``OUT_DIR/motion.npz`` (all K motions; ``graspgen render OUT_DIR/motion.npz --out x.mp4``
makes a video of one) and ``OUT_DIR/motion.png`` (a strip of the best one), and prints a
summary. World coordinates: metres, z-up, the floor at z = 0.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import torch
import trimesh

from graspgen import GraspObject, GraspPipeline
from graspgen.pipeline import PlausibilityWarning
from graspgen.viz import render_motion_strip

TABLE_HEIGHT = 0.8  # m
START_DISTANCE = 1.2  # m from the mug
NUM_SAMPLES = 4


def make_mug() -> trimesh.Trimesh:
    """A 10 cm mug with a handle, in its own frame (bottom at z = 0)."""
    body = trimesh.creation.cylinder(radius=0.04, height=0.10, sections=32)
    body.apply_translation([0.0, 0.0, 0.05])
    handle = trimesh.creation.torus(major_radius=0.025, minor_radius=0.007, major_sections=24, minor_sections=8)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))  # upright, in the x-z plane
    handle.apply_translation([0.045, 0.0, 0.05])
    return trimesh.util.concatenate([body, handle])


def main(bundle: str = "default", out: str = "quickstart_out") -> int:
    if bundle != "default" and not Path(bundle).is_dir():
        print(
            f"{bundle}: no pipeline bundle there; pass `default` for the shipped model, or train one with "
            "`graspgen demo-train` (demo_train_out/checkpoints) or `graspgen train-default` (DIR/bundle)",
            file=sys.stderr,
        )
        return 2
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)

    # the three stages and the marker→joint regressor: the shipped model, or a bundle you trained
    pipe = GraspPipeline.default() if bundle == "default" else GraspPipeline.load(bundle)

    # The mug stands on a 0.8 m table at x = y = 0: `position` puts the bottom centre of its
    # bounding box there. (The table itself is not part of the object the model grasps.)
    mug = GraspObject.from_mesh(make_mug(), position=(0.0, 0.0, TABLE_HEIGHT), name="mug")

    # A built-in standing pose 1.2 m from the mug, at -90 degrees (on the -y side), facing it.
    start_joints, start_markers = pipe.standing_start(mug, distance=START_DISTANCE, angle_deg=-90.0)

    generator = torch.Generator().manual_seed(0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PlausibilityWarning)
        motion = pipe.generate(mug, start_markers, num_samples=NUM_SAMPLES, generator=generator)
    motion = motion.to("cpu")

    path = motion.save(out_dir / "motion.npz")
    render_motion_strip(
        out_dir / "motion.png",
        joints=motion.joints[0],
        markers=motion.markers[0],
        object_vertices=motion.object_vertices,
        object_faces=motion.object_faces,
        title="quickstart: walk to the mug and grasp it (best sample)",
    )

    print(
        f"{motion.num_samples} motions, {motion.num_frames} frames at {motion.fps:g} fps -> {path}, "
        f"{out_dir / 'motion.png'}"
    )
    print(f"start pelvis {start_joints[0].numpy().round(2)}, mug centroid {mug.centroid.numpy().round(2)}")
    for k, (score, report) in enumerate(zip(motion.metadata["scores"], motion.metadata["plausibility"], strict=True)):
        failed = ", ".join(report["failed"]) or "none"
        print(
            f"  sample {k}: score {score['score']:.3f}, hand-mug distance "
            f"{report['final_hand_distance'] * 100:.1f} cm, failed checks: {failed}"
        )
    for w in caught:
        print(f"  warning: {w.message}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
