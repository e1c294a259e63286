"""``graspgen fit-body INPUT --smplx-dir DIR --out OUT [--meshes]``: bodies for generated markers.

INPUT is a ``motion.npz`` (``graspgen generate``'s output, :class:`~graspgen.pipeline.motion.GraspMotion`)
or a ``.npy`` of markers ``(T, 143, 3)`` / ``(K, T, 143, 3)``. With SMPL-X files (``--smplx-dir`` or
``$GRASPGEN_SMPLX_DIR``) every sample is fitted with :func:`graspgen.fitting.fit_smplx` and written
as ``OUT/sample_<k>.npz`` in the AMASS SMPL-X layout; ``--meshes`` adds ``OUT/sample_<k>/frame_<t>.ply``
(body), ``object.ply`` and ``grasp.glb`` (the last frame with the object). For a motion file with
an object mesh, the predicted marker contacts and the object's grid SDF enter the fit at the last
frame. Without SMPL-X files the procedural body is fitted (:func:`graspgen.fitting.fit_procedural`):
``OUT/sample_<k>_procedural.npz`` and its meshes. ``OUT/fit.json`` reports the marker errors.
docs/bodies.md has the details.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

PROG = "graspgen fit-body"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "input", help="motion.npz (graspgen generate) or a .npy of markers (T, 143, 3) / (K, T, 143, 3)"
    )
    parser.add_argument(
        "--smplx-dir",
        default=os.environ.get("GRASPGEN_SMPLX_DIR"),
        help="SMPL-X model folder (<dir>/smplx/SMPLX_*.npz); default $GRASPGEN_SMPLX_DIR; "
        "without it the procedural body is fitted",
    )
    parser.add_argument(
        "--gender", default="neutral", choices=("neutral", "male", "female"), help="SMPL-X model (default: %(default)s)"
    )
    parser.add_argument(
        "--fps", type=float, default=None, help="frame rate written to the files (default: the motion file's, else 30)"
    )
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument(
        "--meshes", action="store_true", help="also write per-frame .ply meshes and a .glb of the grasp frame"
    )
    parser.add_argument("--samples", type=int, nargs="*", default=None, help="which samples k to fit (default: all)")
    parser.add_argument("--no-contact", action="store_true", help="ignore the motion file's object and contacts")
    parser.add_argument("--quiet", action="store_true", help="no per-sample progress lines")


def _error(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


def _read_input(path: Path):
    """``markers (K, T, 143, 3)``, contact ``(K, 143)`` or None, object (vertices, faces) or None, fps or None."""
    import numpy as np

    if path.suffix == ".npy":
        try:
            markers = np.load(path, allow_pickle=False)
        except ValueError as e:
            raise ValueError(f"{path}: refusing to read pickled data ({e})") from e
        return markers, None, None, None
    if path.suffix == ".npz":
        from graspgen.pipeline.motion import GraspMotion

        motion = GraspMotion.load(path)
        obj = None
        if motion.object_vertices is not None and motion.object_faces is not None:
            obj = (motion.object_vertices.numpy(), motion.object_faces.numpy())
        return motion.markers.numpy(), motion.marker_contact.numpy(), obj, motion.fps
    raise ValueError(f"{path}: expected a motion file (.npz) or a marker array (.npy)")


def run(args: argparse.Namespace) -> int:
    import numpy as np
    import torch

    from graspgen._files import atomic_write_npz
    from graspgen.body.smplx_body import SMPLXModelNotFoundError, find_smplx_file
    from graspgen.export import (
        save_amass_npz,
        write_frame_meshes,
        write_scene_glb,
    )
    from graspgen.fitting import MarkerInputError, check_markers, fit_procedural, fit_smplx

    path = Path(args.input)
    if not path.is_file():
        return _error(f"{path}: no such file")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return _error(f"--out {out} exists and is not a folder")
    try:
        markers, contact, obj, file_fps = _read_input(path)
        markers, _ = check_markers(markers, name=str(path))
    except (ValueError, MarkerInputError) as e:
        return _error(str(e))
    fps = float(args.fps or file_fps or 30.0)
    k_total = markers.shape[0]
    samples = list(range(k_total)) if args.samples is None else args.samples
    bad = [k for k in samples if not 0 <= k < k_total]
    if bad:
        return _error(f"--samples {bad} out of range: {path} has {k_total} samples")
    use_smplx = bool(args.smplx_dir)
    if use_smplx:
        try:
            find_smplx_file(args.smplx_dir, args.gender)
        except SMPLXModelNotFoundError as e:
            return _error(str(e))
    object_sdf = None
    if obj is not None and not args.no_contact and use_smplx:
        from graspgen.geometry.grid_sdf import GridSDF

        object_sdf = GridSDF.from_mesh(obj)
    out.mkdir(parents=True, exist_ok=True)
    report = {"input": str(path), "body": "smplx" if use_smplx else "procedural", "fps": fps, "samples": {}}
    for k in samples:
        if use_smplx:
            c = None if (contact is None or object_sdf is None) else torch.as_tensor(contact[k])
            fit = fit_smplx(markers[k], args.smplx_dir, gender=args.gender, contact=c, object_sdf=object_sdf, fps=fps)
            written = [save_amass_npz(out / f"sample_{k}.npz", fit, 0, fps=fps)]
        else:
            fit = fit_procedural(markers[k], fps=fps)
            arrays = {
                "angles": fit.angles[0].numpy(),
                "transl": fit.transl[0].numpy(),
                "betas": fit.betas[0].numpy(),
                "mocap_frame_rate": np.asarray(fps),
                "surface_model_type": np.asarray("graspgen-procedural"),
            }
            written = [atomic_write_npz(out / f"sample_{k}_procedural.npz", arrays)]
        if args.meshes or not use_smplx:
            verts = fit.vertices(0)
            folder = out / f"sample_{k}"
            ov, of = obj if obj is not None else (None, None)
            written += write_frame_meshes(folder, verts, fit.faces, ov, of)
            written.append(write_scene_glb(folder / "grasp.glb", verts[-1], fit.faces, ov, of))
        err, worst = fit.marker_error[0], fit.max_marker_error[0]
        report["samples"][str(k)] = {
            "mean_marker_error_m": float(err.mean()),
            "max_marker_error_m": float(worst.max()),
            "seconds": fit.info["samples"][0]["seconds"],
            "files": [str(p) for p in written[:3]] + ([f"... {len(written) - 3} more"] if len(written) > 3 else []),
        }
        if not args.quiet:
            print(
                f"sample {k}: mean marker error {float(err.mean()) * 100:.2f} cm, "
                f"worst {float(worst.max()) * 100:.2f} cm -> {written[0]}"
            )
    (out / "fit.json").write_text(json.dumps(report, indent=2))
    return 0
