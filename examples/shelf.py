"""A mug on the middle board of a wall shelf (a user mesh as the support): the body walks up to
the shelf, stops in front of it and grasps the mug without putting a hand or a knee into a board.

    python examples/shelf.py OUT_DIR
"""

import sys
from pathlib import Path

import torch
import trimesh

from graspgen import GraspPipeline
from graspgen.pipeline.objects import GraspObject


def wall_shelf() -> trimesh.Trimesh:
    """Three 0.8 × 0.3 m boards (tops at 0.6, 1.0 and 1.4 m) in front of a back panel, as one mesh."""
    parts = []
    for top in (0.6, 1.0, 1.4):
        board = trimesh.creation.box((0.8, 0.3, 0.03))
        board.apply_translation((0.0, 0.0, top - 0.015))
        parts.append(board)
    back = trimesh.creation.box((0.8, 0.02, 1.5))
    back.apply_translation((0.0, 0.165, 0.75))
    parts.append(back)
    return trimesh.util.concatenate(parts)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    pipe = GraspPipeline.default()
    mug = GraspObject.from_mesh(Path(__file__).parent / "objects" / "mug.ply", position=(0.1, -0.02, 1.0))
    joints, _ = pipe.standing_start(mug, 2.0, 250.0)  # 2 m in front of the shelf, a little to the side
    seed = torch.Generator().manual_seed(0)
    motion = pipe.generate(mug, joints, num_samples=2, support=wall_shelf(), generator=seed)
    motion.save(out / "motion.npz")
    from graspgen.cli.render import render_strip

    render_strip(out / "motion.png", motion, 0, title="a mug on a wall shelf")
    for k, report in enumerate(motion.metadata["plausibility"]):
        inside, failed = report["support_markers_inside"], report["failed"] or "none"
        print(f"sample {k}: hand {report['final_hand_distance'] * 100:.1f} cm from the mug, "
              f"{inside} markers in the shelf, failed: {failed}")  # fmt: skip


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "shelf_out"))
