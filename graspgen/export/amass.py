"""Write fitted SMPL-X motions as AMASS-layout ``.npz`` files (the SMPL-X "N" variant).

Keys (everything numeric or a numpy str array, so ``np.load(allow_pickle=False)`` reads it):

| key | shape | meaning |
|---|---|---|
| ``poses`` | (T, 165) | root 0:3, body 3:66, jaw 66:69, left/right eye 69:72/72:75, left/right hand 75:120/120:165 |
| ``root_orient`` | (T, 3) | global orientation (axis-angle) |
| ``pose_body`` | (T, 63) | joints 1–21 |
| ``pose_hand`` | (T, 90) | left then right hand, axis-angle relative to the flat hand (``flat_hand_mean=True``) |
| ``pose_jaw`` | (T, 3) | |
| ``pose_eye`` | (T, 6) | zeros (not fitted) |
| ``trans`` | (T, 3) | translation, metres, world z-up |
| ``betas`` | (10,) | shape |
| ``num_betas`` | () int | 10 |
| ``gender`` | () str | ``neutral``/``male``/``female`` |
| ``mocap_frame_rate`` | () float | 30 |
| ``surface_model_type`` | () str | ``smplx`` |

graspgen's reader (:func:`graspgen.data.amass.read_amass`) and the SMPL-X Blender add-on
("Add animation") read these files.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from graspgen._files import atomic_write_npz

__all__ = ["amass_arrays", "amass_arrays_from_params", "save_amass_npz"]


def _np(x) -> np.ndarray:
    return np.asarray(x.detach().cpu().numpy() if hasattr(x, "detach") else x, dtype=np.float64)


def amass_arrays(fit, k: int = 0, fps: float | None = None) -> dict[str, np.ndarray]:
    """The AMASS-layout arrays of sample ``k`` of a :class:`~graspgen.fitting.BodyFit`."""
    return amass_arrays_from_params(fit.params(k), str(fit.gender), float(fps if fps is not None else fit.fps))


def amass_arrays_from_params(params: dict, gender: str = "neutral", fps: float = 30.0) -> dict[str, np.ndarray]:
    """The AMASS-layout arrays of one SMPL-X motion given as its parameters.

    Args:
        params: ``global_orient (T, 3)``, ``body_pose (T, 63)``, ``left_hand_pose``/``right_hand_pose``
            ``(T, 45)``, ``jaw_pose (T, 3)``, ``transl (T, 3)``, ``betas (10,)`` (tensors or arrays;
            e.g. one sample of a motion file's ``body_params`` with ``body_model == "smplx"``).
        gender: the SMPL-X model the parameters belong to; fps: the motion's frame rate.
    """
    names = ("global_orient", "body_pose", "left_hand_pose", "right_hand_pose", "jaw_pose", "transl", "betas")
    missing = [n for n in names if n not in params]
    if missing:
        raise ValueError(f"SMPL-X parameters lack {missing}: an AMASS file needs {list(names)}")
    p = {n: _np(params[n]) for n in names}
    t = p["global_orient"].shape[0]
    expected = {"global_orient": 3, "body_pose": 63, "left_hand_pose": 45, "right_hand_pose": 45, "jaw_pose": 3}
    for n, width in (*expected.items(), ("transl", 3)):
        if p[n].shape != (t, width):
            raise ValueError(f"SMPL-X parameter {n!r} has shape {p[n].shape}, expected ({t}, {width})")
    root, body, lh, rh, jaw, trans = (p[n] for n in names[:6])
    eyes = np.zeros((t, 6))
    poses = np.concatenate([root, body, jaw, eyes, lh, rh], axis=1)
    betas = p["betas"].reshape(-1)
    return {
        "poses": poses.astype(np.float32),
        "trans": trans.astype(np.float32),
        "betas": betas.astype(np.float32),
        "num_betas": np.asarray(len(betas), dtype=np.int64),
        "gender": np.asarray(str(gender)),
        "mocap_frame_rate": np.asarray(float(fps)),
        "surface_model_type": np.asarray("smplx"),
        "root_orient": root.astype(np.float32),
        "pose_body": body.astype(np.float32),
        "pose_hand": np.concatenate([lh, rh], axis=1).astype(np.float32),
        "pose_jaw": jaw.astype(np.float32),
        "pose_eye": eyes.astype(np.float32),
    }


def save_amass_npz(path: str | os.PathLike, fit, k: int = 0, fps: float | None = None) -> Path:
    """Write sample ``k`` of ``fit`` to ``path`` (AMASS SMPL-X layout, atomically); returns the path."""
    return atomic_write_npz(path, amass_arrays(fit, k, fps))
