"""GRAB reader with a restricted unpickler.

A GRAB sequence (``grab/sN/<object>_<intent>[_k].npz``, 120 fps) stores every key as a pickled
Python object (written with ``np.savez`` of dicts), so ``np.load(allow_pickle=True)`` on a file
from elsewhere would run whatever code its pickles name. :func:`load_grab_npz` never does that: it
opens the zip itself, reads each ``.npy`` header, and unpickles object arrays with
:class:`RestrictedUnpickler`, which admits numpy arrays, numpy scalars and dtypes, dicts, lists,
tuples, strings and numbers only, including the forms old numpy wrote (the published GRAB files
predate numpy 1.19: int dtype flags, protocol 2's ``_codecs.encode(str, 'latin1')`` bytes,
``numpy.core`` names). Anything else is refused with :class:`SourceFileError` naming the file and
the key, before any of it is constructed.

:func:`read_grab` turns a file into a :class:`GrabSequence`: SMPL-X parameters (24-component hand
PCA, ``flat_hand_mean=False``), the subject mesh (the body's ``v_template``), the object mesh and
its pose per frame (GRAB's row-vector convention ``v = v_template @ R(global_orient) + transl``,
i.e. ``R = R(global_orient)ᵀ`` in column convention) and the contact arrays.
"""

from __future__ import annotations

import io
import os
import pickle
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from graspgen.data.amass import SMPLXParams, SourceFileError, normalise_gender
from graspgen.data.cache import HOLDOUT_SPLIT

__all__ = [
    "RestrictedUnpickler",
    "load_grab_npz",
    "read_grab",
    "GrabSequence",
    "load_mesh",
    "GRAB_TEST_OBJECTS",
    "GRAB_VAL_OBJECTS",
    "GRAB_MOTION_TEST_SUBJECTS",
    "GRAB_MOTION_VAL_SUBJECTS",
    "HOLDOUT_SPLIT",
    "RIGHT_HAND_CONTACT_IDS",
    "grab_object_split",
    "grab_subject_split",
    "grab_grasp_split",
]

GRAB_TEST_OBJECTS = ("mug", "wineglass", "camera", "binoculars", "fryingpan", "toothpaste")
GRAB_VAL_OBJECTS = ("apple", "toothbrush", "elephant", "hand")
GRAB_MOTION_TEST_SUBJECTS = ("s9", "s10")
GRAB_MOTION_VAL_SUBJECTS = ("s8",)
# Split of a grasp pose of a *train* object taken from a motion-test subject: it is the end grasp
# of a test motion clip, so it must not train the grasp-pose VAE; no default split selects it.
# Body-part ids in GRAB's contact['object']: 22 = right hand, 41–55 = right-hand finger segments.
RIGHT_HAND_CONTACT_IDS = (22, *range(41, 56))


class _NdarrayType:
    """Stands for ``numpy.ndarray`` inside a pickle: an argument of the array reconstructor only.

    Handing the pickle the real class would let it *call* ``ndarray(shape, dtype=object,
    buffer=<bytes>)`` — an object array whose pointers are bytes from the file, which crashes
    (or worse) on first use.
    """

    def __call__(self, *args, **kwargs):
        raise pickle.UnpicklingError("refusing to call numpy.ndarray directly")


_NDARRAY = _NdarrayType()


def _checked_reconstruct(cls, shape, typecode):
    """``numpy`` array reconstruction (``_reconstruct(ndarray, (0,), b'b')``, then its state)."""
    if cls is not _NDARRAY or not isinstance(shape, tuple) or not isinstance(typecode, bytes):
        raise pickle.UnpicklingError(f"refusing to reconstruct {cls!r} {shape!r} {typecode!r}")
    return np.ndarray.__new__(np.ndarray, shape, typecode)


def _dtype_flag(a) -> bool:
    """A dtype ``align``/``copy`` flag: ``False``/``True``, or ``0``/``1`` as numpy < 1.19 wrote them."""
    if isinstance(a, bool):
        return a
    if type(a) is int and a in (0, 1):
        return bool(a)
    raise pickle.UnpicklingError(f"refusing dtype flag {a!r}")


def _checked_dtype(*args):
    """``numpy.dtype(code, align, copy)`` as pickles call it; only a plain type code is accepted.

    The flags may be bools or, as ``np.dtype.__reduce__`` gave them before numpy 1.19, ints 0/1.
    """
    if not args or len(args) > 3 or not isinstance(args[0], str) or not re.fullmatch(r"[<>|=]?[A-Za-z?]\d*", args[0]):
        raise pickle.UnpicklingError(f"refusing dtype arguments {args!r}")
    return np.dtype(args[0], *(_dtype_flag(a) for a in args[1:]))


def _checked_latin1_encode(*args, **kwargs):
    """``_codecs.encode(str, 'latin1')``: how pickle protocol 2 (``np.save`` before numpy 1.17)
    writes every ``bytes`` value under Python 3. Only that exact call is accepted."""
    if kwargs or len(args) != 2 or type(args[0]) is not str or args[1] not in ("latin1", "latin-1"):
        raise pickle.UnpicklingError(f"refusing _codecs.encode{tuple(args)!r:.80}: only (str, 'latin1') is accepted")
    try:
        return args[0].encode("latin-1")
    except UnicodeEncodeError as e:
        raise pickle.UnpicklingError(f"refusing _codecs.encode of a non-latin-1 string ({e})") from None


def _checked_bytes(*args, **kwargs):
    """``bytes()``: how pickle protocol 2 writes an empty ``bytes`` value. No arguments accepted."""
    if args or kwargs:
        raise pickle.UnpicklingError("refusing builtins.bytes with arguments")
    return b""


def _checked_scalar(dtype, data=None):
    """numpy scalar reconstruction for non-object dtypes only."""
    if not isinstance(dtype, np.dtype) or dtype.hasobject or not isinstance(data, (bytes, type(None))):
        raise pickle.UnpicklingError(f"refusing numpy scalar of dtype {dtype!r}")
    return np.frombuffer(data, dtype=dtype, count=1)[0] if data is not None else dtype.type()


class RestrictedUnpickler(pickle.Unpickler):
    """Unpickler that only builds numpy arrays/scalars/dtypes and built-in containers and values.

    Dicts, lists, tuples, str, bytes, int, float, bool and None need no global lookup; the only
    globals admitted are numpy's array reconstructor (for ``ndarray`` only), ``numpy.dtype`` and
    numpy's scalar constructor (non-object dtypes), under ``numpy.core`` and ``numpy._core``
    names. Legacy pickles (GRAB's files were written by numpy < 1.19) are read too: dtype flags
    ``0``/``1`` instead of ``False``/``True``, and protocol 2's ``_codecs.encode(str, 'latin1')``
    (and ``bytes()``) for bytes — both as checked functions that accept only those arguments.
    Every other global raises :class:`pickle.UnpicklingError` before it is imported or called.
    """

    _ALLOWED = {
        ("numpy", "ndarray"): _NDARRAY,
        ("numpy", "dtype"): _checked_dtype,
        # Pickles from numpy < 1.17 with protocol 2: bytes as _codecs.encode(str, 'latin1'), and
        # b'' as bytes() (``__builtin__`` is Python 2's name that protocol 2 writes for builtins).
        ("_codecs", "encode"): _checked_latin1_encode,
        ("__builtin__", "bytes"): _checked_bytes,
        ("builtins", "bytes"): _checked_bytes,
    }
    # numpy's own module names: ``numpy.core`` (numpy < 2) and ``numpy._core`` (numpy >= 2).
    for _core in ("numpy.core", "numpy._core"):
        for _mod in ("multiarray", "_multiarray_umath"):
            _ALLOWED[(f"{_core}.{_mod}", "_reconstruct")] = _checked_reconstruct
            _ALLOWED[(f"{_core}.{_mod}", "scalar")] = _checked_scalar
            _ALLOWED[(f"{_core}.{_mod}", "ndarray")] = _NDARRAY
            _ALLOWED[(f"{_core}.{_mod}", "dtype")] = _checked_dtype
    del _core, _mod

    def find_class(self, module: str, name: str):
        try:
            return self._ALLOWED[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f"refusing to load global {module}.{name}") from None


def _read_member(fp, path, key: str):
    """One ``.npy`` member: plain arrays read directly, object arrays via the restricted unpickler."""
    version = np.lib.format.read_magic(fp)
    read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    shape, fortran, dtype = read_header(fp)
    if not dtype.hasobject:
        count = int(np.prod(shape, dtype=np.int64))
        arr = np.frombuffer(fp.read(count * dtype.itemsize), dtype=dtype, count=count)
        return arr.reshape(shape, order="F" if fortran else "C").copy()
    try:
        obj = RestrictedUnpickler(fp).load()
    except pickle.UnpicklingError as e:
        raise SourceFileError(
            path,
            key,
            f"refused: its pickle asks for something other than arrays, dicts, lists, strings or numbers ({e})",
        ) from None
    except Exception as e:  # truncated or corrupt pickle
        raise SourceFileError(path, key, f"cannot be unpickled ({type(e).__name__}: {e})") from None
    if not isinstance(obj, np.ndarray):
        raise SourceFileError(path, key, f"expected a pickled numpy array, got {type(obj).__name__}")
    return obj


def load_grab_npz(path: str | os.PathLike) -> dict:
    """All keys of a GRAB ``.npz``, 0-d object arrays unwrapped (``.item()``), safely.

    Raises:
        SourceFileError: not a zip, a member that is not ``.npy``, or a refused pickle.
    """
    path = Path(path)
    out = {}
    try:
        zf = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as e:
        raise SourceFileError(path, None, f"cannot be read as a GRAB .npz ({e})") from e
    with zf:
        for name in zf.namelist():
            key = name[:-4] if name.endswith(".npy") else name
            try:
                with zf.open(name) as member:
                    arr = _read_member(io.BufferedReader(member), path, key)
            except SourceFileError:
                raise
            except (ValueError, OSError, zipfile.BadZipFile) as e:
                raise SourceFileError(path, key, f"is not a readable .npy member ({e})") from e
            out[key] = arr.item() if arr.dtype.hasobject and arr.shape == () else arr
    return out


def load_mesh(path: Path, grab_file, key: str) -> trimesh.Trimesh:
    """A ``.ply`` mesh without processing (vertex order kept); missing → :class:`SourceFileError`."""
    if not path.is_file():
        raise SourceFileError(grab_file, key, f"mesh {path} is missing")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:
        raise SourceFileError(grab_file, key, f"mesh {path} cannot be read ({e})") from e
    if len(mesh.vertices) == 0:
        raise SourceFileError(grab_file, key, f"mesh {path} has no vertices")
    return mesh


@dataclass
class GrabSequence:
    """One GRAB sequence at its own frame rate (120 fps).

    Attributes:
        params: SMPL-X parameters (hands as ``(T, n_comps)`` PCA coefficients, ``expression (T, 10)``).
        subject_vertices: ``(10475, 3)`` the subject mesh, the body's ``v_template``.
        n_comps: hand PCA components (24).
        object_name, intent, subject: names.
        object_mesh: the object's contact mesh (object frame); object_mesh_path: its file.
        object_rotation: ``(T, 3, 3)`` column convention, ``world = R @ v + t``.
        object_transl: ``(T, 3)``.
        body_contact: ``(T, 10475)`` int, > 0 where a body vertex touches the object.
        object_contact: ``(T, V_obj)`` int 0–55, the touching body part per object vertex.
    """

    path: Path
    params: SMPLXParams
    subject_vertices: np.ndarray
    n_comps: int
    subject: str
    object_name: str
    intent: str
    object_mesh: trimesh.Trimesh
    object_mesh_path: Path
    object_rotation: np.ndarray
    object_transl: np.ndarray
    body_contact: np.ndarray
    object_contact: np.ndarray

    @property
    def num_frames(self) -> int:
        return self.params.num_frames

    def right_hand_contact(self) -> np.ndarray:
        """``(T,)`` bool: some object vertex touches the right hand or its fingers."""
        return np.isin(self.object_contact, RIGHT_HAND_CONTACT_IDS).any(axis=1)


def _get(d, path, key: str):
    """``d[a][b]...`` for ``key = "a.b..."``, or :class:`SourceFileError` naming the key."""
    cur = d
    for part in key.split("."):
        if not isinstance(cur, dict) or part not in cur:
            raise SourceFileError(path, key, "missing")
        cur = cur[part]
    return cur


def _arr(d, path, key: str, shape: tuple, dtype=np.float64) -> np.ndarray:
    x = _get(d, path, key)
    try:
        x = np.asarray(x)
    except Exception as e:
        raise SourceFileError(path, key, f"not an array ({e})") from e
    if x.dtype.kind not in "fiub":
        raise SourceFileError(path, key, f"expected a numeric array, got dtype {x.dtype}")
    if x.ndim != len(shape) or any(s is not None and a != s for a, s in zip(x.shape, shape)):
        want = "(" + ", ".join(str(s) for s in shape) + ")"
        raise SourceFileError(path, key, f"expected shape {want}, got {x.shape}")
    if x.dtype.kind == "f" and not np.isfinite(x).all():
        raise SourceFileError(path, key, "contains NaN or inf")
    return x.astype(dtype)


def _scalar_str(d, path, key: str) -> str:
    v = _get(d, path, key)
    if isinstance(v, np.ndarray):
        v = v.item() if v.size == 1 else v
    if isinstance(v, bytes):
        v = v.decode("utf-8", "replace")
    return str(v)


def read_grab(path: str | os.PathLike, grab_root: str | os.PathLike) -> GrabSequence:
    """Read and check one GRAB sequence.

    Args:
        path: the sequence ``.npz``.
        grab_root: the GRAB root, against which the mesh paths in the file (``tools/...``) resolve.

    Raises:
        SourceFileError: refused pickle, missing key, wrong shape, NaN, unknown gender, missing mesh.
    """
    path = Path(path)
    root = Path(grab_root)
    d = load_grab_npz(path)
    gender = normalise_gender(_get(d, path, "gender"), path)
    n_comps = int(_arr(d, path, "n_comps", ()))
    fps = float(_arr(d, path, "framerate", ()))
    if fps <= 0:
        raise SourceFileError(path, "framerate", f"must be positive, got {fps}")
    transl = _arr(d, path, "body.params.transl", (None, 3))
    t = transl.shape[0]
    if "n_frames" in d and int(np.asarray(d["n_frames"])) != t:
        raise SourceFileError(
            path, "n_frames", f"is {int(np.asarray(d['n_frames']))} but body.params.transl has {t} frames"
        )
    p = "body.params."
    params = SMPLXParams(
        global_orient=_arr(d, path, p + "global_orient", (t, 3)),
        body_pose=_arr(d, path, p + "body_pose", (t, 63)),
        left_hand_pose=_arr(d, path, p + "left_hand_pose", (t, n_comps)),
        right_hand_pose=_arr(d, path, p + "right_hand_pose", (t, n_comps)),
        jaw_pose=_arr(d, path, p + "jaw_pose", (t, 3)),
        leye_pose=_arr(d, path, p + "leye_pose", (t, 3)),
        reye_pose=_arr(d, path, p + "reye_pose", (t, 3)),
        transl=transl,
        betas=np.zeros(10),  # the subject mesh carries the shape
        gender=gender,
        fps=fps,
        expression=_arr(d, path, p + "expression", (t, 10)),
    )
    subject_mesh = load_mesh(root / _scalar_str(d, path, "body.vtemp"), path, "body.vtemp")
    obj_mesh_path = root / _scalar_str(d, path, "object.object_mesh")
    obj_mesh = load_mesh(obj_mesh_path, path, "object.object_mesh")
    obj_orient = _arr(d, path, "object.params.global_orient", (t, 3))
    obj_transl = _arr(d, path, "object.params.transl", (t, 3))
    body_contact = _arr(d, path, "contact.body", (t, None), dtype=np.int64)
    if body_contact.shape[1] != len(subject_mesh.vertices):
        raise SourceFileError(
            path,
            "body.vtemp",
            f"subject mesh has {len(subject_mesh.vertices)} vertices, contact.body has {body_contact.shape[1]}",
        )
    object_contact = _arr(d, path, "contact.object", (t, len(obj_mesh.vertices)), dtype=np.int64)
    # GRAB poses row vectors: v_world = v @ R(global_orient) + t  ⇒  column convention R(global_orient)ᵀ.
    rotation = Rotation.from_rotvec(obj_orient).as_matrix().transpose(0, 2, 1)
    return GrabSequence(
        path=path,
        params=params,
        subject_vertices=np.asarray(subject_mesh.vertices, dtype=np.float32),
        n_comps=n_comps,
        subject=_scalar_str(d, path, "sbj_id"),
        object_name=_scalar_str(d, path, "obj_name"),
        intent=_scalar_str(d, path, "motion_intent") if "motion_intent" in d else "",
        object_mesh=obj_mesh,
        object_mesh_path=obj_mesh_path,
        object_rotation=rotation,
        object_transl=obj_transl,
        body_contact=body_contact,
        object_contact=object_contact,
    )


def grab_subject_split(
    subject: str,
    test_subjects: tuple[str, ...] = GRAB_MOTION_TEST_SUBJECTS,
    val_subjects: tuple[str, ...] = GRAB_MOTION_VAL_SUBJECTS,
    object_name: str | None = None,
    test_objects: tuple[str, ...] = GRAB_TEST_OBJECTS,
) -> str:
    """Motion split of a GRAB clip (docs/conventions.md#splits).

    ``test_subjects`` (s9, s10) → ``"test"``; ``val_subjects`` (s8) → ``"val"``, except a clip
    whose ``object_name`` is one of the grasp ``test_objects``: validation picks the best
    checkpoint, so it must not see the held-out test objects, and that clip goes to ``"train"``
    (the motion train split holds every object anyway); every other subject → ``"train"``.
    """
    if subject in test_subjects:
        return "test"
    if subject in val_subjects and object_name not in test_objects:
        return "val"
    return "train"


def grab_object_split(
    name: str, test_objects: tuple[str, ...] = GRAB_TEST_OBJECTS, val_objects: tuple[str, ...] = GRAB_VAL_OBJECTS
) -> str:
    """Grasp-pose split of a GRAB object: held-out test and val objects, the rest train."""
    return "test" if name in test_objects else "val" if name in val_objects else "train"


def grab_grasp_split(
    object_name: str,
    subject: str,
    test_objects: tuple[str, ...] = GRAB_TEST_OBJECTS,
    val_objects: tuple[str, ...] = GRAB_VAL_OBJECTS,
    test_subjects: tuple[str, ...] = GRAB_MOTION_TEST_SUBJECTS,
) -> str:
    """Split of one GRAB grasp pose: its object's split (:func:`grab_object_split`), except that a
    grasp of a train or val object by a motion-test subject (s9, s10) is :data:`HOLDOUT_SPLIT`: it
    is the end grasp of a test motion clip, so it must neither train the grasp-pose VAE nor choose
    its checkpoint."""
    split = grab_object_split(object_name, test_objects, val_objects)
    return HOLDOUT_SPLIT if split in ("train", "val") and subject in test_subjects else split
