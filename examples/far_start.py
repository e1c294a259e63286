"""A start 5 m from the can, facing away from it, on the other side of its table: the body turns,
walks round the table at the training clips' walking speed and makes the final approach of the
infilling model (docs/pipeline.md, "Any distance"); the motion's length follows the distance.

    python examples/far_start.py OUT_DIR
"""

import math
import sys
from pathlib import Path

import torch
import trimesh

from graspgen import GraspPipeline
from graspgen.geometry.rotations import rotation_about_z
from graspgen.geometry.support import BoxSupport
from graspgen.pipeline.objects import GraspObject


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    pipe = GraspPipeline.default()
    can = GraspObject.from_mesh(trimesh.creation.cylinder(radius=0.035, height=0.12), position=(0.0, 0.0, 0.8))
    table = BoxSupport((0.0, 0.0), size=(1.2, 0.6), height=0.8)  # the can at its centre
    joints, _ = pipe.standing_start(can, 5.0, 100.0)
    pelvis = joints[0] * torch.tensor([1.0, 1.0, 0.0])
    joints = (joints - pelvis) @ rotation_about_z(torch.tensor(math.pi)).T + pelvis  # facing away
    motion = pipe.generate(can, joints, num_samples=1, support=table, generator=torch.Generator().manual_seed(0))
    motion.save(out / "motion.npz")
    from graspgen.cli.render import render_strip

    render_strip(out / "motion.png", motion, 0, num_panels=8, title="from 5 m away, round the table")
    walk, report = motion.metadata["walk"], motion.metadata["plausibility"][0]
    steps = len(motion.metadata["steps"][0]["swings"])
    seconds = (motion.num_frames - 1) / motion.fps
    print(f"{motion.num_frames} frames ({seconds:.1f} s): a {walk['path_length'][0]:.2f} m walk at "
          f"{walk['cruise_speed'][0]:.2f} m/s, {steps} steps; hand {report['final_hand_distance'] * 100:.1f} cm "
          f"from the can, {report['support_markers_inside']} markers in the table")  # fmt: skip


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "far_start_out"))
