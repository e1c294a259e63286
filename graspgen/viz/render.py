"""Pictures and videos of bodies, objects and motions (matplotlib, headless).

Every function takes plain arrays (numpy or tensors) in world coordinates, metres, z-up, and
writes files atomically (a temp file renamed into place).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from graspgen.body.joints import JOINT_PARENTS
from graspgen.body.markers import BODY_PARTS, load_marker_set

__all__ = ["draw_scene", "render_pose", "render_motion_strip", "render_motion_video", "render_grid"]

_PART_COLOURS = {
    "body": "#4c72b0",
    "foot": "#55a868",
    "head": "#8172b2",
    "face": "#937860",
    "eyelids": "#937860",
    "left_fingers": "#dd8452",
    "right_fingers": "#c44e52",
    "left_palm": "#dd8452",
    "right_palm": "#c44e52",
}


def _np(x) -> np.ndarray | None:
    if x is None:
        return None
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def _figure(width: float, height: float):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt.figure(figsize=(width, height), dpi=100)


def draw_scene(
    ax,
    joints=None,
    markers=None,
    object_vertices=None,
    object_faces=None,
    object_points=None,
    marker_set: str = "f15_p22",
    title: str | None = None,
    limits: np.ndarray | None = None,
) -> None:
    """Draw one frame on a matplotlib 3D axis.

    Args:
        ax: a ``projection="3d"`` axis.
        joints: ``(22, 3)`` drawn as a skeleton.
        markers: ``(N, 3)`` coloured by body part.
        object_vertices, object_faces: ``(V, 3)``, ``(F, 3)`` an object mesh.
        object_points: ``(P, 3)`` an object point cloud (when there is no mesh).
        limits: ``(2, 3)`` axis box (min, max); fitted to the content when omitted.
    """
    joints, markers = _np(joints), _np(markers)
    verts, pts = _np(object_vertices), _np(object_points)
    content = [a for a in (joints, markers, verts, pts) if a is not None]
    if not content:
        raise ValueError("draw_scene needs at least one of joints, markers, object_vertices, object_points")
    if verts is not None and object_faces is not None:
        faces = np.asarray(_np(object_faces), dtype=np.int64)
        ax.plot_trisurf(verts[:, 0], verts[:, 1], verts[:, 2], triangles=faces, color="#bbbbbb", alpha=0.6, linewidth=0)
    if pts is not None:
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=0.5, c="#888888", alpha=0.5)
    if joints is not None:
        for child, parent in enumerate(JOINT_PARENTS):
            if parent >= 0:
                seg = joints[[parent, child]]
                ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="#333333", linewidth=1.5)
    if markers is not None:
        if len(markers) == len(load_marker_set(marker_set)):
            parts = load_marker_set(marker_set).part_ids.numpy()
            colours = [_PART_COLOURS[BODY_PARTS[p]] for p in parts]
        else:
            colours = "#4c72b0"
        ax.scatter(markers[:, 0], markers[:, 1], markers[:, 2], s=4, c=colours, depthshade=False)
    if limits is None:
        allp = np.concatenate([c.reshape(-1, 3) for c in content])
        limits = np.stack([allp.min(0), allp.max(0)])
    centre, half = limits.mean(0), (limits[1] - limits[0]).max() / 2 + 0.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(0.0, centre[2] - half) if limits[0, 2] >= 0 else centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    if title:
        ax.set_title(title, fontsize=9)


def _save_figure(fig, path: str | os.PathLike) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path


def render_pose(path, joints=None, markers=None, object_vertices=None, object_faces=None, object_points=None,
                title: str | None = None, elev: float = 20.0, azim: float = -60.0) -> Path:  # fmt: skip
    """Write a PNG of one pose (shapes as in :func:`draw_scene`)."""
    fig = _figure(5, 5)
    ax = fig.add_subplot(projection="3d")
    ax.view_init(elev=elev, azim=azim)
    draw_scene(ax, joints, markers, object_vertices, object_faces, object_points, title=title)
    return _save_figure(fig, path)


def render_grid(path, scenes: Sequence[dict], columns: int = 3, elev: float = 20.0, azim: float = -60.0) -> Path:
    """Write a PNG with one panel per scene; each scene is a dict of :func:`draw_scene` keyword
    arguments (``joints``, ``markers``, ``object_vertices``, ``object_faces``, ``object_points``, ``title``)."""
    if not scenes:
        raise ValueError("render_grid needs at least one scene")
    rows = (len(scenes) + columns - 1) // columns
    fig = _figure(3.2 * min(columns, len(scenes)), 3.2 * rows)
    for i, scene in enumerate(scenes):
        ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
        ax.view_init(elev=elev, azim=azim)
        draw_scene(ax, **scene)
    return _save_figure(fig, path)


def _motion_limits(joints, markers, object_vertices, object_points) -> np.ndarray:
    arrays = [a.reshape(-1, 3) for a in map(_np, (joints, markers, object_vertices, object_points)) if a is not None]
    allp = np.concatenate(arrays)
    return np.stack([allp.min(0), allp.max(0)])


def render_motion_strip(path, joints, markers=None, object_vertices=None, object_faces=None, object_points=None,
                        num_panels: int = 6, title: str | None = None) -> Path:  # fmt: skip
    """Write a PNG strip of ``num_panels`` frames evenly spaced over a motion.

    Args:
        joints: ``(T, 22, 3)``.
        markers: ``(T, N, 3)`` or ``None``.
        object_vertices / object_faces / object_points: a static object (world).
    """
    joints, markers = _np(joints), _np(markers)
    t = len(joints)
    frames = np.linspace(0, t - 1, num_panels).round().astype(int)
    limits = _motion_limits(joints, markers, object_vertices, object_points)
    fig = _figure(2.6 * num_panels, 3.0)
    for i, f in enumerate(frames):
        ax = fig.add_subplot(1, num_panels, i + 1, projection="3d")
        ax.view_init(elev=15, azim=-70)
        draw_scene(ax, joints[f], None if markers is None else markers[f], object_vertices, object_faces, object_points,
                   title=f"frame {f}", limits=limits)  # fmt: skip
    if title:
        fig.suptitle(title)
    return _save_figure(fig, path)


def render_motion_video(path, joints, markers=None, object_vertices=None, object_faces=None, object_points=None,
                        fps: float = 30.0, size: int = 4, progress: bool = True) -> Path:  # fmt: skip
    """Write an MP4 (or GIF, by suffix) of a motion, one rendered frame per motion frame.

    Args:
        joints: ``(T, 22, 3)``; markers ``(T, N, 3)`` or ``None``.
    """
    import imageio.v2 as imageio
    from tqdm.auto import tqdm

    joints, markers = _np(joints), _np(markers)
    limits = _motion_limits(joints, markers, object_vertices, object_points)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    fig = _figure(size, size)
    ax = fig.add_subplot(projection="3d")
    kwargs = {"fps": fps}
    if path.suffix.lower() == ".mp4":
        kwargs.update(codec="libx264", macro_block_size=1, quality=6)
    try:
        with imageio.get_writer(tmp, **kwargs) as writer:
            for f in tqdm(range(len(joints)), desc=f"render {path.name}", disable=not progress, leave=False):
                ax.clear()
                ax.view_init(elev=15, azim=-70)
                draw_scene(ax, joints[f], None if markers is None else markers[f], object_vertices, object_faces,
                           object_points, limits=limits)  # fmt: skip
                fig.canvas.draw()
                image = np.asarray(fig.canvas.buffer_rgba())[..., :3]
                writer.append_data(image)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path
