"""Pictures of the synthetic data for docs/synthetic.md (matplotlib, PNG).

``python -m graspgen.synthetic.figures OUT_DIR [--cache ROOT]`` writes ``synthetic_body.png``
(the procedural body with its 143 markers), ``synthetic_grasps.png`` (accepted grasps on
different objects, contact markers highlighted) and ``synthetic_motion.png`` (a walk and an
approach as strips of skeletons). Without ``--cache`` a tiny build is made in a temp folder.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import torch

from graspgen.body.joints import JOINT_PARENTS
from graspgen.body.markers import BODY_PARTS
from graspgen.body.procedural import ProceduralBody

__all__ = ["plot_body", "plot_grasps", "plot_motion_strip", "main"]

_PART_COLOURS = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#ff7f0e", "#d62728", "#bcbd22", "#17becf"]


def _axes3d(fig, pos, title):
    ax = fig.add_subplot(*pos, projection="3d")
    ax.set_title(title, fontsize=9)
    ax.set_axis_off()
    return ax


def _equal(ax, pts, pad=0.02, zoom=1.0):
    lo, hi = pts.min(0) - pad, pts.max(0) + pad
    c, r = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1), zoom=zoom)


def _skin(ax, verts, faces, colour="#cccccc", alpha=0.25):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    ax.add_collection3d(Poly3DCollection(verts[faces], facecolor=colour, edgecolor="none", alpha=alpha))


def plot_body(path: str | Path) -> None:
    """The rest-standing body (arms down) from the front and the side, markers coloured by part."""
    import matplotlib.pyplot as plt

    body = ProceduralBody()
    out = body.forward_angles(body.neutral_angles(1), return_vertices=True)
    v, f, m = out.vertices[0].numpy(), out.faces.numpy(), out.markers[0].numpy()
    parts = body.marker_set.part_ids.numpy()
    fig = plt.figure(figsize=(8, 5.2), dpi=90)
    for k, (elev, azim, title) in enumerate(((5, 90, "front"), (5, 0, "right side"))):
        ax = _axes3d(fig, (1, 2, k + 1), title)
        _skin(ax, v, f)
        for p in range(len(BODY_PARTS)):
            sel = parts == p
            ax.scatter(*m[sel].T, s=6, c=_PART_COLOURS[p], label=BODY_PARTS[p] if k == 0 else None, depthshade=False)
        ax.view_init(elev=elev, azim=azim)
        _equal(ax, v, zoom=1.7)
    fig.legend(loc="lower center", ncol=5, fontsize=7, frameon=False)
    fig.suptitle("Procedural body: 143 markers of f15_p22 on a capsule skin", fontsize=10)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def plot_grasps(path: str | Path, cache_root: str | Path, count: int = 6) -> None:
    """Accepted grasps on different objects: object points, hand markers (red = contact)."""
    import matplotlib.pyplot as plt

    from graspgen.data.cache import GraspPoseCache

    gp = GraspPoseCache.open(Path(cache_root) / "grasp_pose")
    objects = [o["name"] for o in gp.objects]
    chosen, seen = [], set()
    for g in range(len(gp.grasps)):
        oid = int(gp.object_id[g])
        if oid not in seen:
            seen.add(oid)
            chosen.append(g)
        if len(chosen) == count:
            break
    ms = ProceduralBody().marker_set
    hand = ms.right_hand.numpy()
    cols = 3
    rows = int(np.ceil(len(chosen) / cols))
    fig = plt.figure(figsize=(3.0 * cols, 3.0 * rows), dpi=80)
    for k, g in enumerate(chosen):
        oid = int(gp.object_id[g])
        r, t = np.asarray(gp.object_rotation[g]), np.asarray(gp.object_transl[g])
        pts = np.asarray(gp.object_points[oid]) @ r.T + t
        mk = np.asarray(gp.markers[g])
        contact = np.asarray(gp.marker_contact[g])
        oc = np.asarray(gp.object_contact[g])
        ax = _axes3d(fig, (rows, cols, k + 1), objects[oid])
        ax.scatter(*pts[~oc].T, s=1, c="#999999", alpha=0.5, depthshade=False)
        ax.scatter(*pts[oc].T, s=2, c="#ff9900", depthshade=False)
        h = mk[hand]
        ax.scatter(*h[~contact[hand]].T, s=9, c="#1f77b4", depthshade=False)
        ax.scatter(*h[contact[hand]].T, s=12, c="#d62728", depthshade=False)
        wrist = mk[[ms.index("RIWR"), ms.index("ROWR")]]
        ax.scatter(*wrist.T, s=9, c="k", depthshade=False)
        centre = np.concatenate([pts, h]).mean(0)
        to_body = mk[ms.index("STRN")] - centre
        ax.view_init(elev=25, azim=float(np.degrees(np.arctan2(to_body[1], to_body[0]))) + 30)
        _equal(ax, np.concatenate([pts, h]), pad=0.01)
    fig.suptitle("Accepted synthetic grasps (red: marker contact, orange: object contact)", fontsize=10)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def _skeleton(ax, joints, colour, alpha=1.0):
    for j, p in enumerate(JOINT_PARENTS):
        if p >= 0:
            ax.plot(*np.stack([joints[p], joints[j]]).T, c=colour, lw=1.2, alpha=alpha)


def plot_motion_strip(path: str | Path, cache_root: str | Path) -> None:
    """A walk from the motion cache and an approach from the grasp_motion cache, every 10th frame."""
    import matplotlib.pyplot as plt

    from graspgen.data.cache import MotionCache

    fig = plt.figure(figsize=(11, 5.5), dpi=80)
    for k, (sub, pick) in enumerate((("motion", "walk"), ("grasp_motion", None))):
        cache = MotionCache.open(Path(cache_root) / sub)
        candidates = [s for s in cache.sequences if pick is None or s.get("kind") == pick]
        # The approach that walks farthest shows the gait best.
        seq = max(candidates, key=lambda s: s.get("walk", 0.0)) if pick is None else candidates[0]
        joints = np.asarray(cache.joints[seq["start"] : seq["start"] + seq["length"]])
        markers = np.asarray(cache.markers[seq["start"] : seq["start"] + seq["length"]])
        ax = _axes3d(fig, (1, 2, k + 1), f"{sub}: {seq['name']} ({seq['length']} frames)")
        frames = list(range(0, len(joints), 10)) + [len(joints) - 1]
        cmap = plt.get_cmap("viridis")
        for i, f in enumerate(frames):
            _skeleton(ax, joints[f], cmap(i / max(len(frames) - 1, 1)))
        heels = markers[:, [9, 25]]
        ax.plot(*heels[:, 0].T, c="#d62728", lw=0.8)
        ax.plot(*heels[:, 1].T, c="#1f77b4", lw=0.8)
        if sub == "grasp_motion":
            wrist = joints[:, 21]
            ax.plot(*wrist.T, c="#ff7f0e", lw=1.5, label="right wrist")
            t = np.asarray(cache.object_transl[seq["start"]])
            ax.scatter(*t, s=30, c="k", marker="s")
        ax.view_init(elev=20, azim=-60)
        _equal(ax, joints.reshape(-1, 3))
    fig.suptitle("Synthetic motions (skeleton every 10 frames; heel paths red/blue)", fontsize=10)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", help="folder for the PNGs")
    parser.add_argument("--cache", help="a synthetic cache root (default: build tiny in a temp dir)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    cache = args.cache
    if cache is None:
        from graspgen.synthetic import build_synthetic

        cache = tempfile.mkdtemp(prefix="graspgen-synth-fig-")
        build_synthetic(cache, size="tiny", seed=0, progress=False)
    plot_body(out / "synthetic_body.png")
    plot_grasps(out / "synthetic_grasps.png", cache)
    plot_motion_strip(out / "synthetic_motion.png", cache)
    print(
        json.dumps(
            {"written": [str(out / n) for n in ("synthetic_body.png", "synthetic_grasps.png", "synthetic_motion.png")]}
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
