"""The evaluation metrics as pure tensor functions (definitions, units and choices: docs/metrics.md).

Every function accepts tensors on any device and returns a 0-d tensor (``pskl``: two of them),
computed in float64 so that the torchmetrics classes in :mod:`graspgen.metrics` (which keep
float64 sums) give the same numbers. Distances are in metres, speeds in metres per second.

Functions that need an object take ``sdf``: a callable mapping points ``(B, P, 3)`` to signed
distances ``(B, P)`` (negative inside; a :class:`graspgen.geometry.MeshSDF` works), or a tensor
of precomputed signed distances ``(B, P)``.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

__all__ = [
    "ade",
    "displacement_errors",
    "penetration_depths",
    "apd",
    "body_object_penetration",
    "body_penetration_sums",
    "bone_length_consistency",
    "bone_length_sums",
    "contact_ratio",
    "floating_fraction",
    "foot_height_sums",
    "foot_skating",
    "planted_heights",
    "foot_speeds",
    "foot_steps",
    "heel_contact",
    "median_from_histogram",
    "lowest_foot_height",
    "mean_foot_height",
    "max_penetration_depth",
    "mean_penetration_depth",
    "min_ade",
    "penetration_depth",
    "pskl",
    "pskl_spectra",
    "signed_distances",
    "sinking_fraction",
]

SignedDistance = Callable[[Tensor], Tensor] | Tensor

# Foot height over the motion (docs/metrics.md): the lowest foot point of a frame above this floats,
# below this sinks (metres, floor at z = 0).
FLOATING_HEIGHT = 0.10
SINKING_HEIGHT = -0.02
# Whole-body–object penetration: a marker counts as inside when deeper than this (metres; the
# margin of graspgen.metrics.plausibility.body_markers_inside).
INSIDE_MARGIN = 0.005
# Bone-length deviation: bones shorter than this are measured relative to it (metres; as
# graspgen.metrics.plausibility.bone_length_deviation).
SHORT_BONE = 0.2

# Foot contact (docs/metrics.md): a heel is on the floor within this height (the skating band), and
# planted when also slower than this (the contact labels' speed, m/s); a step is a swing of at
# least STEP_MIN_FRAMES frames between two planted frames.
CONTACT_HEIGHT = 0.05
PLANTED_SPEED = 0.22
STEP_MIN_FRAMES = 3
# Median heel speed: from a histogram of this bin width (m/s) up to SPEED_HISTOGRAM_MAX.
SPEED_BIN = 0.001
SPEED_HISTOGRAM_MAX = 5.0

# PSKL constants (docs/metrics.md): series flatter than this in the target set are dropped, and
# this floor keeps the log finite for empty frequency bins.
PSKL_MIN_STD = 1e-4
PSKL_EPS = 1e-8


def _check(name: str, x: Tensor, ndim: int, layout: str) -> None:
    if not torch.is_tensor(x) or x.dim() != ndim or x.shape[-1] != 3:
        shape = tuple(x.shape) if torch.is_tensor(x) else type(x).__name__
        raise ValueError(f"{name} must have shape {layout}, got {shape}")


def _same_shape(pred: Tensor, target: Tensor) -> None:
    if pred.shape != target.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and target {tuple(target.shape)} must have the same shape")


def apd(samples: Tensor) -> Tensor:
    """Average pairwise distance (diversity) of K samples per condition.

    APD = mean_c [ 2 / (K(K−1)) Σ_{i<j} ‖X_{c,i} − X_{c,j}‖₂ ], X the flattened ``N·3`` vector.

    Args:
        samples: ``(C, K, N, 3)`` K samples for each of C conditions, or ``(K, N, 3)`` for one.

    Returns:
        ``()`` metres (of the 3N-dimensional vector), float64.
    """
    if torch.is_tensor(samples) and samples.dim() == 3:
        samples = samples.unsqueeze(0)
    _check("samples", samples, 4, "(C, K, N, 3) or (K, N, 3)")
    return apd_per_condition(samples).mean()


def apd_per_condition(samples: Tensor) -> Tensor:
    """APD of each condition ``(C,)`` float64 for ``samples (C, K, N, 3)``, K ≥ 2."""
    c, k = samples.shape[:2]
    if k < 2:
        raise ValueError(f"APD needs at least 2 samples per condition, got K={k}")
    flat = samples.reshape(c, k, -1).double()
    dist = torch.cdist(flat, flat, compute_mode="donot_use_mm_for_euclid_dist")  # exact, no Gram trick
    i, j = torch.triu_indices(k, k, offset=1, device=samples.device)
    return dist[:, i, j].mean(-1)


def displacement_errors(pred: Tensor, target: Tensor) -> Tensor:
    """Per-point displacement ‖x̂ − x‖₂ of ``(B, T, N, 3)`` markers or joints → ``(B, T, N)``
    metres, float64 (what :func:`ade` averages and :class:`~graspgen.metrics.ADE` sums).

    >>> import torch
    >>> displacement_errors(torch.zeros(1, 1, 2, 3), torch.tensor([[[[3.0, 4.0, 0.0], [0.0, 0.0, 1.0]]]]))
    tensor([[[5., 1.]]], dtype=torch.float64)
    """
    _check("pred", pred, 4, "(B, T, N, 3)")
    _same_shape(pred, target)
    return (pred.double() - target.double()).norm(dim=-1)


def ade(pred: Tensor, target: Tensor) -> Tensor:
    """Average displacement error: mean over B, T, N of ‖x̂ − x‖₂.

    Args:
        pred, target: ``(B, T, N, 3)`` markers or joints.

    Returns:
        ``()`` metres, float64.

    >>> import torch
    >>> ade(torch.zeros(1, 2, 1, 3), torch.tensor([[[[0.0, 0.0, 1.0]], [[0.0, 3.0, 4.0]]]]))
    tensor(3., dtype=torch.float64)
    """
    return displacement_errors(pred, target).mean()


def min_ade(pred: Tensor, target: Tensor) -> Tensor:
    """Best-of-K ADE: mean over B of min over K of (mean over T, N of ‖x̂_k − x‖₂).

    Args:
        pred: ``(B, K, T, N, 3)`` K samples per sequence; target: ``(B, T, N, 3)``.

    Returns:
        ``()`` metres, float64.
    """
    return min_ade_per_sequence(pred, target).mean()


def min_ade_per_sequence(pred: Tensor, target: Tensor) -> Tensor:
    """Best-of-K ADE of each sequence ``(B,)`` float64 (shapes as in :func:`min_ade`)."""
    _check("pred", pred, 5, "(B, K, T, N, 3)")
    _check("target", target, 4, "(B, T, N, 3)")
    if pred.shape[:1] + pred.shape[2:] != target.shape:
        raise ValueError(f"pred {tuple(pred.shape)} must be target {tuple(target.shape)} with a K axis at dim 1")
    per_sample = (pred.double() - target.double().unsqueeze(1)).norm(dim=-1).mean(dim=(2, 3))  # (B, K)
    return per_sample.amin(dim=1)


def _difference(x: Tensor, order: int) -> Tensor:
    """``order``-th finite difference along time of ``(B, T, J, 3)`` → ``(B, T − order, J·3)`` float64."""
    if order < 0:
        raise ValueError(f"order must be >= 0, got {order}")
    if x.shape[1] <= order:
        raise ValueError(f"need more than order={order} frames, got T={x.shape[1]}")
    x = x.double().flatten(2)
    return torch.diff(x, n=order, dim=1) if order else x


def pskl_spectra(pred: Tensor, target: Tensor, order: int = 2) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """The sums PSKL is computed from (so they can be accumulated over batches and processes).

    Args:
        pred, target: ``(B, T, J, 3)``.
        order: finite-difference order along time (0 positions, 1 velocities, 2 accelerations).

    Returns:
        ``power_pred (S, F)`` and ``power_target (S, F)``: Σ_b |FFT_t(x_b)|² per series
        (S = J·3 coordinate series, F = T − order frequencies, the full FFT), and the target's
        per-series ``sum (S,)`` and ``sum of squares (S,)`` over all (b, t) for the std test; float64.
    """
    _check("pred", pred, 4, "(B, T, J, 3)")
    _same_shape(pred, target)
    p, t = _difference(pred, order), _difference(target, order)
    power_p = torch.fft.fft(p, dim=1).abs().square().sum(0).T
    power_t = torch.fft.fft(t, dim=1).abs().square().sum(0).T
    return power_p, power_t, t.sum(dim=(0, 1)), t.square().sum(dim=(0, 1))


def pskl_from_spectra(
    power_pred: Tensor,
    power_target: Tensor,
    target_sum: Tensor,
    target_sq_sum: Tensor,
    count: Tensor | int,
) -> tuple[Tensor, Tensor]:
    """PSKL from accumulated sums (see :func:`pskl_spectra`); ``count`` = number of (b, t) values.

    Returns:
        ``(kl_pred_to_gt, kl_gt_to_pred)`` = (KL(P_pred ‖ P_gt), KL(P_gt ‖ P_pred)), float64;
        NaN when no series varies enough in the target set.
    """
    mean = target_sum / count
    std = (target_sq_sum / count - mean.square()).clamp_min(0).sqrt()  # population std over (b, t)
    keep = std >= PSKL_MIN_STD
    p = power_pred[keep] + PSKL_EPS
    q = power_target[keep] + PSKL_EPS
    p = p / p.sum(-1, keepdim=True)
    q = q / q.sum(-1, keepdim=True)
    if not bool(keep.any()):
        nan = torch.tensor(float("nan"), dtype=torch.float64, device=power_pred.device)
        return nan, nan.clone()
    kl_pq = (p * (p / q).log()).sum(-1).mean()
    kl_qp = (q * (q / p).log()).sum(-1).mean()
    return kl_pq, kl_qp


def pskl(pred: Tensor, target: Tensor, order: int = 2) -> tuple[Tensor, Tensor]:
    """Power-spectrum KL divergence between a set of predicted and a set of ground-truth sequences.

    Take the ``order``-th finite difference along time (default 2: accelerations, the paper's
    PSKL-J); treat each of the J·3 coordinate series separately; keep the series whose (population)
    standard deviation over the whole target set is ≥ 1e-4 (the same series for both directions);
    per series P = Σ_b |FFT_t(x_b)|² + 1e-8 over the full length, normalised over frequency;
    KL(P‖Q) = Σ_f P·log(P/Q), averaged over the kept series.

    Args:
        pred, target: ``(B, T, J, 3)`` joints (or markers).
        order: 0 positions, 1 velocities, 2 accelerations.

    Returns:
        ``(kl_pred_to_gt, kl_gt_to_pred)`` = (KL(P_pred ‖ P_gt), KL(P_gt ‖ P_pred)), float64 scalars
        (NaN if no series is kept).
    """
    power_p, power_t, s, ss = pskl_spectra(pred, target, order)
    count = target.shape[0] * (target.shape[1] - order)
    return pskl_from_spectra(power_p, power_t, s, ss, count)


def foot_skating_counts(
    feet: Tensor,
    fps: float = 30.0,
    height: float = 0.05,
    speed: float = 0.075,
    floor_offsets: Tensor | None = None,
) -> tuple[Tensor, int]:
    """Number of skating (sample, step, foot) triples and the number of triples (see :func:`foot_skating`)."""
    _check("feet", feet, 4, "(B, T, F, 3)")
    if feet.shape[1] < 2:
        raise ValueError(f"foot skating needs T >= 2 frames, got {feet.shape[1]}")
    x = feet.double()
    z = x[..., 2]
    if floor_offsets is not None:
        offsets = torch.as_tensor(floor_offsets, dtype=torch.float64, device=x.device)
        if offsets.shape not in ((feet.shape[2],), (feet.shape[0], feet.shape[2])):
            raise ValueError(
                f"floor_offsets must be (F,) or (B, F) = ({feet.shape[0]}, {feet.shape[2]}), got {tuple(offsets.shape)}"
            )
        z = z - (offsets if offsets.ndim == 1 else offsets[:, None])
    low = torch.minimum(z[:, :-1], z[:, 1:]) <= height
    moving = (x[:, 1:, :, :2] - x[:, :-1, :, :2]).norm(dim=-1) * fps > speed
    skating = low & moving
    return skating.sum(), skating.numel()


def foot_skating(
    feet: Tensor, fps: float = 30.0, height: float = 0.05, speed: float = 0.075, floor_offsets: Tensor | None = None
) -> Tensor:
    """Fraction of (sample, step t = 1..T−1, foot) where the foot is low and slides.

    A step skates when min(z_{t−1}, z_t) − o ≤ ``height`` (near the floor, z = 0) and the
    horizontal speed ‖xy_t − xy_{t−1}‖·fps > ``speed``, o the foot point's ``floor_offsets``
    (0 by default: heel markers sit on the floor).

    Joints do not: a planted ankle joint is ≈ 8 cm up, so without an offset it never passes a
    5 cm test and only dilutes the fraction. Give foot joints their height when planted, e.g.
    :func:`planted_heights` of the recorded motion.

    Args:
        feet: ``(B, T, F, 3)`` heel markers or foot joints, z-up world (floor at 0).
        fps: frame rate; height: metres; speed: metres per second (75 mm/s).
        floor_offsets: ``(F,)`` or ``(B, F)`` metres, each foot point's height when planted.

    Returns:
        ``()`` fraction in [0, 1], float64.
    """
    skating, total = foot_skating_counts(feet, fps, height, speed, floor_offsets)
    return skating.double() / total


def planted_heights(feet: Tensor) -> Tensor:
    """``(B, F)`` each foot point's lowest height over the sequence of ``feet (B, T, F, 3)``: its
    height when planted, in a motion that plants each foot at least once (a recorded walk or stand),
    the ``floor_offsets`` of :func:`foot_skating`."""
    _check("feet", feet, 4, "(B, T, F, 3)")
    return feet[..., 2].amin(dim=1).clamp_min(0.0)


def heel_contact(feet: Tensor, height: float = CONTACT_HEIGHT) -> Tensor:
    """Fraction of frames in which at least one foot point is within ``height`` of the floor.

    Args:
        feet: ``(B, T, F, 3)`` heel markers (or foot joints), z-up world.

    Returns:
        ``()`` fraction in [0, 1], float64.

    >>> import torch
    >>> heels = torch.zeros(1, 4, 2, 3)
    >>> heels[0, 2:, :, 2] = 0.2  # both heels lifted in the last two frames
    >>> heel_contact(heels)
    tensor(0.5000, dtype=torch.float64)
    """
    _check("feet", feet, 4, "(B, T, F, 3)")
    return (feet[..., 2] <= height).any(-1).double().mean()


def foot_speeds(feet: Tensor, fps: float = 30.0) -> Tensor:
    """Horizontal speeds ``(B, T − 1, F)`` (m/s) of foot points ``(B, T, F, 3)`` between frames."""
    _check("feet", feet, 4, "(B, T, F, 3)")
    return (feet[:, 1:, :, :2] - feet[:, :-1, :, :2]).double().norm(dim=-1) * fps


def foot_steps(
    feet: Tensor,
    fps: float = 30.0,
    height: float = CONTACT_HEIGHT,
    speed: float = PLANTED_SPEED,
    min_frames: int = STEP_MIN_FRAMES,
) -> Tensor:
    """Steps of each sequence: swings of its feet, summed over feet (the stride measure).

    A foot point is *planted* in a frame when it is within ``height`` of the floor and its speed
    to the next frame is below ``speed``; a step is a run of at least ``min_frames`` frames that
    are not planted, with a planted frame before and after it. A foot that glides (never slow)
    makes no step, and neither does a short flicker of the speed around the threshold.

    Args:
        feet: ``(B, T, F, 3)`` heel markers, z-up world.

    Returns:
        ``(B,)`` float64 step counts (each step is two contact switches).

    One heel that lifts off for five frames and lands again makes one step:

    >>> import torch
    >>> heel = torch.zeros(1, 12, 1, 3)
    >>> heel[0, 3:8, 0, 2] = 0.1
    >>> heel[0, 3:8, 0, 1] = torch.linspace(0.1, 0.5, 5)
    >>> heel[0, 8:, 0, 1] = 0.6
    >>> foot_steps(heel)
    tensor([1.], dtype=torch.float64)
    """
    _check("feet", feet, 4, "(B, T, F, 3)")
    if feet.shape[1] < 2:
        return torch.zeros(feet.shape[0], dtype=torch.float64, device=feet.device)
    v = foot_speeds(feet, fps)
    v = torch.cat([v, v[:, -1:]], 1)  # the last frame keeps the speed of the step into it
    planted = (feet[..., 2] <= height) & (v < speed)  # (B, T, F)
    p = planted.transpose(1, 2).reshape(-1, planted.shape[1]).cpu()
    counts = []
    for row in p.tolist():
        n, run, seen = 0, 0, False
        for flag in row:
            if flag:
                if seen and run >= min_frames:
                    n += 1
                seen, run = True, 0
            else:
                run += 1
        counts.append(n)
    c = torch.tensor(counts, dtype=torch.float64).reshape(feet.shape[0], feet.shape[2])
    return c.sum(-1).to(feet.device)


def median_from_histogram(counts: Tensor, bin_width: float) -> Tensor:
    """The median of values counted in bins ``[i·w, (i+1)·w)`` (``counts (n,)``): the lower edge
    of the bin that holds it (so a motion whose feet mostly stand still reads exactly 0)."""
    cum = counts.double().cumsum(0)
    i = int(torch.searchsorted(cum, cum[-1] / 2))
    return torch.tensor(i * bin_width, dtype=torch.float64)


def signed_distances(points: Tensor, sdf: SignedDistance) -> Tensor:
    """Signed distances ``(B, P)`` of ``points (B, P, 3)`` from a callable or a precomputed tensor."""
    _check("points", points, 3, "(B, P, 3)")
    d = sdf(points) if callable(sdf) else sdf
    if not torch.is_tensor(d) or d.shape != points.shape[:2]:
        shape = tuple(d.shape) if torch.is_tensor(d) else type(d).__name__
        raise ValueError(f"sdf must give signed distances of shape {tuple(points.shape[:2])}, got {shape}")
    return d.double()


def contact_ratio(points: Tensor, sdf: SignedDistance, threshold: float = 0.003) -> Tensor:
    """Mean over B of the fraction of points with |signed distance| < ``threshold``.

    Args:
        points: ``(B, P, 3)`` hand points (mesh vertices or right-hand markers) in the object's frame.
        sdf: callable ``(B, P, 3) → (B, P)`` or precomputed ``(B, P)``, negative inside.
        threshold: metres (3 mm).

    Returns:
        ``()`` fraction in [0, 1] (the tables report %), float64.
    """
    return (signed_distances(points, sdf).abs() < threshold).double().mean()


def penetration_depths(points: Tensor, sdf: SignedDistance) -> Tensor:
    """Per-point depth inside the object, ``max(0, −signed distance)``: ``(B, P, 3)`` →
    ``(B, P)`` metres (what the penetration metrics sum, average or take the max of)."""
    return (-signed_distances(points, sdf)).clamp_min(0)


def penetration_depth(points: Tensor, sdf: SignedDistance) -> Tensor:
    """Interpenetration: mean over B of Σ_p max(0, −signed distance) (the reference convention).

    Args:
        points: ``(B, P, 3)``; sdf: as in :func:`contact_ratio`.

    Returns:
        ``()`` metres (the tables report cm), float64.
    """
    return penetration_depths(points, sdf).sum(-1).mean()


def mean_penetration_depth(points: Tensor, sdf: SignedDistance) -> Tensor:
    """Mean over B of the mean over all P points of max(0, −signed distance); ``()`` metres."""
    return penetration_depths(points, sdf).mean()


def max_penetration_depth(points: Tensor, sdf: SignedDistance) -> Tensor:
    """Mean over B of the deepest point's max(0, −signed distance); ``()`` metres."""
    return penetration_depths(points, sdf).amax(-1).mean()


# ----------------------------------------------------------------------------------------------
# Plausibility over the motion: foot height, whole-body–object penetration, bone lengths


def lowest_foot_height(feet: Tensor) -> Tensor:
    """``feet (B, T, F, 3)`` → ``(B, T)`` float64: per frame the height z of the lowest foot point."""
    _check("feet", feet, 4, "(B, T, F, 3)")
    return feet[..., 2].double().amin(dim=-1)


def foot_height_sums(
    feet: Tensor, floating: float = FLOATING_HEIGHT, sinking: float = SINKING_HEIGHT
) -> tuple[Tensor, Tensor, Tensor, int]:
    """``(Σ lowest-foot height, #floating frames, #sinking frames, #frames)`` over all (b, t) of
    ``feet (B, T, F, 3)`` (see :func:`mean_foot_height`); sums float64, the count an int."""
    h = lowest_foot_height(feet)
    return h.sum(), (h > floating).sum().double(), (h < sinking).sum().double(), h.numel()


def mean_foot_height(feet: Tensor) -> Tensor:
    """Mean over all (motion b, frame t) of the height of the lowest foot point, min_f z_{btf}.

    Args:
        feet: ``(B, T, F, 3)`` foot markers (heels, toes, MT1/5) or foot joints (7, 8, 10, 11),
            z-up world, floor at z = 0.

    Returns:
        ``()`` metres, float64. A body standing on the floor gives its resting foot height (a few cm
        for markers on the skin); a floating body more, a sinking one less.
    """
    h, _, _, n = foot_height_sums(feet)
    return h / n


def floating_fraction(feet: Tensor, threshold: float = FLOATING_HEIGHT) -> Tensor:
    """Fraction of (b, t) whose lowest foot point is higher than ``threshold`` (10 cm): the body floats."""
    _, f, _, n = foot_height_sums(feet, floating=threshold)
    return f / n


def sinking_fraction(feet: Tensor, threshold: float = SINKING_HEIGHT) -> Tensor:
    """Fraction of (b, t) whose lowest foot point is lower than ``threshold`` (−2 cm): the body sinks."""
    _, _, s, n = foot_height_sums(feet, sinking=threshold)
    return s / n


def body_penetration_sums(
    points: Tensor, sdf: SignedDistance, margin: float = INSIDE_MARGIN
) -> tuple[Tensor, Tensor, int]:
    """``(Σ_frames Σ_p depth, Σ_frames #inside, #frames)`` for ``points (M, P, 3)``, M = motions ×
    frames flattened, P = the body points (see :func:`body_object_penetration`)."""
    d = signed_distances(points, sdf)
    return (-d).clamp_min(0).sum(), (d < -margin).sum().double(), d.shape[0]


def body_object_penetration(
    points: Tensor, sdf: SignedDistance, margin: float = INSIDE_MARGIN
) -> tuple[Tensor, Tensor]:
    """Whole-body–object penetration over every frame of the motions.

    With d the signed distance of each body point (negative inside) and depth = max(0, −d):

        depth  = 1/M Σ_m Σ_p depth_{mp}          (summed over the points, mean over frames)
        inside = 1/M Σ_m #{p : d_{mp} < −margin}  (mean count of points inside, 5 mm margin)

    Args:
        points: ``(M, P, 3)`` body points of all frames of all motions (M = B·T), in the object's
            frame — in the harness the non-hand markers (:func:`graspgen.metrics.plausibility.non_hand_markers`).
        sdf: callable ``(M, P, 3) → (M, P)`` or precomputed ``(M, P)``, negative inside.
        margin: metres.

    Returns:
        ``(depth, inside)``: metres and a count, float64 scalars.
    """
    depth, inside, m = body_penetration_sums(points, sdf, margin)
    return depth / m, inside / m


def _bone_index(num_joints: int, parents) -> tuple[list[int], list[int]]:
    if parents is None:
        from graspgen.body.joints import JOINT_PARENTS

        parents = JOINT_PARENTS
    if len(parents) != num_joints:
        raise ValueError(f"joints have {num_joints} joints but the tree has {len(parents)} parents")
    bones = [(p, c) for c, p in enumerate(parents) if p >= 0]
    return [p for p, _ in bones], [c for _, c in bones]


def bone_length_sums(joints: Tensor, parents=None, short_bone: float = SHORT_BONE) -> tuple[Tensor, Tensor, int, int]:
    """``(Σ_{b,bone} std_t, Σ_b max deviation, #(b, bone), #b)`` for ``joints (B, T, J, 3)``
    (see :func:`bone_length_consistency`)."""
    _check("joints", joints, 4, "(B, T, J, 3)")
    par, child = _bone_index(joints.shape[2], parents)
    x = joints.double()
    lengths = (x[:, :, child] - x[:, :, par]).norm(dim=-1)  # (B, T, bones)
    std = lengths.std(dim=1, correction=0)  # (B, bones), population std over frames
    first = lengths[:, :1]
    dev = ((lengths - first).abs() / first.clamp_min(short_bone)).amax(dim=(1, 2))  # (B,)
    return std.sum(), dev.sum(), std.numel(), dev.numel()


def bone_length_consistency(joints: Tensor, parents=None, short_bone: float = SHORT_BONE) -> tuple[Tensor, Tensor]:
    """Do the bones keep their length over the motion?

    With L_{btk} the length of bone k (parent → child of the kinematic tree) in frame t of motion b:

        std       = 1/(B·K) Σ_{b,k} std_t(L_{btk})                          (population std, metres)
        deviation = 1/B Σ_b max_{t,k} |L_{btk} − L_{b0k}| / max(L_{b0k}, short_bone)

    The deviation is relative to the first frame's bone, or to 20 cm for bones shorter than that
    (collars, neck, feet), as :func:`graspgen.metrics.plausibility.bone_length_deviation`.

    Args:
        joints: ``(B, T, J, 3)``; parents: the tree (default the 22-joint
            :data:`graspgen.body.joints.JOINT_PARENTS`, 21 bones).

    Returns:
        ``(std, deviation)``: metres and a fraction, float64 scalars.
    """
    std, dev, bones, b = bone_length_sums(joints, parents, short_bone)
    return std / bones, dev / b
