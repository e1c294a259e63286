"""Left-hand grasps by mirroring: the reflection through a start body's sagittal plane, applied to
objects, start poses and whole :class:`~graspgen.pipeline.motion.GraspMotion` results.

The models grasp with the right hand. For a left-hand grasp the scene (object, start pose) is
reflected through the vertical plane that contains the start pelvis and the start body's facing
direction, a right-hand motion is generated for the mirrored scene, and the motion is reflected
back: the mirrored body's right hand is then the original body's left hand. Reflecting a body
means reflecting every point *and* swapping left and right (:mod:`graspgen.body.symmetry`), and,
since a reflection reverses orientation, re-winding every mesh's triangles so that normals still
point outward.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import torch
from torch import Tensor

from graspgen.body.joints import NUM_JOINTS, body_forward
from graspgen.body.symmetry import (
    joint_mirror_permutation,
    marker_mirror_permutation,
    mirror_procedural_angles,
)
from graspgen.geometry.support import BoxSupport, Support
from graspgen.pipeline.motion import GraspMotion
from graspgen.pipeline.objects import GraspObject

__all__ = [
    "SagittalMirror",
    "mirror_object",
    "mirror_start",
    "mirror_joints",
    "mirror_markers",
    "mirror_procedural_params",
    "mirror_motion",
    "mirror_support",
    "ReflectedSupport",
    "rewind_faces",
]


def _as_vector(x, n: int, name: str) -> Tensor:
    t = x.detach() if isinstance(x, Tensor) else torch.as_tensor(x)
    t = t.to(device="cpu", dtype=torch.float64)
    if t.shape != (n,) or not bool(torch.isfinite(t).all()):
        raise ValueError(f"SagittalMirror.{name} must be {n} finite numbers ({n},), got {t.tolist()} {tuple(t.shape)}")
    return t


@dataclass
class SagittalMirror:
    """The reflection through the vertical plane that contains ``origin`` and the horizontal
    direction ``heading`` — a standing body's sagittal plane when ``origin`` is its pelvis and
    ``heading`` its facing direction (:meth:`from_start`).

    The plane's normal is the body's right, ``n = (h_y, −h_x, 0)``; a point maps to
    ``x − 2 ((x − origin) · n) n``. It is its own inverse. Computed in float64, returned in the
    input's dtype.

    Attributes:
        origin: ``(3,)`` a point of the plane (its height does not matter: the plane is vertical).
        heading: ``(2,)`` the horizontal facing direction (x, y) in the plane; normalised here.
    """

    origin: Tensor
    heading: Tensor

    def __post_init__(self) -> None:
        self.origin = _as_vector(self.origin, 3, "origin")
        heading = _as_vector(self.heading, 2, "heading")
        norm = float(heading.norm())
        if not norm > 1e-8:
            raise ValueError(
                f"SagittalMirror.heading must be a non-zero horizontal direction (2,), got {heading.tolist()}"
            )
        self.heading = heading / norm

    @classmethod
    def from_start(cls, joints: Tensor) -> SagittalMirror:
        """The sagittal plane of a start body: through its pelvis, along its forward direction
        (``normalise(ẑ × (right_hip − left_hip))``, :func:`graspgen.body.joints.body_forward`).

        Args:
            joints: ``(22, 3)``, or ``(S, 22, 3)`` start poses of which the first defines the
                plane (one plane for the whole scene: the object is mirrored once).

        Raises:
            ValueError: another shape, or hips on one vertical line (no forward direction).
        """
        if not isinstance(joints, Tensor) or joints.dim() not in (2, 3) or joints.shape[-2:] != (NUM_JOINTS, 3):
            shape = tuple(joints.shape) if isinstance(joints, Tensor) else type(joints).__name__
            raise ValueError(f"start joints must be ({NUM_JOINTS}, 3) or (S, {NUM_JOINTS}, 3), got {shape}")
        first = (joints if joints.dim() == 2 else joints[0]).detach().to(torch.float64)
        if not bool(torch.isfinite(first).all()):
            raise ValueError("start joints hold NaN or inf")
        forward = body_forward(first)
        if not float(forward.norm()) > 0.5:
            raise ValueError(
                "start joints: left and right hip lie on one vertical line, the body has no forward direction"
            )
        return cls(first[0], forward[:2])

    @classmethod
    def from_dict(cls, d: dict) -> SagittalMirror:
        """From :meth:`to_dict`'s ``{"origin": [x, y, z], "heading": [hx, hy]}``."""
        return cls(torch.tensor(d["origin"], dtype=torch.float64), torch.tensor(d["heading"], dtype=torch.float64))

    def to_dict(self) -> dict:
        """``{"origin": [x, y, z], "heading": [hx, hy]}`` (JSON-serialisable)."""
        return {"origin": self.origin.tolist(), "heading": self.heading.tolist()}

    @property
    def normal(self) -> Tensor:
        """``(3,)`` float64 unit normal of the plane: the body's right, ``(h_y, −h_x, 0)``."""
        h = self.heading
        return torch.stack([h[1], -h[0], torch.zeros((), dtype=h.dtype)])

    @property
    def normal_angle(self) -> float:
        """φ, radians: the normal is ``(cos φ, sin φ, 0)``, so the reflection is ``Rz(φ) S Rz(−φ)``
        with ``S = diag(−1, 1, 1)``."""
        n = self.normal
        return math.atan2(float(n[1]), float(n[0]))

    @property
    def yaw_offset(self) -> float:
        """``2φ`` radians: a turn about the vertical by ``γ`` mirrors to a turn by ``2φ − γ``
        (``M Rz(γ) S = Rz(2φ − γ)``); the procedural pelvis' yaw maps that way."""
        return 2.0 * self.normal_angle

    @property
    def matrix(self) -> Tensor:
        """``(3, 3)`` float64 linear part ``M = I − 2 n nᵀ`` (symmetric, orthogonal, det −1)."""
        n = self.normal
        return torch.eye(3, dtype=torch.float64) - 2.0 * torch.outer(n, n)

    @property
    def rotation(self) -> Tensor:
        """The same ``(3, 3)`` matrix as :attr:`matrix` (an improper rotation: det −1)."""
        return self.matrix

    def points(self, x: Tensor) -> Tensor:
        """Reflect points ``(..., 3)`` → ``(..., 3)`` (same dtype and device)."""
        _check_last(x, "points")
        x64 = x.to(torch.float64)
        n, o = self.normal.to(x.device), self.origin.to(x.device)
        return (x64 - 2.0 * ((x64 - o) @ n)[..., None] * n).to(x.dtype)

    def vectors(self, v: Tensor) -> Tensor:
        """Reflect directions ``(..., 3)`` (normals, displacements; no translation) → ``(..., 3)``."""
        _check_last(v, "vectors")
        v64 = v.to(torch.float64)
        n = self.normal.to(v.device)
        return (v64 - 2.0 * (v64 @ n)[..., None] * n).to(v.dtype)

    def same_plane(self, other: SagittalMirror, tol: float = 1e-6) -> bool:
        """Whether ``other`` is this reflection (the same plane, either heading sign)."""
        n, m = self.normal, other.normal
        parallel = float(torch.cross(n, m, dim=0).norm()) < tol
        return parallel and abs(float((other.origin - self.origin) @ n)) < tol


def _check_last(x, what: str) -> None:
    if not isinstance(x, Tensor) or x.dim() < 1 or x.shape[-1] != 3:
        shape = tuple(x.shape) if isinstance(x, Tensor) else type(x).__name__
        raise ValueError(f"SagittalMirror.{what}: expected a (..., 3) tensor, got {shape}")


def rewind_faces(faces: Tensor) -> Tensor:
    """``(F, 3)`` → ``(F, 3)`` triangles with their order reversed (``(a, b, c)`` → ``(a, c, b)``):
    a reflection turns a mesh's outward normals inward, re-winding turns them back."""
    if not isinstance(faces, Tensor) or faces.dim() < 1 or faces.shape[-1] != 3:
        shape = tuple(faces.shape) if isinstance(faces, Tensor) else type(faces).__name__
        raise ValueError(f"faces must be (F, 3) triangle indices, got {shape}")
    return faces[..., [0, 2, 1]].clone()


def mirror_joints(joints: Tensor, m: SagittalMirror) -> Tensor:
    """``(..., 22, 3)`` → ``(..., 22, 3)``: reflected, left and right joints swapped."""
    if not isinstance(joints, Tensor) or joints.dim() < 2 or joints.shape[-2:] != (NUM_JOINTS, 3):
        shape = tuple(joints.shape) if isinstance(joints, Tensor) else type(joints).__name__
        raise ValueError(f"joints must be (..., {NUM_JOINTS}, 3), got {shape}")
    return m.points(joints)[..., joint_mirror_permutation().to(joints.device), :]


def mirror_markers(markers: Tensor, m: SagittalMirror, marker_set: str = "f15_p22") -> Tensor:
    """``(..., N, 3)`` → ``(..., N, 3)``: reflected, left and right markers swapped (N = 143 for
    ``f15_p22``)."""
    perm = marker_mirror_permutation(marker_set)
    if not isinstance(markers, Tensor) or markers.dim() < 2 or markers.shape[-2:] != (len(perm), 3):
        shape = tuple(markers.shape) if isinstance(markers, Tensor) else type(markers).__name__
        raise ValueError(f"markers must be (..., {len(perm)}, 3) (marker set {marker_set}), got {shape}")
    return m.points(markers)[..., perm.to(markers.device), :]


def mirror_object(obj: GraspObject, m: SagittalMirror) -> GraspObject:
    """The object reflected: points ``(P, 3)`` and mesh vertices ``(V, 3)`` reflected, normals
    reflected as directions, faces ``(F, 3)`` re-wound so that the mesh still faces outward; the
    same name."""
    if not isinstance(obj, GraspObject):
        raise TypeError(f"mirror_object needs a GraspObject, got {type(obj).__name__}")
    return GraspObject(
        m.points(obj.points),
        m.vectors(obj.normals),
        None if obj.vertices is None else m.points(obj.vertices),
        None if obj.faces is None else rewind_faces(obj.faces),
        name=obj.name,
    )


def mirror_start(
    joints: Tensor, markers: Tensor | None, m: SagittalMirror, marker_set: str = "f15_p22"
) -> tuple[Tensor, Tensor | None]:
    """Start poses reflected, left and right swapped.

    Args:
        joints: ``(S, 22, 3)`` (or ``(22, 3)``).
        markers: ``(S, 143, 3)`` (or ``(143, 3)``), or ``None``.

    Returns:
        ``(joints (S, 22, 3), markers (S, 143, 3) | None)``.
    """
    return mirror_joints(joints, m), None if markers is None else mirror_markers(markers, m, marker_set)


_PROCEDURAL_KEYS = ("angles", "transl", "betas")


def mirror_procedural_params(params: dict[str, Tensor], m: SagittalMirror) -> dict[str, Tensor]:
    """The procedural body's parameters of the mirrored motions: forward kinematics of the result
    gives the reflected joints and markers, left and right swapped.

    Every joint but the root is mirrored in its own frame (:func:`mirror_procedural_angles`:
    counterpart's angles, β and γ negated). The root's global rotation ``R`` becomes
    ``M R S`` (``M`` the world reflection, ``S = diag(−1, 1, 1)`` the body's own); with
    ``M = Rz(φ) S Rz(−φ)`` that is ``Rz(2φ − γ) Ry(−β) Rx(α)`` — in closed form, so no Euler
    branch is chosen and a continuous yaw stays continuous. Each sequence's yaw is then shifted
    by one multiple of 2π so that its first frame lies in (−π, π] (mirroring twice gives back a
    yaw whose first frame lies there). The rest pelvis lies on the vertical through the origin
    and ``M`` keeps heights, so the displacement ``transl`` maps like a point.

    Args:
        params: ``angles (K, T, 52, 3)`` (any leading shape ending in the frame axis T; a single
            pose is ``(1, 52, 3)``), ``transl (K, T, 3)``, ``betas (K, 4)`` (unchanged).

    Returns:
        the same keys, same dtypes.

    Raises:
        ValueError: a key other than these, or wrong shapes.
    """
    unknown = sorted(set(params) - set(_PROCEDURAL_KEYS))
    if unknown:
        raise ValueError(
            f"procedural body_params: cannot mirror key(s) {unknown}; expected only {list(_PROCEDURAL_KEYS)}"
        )
    out = {k: v.clone() for k, v in params.items()}
    if "angles" in params:
        angles = params["angles"]
        if angles.dim() < 3:
            raise ValueError(
                f"body_params['angles'] must be (K, T, 52, 3) (at least (T, 52, 3)), got {tuple(angles.shape)}"
            )
        mirrored = mirror_procedural_angles(angles.to(torch.float64))
        yaw = mirrored[..., 0, 2] + m.yaw_offset  # −γ from the body's own mirror, + 2φ
        first = yaw[..., :1]
        yaw = yaw - 2 * math.pi * torch.ceil((first - math.pi) / (2 * math.pi))
        mirrored[..., 0, 2] = yaw
        out["angles"] = mirrored.to(angles.dtype)
    if "transl" in params:
        out["transl"] = m.points(params["transl"])
    return out


def _swap_side(x):
    return {"left": "right", "right": "left"}.get(x, x) if isinstance(x, str) else x


def _mirror_metadata(metadata: dict, m: SagittalMirror) -> dict:
    """A deep copy with the feet of the gait plans swapped, the walks' paths reflected and the
    plane recorded under
    ``"mirror"``; mirroring again through the same plane removes the record."""
    out = copy.deepcopy(metadata)
    for plan in out.get("steps") or []:
        if not isinstance(plan, dict):
            continue
        if "first_foot" in plan:
            plan["first_foot"] = _swap_side(plan["first_foot"])
        for swing in plan.get("swings") or []:
            if isinstance(swing, dict) and "foot" in swing:
                swing["foot"] = _swap_side(swing["foot"])
    walk = out.get("walk")
    if isinstance(walk, dict) and walk.get("path"):  # the walks' corners (x, y) on the floor
        walk["path"] = [
            m.points(torch.tensor([[*xy, 0.0] for xy in path], dtype=torch.float64))[:, :2].tolist()
            for path in walk["path"]
        ]
    before = out.get("mirror")
    if before is None:
        out["mirror"] = m.to_dict()
    elif m.same_plane(SagittalMirror.from_dict(before)):
        del out["mirror"]  # mirrored back: the motion is the original's again
    else:
        raise ValueError(
            f"motion metadata says it was already mirrored through another plane ({before}); mirror it back "
            "through that plane first (two reflections are a turn, not a mirror)"
        )
    return out


# Field-name suffixes of GraspMotion and what mirroring does to them. Extra fields of a subclass
# (e.g. a support's ``support_vertices``/``support_faces``) follow the same rules by name;
# fields matching none are copied unchanged.
def _generic(name: str, value, m: SagittalMirror, marker_set: str):
    if not isinstance(value, Tensor):
        return copy.deepcopy(value)
    last = name.rsplit("_", 1)[-1]
    if last == "markers":
        return mirror_markers(value, m, marker_set)
    if last == "joints":
        return mirror_joints(value, m)
    if last in ("vertices", "points"):
        return m.points(value)
    if last == "normals":
        return m.vectors(value)
    if last == "faces":
        return rewind_faces(value)
    return value.clone()


def mirror_motion(motion: GraspMotion, m: SagittalMirror, marker_set: str = "f15_p22") -> GraspMotion:
    """The motions reflected through ``m``, left and right swapped (same class, a new object).

    * markers, joints, grasp_markers, grasp_joints, start_joints: reflected and permuted
      (:func:`mirror_markers`, :func:`mirror_joints`); marker_contact ``(K, 143)`` permuted;
      object_contact unchanged (the object points keep their order); object_points and
      object / body vertices reflected, their faces re-wound (:func:`rewind_faces`).
    * body_params of the procedural body: :func:`mirror_procedural_params` (forward kinematics
      of the result equals the mirrored markers and joints; the capsule skin
      :meth:`GraspMotion.sample` rebuilds from them is the mirrored skin).
    * metadata: a deep copy with left/right swapped in ``"steps"`` (``first_foot`` and every
      swing's ``foot``) and the plane recorded as ``metadata["mirror"] = m.to_dict()`` (mirroring
      back through the same plane removes it, so this is an involution). ``metadata["hand"]`` is
      left to the caller.
    * any other dataclass field (a subclass's): by its name's last word, ``*_markers`` and
      ``*_joints`` as above, ``*_vertices``/``*_points`` reflected, ``*_normals`` reflected as
      directions, ``*_faces`` re-wound; anything else copied unchanged.

    Raises:
        ValueError: ``body_model == "smplx"`` (SMPL-X is fitted after mirroring: mirror the
            procedural motion, then fit), body parameters of another body, or a motion already
            mirrored through another plane.
    """
    if not isinstance(motion, GraspMotion):
        raise TypeError(f"mirror_motion needs a GraspMotion, got {type(motion).__name__}")
    if motion.body_model == "smplx":
        raise ValueError(
            "mirror_motion: cannot mirror SMPL-X parameters; SMPL-X is fitted after mirroring (mirror the "
            "procedural or marker-only motion, then fit SMPL-X to the mirrored markers)"
        )
    if motion.body_params and motion.body_model != "procedural":
        raise ValueError(
            f"mirror_motion: body_params of body_model {motion.body_model!r} cannot be mirrored "
            "(only the procedural body's)"
        )
    changes = {}
    for f in dataclasses.fields(motion):
        value = getattr(motion, f.name)
        if f.name == "marker_contact":
            changes[f.name] = value[..., marker_mirror_permutation(marker_set).to(value.device)]
        elif f.name == "object_contact":
            changes[f.name] = value.clone()
        elif f.name == "body_params":
            changes[f.name] = mirror_procedural_params(value, m) if value else {}
        elif f.name == "metadata":
            changes[f.name] = _mirror_metadata(value, m)
        else:
            changes[f.name] = _generic(f.name, value, m, marker_set)
    return dataclasses.replace(motion, **changes)


def mirror_support(support, m: SagittalMirror):
    """A support (:class:`graspgen.geometry.support.Support`) reflected through the plane:
    a :class:`~graspgen.geometry.support.BoxSupport` stays a box (a box is its own mirror image,
    so only its centre and the direction of its sides move), any other support is read through
    the reflection (:class:`ReflectedSupport`: its own distance field, no second one built).
    ``None`` stays ``None``."""
    if support is None:
        return None
    if isinstance(support, ReflectedSupport) and m.same_plane(support.mirror):
        return support.original
    if isinstance(support, BoxSupport):
        centre = m.points(torch.tensor([*support.centre_xy, 0.0], dtype=torch.float64))
        axis = m.vectors(torch.tensor([math.cos(support.yaw), math.sin(support.yaw), 0.0], dtype=torch.float64))
        return BoxSupport(
            centre[:2].tolist(), support.size, support.height, math.atan2(float(axis[1]), float(axis[0])),
            support.thickness, support.name,
        )  # fmt: skip
    return ReflectedSupport(support, m)


class ReflectedSupport(Support):
    """A support seen through a :class:`SagittalMirror`: distances are those of the original
    at the reflected points (a reflection keeps distances), the mesh and footprint are
    reflected (faces re-wound, the footprint's order reversed to stay counter-clockwise)."""

    def __init__(self, original, mirror: SagittalMirror) -> None:
        self.original, self.mirror = original, mirror
        self.name = getattr(original, "name", "support")

    def signed_distance(self, points: Tensor) -> Tensor:
        return self.original.signed_distance(self.mirror.points(points))

    @property
    def vertices(self) -> Tensor:
        return self.mirror.points(self.original.vertices)

    @property
    def faces(self) -> Tensor:
        return rewind_faces(self.original.faces)

    def footprint(self) -> Tensor:
        corners = torch.as_tensor(self.original.footprint(), dtype=torch.float64)
        flat = torch.cat([corners, torch.zeros_like(corners[:, :1])], -1)
        return self.mirror.points(flat)[:, :2].flip(0)

    def top_height(self, xy: Tensor) -> Tensor:
        flat = torch.cat([xy, torch.zeros_like(xy[..., :1])], -1)
        return self.original.top_height(self.mirror.points(flat)[..., :2])

    def to_dict(self) -> dict:
        return {"type": "reflected", "original": self.original.to_dict(), "mirror": self.mirror.to_dict()}
