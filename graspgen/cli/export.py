"""``graspgen export MOTION.npz --format glb|bvh|npz-amass --out OUT``: a motion for other programs.

* ``glb``: glTF 2.0 with the body animated at the motion's fps (the procedural body as a skinned
  mesh, a fitted SMPL-X surface as morph targets), the object and the table; y-up, metres
  (Blender, three.js, Unity, Unreal, game engines).
* ``bvh``: the 22-joint skeleton with its offsets and per-frame rotations (Blender,
  MotionBuilder); y-up by default (``--up``), metres unless ``--scale`` says otherwise.
* ``npz-amass``: SMPL-X parameters in AMASS's layout (the SMPL-X Blender add-on, AMASS tools);
  from a motion generated with ``--body smplx``, or fitted here with ``--smplx-dir``.

docs/bodies.md ("Animation files") states each format's axes and units.
"""

from __future__ import annotations

import argparse
import os
import sys
import zipfile
from pathlib import Path

PROG = "graspgen export"
FORMATS = {"glb": ".glb", "bvh": ".bvh", "npz-amass": ".npz"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Write one sample (or all) of a motion file as an animation other programs open: "
        "glb (glTF 2.0: Blender, three.js, game engines), bvh (Blender, MotionBuilder) or "
        "npz-amass (SMPL-X parameters in AMASS's layout)."
    )
    parser.add_argument("motion", metavar="MOTION.npz", help="a graspgen motion file (graspgen generate)")
    parser.add_argument("--format", required=True, choices=tuple(FORMATS), help="the file format")
    parser.add_argument(
        "--out",
        required=True,
        metavar="OUT",
        help="output file (.glb / .bvh / .npz by --format); with --sample all, OUT_sample<k>.<suffix> per sample",
    )
    parser.add_argument("--sample", default="0", metavar="K|all", help="which sample of the file (default 0), or all")
    parser.add_argument("--no-object", action="store_true", help="glb: leave the object out")
    parser.add_argument("--no-table", action="store_true", help="glb: leave the table (the support) out")
    parser.add_argument(
        "--up", choices=("y", "z"), default="y", help="bvh: the up axis (default y, what BVH readers expect)"
    )
    parser.add_argument(
        "--scale", type=float, default=1.0, help="bvh: length unit per metre (default 1 = metres; 100 = centimetres)"
    )
    parser.add_argument(
        "--smplx-dir",
        default=os.environ.get("GRASPGEN_SMPLX_DIR"),
        help="SMPL-X model folder (<dir>/smplx/SMPLX_*.npz; default $GRASPGEN_SMPLX_DIR): npz-amass of a "
        "motion without SMPL-X parameters fits SMPL-X with it; bvh of an SMPL-X motion takes its skeleton from it",
    )


def _error(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


def _samples(spec: str, motion, path: Path) -> list[int]:
    if spec == "all":
        return list(range(motion.num_samples))
    try:
        k = int(spec)
    except ValueError:
        raise ValueError(f"--sample {spec!r}: expected a sample number or 'all'") from None
    if not 0 <= k < motion.num_samples:
        raise ValueError(
            f"--sample {k} out of range: {path} holds {motion.num_samples} samples (0..{motion.num_samples - 1})"
        )
    return [k]


def _targets(out: Path, samples: list[int], every: bool) -> list[Path]:
    if not every:
        return [out]
    return [out.with_name(f"{out.stem}_sample{k}{out.suffix}") for k in samples]


def write_amass(path: Path, motion, k: int, smplx_dir: str | None) -> Path:
    """Sample ``k`` as an AMASS-layout SMPL-X ``.npz``: its own SMPL-X parameters, else a fit."""
    from graspgen.export import amass_arrays_from_params, save_amass_npz
    from graspgen.fitting import fit_smplx

    if motion.body_model == "smplx" and motion.body_params:
        from graspgen._files import atomic_write_npz

        params = {name: value[k] for name, value in motion.body_params.items()}
        return atomic_write_npz(path, amass_arrays_from_params(params, "neutral", motion.fps))
    if not smplx_dir:
        raise ValueError(
            f"npz-amass needs SMPL-X parameters: this motion's body is {motion.body_model or 'markers only'!r}; "
            "give --smplx-dir DIR (or $GRASPGEN_SMPLX_DIR) to fit SMPL-X to its markers, "
            "or generate with --body smplx"
        )
    fit = fit_smplx(motion.markers[k].detach().cpu(), smplx_dir, fps=motion.fps)
    return save_amass_npz(path, fit, 0, fps=motion.fps)


def smplx_rest_joints(motion, k: int, smplx_dir: str | None):
    """``(22, 3)`` the rest-pose joints of sample ``k``'s SMPL-X shape (what its BVH skeleton needs)."""
    if not smplx_dir:
        raise ValueError(
            "a BVH of an SMPL-X motion needs the rest skeleton of its shape: give --smplx-dir DIR "
            "(or $GRASPGEN_SMPLX_DIR), the model folder it was fitted with"
        )
    import torch

    from graspgen.body.smplx_body import SMPLXBody

    betas = motion.body_params["betas"][k].detach().cpu().float()[None]
    with torch.no_grad():
        body = SMPLXBody(smplx_dir, use_pca=False, flat_hand_mean=True, num_betas=betas.shape[-1])
        return body(torch.zeros(1, 3), torch.zeros(1, 63), betas=betas).joints[0, :22]


def run(args: argparse.Namespace) -> int:
    from graspgen.pipeline import GraspMotion, MotionFileError

    path, out = Path(args.motion), Path(args.out)
    suffix = FORMATS[args.format]
    if out.suffix.lower() != suffix:
        return _error(f"--out {out}: a {args.format} file ends in {suffix}")
    if not path.is_file():
        return _error(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        return _error(f"{path}: not an .npz motion file (write one with `graspgen generate` or GraspMotion.save)")
    if args.scale <= 0:
        return _error(f"--scale must be > 0, got {args.scale}")
    if args.format in ("npz-amass", "bvh") and args.smplx_dir:
        from graspgen.body.smplx_body import SMPLXModelNotFoundError, find_smplx_file

        try:
            find_smplx_file(args.smplx_dir, "neutral")
        except SMPLXModelNotFoundError as e:
            return _error(str(e))
    try:
        motion = GraspMotion.load(path)
        samples = _samples(args.sample, motion, path)
    except (MotionFileError, ValueError) as e:
        return _error(str(e))
    out.parent.mkdir(parents=True, exist_ok=True)
    for k, target in zip(samples, _targets(out, samples, args.sample == "all"), strict=True):
        try:
            if args.format == "glb":
                from graspgen.export import write_motion_glb

                written = write_motion_glb(
                    target, motion, k, include_object=not args.no_object, include_support=not args.no_table
                )
            elif args.format == "bvh":
                from graspgen.export import write_bvh

                rest = smplx_rest_joints(motion, k, args.smplx_dir) if motion.body_model == "smplx" else None
                written = write_bvh(target, motion, k, up=args.up, scale=args.scale, rest_joints=rest)
            else:
                written = write_amass(target, motion, k, args.smplx_dir)
        except ValueError as e:
            return _error(f"{path}, sample {k}: {e}")
        except OSError as e:
            return _error(f"cannot write {target}: {e}")
        size = written.stat().st_size
        print(f"wrote {written} ({args.format}, sample {k} of {motion.num_samples}, {motion.num_frames} frames, "
              f"{size / 1e6:.2f} MB)")  # fmt: skip
    return 0
