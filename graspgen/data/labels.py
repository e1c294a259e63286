"""Labels derived from a sequence's markers when a cache is written (docs/conventions.md#dataset-formats).

:func:`foot_contact_labels` gives the ``foot_contact`` array of the motion caches. It lives apart
from :mod:`graspgen.data.cache` because it needs the marker set (:mod:`graspgen.body`): the storage
layer stays free of the body models.
"""

from __future__ import annotations

import numpy as np

from graspgen.body.markers import load_marker_set
from graspgen.data.cache.format import FOOT_CONTACT_MARKERS

__all__ = ["FOOT_CONTACT_MARKERS", "foot_contact_labels"]


def foot_contact_labels(
    markers: np.ndarray,
    fps: float = 30.0,
    speed_threshold: float = 0.22,
    height_margin: float = 0.10,
    marker_set: str = "f15_p22",
    clip_length: int = 61,
) -> np.ndarray:
    """Foot-contact labels of one sequence (docs/conventions.md#dataset-formats).

    A foot point is in contact when its speed is below ``speed_threshold`` (m/s) and its height
    is below the lowest foot-point height of its clip plus ``height_margin`` (m). A sequence of at
    most ``clip_length`` frames is one clip (GRAB's 2-s clips); in a longer one (AMASS) each
    frame's clip is the ``clip_length`` frames centred on it, so stairs and slopes keep their
    contacts. Speed at frame t is ``|x[t+1] − x[t]| · fps`` (the last frame repeats the previous
    one; a one-frame sequence has speed 0). The four points are the markers LHEL, RHEL, LTOE,
    RTOE (:data:`FOOT_CONTACT_MARKERS`), standing for joints 7, 8, 10, 11 (left ankle, right
    ankle, left foot, right foot).

    Args:
        markers: ``(T, N, 3)`` world markers of one sequence (z-up).
        fps: frame rate of ``markers``.
        marker_set: the marker set of ``markers`` (which columns are the four foot points).

    Returns:
        ``(T, 4)`` bool.
    """
    markers = np.asarray(markers, dtype=np.float64)
    if markers.ndim != 3 or markers.shape[-1] != 3:
        raise ValueError(f"markers must be (T, N, 3), got {markers.shape}")
    ms = load_marker_set(marker_set)
    feet = markers[:, [ms.index(n) for n in FOOT_CONTACT_MARKERS]]  # (T, 4, 3)
    t = feet.shape[0]
    if t > 1:
        step = np.linalg.norm(np.diff(feet, axis=0), axis=-1) * fps  # (T-1, 4)
        speed = np.concatenate([step, step[-1:]], axis=0)
    else:
        speed = np.zeros((t, 4))
    height = feet[..., 2]
    lowest = height.min(axis=1)  # (T,) over the four points
    if t <= clip_length:
        floor = np.full(t, lowest.min())
    else:
        from scipy.ndimage import minimum_filter1d

        floor = minimum_filter1d(lowest, size=clip_length, mode="nearest")
    return (speed < speed_threshold) & (height < floor[:, None] + height_margin)
