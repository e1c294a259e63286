"""The end-to-end demo on built-in data.

Interim version (foundation only): exercises the geometry and body core on a procedural
object and prints what it did. It grows with the synthetic data and the stages.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
import trimesh

from graspgen.body import JOINT_NAMES, load_marker_set
from graspgen.geometry import (
    canonicalize_motion,
    linear_interpolation,
    sample_surface,
    signed_distance,
)


def run_demo(out: str = "demo_out", seed: int = 0) -> dict:
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    markers = load_marker_set("f15_p22")
    mug = trimesh.creation.cylinder(radius=0.04, height=0.1)
    points, normals = sample_surface(mug, 2048, seed=seed)
    sdf = signed_distance(mug, points + 0.005 * normals)
    start, end = torch.randn(1, len(JOINT_NAMES), 3), torch.randn(1, len(JOINT_NAMES), 3)
    path = linear_interpolation(start, end, 61)
    canon, transform = canonicalize_motion(path)
    summary = {
        "marker_set": markers.name,
        "num_markers": len(markers),
        "right_hand_markers": len(markers.right_hand),
        "object_points": list(points.shape),
        "mean_sdf_5mm_outside": float(sdf.mean()),
        "motion_frames": path.shape[1],
        "canonical_round_trip_error": float((transform.invert(canon) - path).abs().max()),
    }
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    print("graspgen demo (foundation only): marker set, object sampling, signed distance, interpolation")
    for k, v in summary.items():
        print(f"  {k}: {v}")
    print(f"wrote {out_dir / 'summary.json'}")
    return summary
