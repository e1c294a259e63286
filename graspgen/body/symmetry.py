"""Left/right symmetry of the marker set, the joints and the procedural body's pose.

The pipeline's models grasp with the right hand; a left-hand grasp is made by mirroring the
scene, generating a right-hand grasp and mirroring the result back. Mirroring a body is a
reflection of its points *and* a swap of every left quantity with its right counterpart: the
reflected left wrist is where the mirrored body's right wrist is. This module gives those swaps
as index permutations, and the mirror of a procedural pose (:mod:`graspgen.body.procedural`)
through its own sagittal plane x = 0.

A permutation ``perm`` here maps an index to its counterpart: mirrored markers are
``reflect(markers)[..., perm, :]`` — marker ``i`` of the mirrored body sits where marker
``perm[i]`` of the original was, reflected. Every permutation is an involution (``perm[perm]``
is the identity); central markers and joints map to themselves.
"""

from __future__ import annotations

from functools import cache

import torch
from torch import Tensor

from graspgen.body.joints import JOINT_NAMES
from graspgen.body.markers import load_marker_set

__all__ = [
    "marker_mirror_permutation",
    "joint_mirror_permutation",
    "procedural_joint_mirror_permutation",
    "mirror_procedural_angles",
    "SAGITTAL_TOLERANCE",
]

SAGITTAL_TOLERANCE = 1e-6
"""Metres a rest-pose marker or joint of the procedural body, reflected through x = 0, may lie from
its counterpart (the body is built symmetric, so the only error is float round-off)."""


def _check_involution(perm: list[int], what: str) -> None:
    n = len(perm)
    if sorted(perm) != list(range(n)):
        raise AssertionError(f"{what} mirror permutation is not a bijection of {n} indices: {perm}")
    bad = [i for i in range(n) if perm[perm[i]] != i]
    if bad:
        raise AssertionError(f"{what} mirror permutation is not an involution at indices {bad}")


def _swap_name(name: str) -> str | None:
    """The joint name of the other side (``left_x`` ↔ ``right_x``), ``None`` for a central joint."""
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a) :]
    return None


def _names_permutation(names: tuple[str, ...] | list[str], what: str) -> list[int]:
    index = {n: i for i, n in enumerate(names)}
    perm = []
    for name in names:
        other = _swap_name(name)
        if other is not None and other not in index:
            raise AssertionError(f"{what}: joint {name!r} has no counterpart {other!r}")
        perm.append(index[other] if other is not None else index[name])
    _check_involution(perm, what)
    return perm


@cache
def _rest_pose(marker_set: str) -> tuple[Tensor, Tensor]:
    """Rest-pose ``(markers (N, 3), all joints (52, 3))`` of the procedural body, float64."""
    from graspgen.body.procedural import NUM_ALL_JOINTS, ProceduralBody

    body = ProceduralBody(marker_set).double()
    with torch.no_grad():
        out = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3, dtype=torch.float64))
    return out.markers[0], out.all_joints[0]


def _reflect_x(x: Tensor) -> Tensor:
    return x * torch.tensor([-1.0, 1.0, 1.0], dtype=x.dtype)


def _verify_on_rest(points: Tensor, perm: list[int], what: str, names) -> None:
    """Raise unless the rest ``points (N, 3)`` reflected through x = 0 land on their counterparts."""
    err = (_reflect_x(points)[perm] - points).norm(dim=-1)
    bad = torch.nonzero(err > SAGITTAL_TOLERANCE).flatten().tolist()
    if bad:
        shown = ", ".join(f"{names[i]} ({float(err[i]):.2e} m)" for i in bad[:5])
        raise AssertionError(f"{what}: mirrored rest positions miss their counterparts: {shown}")


@cache
def _marker_permutation(marker_set: str) -> tuple[int, ...]:
    ms = load_marker_set(marker_set)
    names = ms.names
    index = {n: i for i, n in enumerate(names)}
    perm: list[int | None] = [None] * len(names)
    # Palm markers have numbers, not sides: the k-th of the left palm pairs with the k-th of the
    # right (the procedural body places them so; SAGA's palm_5 subsets keep the same offset).
    left_palm, right_palm = ms.groups["left_palm"].tolist(), ms.groups["right_palm"].tolist()
    if len(left_palm) != len(right_palm):
        raise AssertionError(f"marker set {marker_set}: {len(left_palm)} left and {len(right_palm)} right palm markers")
    for a, b in zip(left_palm, right_palm, strict=True):
        perm[a], perm[b] = b, a
    # SAGA's names carry the side as an L/R prefix (LHEL/RHEL, LIDX1/RIDX1, ...).
    for i, name in enumerate(names):
        if perm[i] is None and name[:1] in ("L", "R"):
            other = ("R" if name[0] == "L" else "L") + name[1:]
            if other in index:
                perm[i] = index[other]
    # The rest (C7, STRN, the mouth ring MTH1–8, the chin CHN1/CHN2, ...) do not say their side in
    # their name: pair each with the marker nearest to its reflection on the procedural rest pose.
    rest, _ = _rest_pose(marker_set)
    mirrored = _reflect_x(rest)
    open_ids = [i for i in range(len(names)) if perm[i] is None]
    if open_ids:
        candidates = torch.tensor(open_ids)
        d = torch.cdist(mirrored[candidates], rest[candidates])
        for row, i in enumerate(open_ids):
            perm[i] = open_ids[int(d[row].argmin())]
    full = [int(p) for p in perm]  # type: ignore[arg-type]
    _check_involution(full, f"marker set {marker_set}")
    _verify_on_rest(rest, full, f"marker set {marker_set}", names)
    return tuple(full)


def marker_mirror_permutation(marker_set: str = "f15_p22") -> Tensor:
    """``(N,)`` long: the left/right counterpart of each marker (central markers map to
    themselves); ``(143,)`` for ``f15_p22``, ``(79,)`` for ``f0_p5``.

    Derived from the names (the L/R prefix of SAGA's names; the k-th left palm marker pairs with
    the k-th right one) and, for names that do not say a side (the mouth ring, the chin), from
    the nearest reflected marker of the procedural body's rest pose; verified to be an involution
    and a bijection, and on that rest pose: every marker reflected through x = 0 lands on its
    counterpart within :data:`SAGITTAL_TOLERANCE`. Computed once per marker set (a fresh copy is
    returned).

    >>> perm = marker_mirror_permutation()
    >>> ms = load_marker_set()
    >>> [ms.names[int(perm[ms.index(n)])] for n in ("LHEL", "RTOE", "palm_0", "MTH1", "C7")]
    ['RHEL', 'LTOE', 'palm_22', 'MTH5', 'C7']
    """
    return torch.tensor(_marker_permutation(marker_set), dtype=torch.long)


@cache
def _joint_permutation() -> tuple[int, ...]:
    return tuple(_names_permutation(JOINT_NAMES, "22 body joints"))


@cache
def _procedural_joint_permutation() -> tuple[int, ...]:
    from graspgen.body.procedural import ALL_JOINT_NAMES

    perm = _names_permutation(ALL_JOINT_NAMES, "procedural body joints")
    _verify_on_rest(_rest_pose("f15_p22")[1], perm, "procedural body joints", ALL_JOINT_NAMES)
    return tuple(perm)


def joint_mirror_permutation() -> Tensor:
    """``(22,)`` long: the counterpart of each of the 22 body joints (``left_hip`` ↔ ``right_hip``,
    ...; pelvis, spine, neck and head map to themselves), by name.

    >>> joint_mirror_permutation()[:6].tolist()
    [0, 2, 1, 3, 5, 4]
    """
    return torch.tensor(_joint_permutation(), dtype=torch.long)


def procedural_joint_mirror_permutation() -> Tensor:
    """``(52,)`` long: the counterpart of each joint of the procedural body
    (:data:`graspgen.body.procedural.ALL_JOINT_NAMES`: the 22 body joints, then 15 left and 15 right
    finger joints), by name; verified on its rest pose like :func:`marker_mirror_permutation`."""
    return torch.tensor(_procedural_joint_permutation(), dtype=torch.long)


def mirror_procedural_angles(angles: Tensor) -> Tensor:
    """The procedural pose mirrored through the body's own sagittal plane x = 0.

    Every bone's rest frame has x = body right, so mirroring a local rotation is conjugating it
    with ``S = diag(−1, 1, 1)``: ``S Rz(γ) Ry(β) Rx(α) S = Rz(−γ) Ry(−β) Rx(α)`` (a reflection
    keeps a rotation's angle about its own normal's axis and reverses it about axes in its plane).
    So α stays, β and γ change sign, and each left joint takes its right counterpart's angles.
    The root (joint 0) is treated the same way, which mirrors the body through the world plane
    x = 0; with the root displacement mirrored too (``transl * (−1, 1, 1)``), forward kinematics
    gives the reflected joints and markers, left and right swapped. The angle limits are mirrored
    the same way, so a pose within :attr:`ProceduralBody.angle_limits` stays within them.

    Args:
        angles: ``(..., 52, 3)`` Euler angles ``(α, β, γ)`` (``R = Rz(γ) Ry(β) Rx(α)``).

    Returns:
        ``(..., 52, 3)`` the mirrored angles, same dtype (an involution, exact).
    """
    from graspgen.body.procedural import NUM_ALL_JOINTS

    if not isinstance(angles, Tensor) or angles.dim() < 2 or angles.shape[-2:] != (NUM_ALL_JOINTS, 3):
        shape = tuple(angles.shape) if isinstance(angles, Tensor) else type(angles).__name__
        raise ValueError(f"angles must be a (..., {NUM_ALL_JOINTS}, 3) tensor of Euler angles, got {shape}")
    perm = procedural_joint_mirror_permutation().to(angles.device)
    sign = torch.tensor([1.0, -1.0, -1.0], dtype=angles.dtype, device=angles.device)
    return angles[..., perm, :] * sign
