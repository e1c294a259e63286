"""``graspgen generate``: K grasping motions towards a mesh, from a start pose, with pictures."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

NUM_JOINTS, NUM_MARKERS = 22, 143


class GenerateError(ValueError):
    """Bad command-line input (reported as ``graspgen generate: error: ...``, exit 2)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Generate K whole-body grasping motions towards an object mesh from a start pose. Writes "
        "OUT/motion.npz (all K motions, graspgen-motion/1), OUT/motion.png (strip of sample 0), "
        "OUT/grasps.png (the K grasps) and OUT/motion.mp4 (sample 0; --no-video skips it), and "
        "prints a summary per sample."
    )
    g = parser.add_argument_group("object")
    g.add_argument(
        "--object",
        required=True,
        metavar="MESH",
        help="object mesh (anything trimesh reads), world coordinates: metres, z-up, floor z = 0",
    )
    g.add_argument(
        "--object-position",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        default=None,
        help="move the mesh so that the bottom centre of its bounding box is at X Y Z (e.g. 0 0 0.8: on a 0.8 m table)",
    )
    g.add_argument(
        "--num-points",
        type=int,
        default=2048,
        help="object surface samples (default 2048, what the models are trained with)",
    )

    g = parser.add_argument_group("start pose (a file, or a built-in standing pose)")
    g.add_argument(
        "--start-pose",
        metavar="FILE.npy",
        default=None,
        help="(22, 3) joints or (143, 3) markers, world (a plain .npy, no pickles)",
    )
    g.add_argument(
        "--start-distance",
        type=float,
        default=None,
        metavar="D",
        help="standing pose D m from the object centroid (default 1.0)",
    )
    g.add_argument(
        "--start-angle",
        type=float,
        default=None,
        metavar="DEG",
        help="... at DEG degrees counter-clockwise from +x (default 0)",
    )

    g = parser.add_argument_group("models (a bundle folder, or the three checkpoints and a regressor)")
    g.add_argument(
        "--checkpoints",
        metavar="DIR",
        default=None,
        help="a pipeline bundle (GraspPipeline.save) or a folder holding grasp_pose.ckpt, infilling.ckpt, "
        "liftup.ckpt (e.g. demo_out/checkpoints)",
    )
    g.add_argument("--pose-ckpt", default=None, help="GraspPoseVAE checkpoint")
    g.add_argument("--infill-ckpt", default=None, help="TemporalInfilling checkpoint")
    g.add_argument("--liftup-ckpt", default=None, help="LiftUp checkpoint")
    g.add_argument(
        "--regressor",
        default=None,
        help="joint_regressor.npy or a cache folder holding it (needed unless --checkpoints DIR holds one)",
    )

    g = parser.add_argument_group("generation")
    g.add_argument("--num-samples", "-k", type=int, default=4, metavar="K", help="motions to generate (default 4)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument(
        "--placement",
        choices=("facing", "sampled"),
        default="facing",
        help="facing: each grasp turned to the side of the object that faces the start (default); sampled: as sampled",
    )
    g.add_argument(
        "--oversample",
        type=int,
        default=4,
        metavar="N",
        help="grasps drawn per kept grasp; the best K are kept (default 4)",
    )
    g.add_argument("--device", default="cpu", help="cpu, cuda, cuda:1, ...")
    g.add_argument(
        "--body",
        choices=("procedural", "smplx", "markers"),
        default="procedural",
        help="what the motion is made of (docs/pipeline.md): one procedural body with planted feet and grasps "
        "refined on it (default); the same with SMPL-X fitted to it (--smplx-dir); or the paper's marker-only "
        "path (LiftUp's markers, no body)",
    )
    g.add_argument(
        "--smplx-dir",
        default=None,
        metavar="DIR",
        help="SMPL-X model folder for --body smplx (default $GRASPGEN_SMPLX_DIR)",
    )

    g = parser.add_argument_group("output")
    g.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    g.add_argument("--no-video", action="store_true", help="skip motion.mp4")
    g.add_argument("--no-pictures", action="store_true", help="skip motion.png and grasps.png too (only motion.npz)")


def run(args: argparse.Namespace) -> int:
    from graspgen.pipeline import BundleError, MotionFileError

    try:
        return _run(args)
    except (GenerateError, FileNotFoundError, BundleError, MotionFileError) as e:
        print(f"graspgen generate: error: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # the pipeline's input checks (shapes, NaNs, meshes, checkpoints of the wrong stage)
        print(f"graspgen generate: error: {e}", file=sys.stderr)
        return 2


def _check_args(args: argparse.Namespace) -> None:
    if args.num_samples < 1:
        raise GenerateError(f"--num-samples must be >= 1, got {args.num_samples}")
    if args.oversample < 1:
        raise GenerateError(f"--oversample must be >= 1, got {args.oversample}")
    if args.num_points < 1:
        raise GenerateError(f"--num-points must be >= 1, got {args.num_points}")
    if not Path(args.object).is_file():
        raise GenerateError(f"--object {args.object}: no such mesh file")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise GenerateError(f"--out {args.out}: exists and is not a folder")
    if args.start_pose is not None and (args.start_distance is not None or args.start_angle is not None):
        raise GenerateError(
            "--start-pose cannot be combined with --start-distance/--start-angle "
            "(they place the built-in standing pose)"
        )
    if args.start_distance is not None and args.start_distance <= 0:
        raise GenerateError(f"--start-distance must be > 0 metres, got {args.start_distance}")
    separate = {"--pose-ckpt": args.pose_ckpt, "--infill-ckpt": args.infill_ckpt, "--liftup-ckpt": args.liftup_ckpt}
    given = [k for k, v in separate.items() if v is not None]
    if args.checkpoints is not None and given:
        raise GenerateError(f"give either --checkpoints DIR or {', '.join(separate)}, not both")
    if args.checkpoints is None:
        if not given:
            raise GenerateError(
                "no models: give --checkpoints DIR (a bundle, e.g. demo_out/checkpoints) "
                "or --pose-ckpt, --infill-ckpt, --liftup-ckpt and --regressor"
            )
        missing = [k for k, v in separate.items() if v is None]
        if missing:
            raise GenerateError(
                f"missing {', '.join(missing)} (the three stage checkpoints go together, with --regressor)"
            )
        if args.regressor is None:
            raise GenerateError(
                "--pose-ckpt/--infill-ckpt/--liftup-ckpt need --regressor "
                "(joint_regressor.npy or a cache folder holding it)"
            )


def load_start_pose(path: str | Path, num_samples: int = 1):
    """A start-pose ``.npy`` → float32 array ``(22, 3)`` / ``(143, 3)`` (or with a leading batch
    of 1 or ``num_samples``); never unpickles.

    Raises:
        GenerateError: missing file, pickled or non-numeric contents, a wrong shape, NaN/inf.
    """
    import numpy as np

    path = Path(path)
    if not path.is_file():
        raise GenerateError(f"--start-pose {path}: no such file")
    try:
        data = np.load(path, allow_pickle=False)
    except ValueError as e:  # object arrays need pickle
        raise GenerateError(
            f"--start-pose {path}: refusing to read pickled data ({e}); save a plain numeric array with np.save"
        ) from e
    except Exception as e:
        raise GenerateError(f"--start-pose {path}: not a readable .npy file ({type(e).__name__}: {e})") from e
    if not isinstance(data, np.ndarray):  # an .npz archive
        data.close()
        raise GenerateError(
            f"--start-pose {path}: an .npz archive; give one .npy array of (22, 3) joints or (143, 3) markers"
        )
    if not (np.issubdtype(data.dtype, np.floating) or np.issubdtype(data.dtype, np.integer)):
        raise GenerateError(f"--start-pose {path}: dtype {data.dtype} is not numeric")
    shape = data.shape
    core_ok = data.ndim in (2, 3) and shape[-2:] in ((NUM_JOINTS, 3), (NUM_MARKERS, 3))
    batch_ok = data.ndim == 2 or shape[0] in (1, num_samples)
    if not (core_ok and batch_ok):
        raise GenerateError(
            f"--start-pose {path}: shape {shape}; expected joints ({NUM_JOINTS}, 3) or markers ({NUM_MARKERS}, 3) "
            f"(world, metres, z-up), optionally with a leading batch of 1 or K = {num_samples}"
        )
    data = data.astype(np.float32)
    if not np.isfinite(data).all():
        raise GenerateError(f"--start-pose {path}: contains NaN or inf")
    return data


def load_pipeline(args: argparse.Namespace):
    """The pipeline named by ``--checkpoints`` or ``--pose-ckpt/--infill-ckpt/--liftup-ckpt`` + ``--regressor``."""
    from graspgen.pipeline import GraspPipeline, load_regressor
    from graspgen.pipeline.bundle import REGRESSOR, STAGE_FILES

    device = args.device
    if args.checkpoints is None:
        return GraspPipeline.from_checkpoints(
            args.pose_ckpt, args.infill_ckpt, args.liftup_ckpt, args.regressor, map_location=device
        )
    d = Path(args.checkpoints)
    if not d.is_dir():
        raise GenerateError(f"--checkpoints {d}: no such folder")
    if (d / REGRESSOR).is_file() or args.regressor is None:
        if not (d / REGRESSOR).is_file() and all((d / n).is_file() for n in STAGE_FILES.values()):
            raise GenerateError(
                f"--checkpoints {d} has the three checkpoints but no {REGRESSOR}: pass --regressor "
                f"(the training cache's, e.g. demo_out/data/motion, or the .npy)"
            )
        pipe = GraspPipeline.load(d, map_location=device)
        if args.regressor is not None:  # replaces the bundle's
            pipe.marker_to_joints = load_regressor(args.regressor).to(device)
            pipe.info["regressor"] = str(args.regressor)
        return pipe
    return GraspPipeline.from_checkpoints(*(d / n for n in STAGE_FILES.values()), args.regressor, map_location=device)


def _resolve_device(name: str):
    import torch

    try:
        device = torch.device(name)
    except (RuntimeError, ValueError) as e:
        raise GenerateError(f"--device {name!r}: {e}") from e
    if device.type == "cuda" and not torch.cuda.is_available():
        raise GenerateError(f"--device {name}: CUDA is not available on this machine")
    return device


def _run(args: argparse.Namespace) -> int:
    _check_args(args)
    start = load_start_pose(args.start_pose, args.num_samples) if args.start_pose is not None else None
    _resolve_device(args.device)

    import torch

    from graspgen.pipeline import GraspObject, PlausibilityWarning

    obj = GraspObject.from_mesh(
        args.object, num_points=args.num_points, position=args.object_position
    )  # surface samples: seed 0
    pipe = load_pipeline(args)
    if start is None:
        distance = 1.0 if args.start_distance is None else args.start_distance
        angle = 0.0 if args.start_angle is None else args.start_angle
        start_joints, start_markers = pipe.standing_start(obj, distance=distance, angle_deg=angle)
        start_pose = start_markers  # the markers give the pipeline an exact first frame
        start_info = {"standing_start": {"distance": distance, "angle_deg": angle}}
    else:
        start_pose = start
        start_info = {"start_pose": str(args.start_pose)}

    generator = torch.Generator().manual_seed(args.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlausibilityWarning)  # reported in the summary instead
        motion = pipe.generate(
            obj,
            start_pose,
            args.num_samples,
            placement=args.placement,
            oversample=args.oversample,
            generator=generator,
            warn=False,
            body=args.body,
            model_dir=args.smplx_dir,
        ).to("cpu")
    motion.metadata["command"] = {
        "tool": "graspgen generate",
        "object": str(args.object),
        "object_position": args.object_position,
        **start_info,
        "seed": args.seed,
    }

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = [motion.save(out / "motion.npz")]
    if not args.no_pictures:
        from graspgen.cli.render import render_grasp_sheet, render_strip, render_video

        written.append(render_strip(out / "motion.png", motion, 0))
        written.append(render_grasp_sheet(out / "grasps.png", motion))
        if not args.no_video:
            written.append(render_video(out / "motion.mp4", motion, 0))
    print(summary(motion))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def summary(motion) -> str:
    """A few lines per sample: ranking score, final hand–object distance, failed checks."""
    meta = motion.metadata
    settings = meta.get("settings", {})
    lines = [
        f"{motion.num_samples} motions of {motion.num_frames} frames ({motion.fps:g} fps) "
        f"towards {meta.get('object', 'the object')}, "
        f"placement {settings.get('placement', '?')}, "
        f"best {motion.num_samples} of {motion.num_samples * settings.get('oversample', 1)} grasps"
    ]
    for note in meta.get("warnings", []):
        lines.append(f"  scene warning: {note}")
    scores, reports = meta.get("scores", []), meta.get("plausibility", [])
    for k in range(motion.num_samples):
        score = scores[k].get("score", float("nan")) if k < len(scores) else float("nan")
        report = reports[k] if k < len(reports) else {}
        hand = report.get("final_hand_distance", float("nan"))
        failed = report.get("failed", [])
        checks = "all plausibility checks pass" if not failed else "fails: " + ", ".join(failed)
        lines.append(f"  sample {k}: score {score:.3f}, final hand–object distance {hand * 100:.1f} cm, {checks}")
    return "\n".join(lines)
