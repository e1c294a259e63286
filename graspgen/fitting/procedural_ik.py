"""The procedural body posed in closed form from markers and joints, and its shape from bone lengths.

:func:`solve_pose` finds every bone's world rotation by a weighted Kabsch (orthogonal Procrustes)
fit of the points the bone carries — its markers and its child joints, at their bone-local rest
offsets — to where they are, parents first, so each bone is solved from where its parent put its
joint. It takes no iterations over the pose, so a whole batch of motions (``K·T`` bodies) is
posed in milliseconds; :func:`~graspgen.fitting.fit_procedural` is the slower, tighter fit. A
bone whose points cannot fix its twist (one child and no marker, e.g. the neck) is pulled
towards its parent's orientation by a small prior. Without markers, a bone whose one child is
a hinge (upper arm, thigh) takes its twist from where the grandchild (wrist, ankle) is. Every
local rotation is kept inside the body's joint limits. The fingers are not solved: they take
the given angles.

:func:`fit_betas` finds the shape ``betas (4,)`` whose bone lengths match given joints, so that
one person (the start pose of a motion) can be carried through a whole motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from graspgen.body.joints import JOINT_NAMES, JOINT_PARENTS, NUM_JOINTS
from graspgen.body.procedural import NUM_ALL_JOINTS, NUM_SHAPE_PARAMS, ProceduralBody, ProceduralOutput
from graspgen.fitting.optim import gauss_newton
from graspgen.geometry.rotations import axis_angle_to_matrix, euler_to_matrix, matrix_to_euler

__all__ = ["ProceduralPose", "euler_within_limits", "fit_betas", "solve_pose", "weighted_kabsch"]

#: Index of the first finger joint in the procedural skeleton (22 body joints come first).
FIRST_FINGER = NUM_JOINTS
#: The bones whose one child is a hinge: the upper arms (elbows) and thighs (knees).
HINGED = ("left_shoulder", "right_shoulder", "left_hip", "right_hip")
#: A limb bent less than this (perpendicular offset of the grandchild, metres) keeps its twist.
STRAIGHT_LIMB = 0.01


@dataclass
class ProceduralPose:
    """Procedural-body parameters of ``B`` bodies.

    Attributes:
        angles: ``(B, 52, 3)`` Euler angles (joint 0: global orientation).
        transl: ``(B, 3)`` pelvis displacement from its rest position (what
            :meth:`ProceduralBody.forward_angles` takes).
        betas: ``(B, 4)`` shape.
    """

    angles: Tensor
    transl: Tensor
    betas: Tensor

    def forward(self, body: ProceduralBody, return_vertices: bool = False) -> ProceduralOutput:
        """Forward kinematics of these bodies."""
        return body.forward_angles(self.angles, self.transl, self.betas, return_vertices=return_vertices)

    def pelvis(self, body: ProceduralBody) -> Tensor:
        """``(B, 3)`` world pelvis positions (the rest pelvis height plus ``transl``)."""
        rest = body.rest_pelvis_height(self.betas, len(self.betas)).to(self.transl)
        return self.transl + torch.stack([torch.zeros_like(rest), torch.zeros_like(rest), rest], -1)


def weighted_kabsch(source: Tensor, target: Tensor, weights: Tensor, prior: Tensor | None = None) -> Tensor:
    """Rotations ``R (B, 3, 3)`` maximising ``Σ_i w_i target_i · (R source_i) + tr(Rᵀ prior)``.

    Args:
        source: ``(B, N, 3)`` points in the bone's rest frame; target: ``(B, N, 3)`` where they
            are, relative to the bone's joint; weights: ``(N,)`` or ``(B, N)``.
        prior: ``(B, 3, 3)`` a (scaled) rotation to lean towards when the points leave a
            rotation undetermined.

    Returns:
        ``(B, 3, 3)`` proper rotations (det = +1).

    Points rotated a quarter turn about z are fitted exactly:

    >>> import math, torch
    >>> from graspgen.geometry.rotations import rotation_about_z
    >>> r = rotation_about_z(torch.tensor([math.pi / 2]))
    >>> src = torch.tensor([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]])
    >>> bool(torch.allclose(weighted_kabsch(src, src @ r.transpose(1, 2), torch.ones(3)), r, atol=1e-6))
    True
    """
    w = weights if weights.dim() == 2 else weights.expand(source.shape[0], -1)
    m = (target * w[..., None]).transpose(1, 2) @ source  # Σ w y xᵀ, (B, 3, 3)
    if prior is not None:
        m = m + prior
    u, _, vt = torch.linalg.svd(m.double())
    d = torch.sign(torch.linalg.det(u @ vt))
    d = torch.where(d == 0, torch.ones_like(d), d)
    fix = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], -1))
    return (u @ fix @ vt).to(source.dtype)


def _wrap(x: Tensor) -> Tensor:
    return torch.remainder(x + torch.pi, 2 * torch.pi) - torch.pi


def euler_within_limits(matrix: Tensor, limits: Tensor, clamp: bool = True) -> Tensor:
    """Euler angles ``(..., 3)`` of rotations ``(..., 3, 3)`` inside ``limits (..., 3, 2)``.

    A rotation has two Euler triples, ``(α, β, γ)`` with ``|β| ≤ π/2`` (what
    :func:`~graspgen.geometry.rotations.matrix_to_euler` returns) and ``(α + π, π − β, γ + π)``;
    joint limits may admit either (a shoulder's β reaches past π/2). The one closer to the limits
    is kept, then clamped into them (``clamp=False``: kept as it is, so that it gives back the
    same rotation).
    """
    a = matrix_to_euler(matrix)
    b = _wrap(a + torch.tensor([torch.pi, 0.0, torch.pi], dtype=a.dtype, device=a.device))
    b = torch.stack([b[..., 0], _wrap(torch.pi - a[..., 1]), b[..., 2]], -1)
    lo, hi = limits[..., 0], limits[..., 1]

    def outside(x: Tensor) -> Tensor:
        return ((lo - x).clamp_min(0) + (x - hi).clamp_min(0)).sum(-1, keepdim=True)

    best = torch.where(outside(b) < outside(a), b, a)
    return torch.maximum(torch.minimum(best, hi), lo) if clamp else best


def fit_betas(joints: Tensor, body: ProceduralBody | None = None, iterations: int = 50, prior: float = 1e-6) -> Tensor:
    """Shape parameters whose bone lengths match ``joints``.

    Minimises ``Σ_bones (|offset_c(betas)| − |joint_c − joint_parent(c)|)² + prior·|betas|²`` over
    the 21 bones of the 22-joint skeleton (damped Gauss–Newton, :func:`graspgen.fitting.optim.gauss_newton`;
    four parameters per body, every body of the batch on its own).

    Args:
        joints: ``(B, 22, 3)`` (or ``(22, 3)``) bodies in any pose.

    Returns:
        ``(B, 4)`` (or ``(4,)``) betas: height, legs, arms, girth.
    """
    single = joints.dim() == 2
    j = joints[None] if single else joints
    if j.dim() != 3 or j.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"joints must be (B, {NUM_JOINTS}, 3) or ({NUM_JOINTS}, 3), got {tuple(joints.shape)}")
    body = body or ProceduralBody().to(joints.device)
    children = torch.arange(1, NUM_JOINTS, device=j.device)
    parents = torch.tensor(JOINT_PARENTS[1:], device=j.device)
    target = (j[:, children] - j[:, parents]).norm(dim=-1).detach().float()  # (B, 21)

    def residuals(betas: Tensor) -> Tensor:  # (B, 4) → (B, 21 + 4)
        off, _, _ = body.scaled_offsets(betas, len(betas))
        return torch.cat([off[:, 1:NUM_JOINTS].norm(dim=-1) - target, math.sqrt(prior) * betas], -1)

    betas = torch.zeros(len(j), NUM_SHAPE_PARAMS, device=j.device)
    out = gauss_newton(residuals, betas, iterations=iterations).to(joints.dtype)
    return out[0] if single else out


def _hinge_twist(rot: Tensor, off: Tensor, limits: Tensor, hinge: tuple[int, int], grand: Tensor) -> Tensor:
    """Turn bones ``rot (B, 3, 3)`` about their child axis so that the grandchild, where it is
    (``grand (B, 3)``, relative to the bone's joint), lies in the plane in which the child hinge
    bends it (the bend halfway through the child's range fixes which side). A limb that is
    nearly straight keeps its twist."""
    child, g = hinge
    axis_local = torch.nn.functional.normalize(off[:, child], dim=-1)
    bent = off[:, child] + (euler_to_matrix(limits[child].mean(-1)).to(off) @ off[:, g, :, None])[..., 0]

    def perpendicular(x: Tensor, a: Tensor) -> Tensor:
        return x - (x * a).sum(-1, keepdim=True) * a

    axis = (rot @ axis_local[..., None])[..., 0]
    want = perpendicular(grand, axis)
    have = perpendicular((rot @ bent[..., None])[..., 0], axis)
    angle = torch.atan2((torch.cross(have, want, dim=-1) * axis).sum(-1), (have * want).sum(-1))
    angle = torch.where(want.norm(dim=-1) > STRAIGHT_LIMB, angle, torch.zeros_like(angle))
    turn = axis_angle_to_matrix(axis * angle[:, None])
    return turn @ rot


def _bone_points(body: ProceduralBody) -> dict[int, tuple[list[int], list[int], tuple[int, int] | None]]:
    """For each of the 22 body bones: ``(marker indices, child joint indices, hinge)`` it carries;
    ``hinge = (child, grandchild)`` when the bone has one child that has one child."""
    bones = body.marker_bones.tolist()
    children = {b: [c for c in range(1, NUM_JOINTS) if JOINT_PARENTS[c] == b] for b in range(NUM_JOINTS)}
    out = {}
    for b in range(NUM_JOINTS):
        markers = [i for i, owner in enumerate(bones) if owner == b]
        hinge = (children[b][0], children[children[b][0]][0]) if JOINT_NAMES[b] in HINGED else None
        out[b] = (markers, children[b], hinge)
    return out


def solve_pose(
    body: ProceduralBody,
    betas: Tensor,
    joints: Tensor | None = None,
    markers: Tensor | None = None,
    fingers: Tensor | None = None,
    joint_weight: float = 3.0,
    marker_weight: float = 1.0,
    prior_weight: float = 0.02,
) -> ProceduralPose:
    """Pose the procedural body of shape ``betas`` onto joints and/or markers, in closed form.

    Args:
        betas: ``(B, 4)`` or ``(4,)`` (shared by all bodies).
        joints: ``(B, 22, 3)`` world joints, or ``None``.
        markers: ``(B, 143, 3)`` world markers (``f15_p22``), or ``None``; at least one is needed.
        fingers: ``(B, 30, 3)`` or ``(30, 3)`` Euler angles of the 30 finger joints (left then
            right); the relaxed hand of :meth:`ProceduralBody.neutral_angles` when omitted.
        joint_weight, marker_weight: weight of a joint and of a marker in each bone's fit.
        prior_weight: how strongly a bone leans towards its parent's orientation, relative to
            one point 10 cm from its joint.

    Returns:
        :class:`ProceduralPose`; the pelvis joint lands on the given pelvis (or, from markers
        alone, where the pelvis markers put it).
    """
    if joints is None and markers is None:
        raise ValueError("solve_pose needs joints, markers or both")
    ref = joints if joints is not None else markers
    b, dev, dt = ref.shape[0], ref.device, ref.dtype
    if joints is not None and joints.shape[1:] != (NUM_JOINTS, 3):
        raise ValueError(f"joints must be (B, {NUM_JOINTS}, 3), got {tuple(joints.shape)}")
    n_markers = len(body.marker_set)
    if markers is not None and markers.shape[1:] != (n_markers, 3):
        raise ValueError(f"markers must be (B, {n_markers}, 3), got {tuple(markers.shape)}")
    betas = betas.to(device=dev, dtype=dt)
    betas = betas.expand(b, -1) if betas.dim() == 1 else betas
    off, moff, _ = body.scaled_offsets(betas, b)
    off, moff = off.to(dt), moff.to(dt)
    limits = body.angle_limits.to(dt)
    carried = _bone_points(body)
    g = [None] * NUM_JOINTS
    p = [None] * NUM_JOINTS
    local = torch.zeros(b, NUM_ALL_JOINTS, 3, dtype=dt, device=dev)
    prior_scale = prior_weight * 0.01  # one point of weight prior_weight at 10 cm

    def gather(bone: int) -> tuple[Tensor, Tensor, Tensor]:
        m_idx, children, _ = carried[bone]
        src, dst, w = [], [], []
        if markers is not None and m_idx:
            src.append(moff[:, m_idx])
            dst.append(markers[:, m_idx])
            w.append(torch.full((len(m_idx),), marker_weight, dtype=dt, device=dev))
        if joints is not None and children:
            src.append(off[:, children])
            dst.append(joints[:, children])
            w.append(torch.full((len(children),), joint_weight, dtype=dt, device=dev))
        if not src:
            return (torch.zeros(b, 0, 3, dtype=dt, device=dev),) * 2 + (torch.zeros(0, dtype=dt, device=dev),)
        return torch.cat(src, 1), torch.cat(dst, 1), torch.cat(w)

    # Root: about the given pelvis joint; from markers alone, rotation and position together
    # (weighted centroids).
    src, dst, w = gather(0)
    if joints is not None:
        p[0] = joints[:, 0]
        g[0] = weighted_kabsch(src, dst - p[0][:, None], w)
    else:
        wn = w / w.sum()
        src_c = (src * wn[None, :, None]).sum(1, keepdim=True)
        dst_c = (dst * wn[None, :, None]).sum(1, keepdim=True)
        g[0] = weighted_kabsch(src - src_c, dst - dst_c, w)
        p[0] = dst_c[:, 0] - (g[0] @ src_c[:, 0, :, None])[..., 0]
    local[:, 0] = matrix_to_euler(g[0])

    for level in body._levels[1:]:
        for bone in (j for j in level if j < NUM_JOINTS):
            parent = JOINT_PARENTS[bone]
            p[bone] = p[parent] + (g[parent] @ off[:, bone, :, None])[..., 0]
            src, dst, w = gather(bone)
            prior = g[parent] * prior_scale
            rot = weighted_kabsch(src, dst - p[bone][:, None], w, prior) if len(w) else g[parent]
            hinge = carried[bone][2]
            if hinge is not None and joints is not None and (markers is None or not carried[bone][0]):
                rot = _hinge_twist(rot, off, limits, hinge, joints[:, hinge[1]] - p[bone])
            euler = euler_within_limits(g[parent].transpose(1, 2) @ rot, limits[bone])
            local[:, bone] = euler
            g[bone] = g[parent] @ euler_to_matrix(euler)

    if fingers is None:
        fingers = body.neutral[FIRST_FINGER:].to(dt)
    local[:, FIRST_FINGER:] = fingers.to(device=dev, dtype=dt).expand(b, -1, -1)
    rest = body.rest_pelvis_height(betas, b).to(dt)
    transl = p[0] - torch.stack([torch.zeros_like(rest), torch.zeros_like(rest), rest], -1)
    return ProceduralPose(local, transl, betas)
