"""Fit SMPL-X to marker sequences (the 143 ``f15_p22`` markers graspgen generates).

What is fitted, per sample: ``betas (10,)`` shared by all frames; per frame ``global_orient (3)``,
``body_pose (63)``, ``left_hand_pose (45)``, ``right_hand_pose (45)`` (full axis-angle, relative to
the flat hand as in AMASS), ``jaw_pose (3)`` and ``transl (3)``. Eyes and expression stay zero.

Energy (weights in :class:`FitWeights`, docs/bodies.md lists them):

* markers: ``Σ_i |m̂_i − m_i|²`` per frame (m²), averaged over frames;
* smoothness: squared joint velocity and acceleration (m/frame, m/frame²), and squared pose
  velocity of the hands, averaged over frames;
* pose prior: a Gaussian over the body pose (:class:`~graspgen.fitting.prior.GaussianPosePrior`,
  fitted by graspgen from AMASS/motion data when given, else a weak L2), a weak L2 on the hands
  and jaw, joint-angle hinges (:func:`~graspgen.fitting.prior.joint_limit_penalty`), L2 on betas;
* floor: squared depth of the foot markers and foot joints below z = 0;
* grasp frames (the last frame by default), when ``contact``/``object_sdf`` are given: contact
  markers (probability ≥ ``contact_threshold``, weighted by it) pulled onto the surface
  (``sdf(m̂)²``), and penetration ``relu(−sdf)²`` of the hand markers and of up to 256 hand
  vertices per hand.

Solver: L-BFGS (strong-Wolfe line search) on the marker-only forward
(:class:`~graspgen.body.fast_markers.MarkerSMPLX`), all frames of a sample at once, in stages:

1. rigid start: per frame the rotation/translation (Kabsch) taking the rest-pose markers onto the
   frame's markers;
2. body: global orientation, translation, body pose and betas, hands flat;
3. all: + hands and jaw, every term;

Samples of a batch are fitted one after the other; sample k starts from the fit of sample k−1
when that explains its markers better than the rigid start.
"""

from __future__ import annotations

import contextlib
import io
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import Tensor

from graspgen.body.joints import FOOT_JOINTS
from graspgen.fitting.prior import GaussianPosePrior, joint_limit_penalty
from graspgen.geometry.rotations import matrix_to_axis_angle

__all__ = ["BodyFit", "FitWeights", "FitSchedule", "fit_smplx", "check_markers", "MarkerInputError"]

NUM_MARKERS = 143
# SMPL-X joints whose vertices count as the hand for the penetration term.
_LEFT_HAND_JOINTS = (20, *range(25, 40))
_RIGHT_HAND_JOINTS = (21, *range(40, 55))


class MarkerInputError(ValueError):
    """Markers of the wrong shape or with NaN/inf."""


@dataclass
class FitWeights:
    """Weights of the energy terms (see the module docstring for their units)."""

    markers: float = 1.0
    joint_velocity: float = 1e-3
    joint_acceleration: float = 0.02
    hand_pose_velocity: float = 1e-4
    body_prior: float = 1e-4
    hand_prior: float = 1e-5
    joint_limits: float = 1e-2
    betas: float = 1e-4
    floor: float = 10.0
    contact: float = 1.0
    penetration: float = 10.0


@dataclass
class FitSchedule:
    """L-BFGS iterations per stage (each iteration evaluates the energy ~1.2 times)."""

    body_iterations: int = 30
    full_iterations: int = 300
    warm_iterations: int = 200
    history_size: int = 100


def check_markers(markers, name: str = "markers") -> tuple[Tensor, bool]:
    """``(T, 143, 3)`` or ``(K, T, 143, 3)`` → float32 ``(K, T, 143, 3)`` and whether it was batched.

    Raises:
        MarkerInputError: wrong shape, fewer than 1 frame, NaN or inf (names ``name``).
    """
    x = torch.as_tensor(
        np.asarray(markers.detach().cpu() if isinstance(markers, Tensor) else markers), dtype=torch.float32
    )
    shape = tuple(x.shape)
    if x.dim() == 3:
        batched, x = False, x[None]
    elif x.dim() == 4:
        batched = True
    else:
        raise MarkerInputError(
            f"{name}: expected markers of shape (T, {NUM_MARKERS}, 3) or (K, T, {NUM_MARKERS}, 3), got {tuple(x.shape)}"
        )
    if x.shape[-2:] != (NUM_MARKERS, 3) or x.shape[0] < 1 or x.shape[1] < 1:
        raise MarkerInputError(
            f"{name}: expected markers of shape (T, {NUM_MARKERS}, 3) or (K, T, {NUM_MARKERS}, 3) "
            f"(the f15_p22 marker set), got {shape}"
        )
    if not torch.isfinite(x).all():
        bad = (~torch.isfinite(x)).any(-1).nonzero()[0].tolist()
        if not batched:
            bad = bad[1:]
        what = "(sample, frame, marker)" if batched else "(frame, marker)"
        raise MarkerInputError(f"{name}: markers contain NaN or inf (first at {what} index {tuple(bad)})")
    return x, batched


@dataclass
class BodyFit:
    """SMPL-X parameters fitted to K marker sequences of T frames (world, metres, z-up).

    Attributes:
        betas: ``(K, 10)``.
        global_orient: ``(K, T, 3)`` axis-angle; body_pose ``(K, T, 63)``; left_hand_pose,
            right_hand_pose ``(K, T, 45)`` (relative to the flat hand: ``flat_hand_mean=True``);
            jaw_pose ``(K, T, 3)``; transl ``(K, T, 3)``.
        markers: ``(K, T, 143, 3)`` the fitted body's markers; target ``(K, T, 143, 3)`` the input.
        joints: ``(K, T, 22, 3)`` the fitted body's joints.
        marker_error: ``(K, T)`` mean marker distance per frame (m); max_marker_error ``(K, T)``.
        gender, model_dir, fps, batched (the input had a K axis), info (timings, energies, prior).
    """

    betas: Tensor
    global_orient: Tensor
    body_pose: Tensor
    left_hand_pose: Tensor
    right_hand_pose: Tensor
    jaw_pose: Tensor
    transl: Tensor
    markers: Tensor
    target: Tensor
    joints: Tensor
    marker_error: Tensor
    max_marker_error: Tensor
    gender: str = "neutral"
    model_dir: str | None = None
    fps: float = 30.0
    batched: bool = True
    info: dict = field(default_factory=dict)

    @property
    def num_samples(self) -> int:
        return int(self.transl.shape[0])

    @property
    def num_frames(self) -> int:
        return int(self.transl.shape[1])

    def params(self, k: int) -> dict[str, Tensor]:
        """Sample ``k``'s parameters as SMPL-X keyword arguments (``(T, ·)`` each, betas ``(10,)``)."""
        if not 0 <= k < self.num_samples:
            raise IndexError(f"sample {k} out of range: the fit has {self.num_samples} samples")
        names = ("global_orient", "body_pose", "left_hand_pose", "right_hand_pose", "jaw_pose", "transl")
        out = {n: getattr(self, n)[k] for n in names}
        out["betas"] = self.betas[k]
        return out

    def body_model(self):
        """The full :class:`~graspgen.body.smplx_body.SMPLXBody` of this fit (built once)."""
        model = getattr(self, "_body", None)
        if model is None:
            from graspgen.body.smplx_body import SMPLXBody

            with contextlib.redirect_stdout(io.StringIO()):
                model = SMPLXBody(self.model_dir, gender=self.gender, use_pca=False, flat_hand_mean=True)
            object.__setattr__(self, "_body", model)
        return model

    @property
    def faces(self) -> np.ndarray:
        """``(F, 3)`` int64 triangles of the SMPL-X mesh."""
        return self.body_model().faces.cpu().numpy().astype(np.int64)

    def vertices(self, k: int | None = None, frames=None, chunk: int = 64) -> Tensor:
        """Posed SMPL-X vertices: ``(K, T, V, 3)``, or ``(T, V, 3)`` for one sample ``k``.

        ``frames`` picks frames (an index, slice or list) of every sample.
        """
        body = self.body_model()
        ks = range(self.num_samples) if k is None else [k]
        out = []
        with torch.no_grad():
            for kk in ks:
                p = self.params(kk)
                ts = list(range(self.num_frames))
                if frames is not None:
                    ts = [
                        ts[i]
                        for i in (
                            frames
                            if isinstance(frames, (list, tuple))
                            else np.atleast_1d(np.arange(self.num_frames)[frames])
                        )
                    ]
                parts = []
                for s in range(0, len(ts), chunk):
                    idx = torch.tensor(ts[s : s + chunk])
                    o = body(
                        global_orient=p["global_orient"][idx], body_pose=p["body_pose"][idx],
                        transl=p["transl"][idx], betas=p["betas"],
                        left_hand_pose=p["left_hand_pose"][idx], right_hand_pose=p["right_hand_pose"][idx],
                        jaw_pose=p["jaw_pose"][idx], return_vertices=True,
                    )  # fmt: skip
                    parts.append(o.vertices)
                out.append(torch.cat(parts))
        v = torch.stack(out)
        return v[0] if k is not None else v


# ---- helpers ----------------------------------------------------------------------------------


def _kabsch(source: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
    """Rotations ``(B, 3, 3)`` and translations ``(B, 3)`` with ``target ≈ R source + t``; ``(B, N, 3)`` each."""
    sc, tc = source.mean(1, keepdim=True), target.mean(1, keepdim=True)
    h = (source - sc).transpose(1, 2) @ (target - tc)  # (B, 3, 3)
    u, _, vt = torch.linalg.svd(h.double())
    d = torch.sign(torch.linalg.det(vt.transpose(1, 2) @ u.transpose(1, 2)))
    diag = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], -1))
    r = (vt.transpose(1, 2) @ diag @ u.transpose(1, 2)).to(source.dtype)
    t = tc[:, 0] - (r @ sc[:, 0, :, None])[..., 0]
    return r, t


def _hand_vertex_ids(model, joints: tuple[int, ...], count: int = 256) -> np.ndarray:
    """Up to ``count`` vertex ids whose strongest skinning joint is one of ``joints`` (evenly spaced)."""
    owner = model.smplx.lbs_weights.argmax(1).cpu().numpy()
    ids = np.flatnonzero(np.isin(owner, joints))
    if len(ids) > count:
        ids = ids[np.linspace(0, len(ids) - 1, count).round().astype(np.int64)]
    return ids


def _lbfgs(params: list[Tensor], energy: Callable[[], Tensor], iterations: int, history: int) -> float:
    """Minimise ``energy()`` over ``params`` with L-BFGS + strong-Wolfe line search; returns the final energy."""
    if iterations <= 0:
        with torch.no_grad():
            return float(energy())
    opt = torch.optim.LBFGS(params, lr=1.0, max_iter=iterations, max_eval=int(iterations * 1.5) + 5,
                            history_size=history, tolerance_grad=1e-10, tolerance_change=1e-14,
                            line_search_fn="strong_wolfe")  # fmt: skip

    def closure() -> Tensor:
        opt.zero_grad()
        e = energy()
        e.backward()
        return e

    opt.step(closure)
    with torch.no_grad():
        return float(energy())


class _Problem:
    """The energy of one sample: parameters, targets and terms."""

    def __init__(self, model, target: Tensor, weights: FitWeights, prior: GaussianPosePrior, contact: Tensor | None,
                 object_sdf, grasp_frames: list[int], contact_threshold: float,
                 hand_vertex_count: int) -> None:  # fmt: skip
        self.model, self.target, self.w, self.prior = model, target, weights, prior
        self.t = target.shape[0]
        ms = model.marker_set
        self.feet = ms.groups["feet"]
        self.hands = torch.cat([ms.groups["left_hand"], ms.groups["right_hand"]])
        self.object_sdf = object_sdf
        self.grasp_frames = torch.tensor(grasp_frames, dtype=torch.long)
        self.contact_ids = self.contact_w = None
        if contact is not None and object_sdf is not None:
            c = contact.float()
            ids = (c >= contact_threshold).nonzero().squeeze(1)
            if len(ids):
                self.contact_ids, self.contact_w = ids, c[ids]
        self.num_extra = 0
        if object_sdf is not None and getattr(model, "num_extra_vertices", 0):
            self.num_extra = model.num_extra_vertices

    def forward(self, p: dict[str, Tensor]):
        return self.model(
            global_orient=p["global_orient"], body_pose=p["body_pose"], transl=p["transl"], betas=p["betas"],
            left_hand_pose=p["left_hand_pose"], right_hand_pose=p["right_hand_pose"], jaw_pose=p["jaw_pose"],
        )  # fmt: skip

    def energy(self, p: dict[str, Tensor], terms: dict[str, float] | None = None, grasp: bool = True) -> Tensor:
        out = self.forward(p)
        w, t = self.w, self.t
        parts: dict[str, Tensor] = {}
        parts["markers"] = w.markers * (out.markers - self.target).square().sum((-1, -2)).mean()
        j = out.joints
        if t > 1:
            parts["joint_velocity"] = w.joint_velocity * (j[1:] - j[:-1]).square().sum((-1, -2)).mean()
            hands = torch.cat([p["left_hand_pose"], p["right_hand_pose"]], -1)
            parts["hand_pose_velocity"] = w.hand_pose_velocity * (hands[1:] - hands[:-1]).square().sum(-1).mean()
        if t > 2:
            parts["joint_acceleration"] = (
                w.joint_acceleration * (j[2:] - 2 * j[1:-1] + j[:-2]).square().sum((-1, -2)).mean()
            )
        hands = torch.cat([p["left_hand_pose"], p["right_hand_pose"]], -1)
        parts["body_prior"] = w.body_prior * self.prior(p["body_pose"]).mean() * 63
        parts["hand_prior"] = w.hand_prior * (hands.square().sum(-1) + p["jaw_pose"].square().sum(-1)).mean()
        parts["joint_limits"] = w.joint_limits * joint_limit_penalty(p["body_pose"], hands).mean()
        parts["betas"] = w.betas * p["betas"].square().sum()
        feet_z = torch.cat([out.markers[:, self.feet, 2], j[:, list(FOOT_JOINTS), 2]], -1)
        parts["floor"] = w.floor * (-feet_z).clamp_min(0).square().sum(-1).mean()
        if grasp and self.object_sdf is not None:
            g = self.grasp_frames
            if self.contact_ids is not None:
                d = self.object_sdf(out.markers[g][:, self.contact_ids])
                parts["contact"] = w.contact * (self.contact_w * d.square()).sum(-1).mean()
            pts = out.markers[g][:, self.hands]
            if out.vertices is not None:
                pts = torch.cat([pts, out.vertices[g]], 1)
            parts["penetration"] = w.penetration * (-self.object_sdf(pts)).clamp_min(0).square().sum(-1).mean()
        if terms is not None:
            terms.update({k: float(v) for k, v in parts.items()})
        return sum(parts.values())


def _rigid_start(model, target: Tensor, betas: Tensor) -> dict[str, Tensor]:
    """Zero pose with each frame's global orientation and translation from a rigid fit."""
    t = target.shape[0]
    z = lambda n: torch.zeros(t, n)  # noqa: E731
    with torch.no_grad():
        rest = model(global_orient=z(3), body_pose=z(63), betas=betas)
        r, tr = _kabsch(rest.markers, target)
        # marker = R (v − J0) + J0 + transl  ⇒  transl = tr − J0 + R J0
        j0 = rest.joints[:, 0]
        transl = tr - j0 + (r @ j0[..., None])[..., 0]
        orient = matrix_to_axis_angle(r)
    return {
        "global_orient": orient,
        "body_pose": z(63),
        "left_hand_pose": z(45),
        "right_hand_pose": z(45),
        "jaw_pose": z(3),
        "transl": transl,
        "betas": betas.clone(),
    }


def _marker_stats(model, p: dict[str, Tensor], target: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    with torch.no_grad():
        out = model(global_orient=p["global_orient"], body_pose=p["body_pose"], transl=p["transl"], betas=p["betas"],
                    left_hand_pose=p["left_hand_pose"], right_hand_pose=p["right_hand_pose"],
                    jaw_pose=p["jaw_pose"])  # fmt: skip
        err = (out.markers - target).norm(dim=-1)
    return out.markers, out.joints, err.mean(-1), err.amax(-1)


def fit_smplx(
    markers,
    model_dir: str | os.PathLike | None,
    gender: str = "neutral",
    contact=None,
    object_sdf: Callable[[Tensor], Tensor] | None = None,
    grasp_frames: list[int] | None = None,
    prior: GaussianPosePrior | str | os.PathLike | None = None,
    weights: FitWeights | None = None,
    schedule: FitSchedule | None = None,
    contact_threshold: float = 0.5,
    hand_vertex_count: int = 256,
    fps: float = 30.0,
    warm_start: bool = True,
    num_threads: int | None = 1,
    verbose: bool = False,
) -> BodyFit:
    """Fit SMPL-X (``use_pca=False, flat_hand_mean=True``, 10 betas) to marker sequences.

    Args:
        markers: ``(T, 143, 3)`` or ``(K, T, 143, 3)`` ``f15_p22`` markers, metres, z-up.
        model_dir: SMPL-X model folder (``<dir>/smplx/SMPLX_<GENDER>.npz``), or ``None`` for
            ``$GRASPGEN_SMPLX_DIR``.
        gender: ``"neutral"``, ``"male"`` or ``"female"``.
        contact: ``(143,)`` or ``(K, 143)`` marker contact probabilities at the grasp frames.
        object_sdf: callable ``(..., 3) → (...)`` signed distance to the object, negative
            inside (e.g. :class:`~graspgen.geometry.grid_sdf.GridSDF`); enables the contact and
            penetration terms.
        grasp_frames: frame indices where contact/penetration apply (default: the last frame).
        prior: a :class:`GaussianPosePrior` or the path of one saved with ``save``; ``None``
            uses the weak L2 prior.
        weights, schedule: energy weights and iteration counts.
        contact_threshold: contact probabilities below it are ignored.
        hand_vertex_count: hand vertices per hand tested for penetration (0: markers only).
        fps: frame rate of the markers (kept in the result).
        warm_start: start sample k from the fit of sample k−1 when that is better.
        num_threads: torch CPU threads during the fit (restored after); the batches are small,
            so one thread is fastest (more threads are slower on a busy machine); ``None`` keeps
            the current setting.

    Returns:
        :class:`BodyFit` with a K axis (K = 1 for ``(T, 143, 3)`` input; ``batched`` says which).

    Raises:
        MarkerInputError: bad markers; ValueError: bad contact/grasp_frames;
        SMPLXModelNotFoundError: no model file.
    """
    target_all, batched = check_markers(markers)
    saved_threads = torch.get_num_threads()
    if num_threads is not None:
        torch.set_num_threads(int(num_threads))
    try:
        return _fit_smplx(target_all, batched, model_dir, gender, contact, object_sdf, grasp_frames, prior, weights,
                          schedule, contact_threshold, hand_vertex_count, fps, warm_start, verbose)  # fmt: skip
    finally:
        torch.set_num_threads(saved_threads)


def _fit_smplx(target_all, batched, model_dir, gender, contact, object_sdf, grasp_frames, prior, weights, schedule,
               contact_threshold, hand_vertex_count, fps, warm_start, verbose) -> BodyFit:  # fmt: skip
    from graspgen.body.fast_markers import MarkerSMPLX
    from graspgen.body.smplx_body import SMPLXBody

    k_total, t = target_all.shape[:2]
    weights = weights or FitWeights()
    schedule = schedule or FitSchedule()
    if prior is None:
        prior = GaussianPosePrior.weak()
    elif not isinstance(prior, GaussianPosePrior):
        prior = GaussianPosePrior.load(prior)
    contacts = None
    if contact is not None:
        c = torch.as_tensor(
            np.asarray(contact.detach().cpu() if isinstance(contact, Tensor) else contact), dtype=torch.float32
        )
        if c.shape == (NUM_MARKERS,):
            c = c.expand(k_total, -1)
        if c.shape != (k_total, NUM_MARKERS):
            raise ValueError(
                f"contact: expected marker contact probabilities of shape ({NUM_MARKERS},) "
                f"or ({k_total}, {NUM_MARKERS}), got {tuple(c.shape)}"
            )
        if not torch.isfinite(c).all():
            raise ValueError("contact: contains NaN or inf")
        contacts = c
    grasp_frames = [t - 1] if grasp_frames is None else [int(g) for g in grasp_frames]
    if any(not -t <= g < t for g in grasp_frames):
        raise ValueError(f"grasp_frames: {grasp_frames} out of range for {t} frames")
    grasp_frames = [g % t for g in grasp_frames]

    start_time = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # smplx prints shape-count warnings
        body = SMPLXBody(model_dir, gender=gender, use_pca=False, flat_hand_mean=True)
    extra = None
    if object_sdf is not None and hand_vertex_count > 0:
        extra = np.concatenate(
            [
                _hand_vertex_ids(body, _LEFT_HAND_JOINTS, hand_vertex_count),
                _hand_vertex_ids(body, _RIGHT_HAND_JOINTS, hand_vertex_count),
            ]
        )
    model = MarkerSMPLX.from_body(body, vertex_ids=extra)
    model.num_extra_vertices = 0 if extra is None else len(extra)
    for b in model.buffers():
        b.requires_grad_(False)
    build_s = time.perf_counter() - start_time

    results: list[dict[str, Tensor]] = []
    info: dict = {
        "prior": prior.source,
        "weights": asdict(weights),
        "schedule": asdict(schedule),
        "model_build_s": build_s,
        "samples": [],
    }
    previous: dict[str, Tensor] | None = None
    for k in range(k_total):
        t0 = time.perf_counter()
        target = target_all[k]
        problem = _Problem(
            model,
            target,
            weights,
            prior,
            None if contacts is None else contacts[k],
            object_sdf,
            grasp_frames,
            contact_threshold,
            hand_vertex_count,
        )
        betas0 = torch.zeros(body.num_betas)
        start = _rigid_start(model, target, betas0)
        warm = False
        if warm_start and previous is not None:
            with torch.no_grad():
                e_rigid = float(problem.energy(start, grasp=False))
                e_prev = float(problem.energy(previous, grasp=False))
            if e_prev < e_rigid:
                start, warm = {n: v.clone() for n, v in previous.items()}, True
        p = {n: v.clone().requires_grad_(True) for n, v in start.items()}
        if not warm:
            # Stage 2: body (global orientation, translation, body pose, betas), hands flat.
            body_params = [p["global_orient"], p["transl"], p["body_pose"], p["betas"]]
            _lbfgs(
                body_params,
                lambda problem=problem, p=p: problem.energy(p, grasp=False),
                schedule.body_iterations,
                schedule.history_size,
            )
        # Stage 3: everything, every term.
        iters = schedule.warm_iterations if warm else schedule.full_iterations
        _lbfgs(list(p.values()), lambda problem=problem, p=p: problem.energy(p), iters, schedule.history_size)
        p = {n: v.detach() for n, v in p.items()}
        terms: dict[str, float] = {}
        with torch.no_grad():
            problem.energy(p, terms)
        results.append(p)
        previous = p
        m, j, mean_err, max_err = _marker_stats(model, p, target)
        p["_markers"], p["_joints"], p["_mean"], p["_max"] = m, j, mean_err, max_err
        elapsed = time.perf_counter() - t0
        info["samples"].append(
            {
                "seconds": elapsed,
                "warm_start": warm,
                "terms": terms,
                "mean_marker_error_m": float(mean_err.mean()),
                "max_marker_error_m": float(max_err.max()),
            }
        )
        if verbose:
            print(
                f"sample {k}: {elapsed:.1f} s, mean marker error {float(mean_err.mean()) * 100:.2f} cm, "
                f"max {float(max_err.max()) * 100:.2f} cm{' (warm start)' if warm else ''}"
            )
    info["seconds"] = time.perf_counter() - start_time

    def stack(name: str) -> Tensor:
        return torch.stack([r[name] for r in results])

    fit = BodyFit(
        betas=stack("betas"), global_orient=stack("global_orient"), body_pose=stack("body_pose"),
        left_hand_pose=stack("left_hand_pose"), right_hand_pose=stack("right_hand_pose"), jaw_pose=stack("jaw_pose"),
        transl=stack("transl"), markers=stack("_markers"), target=target_all, joints=stack("_joints"),
        marker_error=stack("_mean"), max_marker_error=stack("_max"), gender=gender,
        model_dir=None if model_dir is None else str(model_dir), fps=float(fps), batched=batched, info=info,
    )  # fmt: skip
    object.__setattr__(fit, "_body", body)
    return fit
