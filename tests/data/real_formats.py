"""Writers of small files in exactly the real AMASS and GRAB formats (docs/conventions.md#dataset-formats).

AMASS: one ``.npz`` of plain arrays per sequence, SMPL+H ("G") or SMPL-X ("N") variant, plus
motion-less ``shape.npz`` files. GRAB: ``grab/sN/<obj>_<intent>_1.npz`` written like GRAB does,
``np.savez`` of dicts (so every dict key is a pickled object), with the subject and object meshes
under ``tools/`` where the file names them; and the same files as numpy < 1.19 wrote them
(:func:`write_grab_sequence_legacy`: protocol 2 with ``_codecs.encode`` bytes, int dtype flags,
``numpy.core.multiarray`` names), as the published GRAB files are.
"""

from __future__ import annotations

import io
import pickle
import zipfile
from pathlib import Path

import numpy as np
import trimesh


def write_amass_smplh(
    path: Path, num_frames: int = 40, fps: float = 120.0, gender: str = "male", seed: int = 0
) -> Path:
    """An AMASS SMPL+H ("G") file: ``poses (T, 156)``, ``trans``, ``betas (16,)``, ``dmpls``, ``gender``,
    ``mocap_framerate``."""
    rng = np.random.default_rng(seed)
    t = np.arange(num_frames)[:, None] / fps
    poses = 0.3 * rng.normal(size=(1, 156)) + 0.2 * np.sin(2 * np.pi * 0.7 * t + rng.uniform(0, 6, size=156))
    trans = np.concatenate([0.6 * t, 0.2 * t, 0.9 + 0.02 * np.sin(5 * t)], axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        poses=poses,
        trans=trans,
        betas=rng.normal(size=16),
        dmpls=rng.normal(size=(num_frames, 8)),
        gender=np.array(gender),
        mocap_framerate=np.array(fps),
    )
    return path


def write_amass_smplx(
    path: Path, num_frames: int = 40, fps: float = 60.0, gender: str = "female", seed: int = 1
) -> Path:
    """An AMASS SMPL-X ("N") file with the split pose keys, ``poses (T, 165)`` and ``mocap_frame_rate``."""
    rng = np.random.default_rng(seed)
    t = np.arange(num_frames)[:, None] / fps
    poses = 0.3 * rng.normal(size=(1, 165)) + 0.2 * np.sin(2 * np.pi * 0.5 * t + rng.uniform(0, 6, size=165))
    trans = np.concatenate([-0.4 * t, 0.5 * t, 0.95 + 0.0 * t], axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        poses=poses,
        root_orient=poses[:, :3],
        pose_body=poses[:, 3:66],
        pose_jaw=poses[:, 66:69],
        pose_eye=poses[:, 69:75],
        pose_hand=poses[:, 75:165],
        trans=trans,
        betas=rng.normal(size=16),
        num_betas=np.array(16),
        gender=np.array(gender),
        mocap_frame_rate=np.array(fps),
        mocap_time_length=np.array(num_frames / fps),
        surface_model_type=np.array("smplx"),
    )
    return path


def write_amass_shape(path: Path, gender: str = "male") -> Path:
    """A motion-less AMASS ``shape.npz`` (betas and gender only)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, betas=np.zeros(16), gender=np.array(gender))
    return path


def write_amass_tree(root: Path) -> dict[str, Path]:
    """A tiny AMASS root: CMU (G, 120 fps), KIT (N, 60 fps, val), ACCAD (G, 100 fps), shape files,
    and AMASS's GRAB copy (excluded by default) with a train (s1) and a test (s9, never admitted) subject."""
    files = {
        "CMU/01/01_01_poses.npz": write_amass_smplh(root / "CMU/01/01_01_poses.npz", 40, 120.0, "male", seed=0),
        "CMU/01/shape.npz": write_amass_shape(root / "CMU/01/shape.npz"),
        "KIT/3/walk_stageii.npz": write_amass_smplx(root / "KIT/3/walk_stageii.npz", 30, 60.0, "female", seed=1),
        "ACCAD/Female1/jump_poses.npz": write_amass_smplh(
            root / "ACCAD/Female1/jump_poses.npz", 25, 100.0, "female", seed=2
        ),
        "GRAB/s1/apple_lift_poses.npz": write_amass_smplh(
            root / "GRAB/s1/apple_lift_poses.npz", 12, 120.0, "male", seed=3
        ),
        "GRAB/s9/mug_drink_poses.npz": write_amass_smplh(
            root / "GRAB/s9/mug_drink_poses.npz", 12, 120.0, "male", seed=4
        ),
    }
    return files


# ----------------------------------------------------------------------------------------------
# GRAB


def _export(mesh: trimesh.Trimesh, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)


def write_grab_meshes(
    root: Path, smplx_model_dir: str, subject: str = "s1", gender: str = "male", obj: str = "mug", seed: int = 0
) -> tuple[str, str]:
    """The subject mesh (the test model's template, perturbed) and the object mesh; returns their
    GRAB-relative paths."""
    rng = np.random.default_rng(seed)
    model = np.load(Path(smplx_model_dir) / "smplx" / f"SMPLX_{gender.upper()}.npz")
    verts = model["v_template"] + rng.normal(scale=0.005, size=model["v_template"].shape)
    vtemp = f"tools/subject_meshes/{gender}/{subject}.ply"
    if not (root / vtemp).exists():
        _export(trimesh.Trimesh(verts, model["f"], process=False), root / vtemp)
    obj_mesh = f"tools/object_meshes/contact_meshes/{obj}.ply"
    if not (root / obj_mesh).exists():
        shape = (
            trimesh.creation.icosphere(subdivisions=1, radius=0.04)
            if obj != "box"
            else trimesh.creation.box((0.05, 0.08, 0.1))
        )
        _export(shape, root / obj_mesh)
    return vtemp, obj_mesh


def grab_sequence_dict(
    root: Path,
    smplx_model_dir: str,
    subject: str = "s1",
    gender: str = "male",
    obj: str = "mug",
    intent: str = "lift",
    num_frames: int = 300,
    grasp_start: int = 240,
    lift_start: int = 250,
    seed: int = 0,
) -> dict:
    """The dict GRAB saves with ``np.savez(path, **d)`` for one sequence (120 fps, 24 hand PCA comps).

    The right hand touches the object from ``grasp_start``; the object rises 1 mm per frame
    from ``lift_start``.
    """
    rng = np.random.default_rng(seed)
    vtemp, obj_mesh = write_grab_meshes(root, smplx_model_dir, subject, gender, obj, seed)
    t = np.arange(num_frames)[:, None] / 120.0
    wave = np.sin(2 * np.pi * 0.5 * t)

    def f32(x):
        return np.asarray(x, dtype=np.float32)

    params = {
        "transl": f32(np.concatenate([0.3 * t, 0.1 * t, 0.9 + 0 * t], 1)),
        "global_orient": f32(0.2 * rng.normal(size=(1, 3)) + 0.1 * wave),
        "body_pose": f32(0.2 * rng.normal(size=(1, 63)) + 0.2 * wave * rng.normal(size=63)),
        "jaw_pose": f32(0.05 * wave + np.zeros((1, 3))),
        "leye_pose": f32(np.zeros((num_frames, 3))),
        "reye_pose": f32(np.zeros((num_frames, 3))),
        "left_hand_pose": f32(0.5 * rng.normal(size=(1, 24)) + 0.3 * wave),
        "right_hand_pose": f32(0.5 * rng.normal(size=(1, 24)) - 0.3 * wave),
        "expression": f32(0.1 * rng.normal(size=(num_frames, 10))),
    }
    params["fullpose"] = f32(np.zeros((num_frames, 165)))
    n_obj = len(trimesh.load(root / obj_mesh, process=False).vertices)
    obj_transl = np.tile([0.5, 0.4, 0.75], (num_frames, 1)).astype(np.float32)
    obj_transl[lift_start:, 2] += 0.001 * np.arange(1, num_frames - lift_start + 1)
    obj_orient = f32(np.tile(rng.normal(size=3), (num_frames, 1)) + 0.01 * wave)
    body_contact = np.zeros((num_frames, 10475), dtype=np.int32)
    contact_vertices = rng.choice(10475, size=400, replace=False)
    body_contact[grasp_start:, contact_vertices] = 1
    object_contact = np.zeros((num_frames, n_obj), dtype=np.int32)
    object_contact[grasp_start:, : n_obj // 3] = 22  # right hand
    object_contact[grasp_start:, n_obj // 3 : n_obj // 2] = 45  # a right-hand finger segment
    mano = {
        "global_orient": f32(np.zeros((num_frames, 3))),
        "hand_pose": f32(np.zeros((num_frames, 24))),
        "transl": f32(np.zeros((num_frames, 3))),
        "fullpose": f32(np.zeros((num_frames, 45))),
    }
    return {
        "gender": gender,
        "sbj_id": subject,
        "obj_name": obj,
        "motion_intent": intent,
        "framerate": 120,
        "n_frames": num_frames,
        "n_comps": 24,
        "body": {"params": params, "vtemp": vtemp},
        "lhand": {"params": mano, "vtemp": f"tools/subject_meshes/{gender}/{subject}_lhand.ply"},
        "rhand": {"params": mano, "vtemp": f"tools/subject_meshes/{gender}/{subject}_rhand.ply"},
        "object": {"params": {"transl": obj_transl, "global_orient": obj_orient}, "object_mesh": obj_mesh},
        "table": {
            "params": {"transl": f32(np.zeros((num_frames, 3))), "global_orient": f32(np.zeros((num_frames, 3)))},
            "table_mesh": "tools/object_meshes/contact_meshes/table.ply",
        },
        "contact": {"body": body_contact, "object": object_contact},
    }


def write_grab_sequence(
    root: Path,
    smplx_model_dir: str,
    subject: str = "s1",
    obj: str = "mug",
    intent: str = "lift",
    gender: str = "male",
    **kwargs,
) -> Path:
    """``root/grab/<subject>/<obj>_<intent>_1.npz`` written like GRAB (``np.savez`` of dicts)."""
    d = grab_sequence_dict(root, smplx_model_dir, subject=subject, gender=gender, obj=obj, intent=intent, **kwargs)
    path = root / "grab" / subject / f"{obj}_{intent}_1.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **d)
    return path


# ----------------------------------------------------------------------------------------------
# GRAB files as old numpy wrote them (the published GRAB files date from 2020, numpy < 1.19)


def _legacy_reconstruct():  # stands for numpy.core.multiarray._reconstruct (written by name only)
    raise AssertionError("never called")


def _legacy_scalar():  # stands for numpy.core.multiarray.scalar
    raise AssertionError("never called")


_LEGACY_GLOBALS = {
    _legacy_reconstruct: b"numpy.core.multiarray\n_reconstruct\n",
    _legacy_scalar: b"numpy.core.multiarray\nscalar\n",
}


class LegacyNumpyPickler(pickle._Pickler):
    """Pickles numpy objects as numpy < 1.19 did, whatever numpy runs the test.

    * ``np.dtype.__reduce__`` gives its align/copy flags as ints ``0``/``1`` (bools since numpy 1.19);
    * arrays and scalars name ``numpy.core.multiarray._reconstruct`` / ``.scalar`` (numpy < 2);
    * with ``protocol=2`` (``np.save`` before numpy 1.17) the pure-Python pickler writes every
      ``bytes`` value as ``_codecs.encode(str, 'latin1')`` (and ``b''`` as ``bytes()``), exactly as
      CPython's pickler does under protocol 2.
    """

    def reducer_override(self, obj):
        if isinstance(obj, np.dtype):
            _, args, state = obj.__reduce__()
            return (np.dtype, (args[0], int(args[1]), int(args[2])), state)
        if type(obj) is np.ndarray:
            _, args, state = obj.__reduce__()
            return (_legacy_reconstruct, args, state)
        if isinstance(obj, np.generic):
            _, args = obj.__reduce__()[:2]
            return (_legacy_scalar, args)
        return NotImplemented

    def save_global(self, obj, name=None):
        if obj in _LEGACY_GLOBALS:
            self.write(pickle.GLOBAL + _LEGACY_GLOBALS[obj])
            self.memoize(obj)
            return
        super().save_global(obj, name)

    dispatch = dict(pickle._Pickler.dispatch)
    dispatch[type(_legacy_reconstruct)] = save_global


def save_npz_legacy(path: Path, protocol: int = 2, **arrays) -> Path:
    """``np.savez(path, **arrays)`` as numpy 1.16 (``protocol=2``) or 1.17–1.18 (``protocol=3``) wrote
    it: object arrays pickled by :class:`LegacyNumpyPickler`; plain arrays as ``np.save`` does."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as zf:
        for key, value in arrays.items():
            arr = np.asanyarray(value)
            buf = io.BytesIO()
            if arr.dtype.hasobject:
                np.lib.format.write_array_header_1_0(buf, {"descr": "|O", "fortran_order": False, "shape": arr.shape})
                LegacyNumpyPickler(buf, protocol=protocol).dump(arr)
            else:
                np.lib.format.write_array(buf, arr)
            zf.writestr(f"{key}.npy", buf.getvalue())
    return path


def write_grab_sequence_legacy(
    root: Path,
    smplx_model_dir: str,
    subject: str = "s1",
    obj: str = "mug",
    intent: str = "lift",
    gender: str = "male",
    protocol: int = 2,
    name: str | None = None,
    **kwargs,
) -> Path:
    """:func:`write_grab_sequence`'s file as old numpy wrote it (see :func:`save_npz_legacy`)."""
    d = grab_sequence_dict(root, smplx_model_dir, subject=subject, gender=gender, obj=obj, intent=intent, **kwargs)
    return save_npz_legacy(root / "grab" / subject / (name or f"{obj}_{intent}_1.npz"), protocol=protocol, **d)


def run_preprocess(kind: str, src, smplx_dir, out, *extra: str) -> int:
    """``graspgen preprocess <kind> --src <src> --smplx-dir <smplx_dir> --out <out> [extra]``, its exit code."""
    from graspgen.cli.main import main

    return main(["preprocess", kind, "--src", str(src), "--smplx-dir", str(smplx_dir), "--out", str(out), *extra])
