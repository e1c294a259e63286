"""``GraspMotion``: K generated grasping motions, and their file format (``graspgen-motion/1``).

One ``.npz`` of numeric and string arrays only, read with ``allow_pickle=False`` (a file holding
pickled objects is refused); docs/pipeline.md lists the keys.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from graspgen._files import atomic_write_npz

__all__ = ["GraspMotion", "MotionFileError", "MOTION_FORMAT"]

MOTION_FORMAT = "graspgen-motion/1"


class MotionFileError(ValueError):
    """A motion file that is not a readable ``graspgen-motion/1`` file."""


@dataclass
class GraspMotion:
    """K generated grasping motions for one object (world coordinates, metres, z-up).

    Attributes:
        markers: ``(K, T, 143, 3)`` markers of every frame; frame T−1 equals ``grasp_markers``.
        joints: ``(K, T, 22, 3)`` the infilled joints; frame 0 is the start pose, frame T−1
            ``grasp_joints``.
        grasp_markers: ``(K, 143, 3)`` the grasp poses the motions end in (GraspPoseVAE output,
            placed for the start pose).
        grasp_joints: ``(K, 22, 3)`` their joints (marker→joint regressor).
        marker_contact: ``(K, 143)`` predicted marker contact probabilities at the grasp.
        object_contact: ``(K, P)`` predicted object-point contact probabilities.
        object_points: ``(P, 3)`` the object points the grasps were generated for.
        start_joints: ``(22, 3)``, or ``(K, 22, 3)`` when every motion has its own start.
        object_vertices, object_faces: ``(V, 3)``, ``(F, 3)`` the object mesh, when one was given.
        fps: frame rate of ``markers``/``joints``.
        metadata: settings, seed, checkpoints, per-sample ``plausibility`` and ``scores``, ...
            (JSON-serialisable).
        body_model: ``"procedural"`` (the default of ``generate``: the motion is that body's) or
            ``"smplx"`` (SMPL-X fitted to it), ``None`` for the marker-only path.
        body_vertices, body_faces: ``(K, T, V, 3)``, ``(F, 3)`` the body surface (SMPL-X; the
            procedural body's capsule skin is rebuilt from ``body_params`` by :meth:`sample`).
        body_params: the body's parameters, each ``(K, ...)`` (SMPL-X: ``betas (K, 10)``,
            ``global_orient``, ``body_pose``, ``left_hand_pose``, ``right_hand_pose``,
            ``jaw_pose``, ``transl`` ``(K, T, ·)``; procedural: ``angles (K, T, 52, 3)``,
            ``transl (K, T, 3)``, ``betas (K, 4)``).
        support_vertices, support_faces: ``(V, 3)``, ``(F, 3)`` the closed mesh of the support
            the object stands on (a table, a shelf: :mod:`graspgen.geometry.support`), when there
            is one; ``metadata["support"]`` describes it.
    """

    markers: Tensor
    joints: Tensor
    grasp_markers: Tensor
    grasp_joints: Tensor
    marker_contact: Tensor
    object_contact: Tensor
    object_points: Tensor
    start_joints: Tensor
    object_vertices: Tensor | None = None
    object_faces: Tensor | None = None
    fps: float = 30.0
    metadata: dict = field(default_factory=dict)
    body_model: str | None = None
    body_vertices: Tensor | None = None
    body_faces: Tensor | None = None
    body_params: dict = field(default_factory=dict)
    support_vertices: Tensor | None = None
    support_faces: Tensor | None = None

    @property
    def num_samples(self) -> int:
        return self.markers.shape[0]

    @property
    def num_frames(self) -> int:
        return self.markers.shape[1]

    def to(self, *args, **kwargs) -> GraspMotion:
        def move(k, v):
            return v.to(device=v.to(*args, **kwargs).device) if k.endswith("faces") else v.to(*args, **kwargs)

        moved = {}
        for k, v in self.__dict__.items():
            if isinstance(v, Tensor):
                moved[k] = move(k, v)
            elif k == "body_params":
                moved[k] = {n: t.to(*args, **kwargs) for n, t in v.items()}
            else:
                moved[k] = v
        return GraspMotion(**moved)

    def sample(self, k: int) -> dict[str, np.ndarray]:
        """Arrays of motion ``k`` (numpy, for pictures and exports): ``joints (T, 22, 3)``,
        ``markers (T, 143, 3)``, ``grasp_markers (143, 3)``, ``marker_contact (143,)``, and with
        a body ``body_vertices (T, V, 3)``, ``body_faces (F, 3)`` (the procedural body's
        capsule skin built here from ``body_params``)."""
        if not 0 <= k < self.num_samples:
            raise IndexError(f"sample {k} out of range: the motion file has {self.num_samples} samples")
        out = {
            "joints": self.joints[k].detach().cpu().numpy(),
            "markers": self.markers[k].detach().cpu().numpy(),
            "grasp_markers": self.grasp_markers[k].detach().cpu().numpy(),
            "marker_contact": self.marker_contact[k].detach().cpu().numpy(),
        }
        if self.body_vertices is not None and self.body_faces is not None:
            out["body_vertices"] = self.body_vertices[k].detach().cpu().numpy()
            out["body_faces"] = self.body_faces.detach().cpu().numpy()
        elif self.body_model == "procedural" and {"angles", "transl", "betas"} <= set(self.body_params):
            out["body_vertices"], out["body_faces"] = self._procedural_surface(k)
        return out

    def _procedural_surface(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        from graspgen.body.procedural import ProceduralBody

        body = ProceduralBody()
        p = {name: v.detach().cpu().float() for name, v in self.body_params.items()}
        t = p["angles"].shape[1]
        with torch.no_grad():
            out = body.forward_angles(p["angles"][k], p["transl"][k], p["betas"][k].expand(t, -1), return_vertices=True)
        return out.vertices.numpy(), body.faces.numpy()

    # ---- file format ----------------------------------------------------------------------
    _ARRAYS = (
        "markers",
        "joints",
        "grasp_markers",
        "grasp_joints",
        "marker_contact",
        "object_contact",
        "object_points",
        "start_joints",
    )

    def save(self, path: str | os.PathLike) -> Path:
        """Write one ``.npz`` (compressed) atomically; returns the path.

        Keys: the tensors of this class as float32 arrays (``object_faces`` int64; the mesh
        keys only when there is a mesh), ``fps``, ``format`` = ``"graspgen-motion/1"`` and
        ``metadata`` (a JSON string); with a fitted body also ``body_model`` (str),
        ``body_vertices``, ``body_faces`` and ``body_param_<name>`` per parameter; with a
        support ``support_vertices`` (float32) and ``support_faces`` (int64).
        """
        arrays = {k: getattr(self, k).detach().cpu().float().numpy() for k in self._ARRAYS}
        if self.object_vertices is not None and self.object_faces is not None:
            arrays["object_vertices"] = self.object_vertices.detach().cpu().float().numpy()
            arrays["object_faces"] = self.object_faces.detach().cpu().long().numpy()
        if self.body_model is not None:
            arrays["body_model"] = np.asarray(self.body_model)
            if self.body_vertices is not None and self.body_faces is not None:
                arrays["body_vertices"] = self.body_vertices.detach().cpu().float().numpy()
                arrays["body_faces"] = self.body_faces.detach().cpu().long().numpy()
            for name, value in self.body_params.items():
                arrays[f"body_param_{name}"] = value.detach().cpu().float().numpy()
        if (self.support_vertices is None) != (self.support_faces is None):
            raise ValueError(
                "GraspMotion.save: support_vertices and support_faces go together; got only "
                + ("support_vertices" if self.support_faces is None else "support_faces")
            )
        if self.support_vertices is not None:
            arrays["support_vertices"] = self.support_vertices.detach().cpu().float().numpy()
            arrays["support_faces"] = self.support_faces.detach().cpu().long().numpy()
        arrays["fps"] = np.asarray(float(self.fps))
        arrays["format"] = np.asarray(MOTION_FORMAT)
        arrays["metadata"] = np.asarray(json.dumps(self.metadata, default=_json_default))
        return atomic_write_npz(path, arrays, what="motion file")

    @classmethod
    def load(cls, path: str | os.PathLike) -> GraspMotion:
        """Read a file written by :meth:`save` (never unpickles anything).

        Raises:
            FileNotFoundError: no such file.
            MotionFileError: not an ``.npz`` of this format, pickled contents, missing keys or
                inconsistent shapes (the message names the file and key).
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such motion file")
        if not zipfile.is_zipfile(path):
            raise MotionFileError(f"{path}: not an .npz file (a graspgen motion file is a zip of .npy arrays)")
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
        except ValueError as e:  # object arrays need pickle, which is never allowed here
            raise MotionFileError(
                f"{path}: refusing to read pickled data ({e}); "
                "a graspgen motion file holds numeric and string arrays only"
            ) from e
        except Exception as e:
            raise MotionFileError(f"{path}: not a readable .npz file ({type(e).__name__}: {e})") from e
        fmt = str(data.get("format", ""))
        if fmt != MOTION_FORMAT:
            raise MotionFileError(f"{path}: key 'format' is {fmt!r}, expected {MOTION_FORMAT!r}")
        missing = [k for k in (*cls._ARRAYS, "fps", "metadata") if k not in data]
        if missing:
            raise MotionFileError(f"{path}: missing keys {missing}")
        t = {k: torch.from_numpy(np.asarray(data[k])) for k in cls._ARRAYS}
        k_, frames = t["markers"].shape[:2] if t["markers"].dim() == 4 else (None, None)
        expected = {
            "markers": (k_, frames, 143, 3) if k_ else None,
            "joints": (k_, frames, 22, 3),
            "grasp_markers": (k_, 143, 3),
            "grasp_joints": (k_, 22, 3),
            "marker_contact": (k_, 143),
        }
        for key, shape in expected.items():
            if shape is None or tuple(t[key].shape) != shape:
                raise MotionFileError(
                    f"{path}: key {key!r} has shape {tuple(t[key].shape)}, expected {shape or '(K, T, 143, 3)'}"
                )
        try:
            metadata = json.loads(str(data["metadata"]))
        except json.JSONDecodeError as e:
            raise MotionFileError(f"{path}: key 'metadata' is not JSON ({e})") from e
        mesh = {}
        if "object_vertices" in data and "object_faces" in data:
            mesh = {
                "object_vertices": torch.from_numpy(data["object_vertices"]),
                "object_faces": torch.from_numpy(data["object_faces"]).long(),
            }
        if "body_model" in data:
            mesh["body_model"] = str(data["body_model"])
            mesh["body_params"] = {
                k[len("body_param_") :]: torch.from_numpy(v) for k, v in data.items() if k.startswith("body_param_")
            }
            if "body_vertices" in data and "body_faces" in data:
                bv = torch.from_numpy(data["body_vertices"])
                if bv.dim() != 4 or bv.shape[:2] != (k_, frames):
                    raise MotionFileError(
                        f"{path}: key 'body_vertices' has shape {tuple(bv.shape)}, expected ({k_}, {frames}, V, 3)"
                    )
                mesh["body_vertices"], mesh["body_faces"] = bv, torch.from_numpy(data["body_faces"]).long()
        mesh.update(_load_support(path, data))
        return cls(**t, **mesh, fps=float(data["fps"]), metadata=metadata)


def _load_support(path: Path, data: dict) -> dict:
    """``support_vertices (V, 3)`` and ``support_faces (F, 3)`` of a motion file, checked; ``{}``
    for a file without a support (older files too)."""
    keys = [k for k in ("support_vertices", "support_faces") if k in data]
    if not keys:
        return {}
    if len(keys) == 1:
        other = "support_faces" if keys[0] == "support_vertices" else "support_vertices"
        raise MotionFileError(f"{path}: key {keys[0]!r} without {other!r} (a support needs both)")
    v, f = np.asarray(data["support_vertices"]), np.asarray(data["support_faces"])
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0 or v.dtype.kind != "f":
        raise MotionFileError(
            f"{path}: key 'support_vertices' has shape {v.shape} ({v.dtype}), expected (V, 3) floats with V > 0"
        )
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.dtype.kind not in "iu":
        raise MotionFileError(
            f"{path}: key 'support_faces' has shape {f.shape} ({f.dtype}), expected (F, 3) integers with F > 0"
        )
    if f.min() < 0 or f.max() >= len(v):
        raise MotionFileError(
            f"{path}: key 'support_faces' indexes vertices [{f.min()}, {f.max()}], but 'support_vertices' has {len(v)}"
        )
    return {"support_vertices": torch.from_numpy(v), "support_faces": torch.from_numpy(f).long()}


def _json_default(x):
    if isinstance(x, Tensor):
        return x.tolist()
    if isinstance(x, np.ndarray | np.generic):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"metadata value of type {type(x).__name__} is not JSON-serialisable")
