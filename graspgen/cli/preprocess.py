"""``graspgen preprocess amass|grab --src DIR --smplx-dir DIR --out DIR``: build caches from the real datasets.

See ``docs/data.md`` for where to get AMASS, GRAB and the SMPL-X model files and
``docs/cache-format.md`` for what is written. The run is resumable: rerun the same command after an
interruption and it continues after the last finished source file.
"""

from __future__ import annotations

import argparse
import os
import sys

from graspgen.data.amass import (
    AMASS_PAPER_TRAIN_DATASETS,
    AMASS_PRESETS,
    AMASS_VAL_DATASETS,
    GRAB_TEST_SUBJECTS,
)
from graspgen.data.grab import (
    GRAB_MOTION_TEST_SUBJECTS,
    GRAB_MOTION_VAL_SUBJECTS,
    GRAB_TEST_OBJECTS,
    GRAB_VAL_OBJECTS,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dataset", choices=("amass", "grab"), help="which dataset --src holds")
    parser.add_argument(
        "--src",
        required=True,
        help="dataset root (AMASS: <dataset>/<subject>/*.npz; GRAB: the folder holding grab/ and tools/, "
        "or its grab/ folder as GRAB's own scripts take it)",
    )
    parser.add_argument(
        "--smplx-dir",
        default=os.environ.get("GRASPGEN_SMPLX_DIR"),
        help="SMPL-X model folder (<dir>/smplx/SMPLX_*.npz); default $GRASPGEN_SMPLX_DIR",
    )
    parser.add_argument(
        "--out",
        required=True,
        help="cache root; AMASS writes <out>/motion, GRAB <out>/grasp_motion, <out>/grasp_pose, <out>/objects",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=max(1, (os.cpu_count() or 2) - 1),
        help="worker processes (default: CPU count - 1)",
    )
    parser.add_argument("--overwrite", action="store_true", help="rebuild caches that are already finished")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-regressor", action="store_true", help="do not fit the marker-to-joint regressor")
    amass = parser.add_argument_group("AMASS")
    amass.add_argument(
        "--val-datasets",
        nargs="*",
        default=list(AMASS_VAL_DATASETS),
        help="AMASS sub-datasets of the val split (default: %(default)s)",
    )
    amass.add_argument(
        "--amass-preset", choices=AMASS_PRESETS, default="paper",
        help=f"'paper': train on {', '.join(AMASS_PAPER_TRAIN_DATASETS)} and skip the other non-val sub-datasets; "
        "'all': every non-val sub-dataset trains (default: %(default)s)",
    )  # fmt: skip
    amass.add_argument(
        "--include-grab", action="store_true",
        help="admit AMASS's copy of GRAB (excluded by default: it holds the grasp test objects); "
        f"its subjects {'/'.join(GRAB_TEST_SUBJECTS)} are never admitted",
    )  # fmt: skip
    grab = parser.add_argument_group("GRAB")
    grab.add_argument(
        "--grasp-stride", type=int, default=4, help="keep every n-th 120 fps grasp frame (default: %(default)s)"
    )
    grab.add_argument(
        "--lift-threshold",
        type=float,
        default=0.005,
        help="metres the object must rise to count as lifted (default: %(default)s)",
    )
    grab.add_argument(
        "--test-subjects",
        nargs="*",
        default=list(GRAB_MOTION_TEST_SUBJECTS),
        help="motion test subjects (default: %(default)s)",
    )
    grab.add_argument(
        "--val-subjects", nargs="*", default=list(GRAB_MOTION_VAL_SUBJECTS),
        help="motion val subjects held out of training (default: %(default)s; "
        "their clips of a test object go to train; "
        "pass the flag alone for none, then the DataModules carve val out of train)",
    )  # fmt: skip
    grab.add_argument(
        "--test-objects",
        nargs="*",
        default=list(GRAB_TEST_OBJECTS),
        help="grasp-pose test objects (default: %(default)s)",
    )
    grab.add_argument(
        "--val-objects", nargs="*", default=list(GRAB_VAL_OBJECTS), help="grasp-pose val objects (default: %(default)s)"
    )


def run(args: argparse.Namespace) -> int:
    from graspgen.body.smplx_body import SMPLXModelNotFoundError, find_smplx_file
    from graspgen.data.preprocess import preprocess_amass, preprocess_grab

    if not os.path.isdir(args.src):
        print(f"error: --src {args.src} is not a folder", file=sys.stderr)
        return 2
    try:
        find_smplx_file(args.smplx_dir, "neutral" if args.dataset == "amass" else "male")
    except SMPLXModelNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    common = {
        "workers": args.workers,
        "progress": not args.no_progress,
        "overwrite": args.overwrite,
        "fit_regressor": not args.no_regressor,
    }
    if args.dataset == "amass":
        summary = preprocess_amass(
            args.src, args.smplx_dir, args.out, val_datasets=tuple(args.val_datasets),
            preset=args.amass_preset, include_grab=args.include_grab, **common,
        )  # fmt: skip
    else:
        summary = preprocess_grab(
            args.src, args.smplx_dir, args.out, grasp_stride=args.grasp_stride, lift_threshold=args.lift_threshold,
            test_subjects=tuple(args.test_subjects), val_subjects=tuple(args.val_subjects),
            test_objects=tuple(args.test_objects), val_objects=tuple(args.val_objects), **common,
        )  # fmt: skip
    print(summary.text())
    if not summary.usable:
        print("error: nothing usable was produced", file=sys.stderr)
        return 1
    return 0
