"""Fitting the marker → joint regressor on a cache, and its file next to the cache.

The map itself (``joints = W @ markers``, rows of ``W`` summing to one) is
:mod:`graspgen.body.regressor` (:class:`~graspgen.body.regressor.MarkerToJoints`); this module
fits ``W`` by least squares on a cache's rows and stores it there. The fit streams over the
cache in chunks through the normal equations, so memory does not depend on the cache size.

Stored next to the cache as ``joint_regressor.npy (22, 143) float32`` and ``joint_regressor.json``
(fitting errors, rows used, ridge).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from graspgen._files import atomic_path
from graspgen.body import regressor as _body
from graspgen.body.regressor import MarkerToJoints, solve_joint_regressor
from graspgen.data.cache import (
    CacheFormatError,
    GraspPoseCache,
    MotionCache,
    atomic_write_json,
    open_cache,
)

__all__ = [
    "JointRegressor",
    "fit_joint_regressor",
    "fit_and_save_regressor",
    "load_marker_to_joints",
    "REGRESSOR_FILE",
]

REGRESSOR_FILE = "joint_regressor.npy"
REGRESSOR_INFO = "joint_regressor.json"


class JointRegressor(_body.JointRegressor):
    """A fitted :class:`graspgen.body.regressor.JointRegressor` that is saved next to its cache.

    Attributes:
        weights: ``(J, N)`` float64, rows summing to 1.
        errors: ``{"<split>_mpjpe": mean joint error in m, "<split>_max": max joint error in m}``.
        rows: frames used for the fit.
        ridge: Tikhonov weight (relative to the mean diagonal of the normal matrix).
    """

    def save(self, cache_dir: str | os.PathLike) -> None:
        """Write ``joint_regressor.npy`` and ``joint_regressor.json`` into ``cache_dir`` atomically."""
        d = Path(cache_dir)
        with atomic_path(d / REGRESSOR_FILE) as tmp, open(tmp, "wb") as f:
            np.save(f, self.weights.astype(np.float32))
        atomic_write_json(
            d / REGRESSOR_INFO,
            {
                "shape": list(self.weights.shape),
                "rows": self.rows,
                "ridge": self.ridge,
                "errors": self.errors,
                "rows_sum_to_one": True,
            },
        )

    @classmethod
    def load(cls, cache_dir: str | os.PathLike) -> JointRegressor:
        """Read a regressor saved by :meth:`save`; :class:`CacheFormatError` when absent or malformed."""
        d = Path(cache_dir)
        path = d / REGRESSOR_FILE
        if not path.is_file():
            raise CacheFormatError(f"{path}: missing (fit one with graspgen.data.regressor.fit_and_save_regressor)")
        w = np.load(path, allow_pickle=False)
        if w.ndim != 2:
            raise CacheFormatError(f"{path}: expected shape (J, N), got {w.shape}")
        info = json.loads((d / REGRESSOR_INFO).read_text()) if (d / REGRESSOR_INFO).is_file() else {}
        return cls(w.astype(np.float64), info.get("errors", {}), info.get("rows", 0), info.get("ridge", 0.0))


def load_marker_to_joints(cache_dir: str | os.PathLike) -> MarkerToJoints:
    """The regressor saved in ``cache_dir`` (:meth:`JointRegressor.load`) as a :class:`MarkerToJoints` module."""
    return MarkerToJoints(JointRegressor.load(cache_dir).weights)


def _rows_of(cache: MotionCache | GraspPoseCache, splits: tuple[str, ...]) -> np.ndarray:
    if isinstance(cache, GraspPoseCache):
        return np.array([i for i, g in enumerate(cache.grasps) if g["split"] in splits], dtype=np.int64)
    starts, lengths = cache.starts_lengths(splits)
    if len(starts) == 0:
        return np.zeros(0, np.int64)
    return np.concatenate([np.arange(s, s + n) for s, n in zip(starts, lengths)])


def _chunks(rows: np.ndarray, chunk: int):
    for s in range(0, len(rows), chunk):
        yield rows[s : s + chunk]


def fit_joint_regressor(
    cache: MotionCache | GraspPoseCache | str | os.PathLike,
    splits: tuple[str, ...] = ("train",),
    eval_splits: tuple[str, ...] = ("val", "test"),
    ridge: float = 1e-8,
    chunk: int = 8192,
) -> JointRegressor:
    """Least-squares fit of ``W (J, N)`` with rows summing to 1 on the ``splits`` rows of a cache.

    Accumulates the normal equations ``AᵀA``, ``Aᵀb`` over the rows in chunks (A: the markers of
    every frame and coordinate, b: the joints) and solves them with the row constraint
    (:func:`graspgen.body.regressor.solve_joint_regressor`).

    Args:
        cache: an opened cache or its folder (any kind: markers and joints are in all of them).
        splits: rows used for the fit; ``eval_splits``: rows on which the error is also reported.

    Raises:
        ValueError: the ``splits`` select no rows.
    """
    if not isinstance(cache, (MotionCache, GraspPoseCache)):
        cache = open_cache(cache)
    rows = _rows_of(cache, splits)
    if len(rows) == 0:
        raise ValueError(f"{cache.path}: no rows in splits {splits} to fit the regressor on")
    n, j = cache.markers.shape[1], cache.joints.shape[1]
    ata = np.zeros((n, n))
    atb = np.zeros((n, j))
    for r in _chunks(rows, chunk):
        m = np.asarray(cache.markers[r], dtype=np.float64).transpose(0, 2, 1).reshape(-1, n)  # (R·3, N)
        b = np.asarray(cache.joints[r], dtype=np.float64).transpose(0, 2, 1).reshape(-1, j)  # (R·3, J)
        ata += m.T @ m
        atb += m.T @ b
    reg = JointRegressor(solve_joint_regressor(ata, atb, ridge), rows=len(rows), ridge=ridge)
    for name, sel in (("train", rows), *((s, _rows_of(cache, (s,))) for s in eval_splits)):
        if len(sel) == 0:
            continue
        total, worst, count = 0.0, 0.0, 0
        for r in _chunks(sel, chunk):
            err = np.linalg.norm(reg(np.asarray(cache.markers[r], np.float64)) - cache.joints[r], axis=-1)
            total += err.sum()
            worst = max(worst, float(err.max()))
            count += err.size
        reg.errors[f"{name}_mpjpe"] = total / count
        reg.errors[f"{name}_max"] = worst
    return reg


def fit_and_save_regressor(cache_dir: str | os.PathLike, **kwargs) -> JointRegressor:
    """Fit on a finished cache and store the result in it; returns the regressor."""
    reg = fit_joint_regressor(cache_dir, **kwargs)
    reg.save(cache_dir)
    return reg
