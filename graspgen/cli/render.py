"""``graspgen render``: a picture or a video of one sample of a motion file (``graspgen generate``).

The helpers here (:func:`render_strip`, :func:`render_video`, :func:`render_grasp_sheet`) are
shared with ``graspgen generate``; a motion file with a fitted body (``generate --body``) is drawn
with that surface, and one with a support (the table or shelf under the object) shows it.
"""

from __future__ import annotations

import argparse
import sys
import zipfile
from pathlib import Path

PICTURE_SUFFIXES = (".png",)
VIDEO_SUFFIXES = (".gif", ".mp4")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Render one sample of a motion file written by `graspgen generate` (or GraspMotion.save): "
        "OUT.png is a strip of frames, OUT.gif / OUT.mp4 a video of every frame."
    )
    parser.add_argument("motion", metavar="FILE.npz", help="a graspgen motion file (graspgen-motion/1)")
    parser.add_argument("--out", required=True, metavar="OUT", help="output file: .png (strip), .gif or .mp4 (video)")
    parser.add_argument("--sample", type=int, default=0, metavar="K", help="which sample of the file (default 0)")
    parser.add_argument("--panels", type=int, default=6, help="frames in a .png strip (default 6)")
    parser.add_argument("--fps", type=float, default=None, help="video frame rate (default: the motion's)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar while rendering a video")


def run(args: argparse.Namespace) -> int:
    from graspgen.pipeline import GraspMotion, MotionFileError

    def error(message: str) -> int:
        print(f"graspgen render: error: {message}", file=sys.stderr)
        return 2

    out = Path(args.out)
    suffix = out.suffix.lower()
    if suffix not in (*PICTURE_SUFFIXES, *VIDEO_SUFFIXES):
        return error(
            f"--out {out}: unsupported file type {out.suffix or '(none)'!r}; use .png (strip), .gif or .mp4 (video)"
        )
    if args.panels < 1:
        return error(f"--panels must be >= 1, got {args.panels}")
    if Path(args.motion).is_file() and not zipfile.is_zipfile(args.motion):
        return error(f"{args.motion}: not an .npz motion file (write one with `graspgen generate` or GraspMotion.save)")
    try:
        motion = GraspMotion.load(args.motion)
    except (FileNotFoundError, MotionFileError) as e:
        return error(str(e))
    if not 0 <= args.sample < motion.num_samples:
        return error(
            f"--sample {args.sample} out of range: {args.motion} holds {motion.num_samples} samples "
            f"(0..{motion.num_samples - 1})"
        )
    try:
        if suffix in PICTURE_SUFFIXES:
            render_strip(out, motion, args.sample, num_panels=args.panels)
        else:
            render_video(out, motion, args.sample, fps=args.fps, progress=not args.no_progress)
    except OSError as e:
        return error(f"cannot write {out}: {e}")
    print(f"wrote {out} (sample {args.sample} of {motion.num_samples}, {motion.num_frames} frames)")
    return 0


# ---- shared with `graspgen generate` ----------------------------------------------------------


def _object_kwargs(motion) -> dict:
    """The object as the renderers take it: the mesh when the motion has one, else its points;
    and the support it stands on (a table, a shelf) when the motion has one."""
    if motion.object_vertices is not None and motion.object_faces is not None:
        out = {"object_vertices": motion.object_vertices, "object_faces": motion.object_faces}
    else:
        out = {"object_points": motion.object_points}
    return out | _support_kwargs(motion)


def _support_kwargs(motion) -> dict:
    """``support_vertices``/``support_faces`` of the motion, or ``{}`` without a support."""
    if motion.support_vertices is None:
        return {}
    return {"support_vertices": motion.support_vertices, "support_faces": motion.support_faces}


def _body_kwargs(sample: dict) -> dict:
    """The fitted body surface of a sample, when the motion file has one."""
    if "body_vertices" in sample:
        return {"body_vertices": sample["body_vertices"], "body_faces": sample["body_faces"]}
    return {}


def _sample_title(motion, k: int) -> str:
    scores = motion.metadata.get("scores") or []
    reports = motion.metadata.get("plausibility") or []
    parts = [f"sample {k}"]
    if k < len(scores) and "score" in scores[k]:
        parts.append(f"score {scores[k]['score']:.2f}")
    if k < len(reports) and "final_hand_distance" in reports[k]:
        parts.append(f"hand {reports[k]['final_hand_distance'] * 100:.0f} cm")
    return ", ".join(parts)


def render_strip(path, motion, k: int = 0, num_panels: int = 6, title: str | None = None) -> Path:
    """A PNG strip of ``num_panels`` frames of sample ``k`` (the fitted body when there is one)."""
    from graspgen.viz import render_motion_strip

    s = motion.sample(k)
    return render_motion_strip(
        path, s["joints"], s["markers"], **_object_kwargs(motion), num_panels=num_panels,
        title=title or _sample_title(motion, k), marker_contact=s["marker_contact"], **_body_kwargs(s),
    )  # fmt: skip


def render_video(path, motion, k: int = 0, fps: float | None = None, progress: bool = False) -> Path:
    """An MP4 or GIF (by suffix) of sample ``k`` (the fitted body when there is one)."""
    from graspgen.viz import render_motion_video

    s = motion.sample(k)
    return render_motion_video(
        path, s["joints"], s["markers"], **_object_kwargs(motion), fps=float(fps or motion.fps),
        progress=progress, marker_contact=s["marker_contact"], **_body_kwargs(s),
    )  # fmt: skip


def render_grasp_sheet(path, motion, columns: int = 4) -> Path:
    """A PNG contact sheet of all K grasps the motions end in."""
    from graspgen.viz import render_grasps

    titles = [_sample_title(motion, k) for k in range(motion.num_samples)]
    return render_grasps(
        path, motion.grasp_markers, motion.grasp_joints, motion.marker_contact, **_object_kwargs(motion),
        titles=titles, columns=max(1, min(columns, motion.num_samples)), hand=motion.metadata.get("hand", "right"),
    )  # fmt: skip
