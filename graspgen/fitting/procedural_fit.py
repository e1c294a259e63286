"""Fit graspgen's built-in :class:`~graspgen.body.procedural.ProceduralBody` to marker sequences,
so that users without SMPL-X files still get a posed surface mesh (the capsule skin).

Fitted per sample: shape ``betas (4,)`` shared by all frames; per frame the 52 Euler-angle joint
rotations (the root unconstrained, every other joint kept inside
:attr:`~graspgen.body.procedural.ProceduralBody.angle_limits` by a sigmoid) and the pelvis
translation. Energy: squared marker distances, joint acceleration, a weak pull towards the
middle of the joint ranges, L2 on betas and the floor term; solved with L-BFGS after a rigid
start (Kabsch on the torso markers), as :func:`~graspgen.fitting.fit_smplx`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor

from graspgen.body.joints import FOOT_JOINTS
from graspgen.fitting.smplx_fit import _kabsch, _lbfgs, check_markers

__all__ = ["ProceduralFit", "fit_procedural"]


@dataclass
class ProceduralFit:
    """Procedural-body parameters fitted to K marker sequences of T frames.

    Attributes:
        angles: ``(K, T, 52, 3)`` Euler angles (joint 0: global orientation).
        transl: ``(K, T, 3)`` pelvis displacement from the rest pose; betas ``(K, 4)``.
        markers, target: ``(K, T, 143, 3)`` fitted and input markers; joints ``(K, T, 22, 3)``.
        marker_error, max_marker_error: ``(K, T)`` mean / max marker distance per frame (m).
        fps, batched, info: as in :class:`~graspgen.fitting.BodyFit`.
    """

    angles: Tensor
    transl: Tensor
    betas: Tensor
    markers: Tensor
    target: Tensor
    joints: Tensor
    marker_error: Tensor
    max_marker_error: Tensor
    fps: float = 30.0
    batched: bool = True
    info: dict = field(default_factory=dict)

    @property
    def num_samples(self) -> int:
        return int(self.transl.shape[0])

    @property
    def num_frames(self) -> int:
        return int(self.transl.shape[1])

    def body_model(self):
        from graspgen.body.procedural import ProceduralBody

        body = getattr(self, "_body", None)
        if body is None:
            body = ProceduralBody()
            object.__setattr__(self, "_body", body)
        return body

    @property
    def faces(self) -> np.ndarray:
        """``(F, 3)`` int64 triangles of the capsule skin."""
        return self.body_model().faces.cpu().numpy().astype(np.int64)

    def vertices(self, k: int | None = None, frames=None) -> Tensor:
        """Capsule-skin vertices: ``(K, T, V, 3)``, or ``(T, V, 3)`` for one sample ``k``."""
        body = self.body_model()
        ks = range(self.num_samples) if k is None else [k]
        ts = np.arange(self.num_frames) if frames is None else np.atleast_1d(np.arange(self.num_frames)[frames])
        idx = torch.as_tensor(ts, dtype=torch.long)
        with torch.no_grad():
            out = [
                body.forward_angles(
                    self.angles[kk, idx],
                    self.transl[kk, idx],
                    self.betas[kk].expand(len(idx), -1),
                    return_vertices=True,
                ).vertices
                for kk in ks
            ]
        v = torch.stack(out)
        return v[0] if k is not None else v


def _angles(body, root: Tensor, u: Tensor) -> Tensor:
    a = body.angles_from_unconstrained(u)
    return torch.cat([root[:, None], a[:, 1:]], 1)


def _energy_fn(body, target, root, u, transl, betas, feet, smoothness, range_prior, betas_weight, floor):
    t = target.shape[0]

    def energy() -> Tensor:
        out = body.forward_angles(_angles(body, root, u), transl, betas.expand(t, -1))
        e = (out.markers - target).square().sum((-1, -2)).mean()
        if t > 2:
            j = out.all_joints
            e = e + smoothness * (j[2:] - 2 * j[1:-1] + j[:-2]).square().sum((-1, -2)).mean()
        e = e + range_prior * u[:, 1:].square().sum((-1, -2)).mean() + betas_weight * betas.square().sum()
        feet_z = torch.cat([out.markers[:, feet, 2], out.joints[:, list(FOOT_JOINTS), 2]], -1)
        return e + floor * (-feet_z).clamp_min(0).square().sum(-1).mean()

    return energy


def fit_procedural(
    markers,
    iterations: int = 300,
    smoothness: float = 0.02,
    range_prior: float = 1e-5,
    betas_weight: float = 1e-4,
    floor: float = 10.0,
    fps: float = 30.0,
    num_threads: int | None = 1,
    verbose: bool = False,
) -> ProceduralFit:
    """Fit the procedural body to ``(T, 143, 3)`` or ``(K, T, 143, 3)`` markers.

    Args:
        iterations: L-BFGS iterations of the full stage (a quarter more for the rigid + torso stage).
        smoothness: weight of the squared joint acceleration (m/frame²), frame-averaged.
        range_prior: weight of the squared distance of the angles from mid-range (sigmoid space).
        betas_weight, floor: L2 on betas; squared depth of foot joints/markers below z = 0.

    Returns:
        :class:`ProceduralFit` (K = 1 for unbatched input).
    """
    from graspgen.body.procedural import ProceduralBody
    from graspgen.geometry.rotations import euler_to_matrix, matrix_to_euler

    target_all, batched = check_markers(markers)
    saved = torch.get_num_threads()
    if num_threads is not None:
        torch.set_num_threads(int(num_threads))
    try:
        body = ProceduralBody()
        for b in body.buffers():
            b.requires_grad_(False)
        torso = body._marker_girth.bool()
        feet = body.marker_set.groups["feet"]
        start_time = time.perf_counter()
        results, info = [], {"samples": []}
        for k in range(target_all.shape[0]):
            t0 = time.perf_counter()
            target = target_all[k]
            t = target.shape[0]
            with torch.no_grad():
                rest = body.forward_angles(torch.zeros(1, 52, 3))
                r, tr = _kabsch(rest.markers[:, torso].expand(t, -1, -1), target[:, torso])
                root_rest = rest.all_joints[:, 0]  # (1, 3)
                transl0 = tr + (r @ root_rest[0]) - root_rest
                root0 = matrix_to_euler(r)
            # Two starts, both with the rigid root: mid-range angles, and the relaxed standing pose
            # (arms down); after a short fit the better one is refined.
            starts = [torch.zeros(t, 52, 3), body.unconstrained_from_angles(body.neutral_angles(t))]
            best = None
            for u_start in starts:
                root = root0.clone().requires_grad_(True)
                u = u_start.clone().requires_grad_(True)
                transl = transl0.clone().requires_grad_(True)
                betas = torch.zeros(4, requires_grad=True)
                e = _lbfgs(
                    [root, transl, u],
                    _energy_fn(
                        body, target, root, u, transl, betas, feet, smoothness, range_prior, betas_weight, floor
                    ),
                    iterations // 4,
                    50,
                )
                if best is None or e < best[0]:
                    best = (e, root, u, transl, betas)
            _, root, u, transl, betas = best

            energy = _energy_fn(
                body, target, root, u, transl, betas, feet, smoothness, range_prior, betas_weight, floor
            )
            _lbfgs([root, transl, u, betas], energy, iterations, 100)
            with torch.no_grad():
                a = _angles(body, root, u)
                # Fold the root angles back into a canonical range (same rotation).
                a[:, 0] = matrix_to_euler(euler_to_matrix(a[:, 0]))
                out = body.forward_angles(a, transl, betas.expand(t, -1))
                err = (out.markers - target).norm(dim=-1)
            results.append(
                {
                    "angles": a,
                    "transl": transl.detach(),
                    "betas": betas.detach(),
                    "markers": out.markers,
                    "joints": out.joints,
                    "mean": err.mean(-1),
                    "max": err.amax(-1),
                }
            )
            info["samples"].append(
                {
                    "seconds": time.perf_counter() - t0,
                    "mean_marker_error_m": float(err.mean()),
                    "max_marker_error_m": float(err.max()),
                }
            )
            if verbose:
                print(
                    f"sample {k}: mean marker error {float(err.mean()) * 100:.2f} cm, "
                    f"max {float(err.max()) * 100:.2f} cm"
                )
        info["seconds"] = time.perf_counter() - start_time
    finally:
        torch.set_num_threads(saved)

    def stack(name: str) -> Tensor:
        return torch.stack([r[name] for r in results])

    fit = ProceduralFit(
        angles=stack("angles"), transl=stack("transl"), betas=stack("betas"), markers=stack("markers"),
        target=target_all, joints=stack("joints"), marker_error=stack("mean"), max_marker_error=stack("max"),
        fps=float(fps), batched=batched, info=info,
    )  # fmt: skip
    object.__setattr__(fit, "_body", body)
    return fit
