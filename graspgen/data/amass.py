"""AMASS reader: both file variants, resampled to 30 fps, as SMPL-X parameters.

AMASS ships one ``.npz`` per sequence in two variants (docs/conventions.md#dataset-formats):

* SMPL+H ("G"): ``poses (T, 156)`` (root 0:3, body 3:66, left hand 66:111, right hand 111:156),
  ``trans (T, 3)``, ``betas (16,)``, ``gender``, ``mocap_framerate``;
* SMPL-X ("N"): ``root_orient (T, 3)``, ``pose_body (T, 63)``, ``pose_hand (T, 90)``,
  ``pose_jaw (T, 3)``, ``pose_eye (T, 6)``, ``trans (T, 3)``, ``betas``, ``gender``,
  ``mocap_frame_rate`` (and ``poses (T, 165)``, used when the split keys are absent).

Both become :class:`SMPLXParams` for an SMPL-X body built with ``use_pca=False,
flat_hand_mean=True`` (AMASS hand poses are relative to a flat hand). Shapes: SMPL-X files carry
16 betas fitted in SMPL-X's own shape space and all of them are kept (the body uses as many as
its model file has); SMPL+H files keep their first 10 (as SAGA does), read in SMPL-X's shape
space, an approximation. SMPL+H gets zero jaw/eyes. Files with a ``v_template (10475, 3)`` and no
``betas`` (MoSh++ without shape fitting) keep that template. Which body model a file was fitted
with is kept in :attr:`SMPLXParams.body_model` (``surface_model_type``, or ``"smplh"`` for the
SMPL+H variant). Files without motion (``shape.npz``) give ``None``. AMASS files hold no pickled
objects, so they are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

__all__ = [
    "SourceFileError",
    "SMPLXParams",
    "read_amass",
    "resample_indices",
    "resample_params",
    "pose_markers",
    "normalise_gender",
    "AMASS_VAL_DATASETS",
    "AMASS_PAPER_TRAIN_DATASETS",
    "AMASS_PRESETS",
    "AMASS_SUB_DATASETS",
    "GRAB_TEST_SUBJECTS",
    "amass_split",
    "amass_split_reason",
]

AMASS_VAL_DATASETS = ("HUMAN4D", "KIT")
# The paper's pretraining subset (docs/conventions.md#splits): these train, AMASS_VAL_DATASETS validate.
AMASS_PAPER_TRAIN_DATASETS = ("HumanEva", "ACCAD", "CMU", "DanceDB", "Eyes_Japan_Dataset")
# "paper": only the paper's sub-datasets; "all": every sub-dataset (the val ones validate).
AMASS_PRESETS = ("paper", "all")
# AMASS's sub-dataset folders (as its archives unpack), used to find the sub-dataset among a path's folders.
AMASS_SUB_DATASETS = (
    "ACCAD", "BMLhandball", "BMLmovi", "BMLrub", "BioMotionLab_NTroje", "CMU", "CNRS", "DanceDB", "DFaust", "DFaust_67",
    "EKUT", "Eyes_Japan_Dataset", "GRAB", "HDM05", "MPI_HDM05", "HUMAN4D", "HumanEva", "KIT", "MoSh", "MPI_mosh",
    "PosePrior", "MPI_Limits", "SFU", "SOMA", "SSM", "SSM_synced", "TCDHands", "TCD_handMocap", "TotalCapture",
    "Transitions", "Transitions_mocap", "WEIZMANN",
)  # fmt: skip
GRAB_TEST_SUBJECTS = ("s9", "s10")
NUM_BETAS = 10  # betas kept of SMPL+H files (and the least any file gives)
SMPLX_NUM_VERTICES = 10475
TARGET_FPS = 30.0
STRIDE_TOLERANCE = 1e-4  # source/target frame-rate ratios this close to an integer are strides


class SourceFileError(ValueError):
    """A source file (AMASS, GRAB, mesh) is broken; names the file and the offending key."""

    def __init__(self, path: str | os.PathLike, key: str | None, message: str) -> None:
        self.path, self.key, self.reason = str(path), key, message
        where = f"key {key!r}: " if key else ""
        super().__init__(f"{path}: {where}{message}")


@dataclass
class SMPLXParams:
    """Per-frame SMPL-X parameters of one sequence.

    Attributes:
        global_orient: ``(T, 3)`` axis-angle; body_pose ``(T, 63)``; left/right_hand_pose
            ``(T, 45)`` axis-angle or ``(T, C)`` PCA coefficients; jaw/leye/reye_pose ``(T, 3)``;
            transl ``(T, 3)``; expression ``(T, 10)`` or ``None``.
        betas: ``(B,)``, ``B`` ≥ 10 (AMASS SMPL-X files: 16).
        gender: ``"male"``, ``"female"`` or ``"neutral"``.
        fps: frame rate of the arrays.
        expression: ``(T, 10)`` or ``None``.
        v_template: ``(10475, 3)`` the subject's template when the file gives one instead of
            betas (then ``betas`` are zeros), else ``None``.
        body_model: the body model the file was fitted with (``"smplx"``, ``"smplh"``).
    """

    global_orient: np.ndarray
    body_pose: np.ndarray
    left_hand_pose: np.ndarray
    right_hand_pose: np.ndarray
    jaw_pose: np.ndarray
    leye_pose: np.ndarray
    reye_pose: np.ndarray
    transl: np.ndarray
    betas: np.ndarray
    gender: str
    fps: float
    expression: np.ndarray | None = None
    v_template: np.ndarray | None = None
    body_model: str = "smplx"

    _PER_SEQUENCE = ("betas", "gender", "fps", "v_template", "body_model")
    # Axis-angle fields are interpolated on the rotation manifold, the rest linearly.
    _ROTATIONS = ("global_orient", "body_pose", "jaw_pose", "leye_pose", "reye_pose")

    @property
    def num_frames(self) -> int:
        return int(self.transl.shape[0])

    def per_frame_fields(self) -> list[str]:
        return [f.name for f in fields(self) if f.name not in self._PER_SEQUENCE and getattr(self, f.name) is not None]


def normalise_gender(value, path, key: str = "gender") -> str:
    """``"male"``/``"female"``/``"neutral"`` from a str, bytes or 0-d array; else :class:`SourceFileError`."""
    if isinstance(value, np.ndarray):
        value = value.item() if value.size == 1 else value
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    gender = str(value).strip().lower()
    if gender not in ("male", "female", "neutral"):
        raise SourceFileError(path, key, f"unknown gender {gender!r} (expected male, female or neutral)")
    return gender


def _get(data, key: str, path) -> np.ndarray:
    """``data[key]`` of an ``np.load`` result opened with ``allow_pickle=False``."""
    if key not in data:
        raise SourceFileError(path, key, "missing")
    try:
        return np.asarray(data[key])
    except ValueError as e:  # an object array: its pickle is never loaded
        raise SourceFileError(path, key, f"holds pickled objects, refused ({e})") from None


def _array(data, key: str, path, shape: tuple, dtype=np.float64) -> np.ndarray:
    """``data[key]`` checked against ``shape`` (``None`` = any size) and for NaN/inf."""
    arr = _get(data, key, path)
    if arr.dtype.kind not in "fiu":
        raise SourceFileError(path, key, f"expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        want = "(" + ", ".join("T" if s is None else str(s) for s in shape) + ")"
        raise SourceFileError(path, key, f"expected shape {want}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise SourceFileError(path, key, "contains NaN or inf")
    return arr.astype(dtype)


def _frames(arr: np.ndarray, t: int, path, key: str) -> np.ndarray:
    if arr.shape[0] != t:
        raise SourceFileError(path, key, f"has {arr.shape[0]} frames, 'trans' has {t}")
    return arr


def read_amass(path: str | os.PathLike) -> SMPLXParams | None:
    """Read one AMASS ``.npz`` (either variant) at its own frame rate.

    Returns:
        :class:`SMPLXParams` (hands axis-angle, 45 each), or ``None`` for a file without motion.

    Raises:
        SourceFileError: unreadable file, missing key, wrong shape, NaN, unknown gender.
    """
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
        keys = set(data.files)
    except (OSError, ValueError) as e:  # not a zip, or pickled objects (never loaded)
        raise SourceFileError(path, None, f"cannot be read as an AMASS .npz ({e})") from e
    with data:
        if "poses" not in keys and "pose_body" not in keys:
            return None
        trans = _array(data, "trans", path, (None, 3))
        t = trans.shape[0]
        if t == 0:
            return None
        if "mocap_framerate" in keys:
            fps_key = "mocap_framerate"
        elif "mocap_frame_rate" in keys:
            fps_key = "mocap_frame_rate"
        else:
            raise SourceFileError(path, "mocap_framerate", "missing (nor 'mocap_frame_rate')")
        fps = float(_array(data, fps_key, path, ()))
        if fps <= 0:
            raise SourceFileError(path, fps_key, f"frame rate must be positive, got {fps}")
        gender = normalise_gender(_get(data, "gender", path), path)
        body_model = _body_model(data, keys, path)
        betas, v_template = _shape(data, keys, path, body_model)
        zeros3 = np.zeros((t, 3))
        if "pose_body" in keys:  # SMPL-X ("N")
            root = _frames(_array(data, "root_orient", path, (None, 3)), t, path, "root_orient")
            body = _frames(_array(data, "pose_body", path, (None, 63)), t, path, "pose_body")
            hands = _frames(_array(data, "pose_hand", path, (None, 90)), t, path, "pose_hand")
            jaw = (
                _frames(_array(data, "pose_jaw", path, (None, 3)), t, path, "pose_jaw")
                if "pose_jaw" in keys
                else zeros3
            )
            eyes = (
                _frames(_array(data, "pose_eye", path, (None, 6)), t, path, "pose_eye")
                if "pose_eye" in keys
                else np.zeros((t, 6))
            )
            lh, rh, leye, reye = hands[:, :45], hands[:, 45:], eyes[:, :3], eyes[:, 3:]
        else:
            poses = _frames(_array(data, "poses", path, (None, None)), t, path, "poses")
            if poses.shape[1] == 156:  # SMPL+H ("G")
                root, body, lh, rh = poses[:, :3], poses[:, 3:66], poses[:, 66:111], poses[:, 111:156]
                jaw = leye = reye = zeros3
            elif poses.shape[1] == 165:  # SMPL-X without the split keys
                root, body, jaw, leye, reye = (
                    poses[:, :3],
                    poses[:, 3:66],
                    poses[:, 66:69],
                    poses[:, 69:72],
                    poses[:, 72:75],
                )
                lh, rh = poses[:, 75:120], poses[:, 120:165]
            else:
                raise SourceFileError(
                    path, "poses", f"expected shape (T, 156) (SMPL+H) or (T, 165) (SMPL-X), got {poses.shape}"
                )
    return SMPLXParams(
        root, body, lh, rh, jaw, leye, reye, trans, betas, gender, fps, v_template=v_template, body_model=body_model
    )


def _body_model(data, keys: set, path) -> str:
    """``surface_model_type`` (SMPL-X "N" files), else ``"smplh"`` for ``poses (T, 156)``, else ``"smplx"``."""
    if "surface_model_type" in keys:
        v = _get(data, "surface_model_type", path)
        item = v.item() if v.size == 1 and v.dtype.kind in "US" else ""
        name = (item.decode("utf-8", "replace") if isinstance(item, bytes) else item).strip().lower()
        if not name:
            raise SourceFileError(path, "surface_model_type", f"expected a model name such as 'smplx', got {v!r:.60}")
        return name
    poses = None if "pose_body" in keys else _get(data, "poses", path)
    return "smplh" if poses is not None and poses.ndim == 2 and poses.shape[1] == 156 else "smplx"


def _shape(data, keys: set, path, body_model: str) -> tuple[np.ndarray, np.ndarray | None]:
    """``(betas, v_template)`` of a file: SMPL-X files keep all their betas (``num_betas`` of
    them when given), SMPL+H files the first 10; a ``v_template`` without ``betas`` is kept."""
    if "betas" not in keys:
        if "v_template" not in keys:
            raise SourceFileError(path, "betas", "missing (nor a 'v_template')")
        v_template = _array(data, "v_template", path, (SMPLX_NUM_VERTICES, 3))
        return np.zeros(NUM_BETAS), v_template
    betas_all = _array(data, "betas", path, (None,))
    if betas_all.ndim != 1:
        raise SourceFileError(path, "betas", f"expected shape (B,), got {betas_all.shape}")
    n = NUM_BETAS if body_model == "smplh" else len(betas_all)
    if body_model != "smplh" and "num_betas" in keys:
        n = int(_array(data, "num_betas", path, ()))
        if not 0 < n <= len(betas_all):
            raise SourceFileError(path, "num_betas", f"is {n} but 'betas' has {len(betas_all)}")
    betas = np.zeros(max(NUM_BETAS, n))
    betas[: min(n, len(betas_all))] = betas_all[:n]
    return betas, None


def resample_indices(
    num_frames: int,
    src_fps: float,
    dst_fps: float = TARGET_FPS,
    end_time: float | None = None,
    num_out: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the frames of a ``dst_fps`` grid fall in a ``src_fps`` sequence.

    By default the grid starts at the first frame and covers the sequence; with ``end_time``
    (seconds) and ``num_out`` it is the ``num_out`` frames ending exactly at ``end_time``.

    Returns:
        ``i0 (K,)``, ``i1 (K,)`` bracketing source frames and ``w (K,)`` in [0, 1): the frame
        is ``(1 − w)·x[i0] + w·x[i1]`` (``w`` = 0 exactly on source frames, so integer ratios
        such as 120 → 30 pick frames without interpolating). A ratio within
        :data:`STRIDE_TOLERANCE` (1e-4) of an integer counts as that integer (a stride), so
        120.00004577636719 fps picks every 4th frame too.
    """
    ratio = src_fps / dst_fps
    if abs(ratio - round(ratio)) < STRIDE_TOLERANCE and round(ratio) >= 1:
        ratio = float(round(ratio))  # 120.00004577636719 fps (real AMASS files) → every 4th frame, exactly
    if end_time is None:
        k = (
            (num_frames - 1) // int(ratio) + 1
            if ratio.is_integer()
            else int(np.floor((num_frames - 1) / ratio + 1e-6)) + 1
        )
        t = np.arange(k) * ratio
    else:
        t = end_time * src_fps - np.arange(num_out - 1, -1, -1) * ratio
    nearest = np.round(t)
    t = np.where(np.abs(t - nearest) < 1e-6, nearest, t)  # 3.9999999999 → source frame 4 exactly
    if t.min() < 0 or t.max() > num_frames - 1:
        raise ValueError(f"resampling grid {t.min():.3f}…{t.max():.3f} leaves the {num_frames} source frames")
    i0 = np.floor(t).astype(np.int64)
    w = t - i0
    i1 = np.minimum(i0 + 1, num_frames - 1)
    return i0, i1, w


def _slerp_axis_angle(aa: np.ndarray, i0: np.ndarray, i1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``aa (T, 3J)`` axis-angle rows interpolated on the rotation manifold → ``(K, 3J)``."""
    t, d = aa.shape
    out = aa[i0].copy()
    between = w > 0
    if not between.any():
        return out
    j = d // 3
    a = aa[i0[between]].reshape(-1, 3)
    b = aa[i1[between]].reshape(-1, 3)
    ww = np.repeat(w[between], j)
    qa, qb = Rotation.from_rotvec(a).as_quat(), Rotation.from_rotvec(b).as_quat()
    dot = np.sum(qa * qb, axis=1)
    qb[dot < 0] *= -1  # shortest path
    dot = np.abs(dot).clip(-1, 1)
    theta = np.arccos(dot)
    small = theta < 1e-6
    s = np.sin(theta)
    ca = np.where(small, 1 - ww, np.sin((1 - ww) * theta) / np.where(small, 1, s))
    cb = np.where(small, ww, np.sin(ww * theta) / np.where(small, 1, s))
    q = ca[:, None] * qa + cb[:, None] * qb
    out[between] = Rotation.from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)).as_rotvec().reshape(-1, d)
    return out


def resample_params(
    params: SMPLXParams,
    i0: np.ndarray,
    i1: np.ndarray,
    w: np.ndarray,
    fps: float = TARGET_FPS,
    hands_axis_angle: bool = True,
) -> SMPLXParams:
    """Resample every per-frame field at the grid of :func:`resample_indices`.

    Axis-angle fields (and the hands when ``hands_axis_angle``) are interpolated by quaternion
    slerp per joint; translation, expression and PCA hand coefficients linearly.
    """
    rotations = set(SMPLXParams._ROTATIONS) | ({"left_hand_pose", "right_hand_pose"} if hands_axis_angle else set())
    out = {}
    for name in params.per_frame_fields():
        x = getattr(params, name)
        if name in rotations:
            out[name] = _slerp_axis_angle(x, i0, i1, w)
        else:
            out[name] = (1 - w)[:, None] * x[i0] + w[:, None] * x[i1]
    return replace(params, fps=fps, **out)


def pose_markers(model, params: SMPLXParams, chunk: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Markers and joints of every frame with a :class:`~graspgen.body.fast_markers.MarkerSMPLX`.

    Returns:
        ``markers (T, N, 3)`` and ``joints (T, 22, 3)`` float32, world coordinates.
    """
    markers, joints = [], []
    n = getattr(model, "num_betas", len(params.betas))  # as many betas as the model file has
    b = np.zeros(n)
    b[: min(n, len(params.betas))] = params.betas[:n]
    betas = torch.as_tensor(b, dtype=torch.float32)

    def rows(name: str, sl: slice) -> torch.Tensor | None:
        x = getattr(params, name)
        return None if x is None else torch.as_tensor(np.ascontiguousarray(x[sl]), dtype=torch.float32)

    with torch.no_grad():
        for s in range(0, params.num_frames, chunk):
            sl = slice(s, s + chunk)
            names = (
                "global_orient",
                "body_pose",
                "transl",
                "left_hand_pose",
                "right_hand_pose",
                "jaw_pose",
                "leye_pose",
                "reye_pose",
                "expression",
            )
            out = model(betas=betas, **{n: rows(n, sl) for n in names})
            markers.append(out.markers.numpy())
            joints.append(out.joints.numpy())
    return np.concatenate(markers).astype(np.float32), np.concatenate(joints).astype(np.float32)


def _dataset_key(name: str) -> str:
    """A sub-dataset folder name for matching: lower case, letters and digits only, so ``"HumanEva"``,
    ``"HUMANEVA"``, ``"Eyes_Japan_Dataset"`` and ``"eyes-japan-dataset"`` compare equal."""
    return "".join(c for c in name.lower() if c.isalnum())


def amass_split_reason(
    relative_path: str,
    val_datasets: tuple[str, ...] = AMASS_VAL_DATASETS,
    exclude_grab_subjects: tuple[str, ...] = GRAB_TEST_SUBJECTS,
    preset: str = "paper",
    include_grab: bool = False,
) -> tuple[str | None, str | None]:
    """``(split, reason)`` of an AMASS file; see :func:`amass_split`. ``reason`` says why a file
    is excluded (``split`` ``None``), else it is ``None``.

    Raises:
        ValueError: an unknown ``preset``.
    """
    if preset not in AMASS_PRESETS:
        raise ValueError(f"unknown AMASS preset {preset!r}; expected one of {AMASS_PRESETS}")
    folders = list(Path(relative_path).parts[:-1])
    keys = [_dataset_key(f) for f in folders]
    val = {_dataset_key(d) for d in val_datasets}
    paper = {_dataset_key(d) for d in AMASS_PAPER_TRAIN_DATASETS}
    known = {_dataset_key(d) for d in AMASS_SUB_DATASETS} | val | paper
    # The sub-dataset is the first folder with a known name (a --src one level up, "SMPL-X N/KIT/...",
    # still splits right); without one, the first folder.
    at = next((i for i, k in enumerate(keys) if k in known), 0)
    dataset = keys[at] if keys else ""
    name = folders[at] if folders else relative_path
    if dataset == "grab":
        excluded = {s.lower() for s in (*exclude_grab_subjects, *GRAB_TEST_SUBJECTS)}
        subject = folders[at + 1].lower() if at + 1 < len(folders) else ""
        if subject in excluded:
            return (
                None,
                f"AMASS copy of a GRAB test subject ({'/'.join(GRAB_TEST_SUBJECTS)}), excluded from pretraining",
            )
        if not include_grab:
            return (
                None,
                "AMASS copy of GRAB, excluded from pretraining by default (it holds the held-out grasp test objects; "
                "--include-grab admits subjects other than s9/s10)",
            )
        return "train", None
    if dataset in val:
        return "val", None
    if preset == "all" or dataset in paper:
        return "train", None
    return None, (
        f"sub-dataset {name!r} is not in the AMASS preset 'paper' (train: {', '.join(AMASS_PAPER_TRAIN_DATASETS)}; "
        f"val: {', '.join(val_datasets)}); --amass-preset all trains on every sub-dataset"
    )


def amass_split(
    relative_path: str,
    val_datasets: tuple[str, ...] = AMASS_VAL_DATASETS,
    exclude_grab_subjects: tuple[str, ...] = GRAB_TEST_SUBJECTS,
    preset: str = "paper",
    include_grab: bool = False,
) -> str | None:
    """Split of an AMASS file from its path relative to the folder given as ``--src``.

    The sub-dataset is the first of the path's folders with a known AMASS sub-dataset name
    (:data:`AMASS_SUB_DATASETS`, the ``val_datasets`` and the paper's; compared case-insensitively
    and ignoring ``_``/``-``/spaces), not only the first folder, so a root one level up
    (``SMPL-X N/KIT/...``) still splits right. Returns ``"val"`` for the ``val_datasets``
    (HUMAN4D, KIT) and, by ``preset``:

    * ``"paper"`` (default): ``"train"`` for :data:`AMASS_PAPER_TRAIN_DATASETS` (HumanEva, ACCAD,
      CMU, DanceDB, Eyes_Japan_Dataset), ``None`` (skipped) for every other sub-dataset;
    * ``"all"``: ``"train"`` for every other sub-dataset.

    AMASS's own copy of GRAB (``.../GRAB/<subject>/...``) is ``None`` in both presets: it holds
    the held-out grasp test objects. ``include_grab`` admits its subjects (as train) except
    ``exclude_grab_subjects`` and GRAB's test subjects s9/s10, which are never admitted.
    """
    return amass_split_reason(relative_path, val_datasets, exclude_grab_subjects, preset, include_grab)[0]
