"""``graspgen generate``: K grasping motions towards a mesh, from a start pose, with pictures.

Every input is checked before a model is loaded: first the command line and the files it names
(no heavy import: a typo is reported at once), then the mesh and the scene (the object's size,
up axis, floor and height, a start pose inside it: graspgen.pipeline.scene) and the SMPL-X folder,
then the models. Without --checkpoints the models are the shipped default (GraspPipeline.default()); nothing
on this path imports Lightning, torchmetrics or torch._dynamo (docs/benchmarks.md: start-up).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from pathlib import Path

NUM_JOINTS, NUM_MARKERS = 22, 143
# graspgen.pipeline.objects.MIN_OBJECT_POINTS (tests/cli keep the two equal), here so that the
# command-line checks import neither torch nor the pipeline
MIN_OBJECT_POINTS = 512


class GenerateError(ValueError):
    """Bad command-line input (reported as ``graspgen generate: error: ...``, exit 2)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Generate K whole-body grasping motions towards an object mesh from a start pose. Writes "
        "OUT/motion.npz (all K motions, graspgen-motion/1), OUT/motion.png (strip of sample 0), "
        "OUT/grasps.png (the K grasps) and, with --video, OUT/motion.mp4 (sample 0), and "
        "prints a summary per sample."
    )
    g = parser.add_argument_group("object")
    g.add_argument(
        "--object",
        required=True,
        metavar="MESH",
        help="object mesh (anything trimesh reads), world coordinates: metres, z-up, floor z = 0 (or see --units, "
        "--up)",
    )
    g.add_argument(
        "--units",
        choices=("m", "cm", "mm"),
        default="m",
        help="the length unit the mesh file is written in (default m); it is scaled to metres first",
    )
    g.add_argument(
        "--up",
        choices=("z", "y"),
        default="z",
        help="the mesh file's up axis (default z); y: turned z-up (x stays, y -> z, z -> -y) before --object-position",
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
        help=f"object surface samples (default 2048, what the models are trained with; at least {MIN_OBJECT_POINTS})",
    )
    g.add_argument(
        "--table",
        default="auto",
        metavar="auto|none|HEIGHT|MESH",
        help="what the object stands on: auto (found from the scene, default), none, a table top HEIGHT in metres, "
        "or a support MESH file (world coordinates)",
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

    g = parser.add_argument_group(
        "models (default: the shipped model, GraspPipeline.default(); or a bundle folder, or the three "
        "checkpoints and a regressor)"
    )
    g.add_argument(
        "--checkpoints",
        metavar="DIR",
        default=None,
        help="a pipeline bundle (GraspPipeline.save; e.g. DIR/bundle of `graspgen train-default --out DIR`) or a "
        "folder holding grasp_pose.ckpt, infilling.ckpt, liftup.ckpt (e.g. demo_train_out/checkpoints)",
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
    g.add_argument(
        "--hand",
        choices=("right", "left", "auto"),
        default="right",
        help="the grasping hand (default right); auto: the one that suits the scene",
    )
    length = g.add_mutually_exclusive_group()
    length.add_argument(
        "--num-frames",
        type=int,
        default=None,
        metavar="N",
        help="frames per motion (default: from the distance to walk)",
    )
    length.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="SECONDS",
        help="length of each motion in seconds (default: from the distance to walk)",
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
    g.add_argument("--video", action="store_true", help="also write motion.mp4 (sample 0; a few seconds more)")
    g.add_argument("--no-video", action="store_true", help=argparse.SUPPRESS)  # the default now; kept for old scripts
    g.add_argument("--no-pictures", action="store_true", help="skip motion.png and grasps.png too (only motion.npz)")


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except (GenerateError, OSError, ValueError) as e:
        # OSError: files (missing, unreadable, no SMPL-X model); ValueError: the pipeline's input
        # checks (meshes, shapes, NaNs), BundleError and MotionFileError (both ValueErrors)
        print(f"graspgen generate: error: {e}", file=sys.stderr)
        return 2


def _check_readable_file(path: str | Path, option: str, what: str) -> None:
    path = Path(path)
    if path.is_dir():
        raise GenerateError(f"{option} {path}: a folder, not a {what}")
    if not path.is_file():
        raise GenerateError(f"{option} {path}: no such {what}")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except OSError as e:
        raise GenerateError(f"{option} {path}: cannot read the {what} ({e.strerror or e})") from e


def _check_out(out: str | Path) -> None:
    """``--out`` is a folder that can be written, or can be created."""
    path = Path(out)
    if path.exists():
        if not path.is_dir():
            raise GenerateError(f"--out {out}: exists and is not a folder")
        target = path
    else:
        target = next(p for p in path.absolute().parents if p.exists())
        if not target.is_dir():
            raise GenerateError(f"--out {out}: cannot create the folder: {target} is a file, not a folder")
    if not os.access(target, os.W_OK | os.X_OK):
        raise GenerateError(f"--out {out}: cannot write there ({target} is not writable)")


def _check_args(args: argparse.Namespace) -> None:
    """The command line and the files it names, before anything heavy is imported."""
    if args.num_samples < 1:
        raise GenerateError(f"--num-samples must be >= 1, got {args.num_samples}")
    if args.oversample < 1:
        raise GenerateError(f"--oversample must be >= 1, got {args.oversample}")
    if args.num_points < MIN_OBJECT_POINTS:
        raise GenerateError(
            f"--num-points must be >= {MIN_OBJECT_POINTS} (the object encoder samples {MIN_OBJECT_POINTS} centres "
            f"from the surface points; the models are trained with 2048), got {args.num_points}"
        )
    if args.object_position is not None and not all(math.isfinite(v) for v in args.object_position):
        raise GenerateError(f"--object-position must be 3 finite numbers X Y Z (metres), got {args.object_position}")
    _check_readable_file(args.object, "--object", "mesh file")
    table_support(args.table)
    if args.num_frames is not None and args.num_frames < 3:
        raise GenerateError(f"--num-frames must be >= 3 (a start, a grasp and a frame between), got {args.num_frames}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise GenerateError(f"--duration must be a finite number of seconds > 0, got {args.duration}")
    _check_out(args.out)
    if args.start_pose is not None and (args.start_distance is not None or args.start_angle is not None):
        raise GenerateError(
            "--start-pose cannot be combined with --start-distance/--start-angle "
            "(they place the built-in standing pose)"
        )
    if args.start_distance is not None and not (math.isfinite(args.start_distance) and args.start_distance > 0):
        raise GenerateError(f"--start-distance must be a finite number > 0 (metres), got {args.start_distance}")
    if args.start_angle is not None and not math.isfinite(args.start_angle):
        raise GenerateError(f"--start-angle must be a finite number of degrees, got {args.start_angle}")
    if args.body == "smplx" and args.smplx_dir is not None and not Path(args.smplx_dir).is_dir():
        raise GenerateError(f"--smplx-dir {args.smplx_dir}: no such folder (expected <dir>/smplx/SMPLX_NEUTRAL.npz)")
    separate = {"--pose-ckpt": args.pose_ckpt, "--infill-ckpt": args.infill_ckpt, "--liftup-ckpt": args.liftup_ckpt}
    given = [k for k, v in separate.items() if v is not None]
    if args.checkpoints is not None and given:
        raise GenerateError(f"give either --checkpoints DIR or {', '.join(separate)}, not both")
    if args.checkpoints is None and given:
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
        for option, path in separate.items():
            _check_readable_file(path, option, "checkpoint file")
    elif args.checkpoints is None:
        _check_default_model()
    elif not Path(args.checkpoints).is_dir():
        raise GenerateError(
            f"--checkpoints {args.checkpoints}: no such folder (a pipeline bundle, e.g. demo_train_out/checkpoints "
            "after `graspgen demo-train --out demo_train_out`)"
        )
    if args.regressor is not None and not Path(args.regressor).exists():
        raise GenerateError(f"--regressor {args.regressor}: no such file or folder (joint_regressor.npy or its cache)")


def table_support(value: str):
    """``--table`` → the ``support`` keyword of ``GraspPipeline.generate``: ``"auto"``, ``None``
    (``none``), a table top height in metres (a float > 0), or a support mesh path (a str).

    Raises:
        GenerateError: a negative or non-finite height, or a mesh file that is missing.
    """
    if value == "auto":
        return "auto"
    if value == "none":
        return None
    try:
        height = float(value)
    except ValueError:
        _check_readable_file(value, "--table", "support mesh file (or auto, none, a height in metres)")
        return str(value)
    if not (math.isfinite(height) and height > 0):
        raise GenerateError(f"--table {value}: a table height must be a finite number of metres > 0")
    return height


def _read_support(args: argparse.Namespace, spec, obj, start):
    """The ``--table`` support, built before the models load (a mesh is read, a height checked
    against the object); the side it faces is the start's: the start pose file's pelvis, or where
    the standing start will stand."""
    import torch

    from graspgen.geometry.support import support_from_spec

    if start is not None:
        toward = torch.as_tensor(start, dtype=torch.float32).reshape(-1, start.shape[-2], 3)[0].mean(0)[:2]
    else:
        distance = 1.0 if args.start_distance is None else args.start_distance
        angle = math.radians(0.0 if args.start_angle is None else args.start_angle)
        toward = obj.centroid[:2] + distance * torch.tensor([math.cos(angle), math.sin(angle)])
    try:
        return support_from_spec(spec, obj.points, toward)
    except ValueError as e:
        raise GenerateError(f"--table {args.table}: {e}") from e


def generation_options(args: argparse.Namespace) -> dict:
    """``--table``, ``--hand``, ``--num-frames``, ``--duration`` → keyword arguments of
    :meth:`GraspPipeline.generate`."""
    return {"support": table_support(args.table), "hand": args.hand, "num_frames": args.num_frames,
            "duration": args.duration}  # fmt: skip


def _bundle_height_range(args: argparse.Namespace) -> tuple[float, float]:
    """The training grasps' object centroid heights ``(low, high)`` of the models that
    :func:`load_pipeline` will load, read from the bundle's manifest without loading it; the
    pipeline's default (``BodyReference``) when the models carry none."""
    import dataclasses
    import json

    from graspgen.metrics.plausibility import BodyReference
    from graspgen.pipeline.bundle import REGRESSOR

    default = next(f.default for f in dataclasses.fields(BodyReference) if f.name == "object_height_range")
    if args.checkpoints is None and args.pose_ckpt is None:
        folder = _default_bundle()
    elif args.checkpoints is not None and (
        (Path(args.checkpoints) / REGRESSOR).is_file() or args.regressor is None
    ):  # GraspPipeline.load reads this folder (load_pipeline)
        folder = Path(args.checkpoints)
    else:  # from_checkpoints: no reference
        return default
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
        reference = manifest.get("reference") or {}
        low, high = reference.get("object_height_range", default)
        return float(low), float(high)
    except (OSError, ValueError, TypeError, AttributeError):
        return default  # no or a broken manifest: loading the models reports it


def read_object(args: argparse.Namespace):
    """The ``--object`` mesh as a :class:`~graspgen.pipeline.GraspObject` (``--units``, ``--up``,
    ``--object-position``, ``--num-points``) and the scene checks that need no model: its size,
    its up axis, the floor and its height (:mod:`graspgen.pipeline.scene`).

    Returns:
        ``(object, notes)``: the notes are warnings to show (a size moderately outside the
        training objects', a mesh that looks y-up but was placed with --object-position).

    Raises:
        ValueError: the mesh (:func:`~graspgen.pipeline.objects.load_mesh`), or a
            :class:`~graspgen.pipeline.scene.SceneError`: a size far outside the training
            objects', an object below the floor or outside the supported heights.
    """
    import numpy as np

    from graspgen.pipeline import GraspObject
    from graspgen.pipeline.objects import UNITS, load_mesh
    from graspgen.pipeline.scene import check_below_floor, check_object_height, check_object_size, check_up_axis

    name = Path(args.object).stem
    mesh = load_mesh(args.object)
    obj = GraspObject.from_mesh(
        mesh, num_points=args.num_points, position=args.object_position, units=args.units, up=args.up, name=name
    )  # surface samples: seed 0
    notes = [n for n in [check_object_size(obj, name)] if n]
    # the hint looks at the file as written (in metres): --object-position may have lifted it
    hint = check_up_axis(np.asarray(mesh.vertices) * UNITS[args.units]) if args.up == "z" else None
    check_below_floor(obj, hint)
    if hint and args.object_position is not None:
        notes.append(f"object {name}: {hint} (else it lies on its side)")
    check_object_height(float(obj.centroid[2]), _bundle_height_range(args))
    return obj, notes


def _check_start(obj, joints, markers, how: str) -> None:
    from graspgen.pipeline.scene import start_inside_object

    inside = start_inside_object(obj, joints, markers)
    if inside:
        raise GenerateError(f"{inside} ({how})")


def _default_bundle() -> Path:
    # graspgen.models.DEFAULT_BUNDLE, found without importing graspgen.models (which imports torch)
    import importlib.util

    spec = importlib.util.find_spec("graspgen")
    return Path(spec.origin).parent / "models" / "default"


def _check_default_model() -> None:
    if not (_default_bundle() / "manifest.json").is_file():
        raise GenerateError(
            f"no models: this installation has no default model ({_default_bundle()} is missing); give "
            "--checkpoints DIR (a bundle, e.g. from `graspgen train-default --out DIR`: DIR/bundle) "
            "or --pose-ckpt, --infill-ckpt, --liftup-ckpt and --regressor"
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
    if args.checkpoints is None and args.pose_ckpt is None:
        pipe = GraspPipeline.default(map_location=device)
        if args.regressor is not None:  # replaces the bundle's
            pipe.marker_to_joints = load_regressor(args.regressor).to(device)
            pipe.info["regressor"] = str(args.regressor)
        return pipe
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
                f"(the training cache's, e.g. demo_train_out/data/motion, or the .npy)"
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
    # 1. the command line and its files: numpy at most
    _check_args(args)
    start = load_start_pose(args.start_pose, args.num_samples) if args.start_pose is not None else None
    # 2. the device, the mesh, the scene and the SMPL-X files: torch and the pipeline's code (a few seconds)
    _resolve_device(args.device)

    import torch

    from graspgen.pipeline import PlausibilityWarning

    options = generation_options(args)
    obj, notes = read_object(args)  # the object's size, up axis, floor and height: refused here
    for note in notes:
        print(f"graspgen generate: warning: {note}", file=sys.stderr)
    if start is not None:
        joints = start if start.shape[-2] == NUM_JOINTS else None
        _check_start(obj, joints, None if joints is not None else start, f"--start-pose {args.start_pose}")
    support = _read_support(args, options["support"], obj, start)  # a bad --table is refused here
    if args.body == "smplx":
        from graspgen.body.smplx_body import find_smplx_file

        find_smplx_file(args.smplx_dir)  # SMPLXModelNotFoundError (an OSError) names where it looked
    # 3. the models, only now (the shipped bundle loads in about 0.3 s)
    pipe = load_pipeline(args)
    if start is None:
        distance = 1.0 if args.start_distance is None else args.start_distance
        angle = 0.0 if args.start_angle is None else args.start_angle
        start_joints, start_markers = pipe.standing_start(obj, distance=distance, angle_deg=angle)
        _check_start(obj, start_joints, start_markers, f"the standing start {distance:g} m from its centroid")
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
            **{**options, "support": support},
        ).to("cpu")
    motion.metadata["command"] = {
        "tool": "graspgen generate",
        "object": str(args.object),
        "object_position": args.object_position,
        "units": args.units,
        "up": args.up,
        **start_info,
        **options,
        "notes": notes,
        "seed": args.seed,
    }

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = [motion.save(out / "motion.npz")]
    if not args.no_pictures:
        from graspgen.cli.render import render_grasp_sheet, render_strip, render_video

        written.append(render_strip(out / "motion.png", motion, 0))
        written.append(render_grasp_sheet(out / "grasps.png", motion))
        if args.video and not args.no_video:
            written.append(render_video(out / "motion.mp4", motion, 0))
    print(summary(motion))
    print("wrote " + ", ".join(str(p) for p in written))
    motion_file = written[0]
    print(f"look at it: graspgen view {motion_file}; take it elsewhere: graspgen export {motion_file} --format glb")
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
