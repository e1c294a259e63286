"""A left-hand grasp of a bottle on an automatic table: the scene is mirrored through the start
body's sagittal plane, generated with the right-hand models and mirrored back
(docs/pipeline.md, "Either hand"). ``hand="auto"`` picks the hand on the object's side.

    python examples/left_hand.py OUT_DIR
"""

import sys
from pathlib import Path

import torch

from graspgen import GraspPipeline
from graspgen.pipeline.objects import GraspObject


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    pipe = GraspPipeline.default()
    bottle = GraspObject.from_mesh(Path(__file__).parent / "objects" / "bottle.ply", position=(0.0, 0.0, 0.8))
    joints, _ = pipe.standing_start(bottle, 1.0, 30.0)
    motion = pipe.generate(bottle, joints, num_samples=2, hand="left", generator=torch.Generator().manual_seed(0))
    motion.save(out / "motion.npz")
    from graspgen.cli.render import render_strip

    render_strip(out / "motion.png", motion, 0, title="a left-hand grasp")
    for k, report in enumerate(motion.metadata["plausibility"]):
        print(f"sample {k}: {motion.metadata['hand']} hand {report['final_hand_distance'] * 100:.1f} cm from the "
              f"bottle, failed: {report['failed'] or 'none'}")  # fmt: skip


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "left_hand_out"))
