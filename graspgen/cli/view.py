"""``graspgen view``: an interactive 3-D viewer of a motion file (or a dataset clip) in the browser.

Without ``--html`` it serves the viewer (:class:`graspgen.viz.viewer.MotionViewer`) on
``http://127.0.0.1:8080`` until Ctrl-C; with ``--html OUT.html`` it writes one self-contained file
that plays offline (:func:`graspgen.viz.viewer.write_viewer_html`) and exits. A motion file and a
clip together (``graspgen view gen/motion.npz --cache DIR --clip N``) are shown side by side.
"""

from __future__ import annotations

import argparse
import math
import sys
import zipfile
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "View a motion file written by `graspgen generate` (or GraspMotion.save), a clip of a dataset "
        "cache (`graspgen synth` / `graspgen preprocess`), or both side by side, in the browser: frame "
        "slider, play/pause, speed, sample selector and checkboxes for the surface, markers (grey → red "
        "by contact), joints, object and table. --html OUT.html writes a single file that plays offline."
    )
    parser.add_argument("motion", metavar="MOTION.npz", nargs="?", help="a graspgen motion file (graspgen-motion/1)")
    parser.add_argument(
        "--cache", metavar="DIR", help="a dataset cache root (its grasp_motion/, else motion/) or such a cache folder"
    )
    parser.add_argument("--clip", type=int, metavar="N", help="which clip of --cache (index into sequences.json)")
    parser.add_argument(
        "--sample", type=int, metavar="K", help="only this sample of MOTION.npz (default: all; the first is shown)"
    )
    parser.add_argument("--host", default="127.0.0.1", help="interface to serve on (default 127.0.0.1: this machine)")
    parser.add_argument(
        "--port", type=int, default=8080, help="port to try first; a busy one moves to the next free (default 8080)"
    )
    parser.add_argument("--html", metavar="OUT.html", help="write a self-contained viewer file instead of serving")
    parser.add_argument(
        "--offset", type=float, default=1.5, metavar="M", help="metres between motions side by side (default 1.5)"
    )


def run(args: argparse.Namespace) -> int:
    def error(message: str) -> int:
        print(f"graspgen view: error: {message}", file=sys.stderr)
        return 2

    if args.motion is None and args.cache is None:
        return error("nothing to view: give MOTION.npz, or --cache DIR --clip N, or both")
    if (args.cache is None) != (args.clip is None):
        return error("--cache DIR and --clip N go together" if args.cache else "--clip needs --cache DIR")
    if args.sample is not None and args.motion is None:
        return error("--sample picks a sample of MOTION.npz (a dataset clip has one)")
    if not 0 < args.port < 65536:
        return error(f"--port must be in 1..65535, got {args.port}")
    if not math.isfinite(args.offset):
        return error(f"--offset must be a number of metres, got {args.offset}")
    if args.html is not None and Path(args.html).suffix.lower() not in (".html", ".htm"):
        return error(f"--html {args.html}: expected a .html file name")
    try:
        motions, samples = _load(args)
    except _Refused as e:
        return error(str(e))
    if args.html is not None:
        return _write_html(args, motions, samples, error)
    return _serve(args, motions, samples, error)


class _Refused(Exception):
    """An input the tool refuses, with the one-line reason."""


def _load(args: argparse.Namespace) -> tuple[list, list]:
    from graspgen.pipeline import GraspMotion, MotionFileError
    from graspgen.viz.viewer import clip_motion

    motions, samples = [], []
    if args.motion is not None:
        path = Path(args.motion)
        if path.is_file() and not zipfile.is_zipfile(path):
            raise _Refused(f"{path}: not an .npz motion file (write one with `graspgen generate` or GraspMotion.save)")
        try:
            motion = GraspMotion.load(path)
        except (FileNotFoundError, MotionFileError) as e:
            raise _Refused(str(e)) from e
        if args.sample is not None and not 0 <= args.sample < motion.num_samples:
            raise _Refused(
                f"--sample {args.sample} out of range: {path} holds {motion.num_samples} samples "
                f"(0..{motion.num_samples - 1})"
            )
        motions.append(motion)
        samples.append(None if args.sample is None else [args.sample])
    if args.cache is not None:
        try:
            motions.append(clip_motion(args.cache, args.clip))
        except ValueError as e:  # a bad folder or clip, or a malformed cache (CacheFormatError)
            raise _Refused(f"--cache {args.cache} --clip {args.clip}: {e}") from e
        samples.append(None)
    return motions, samples


def _write_html(args, motions, samples, error) -> int:
    from graspgen.viz.viewer import write_viewer_html

    try:
        path = write_viewer_html(args.html, motions, samples=samples, offset=args.offset)
    except OSError as e:
        return error(f"cannot write {args.html}: {e}")
    size = path.stat().st_size / 1e6
    frames = max(m.num_frames for m in motions)
    print(f"wrote {path} ({size:.1f} MB, {frames} frames; open it in a browser, no server needed)")
    return 0


def _serve(args, motions, samples, error) -> int:
    from graspgen.viz.viewer import MotionViewer

    try:
        viewer = MotionViewer(motions, samples=samples, offset=args.offset, host=args.host, port=args.port)
    except OSError as e:
        return error(f"cannot serve on {args.host}:{args.port}: {e}")
    print("press Ctrl-C to stop", flush=True)
    try:
        viewer.wait()
    except KeyboardInterrupt:
        print()
    finally:
        viewer.stop()
    return 0
