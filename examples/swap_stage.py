"""Swap a stage: replace the learned motion infiller with your own.

    python examples/swap_stage.py [BUNDLE_DIR] [OUT_DIR]

BUNDLE_DIR is a pipeline bundle, or ``default`` (the default): the model that ships with graspgen.

Any object with an ``infill(start_joints (B, 22, 3), end_joints (B, 22, 3)) -> (B, T, 22, 3)``
method fills the infiller's role (:class:`graspgen.pipeline.MotionInfiller`). Here it is a
minimum-jerk interpolation of every joint; the grasps (sampled before the infiller runs) are the
same for the same seed, so the two runs differ only in the motion between the start and the grasp.
Both motions are carried by the same procedural body with planted feet (``generate``'s default);
``body="markers"`` would give the infillers' joints unchanged.

Writes ``OUT_DIR/learned.npz`` and ``OUT_DIR/min_jerk.npz`` (K motions each), ``learned.png``
and ``min_jerk.png`` (strips of sample 0), and prints a comparison.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import torch
import trimesh
from torch import Tensor, nn

from graspgen import GraspObject, GraspPipeline
from graspgen.pipeline import MotionInfiller, PlausibilityWarning
from graspgen.viz import render_motion_strip

NUM_SAMPLES = 4
SEED = 0


class MinimumJerkInfiller(nn.Module):
    """Every joint moves from its start to its end position along a straight line with the
    minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (zero velocity and acceleration at both ends).

    It is an ``nn.Module`` (with no parameters) so that it can be assigned to ``pipe.infill`` of
    an existing pipeline: ``torch.nn.Module`` only lets modules replace a child module. A plain
    object with an ``infill`` method works when passed to the ``GraspPipeline`` constructor.
    """

    def __init__(self, num_frames: int = 61) -> None:
        super().__init__()
        self.num_frames = num_frames

    def profile(self, device=None, dtype=torch.float32) -> Tensor:
        tau = torch.linspace(0.0, 1.0, self.num_frames, device=device, dtype=dtype)
        return 10 * tau**3 - 15 * tau**4 + 6 * tau**5

    def infill(self, start_joints: Tensor, end_joints: Tensor) -> Tensor:
        s = self.profile(start_joints.device, start_joints.dtype)[None, :, None, None]  # (1, T, 1, 1)
        return start_joints[:, None] + s * (end_joints - start_joints)[:, None]


def make_mug() -> trimesh.Trimesh:
    body = trimesh.creation.cylinder(radius=0.04, height=0.10, sections=32)
    body.apply_translation([0.0, 0.0, 0.05])
    handle = trimesh.creation.torus(major_radius=0.025, minor_radius=0.007, major_sections=24, minor_sections=8)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    handle.apply_translation([0.045, 0.0, 0.05])
    return trimesh.util.concatenate([body, handle])


def generate(pipe: GraspPipeline, mug: GraspObject, start):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlausibilityWarning)  # compared below instead
        return pipe.generate(mug, start, num_samples=NUM_SAMPLES, generator=torch.Generator().manual_seed(SEED)).to(
            "cpu"
        )


def jerk(joints: Tensor, fps: float) -> float:
    """Mean magnitude of the third derivative of the joint positions (m/s³)."""
    d3 = torch.diff(joints, n=3, dim=1) * fps**3
    return float(d3.norm(dim=-1).mean())


def main(bundle: str = "default", out: str = "swap_stage_out") -> int:
    if bundle != "default" and not Path(bundle).is_dir():
        print(
            f"{bundle}: no pipeline bundle there; pass `default` for the shipped model, or train one with "
            "`graspgen demo-train` (demo_train_out/checkpoints) or `graspgen train-default` (DIR/bundle)",
            file=sys.stderr,
        )
        return 2
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)

    pipe = GraspPipeline.default() if bundle == "default" else GraspPipeline.load(bundle)
    mug = GraspObject.from_mesh(make_mug(), position=(0.0, 0.0, 0.8), name="mug")
    _, start_markers = pipe.standing_start(mug, distance=1.2, angle_deg=-90.0)

    learned = generate(pipe, mug, start_markers)

    infiller = MinimumJerkInfiller(num_frames=learned.num_frames)
    assert isinstance(infiller, MotionInfiller)  # the structural check of the role
    pipe.infill = infiller
    swapped = generate(pipe, mug, start_markers)

    learned.save(out_dir / "learned.npz")
    swapped.save(out_dir / "min_jerk.npz")
    fig_kwargs = {"object_vertices": mug.vertices, "object_faces": mug.faces}
    render_motion_strip(
        out_dir / "learned.png",
        joints=learned.joints[0],
        markers=learned.markers[0],
        title="learned infiller",
        **fig_kwargs,
    )
    render_motion_strip(
        out_dir / "min_jerk.png",
        joints=swapped.joints[0],
        markers=swapped.markers[0],
        title="minimum-jerk infiller",
        **fig_kwargs,
    )

    same_grasps = torch.equal(learned.grasp_markers, swapped.grasp_markers)
    between = (learned.joints[:, 1:-1] - swapped.joints[:, 1:-1]).norm(dim=-1).mean()
    print(f"{NUM_SAMPLES} motions each -> {out_dir}/learned.npz, {out_dir}/min_jerk.npz (+ .png strips)")
    print(f"same grasps: {same_grasps}; same start and end frames: "
          f"{torch.allclose(learned.joints[:, [0, -1]], swapped.joints[:, [0, -1]])}; "
          f"mean joint distance between them: {float(between) * 100:.1f} cm")  # fmt: skip
    print(f"{'':>14} {'jerk m/s^3':>11} {'peak pelvis m/s':>16} {'failed checks':>14}")
    for name, m in (("learned", learned), ("minimum-jerk", swapped)):
        peak = max(r["peak_pelvis_speed"] for r in m.metadata["plausibility"])
        failed = sum(len(r["failed"]) for r in m.metadata["plausibility"])
        print(f"{name:>14} {jerk(m.joints, m.fps):>11.1f} {peak:>16.2f} {failed:>14d}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
