"""The evaluation harness behind ``graspgen evaluate``: the paper's two tables on a test split.

Grasp-pose table (needs a GraspPoseVAE): for every test grasp of the ``grasp_pose`` cache (held-out
objects), the object posed as in the cache is put in the object frame exactly as
:class:`graspgen.data.GraspPoseDataset` does, K grasps are sampled, and their right-hand markers
(the grasping hand, docs/conventions.md) are measured against the object's mesh (a
:class:`graspgen.geometry.MeshSDF` in the mesh frame; hand points are moved into it). Rows: the
model and the recorded (ground-truth) grasps; per object and overall.

Motion table (needs a TemporalInfilling; LiftUp adds the marker columns): for every test clip of
the ``grasp_motion`` cache, the model infills the motion between the clip's **ground-truth** start
and end joints and LiftUp lifts it to markers. Rows: the model, linear interpolation (joints and
lifted by the same LiftUp), LiftUp of the ground-truth joints, the ground truth itself (skating),
and — only when a GraspPoseVAE is also given — the full pipeline, where K grasp poses sampled for
the clip's object go through the marker→joint regressor to give the end poses.

All numbers come from :mod:`graspgen.metrics` (sum-reduced torchmetrics, so batching does not
change them). Results are deterministic for a seed.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen.body.joints import FOOT_JOINTS, NUM_JOINTS
from graspgen.body.markers import load_marker_set
from graspgen.evaluate.baselines import MotionCandidate, ground_truth, lifted, linear_baseline

__all__ = [
    "EvaluationError",
    "EvaluationInputs",
    "EvaluationSettings",
    "load_stage",
    "evaluate_grasp_pose",
    "evaluate_motion",
    "run_evaluation",
    "resolve_regressor",
    "summarise_plausibility",
]


class EvaluationError(ValueError):
    """Bad evaluation input (a checkpoint of the wrong kind, an empty test split, ...)."""


@dataclass
class EvaluationSettings:
    """How the harness runs.

    Attributes:
        num_samples: K grasps sampled per condition (grasp-pose table and the pipeline row).
        seed: seeds the sampling generator and the global RNG; same seed → same results.
        batch_size: conditions (grasps or clips) per forward pass.
        limit: evaluate only the first ``limit`` test items of each table (quick runs).
        device: where the stages run (``cpu``, ``cuda``, ``cuda:1``, ...).
        progress: tqdm bars over the test items.
        contact_threshold: metres (3 mm, docs/metrics.md).
    """

    num_samples: int = 4
    seed: int = 0
    batch_size: int = 8
    limit: int | None = None
    device: str = "cpu"
    progress: bool = True
    contact_threshold: float = 0.003

    def __post_init__(self) -> None:
        if self.num_samples < 1:
            raise EvaluationError(f"num_samples must be >= 1, got {self.num_samples}")
        if self.batch_size < 1:
            raise EvaluationError(f"batch_size must be >= 1, got {self.batch_size}")
        if self.limit is not None and self.limit < 1:
            raise EvaluationError(f"limit must be >= 1, got {self.limit}")


def _float(x) -> float | None:
    """A JSON-safe float: NaN (e.g. PSKL with no varying series) becomes ``None``."""
    if x is None:
        return None
    v = float(x)
    return None if math.isnan(v) else v


def _bar(total: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="item", disable=not enabled, leave=False)


def load_stage(stage_cls: type, path: str | os.PathLike, flag: str, device: str = "cpu") -> nn.Module:
    """A ``stage_cls`` from a checkpoint (``torch.load(weights_only=True)``), eval mode, on ``device``.

    Raises:
        FileNotFoundError: ``path`` is not a file (the message names ``flag``).
        EvaluationError: the file is not a checkpoint of ``stage_cls``.
    """
    from graspgen.stages import StageCheckpointError, load_stage_checkpoint

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{flag} {p}: no such checkpoint file")
    try:
        module = load_stage_checkpoint(stage_cls, p, map_location=device)
    except StageCheckpointError as e:
        raise EvaluationError(f"{flag} {p}: not a loadable {stage_cls.__name__} checkpoint ({e})") from e
    return module.to(device).eval()


# ----------------------------------------------------------------------------------------------
# Grasp-pose table


# Building a MeshSDF for a ~50k-face mesh takes seconds; repeated evaluations in one process
# (sweeps, tests) reuse it. Keyed by the file's path, size and mtime, so an edited mesh is rebuilt.
_SDF_CACHE: dict[tuple, nn.Module] = {}
_SDF_CACHE_SIZE = 32


def _mesh_sdf(pose_dir: Path, record: dict, device: str):
    """The object's :class:`MeshSDF` in its mesh frame, from ``objects.json``'s ``mesh`` path."""
    import trimesh

    from graspgen.geometry.sdf import MeshSDF

    rel = record.get("mesh") or f"../objects/{record['name']}.ply"
    path = (pose_dir / rel).resolve()
    if not path.is_file():
        raise EvaluationError(f"{pose_dir / 'objects.json'}: mesh of object {record['name']!r} not found at {path}")
    stat = path.stat()
    key = (str(path), stat.st_size, stat.st_mtime_ns, str(device))
    if key not in _SDF_CACHE:
        if len(_SDF_CACHE) >= _SDF_CACHE_SIZE:
            _SDF_CACHE.pop(next(iter(_SDF_CACHE)))
        _SDF_CACHE[key] = MeshSDF.from_trimesh(trimesh.load(path, force="mesh", process=False)).to(device)
    return _SDF_CACHE[key]


def _grasp_metrics(threshold: float) -> dict:
    from graspgen.metrics import APD, ContactRatio, PenetrationDepth

    return {"apd": APD(), "contact": ContactRatio(threshold=threshold), "penetration": PenetrationDepth(), "conditions": 0, "samples": 0}


def _grasp_row(method: str, obj: str, m: dict, with_apd: bool) -> dict:
    pen = m["penetration"].compute() if m["samples"] else None
    return {
        "method": method,
        "object": obj,
        "conditions": m["conditions"],
        "samples": m["samples"],
        "apd": _float(m["apd"].compute()) if with_apd and m["conditions"] else None,
        "contact_ratio_pct": _float(m["contact"].compute() * 100) if m["samples"] else None,
        "penetration_cm": _float(pen["depth"] * 100) if pen else None,
        "penetration_mean_cm": _float(pen["mean_depth"] * 100) if pen else None,
        "penetration_max_cm": _float(pen["max_depth"] * 100) if pen else None,
    }


@torch.no_grad()
def evaluate_grasp_pose(vae: nn.Module, pose_dir: str | os.PathLike, settings: EvaluationSettings) -> dict:
    """The grasp-pose table on the test split of a ``grasp_pose`` cache.

    Per test grasp (a condition: an object in the pose it has in the cache), ``K = num_samples``
    grasps ``(K, 143, 3)`` are drawn; APD is over all 143 markers, contact ratio and
    interpenetration over the 37 right-hand markers against the object mesh.

    Returns:
        ``{"num_samples", "hand_points", "objects", "rows"}``; each row has ``method``, ``object``
        (a name or ``"overall"``), ``conditions``, ``samples``, ``apd`` (m), ``contact_ratio_pct``,
        ``penetration_cm`` (sum over hand points, mean over samples), ``penetration_mean_cm``,
        ``penetration_max_cm``. Overall = over all samples (not the mean of the per-object rows).
    """
    from graspgen.data.cache import GraspPoseCache
    from graspgen.data.datamodules import GraspPoseDataset
    from graspgen.geometry.frames import FloorTransform

    pose_dir = Path(pose_dir)
    cache = GraspPoseCache.open(pose_dir)
    rows = [i for i, g in enumerate(cache.grasps) if g["split"] == "test"]
    rows = rows[: settings.limit] if settings.limit else rows
    if not rows:
        raise EvaluationError(f"{pose_dir / 'grasps.json'}: no grasps in the test split")
    object_ids = np.asarray(cache.object_id)
    rows = sorted(rows, key=lambda r: (int(object_ids[r]), r))  # one object per batch: one SDF
    dataset = GraspPoseDataset(pose_dir, np.asarray(rows, np.int64), train=False, frame=getattr(vae, "grasp_frame", "object"))
    hand = load_marker_set(cache.manifest["marker_set"]).right_hand
    device, k = settings.device, settings.num_samples
    generator = torch.Generator().manual_seed(settings.seed)

    methods = ("GraspPoseVAE", "ground truth")
    names = [cache.objects[i]["name"] for i in sorted({int(object_ids[r]) for r in rows})]
    metrics = {(m, o): _grasp_metrics(settings.contact_threshold) for m in methods for o in (*names, "overall")}
    sdfs: dict[int, nn.Module] = {}
    bar = _bar(len(rows), "grasp poses", settings.progress)
    start = 0
    while start < len(rows):
        oid = int(object_ids[rows[start]])
        stop = start
        while stop < len(rows) and stop - start < settings.batch_size and int(object_ids[rows[stop]]) == oid:
            stop += 1
        batch_rows = np.asarray(rows[start:stop], np.int64)
        batch = dataset.fetch(batch_rows)
        rot = torch.from_numpy(np.array(cache.object_rotation[batch_rows]))  # (B, 3, 3)
        transl = torch.from_numpy(np.array(cache.object_transl[batch_rows]))  # (B, 3)
        frame = FloorTransform.from_yaw_translation(batch["frame_yaw"], batch["frame_translation"])
        if oid not in sdfs:
            sdfs[oid] = _mesh_sdf(pose_dir, cache.objects[oid], device)

        def to_mesh(points: Tensor, frame=frame, rot=rot, transl=transl, sdf=sdfs[oid]) -> tuple[Tensor, Tensor]:
            """``(B, M, 3)`` object frame → mesh frame R⁻¹(world − t) ``(B, M, 3)`` and signed distances ``(B, M)``."""
            mesh_frame = (frame.invert(points.cpu().float()) - transl[:, None]) @ rot
            return mesh_frame, sdf(mesh_frame.to(device)).cpu()

        out = vae.sample(
            batch["object_points"].to(device), batch["object_normals"].to(device), batch["object_height"].to(device),
            num_samples=k, generator=generator,
        )  # fmt: skip
        samples = out.markers.float().cpu()  # (B, K, 143, 3) object frame
        b = samples.shape[0]
        sample_p, sample_d = to_mesh(samples[:, :, hand].reshape(b, k * len(hand), 3))
        sample_p, sample_d = sample_p.reshape(b * k, len(hand), 3), sample_d.reshape(b * k, len(hand))
        gt_p, gt_d = to_mesh(batch["markers"][:, hand])
        name = cache.objects[oid]["name"]
        for obj in (name, "overall"):
            for method, p, d in (("GraspPoseVAE", sample_p, sample_d), ("ground truth", gt_p, gt_d)):
                m = metrics[(method, obj)]
                m["contact"].update(p, d)  # signed distances precomputed once for both metrics
                m["penetration"].update(p, d)
                m["conditions"] += b
                m["samples"] += d.shape[0]
            if k >= 2:
                metrics[("GraspPoseVAE", obj)]["apd"].update(samples)
        bar.update(b)
        start = stop
    bar.close()
    table = [_grasp_row(m, o, metrics[(m, o)], with_apd=(m == "GraspPoseVAE" and k >= 2)) for m in methods for o in (*names, "overall")]
    return {"num_samples": k, "hand_points": f"right-hand markers ({len(hand)})", "objects": names, "rows": table}


# ----------------------------------------------------------------------------------------------
# Motion table


class _MotionRow:
    """Accumulates one motion-table row over batches of clips."""

    def __init__(self, method: str, num_frames: int, fps: float, heels: Tensor, columns: tuple[str, ...], num_samples: int = 1) -> None:
        from graspgen.metrics import PSKL, FootSkating, MinADE

        self.method, self.columns, self.num_samples, self.heels = method, columns, num_samples, heels
        self.clips = 0
        self.has_markers = False
        self.ade_markers, self.ade_joints = MinADE(), MinADE()
        self.skating_heels, self.skating_joints = FootSkating(fps=fps), FootSkating(fps=fps)
        self.pskl = PSKL(num_frames=num_frames, num_joints=NUM_JOINTS)

    def update(self, cand: MotionCandidate, gt_joints: Tensor, gt_markers: Tensor) -> None:
        """``cand`` ``(B, K, T, ·, 3)``; ``gt_joints (B, T, 22, 3)``, ``gt_markers (B, T, 143, 3)``."""
        j = cand.joints.float().cpu()
        b, k = j.shape[:2]
        self.clips += b
        if "ade_joints" in self.columns:
            self.ade_joints.update(j, gt_joints)
        if "skating_foot_joints" in self.columns:
            self.skating_joints.update(j.flatten(0, 1)[:, :, list(FOOT_JOINTS)])
        if "pskl" in self.columns:
            self.pskl.update(j.flatten(0, 1), gt_joints.repeat_interleave(k, dim=0))
        if cand.markers is not None:
            m = cand.markers.float().cpu()
            self.has_markers = True
            if "ade_markers" in self.columns:
                self.ade_markers.update(m, gt_markers)
            if "skating_heels" in self.columns:
                self.skating_heels.update(m.flatten(0, 1)[:, :, self.heels])

    def row(self) -> dict:
        has = self.clips > 0
        cols = self.columns

        def value(metric, column: str, ok: bool = True):
            return _float(metric.compute()) if has and ok and column in cols else None

        pskl = self.pskl.compute() if has and "pskl" in cols else (None, None)
        return {
            "method": self.method,
            "clips": self.clips,
            "samples_per_clip": self.num_samples,
            "ade_markers_m": value(self.ade_markers, "ade_markers", self.has_markers),
            "ade_joints_m": value(self.ade_joints, "ade_joints"),
            "skating_heels": value(self.skating_heels, "skating_heels", self.has_markers),
            "skating_foot_joints": value(self.skating_joints, "skating_foot_joints"),
            "pskl_j_pred_to_gt": _float(pskl[0]),
            "pskl_j_gt_to_pred": _float(pskl[1]),
        }


ALL_MOTION_COLUMNS = ("ade_markers", "ade_joints", "skating_heels", "skating_foot_joints", "pskl")


def resolve_regressor(data_root: Path, regressor: str | os.PathLike | None) -> tuple[nn.Module, str]:
    """The marker → joint regressor for the pipeline row, and where it came from.

    ``regressor`` may be a ``joint_regressor.npy`` file or a cache folder holding one. Without it,
    a saved regressor of the cache root's ``grasp_motion/``, ``motion/`` or ``grasp_pose/`` is used,
    else one is fitted in memory (nothing is written) on the train split of ``motion/`` (or
    ``grasp_motion/``), as ``graspgen.data.regressor.fit_joint_regressor`` does.
    """
    from graspgen.data.regressor import (
        REGRESSOR_FILE,
        JointRegressor,
        MarkerToJoints,
        fit_joint_regressor,
    )

    if regressor is not None:
        p = Path(regressor)
        folder = p.parent if p.is_file() else p
        if not (folder / REGRESSOR_FILE).is_file():
            raise FileNotFoundError(f"--regressor {p}: no {REGRESSOR_FILE} there")
        return MarkerToJoints(JointRegressor.load(folder).weights), str(folder / REGRESSOR_FILE)
    for kind in ("grasp_motion", "motion", "grasp_pose"):
        if (data_root / kind / REGRESSOR_FILE).is_file():
            return MarkerToJoints(JointRegressor.load(data_root / kind).weights), str(data_root / kind / REGRESSOR_FILE)
    for kind in ("motion", "grasp_motion"):
        if (data_root / kind / "manifest.json").is_file():
            fitted = fit_joint_regressor(data_root / kind)
            return MarkerToJoints(fitted.weights), f"fitted on {data_root / kind} (train split, not saved)"
    raise EvaluationError(f"--data {data_root}: no marker→joint regressor and no motion cache to fit one on")


def _object_normals(motion_dir: Path, names: list[str], points: np.ndarray) -> np.ndarray:
    """Mesh-frame unit normals ``(O, P, 3)`` matching ``load_object_table``'s points ``(O, P, 3)``."""
    from graspgen.data.cache import GraspPoseCache, object_seed

    out = np.zeros_like(points)
    pose_dir = motion_dir.parent / "grasp_pose"
    table = {}
    if (pose_dir / "manifest.json").is_file():
        pose = GraspPoseCache.open(pose_dir)
        table = {o["name"]: i for i, o in enumerate(pose.objects)}
    for i, name in enumerate(names):
        if name in table:
            out[i] = np.asarray(pose.object_normals[table[name]])
        else:
            import trimesh

            from graspgen.geometry.mesh import sample_surface

            mesh = trimesh.load(motion_dir.parent / "objects" / f"{name}.ply", force="mesh", process=False)
            p, n = sample_surface(mesh, points.shape[1], seed=object_seed(name))
            if not np.allclose(p, points[i], atol=1e-6):
                raise EvaluationError(f"{motion_dir}: object {name!r}: resampled points differ from the object table")
            out[i] = n
    return out


@torch.no_grad()
def evaluate_motion(
    infill: nn.Module,
    liftup: nn.Module | None,
    motion_dir: str | os.PathLike,
    settings: EvaluationSettings,
    pose: nn.Module | None = None,
    regressor: nn.Module | None = None,
) -> dict:
    """The motion table on the test clips of a ``grasp_motion`` cache.

    Clips are read as :class:`graspgen.data.GraspMotionDataModule` gives them: in the canonical
    frame of their first frame (pelvis at x = y = 0, facing +y). ADE and skating are invariant to
    that yaw + floor translation; PSKL-J is not (it treats x and y series separately), so it is
    defined here in that canonical frame, independent of where a clip lies in the world. The model and the linear
    baseline use each clip's ground-truth start and end joints. With ``pose`` and ``regressor``,
    two more rows use K grasp poses sampled for the clip's object instead of the GT end pose
    (ADE: min over K, skating and PSKL over all K motions).

    Returns:
        ``{"num_clips", "num_frames", "fps", "num_samples", "end_pose", "rows"}``; each row has
        ``method``, ``clips``, ``samples_per_clip``, ``ade_markers_m``, ``ade_joints_m``,
        ``skating_heels`` (heel markers LHEL/RHEL), ``skating_foot_joints`` (joints 7, 8, 10, 11),
        ``pskl_j_pred_to_gt``, ``pskl_j_gt_to_pred`` (joint accelerations); ``None`` where a metric
        does not apply (no LiftUp, or trivially 0 for the ground truth).
    """
    from graspgen.data.datamodules import GraspMotionDataModule
    from graspgen.geometry.frames import FloorTransform

    motion_dir = Path(motion_dir)
    dm = GraspMotionDataModule(str(motion_dir), batch_size=settings.batch_size)
    dm.setup("test")
    dataset = dm.datasets["test"]
    cache = dataset.cache
    count = len(dataset) if not settings.limit else min(settings.limit, len(dataset))
    if count == 0:
        raise EvaluationError(f"{motion_dir / 'sequences.json'}: no clips in the test split")
    num_frames, fps = dataset.clip_length, cache.fps
    heels = load_marker_set(cache.manifest["marker_set"]).heels
    device, k = settings.device, settings.num_samples
    generator = torch.Generator().manual_seed(settings.seed)

    marker_cols = ("ade_markers", "skating_heels") if liftup is not None else ()
    joint_cols = ("ade_joints", "skating_foot_joints", "pskl")
    rows = {
        "model": _MotionRow(f"TemporalInfilling{' + LiftUp' if liftup is not None else ''}", num_frames, fps, heels, marker_cols + joint_cols),
        "linear": _MotionRow(f"linear interpolation{' + LiftUp' if liftup is not None else ''}", num_frames, fps, heels, marker_cols + joint_cols),
    }
    if liftup is not None:
        rows["lift_gt"] = _MotionRow("LiftUp of ground-truth joints", num_frames, fps, heels, ("ade_markers", "skating_heels"))
    rows["gt"] = _MotionRow("ground truth", num_frames, fps, heels, ("skating_heels", "skating_foot_joints"))
    pipeline = pose is not None and regressor is not None
    plausibility: list[dict] = []
    if pipeline:
        from graspgen.metrics.plausibility import BodyReference
        from graspgen.pipeline.pipeline import GraspPipeline

        pose_dir = motion_dir.parent / "grasp_pose"
        reference = BodyReference.from_motion_cache(
            motion_dir, grasp_motion_dir=motion_dir, grasp_pose_dir=pose_dir if (pose_dir / "manifest.json").is_file() else None
        )
        chain = GraspPipeline(pose, infill, liftup if liftup is not None else _NoLift(), regressor.to(device), reference=reference).eval()
        normals_table = torch.from_numpy(_object_normals(motion_dir, dm.object_names, dataset.object_points))
        suffix = f" (K={k} sampled grasps, min-ADE)"
        rows["pipeline"] = _MotionRow(f"pipeline: GraspPoseVAE → regressor → TemporalInfilling{' + LiftUp' if liftup is not None else ''}{suffix}", num_frames, fps, heels, marker_cols + joint_cols, k)
        rows["pipeline_linear"] = _MotionRow(f"linear interpolation to the sampled grasps{' + LiftUp' if liftup is not None else ''}{suffix}", num_frames, fps, heels, marker_cols + joint_cols, k)

    bar = _bar(count, "motion clips", settings.progress)
    for start in range(0, count, settings.batch_size):
        idx = list(range(start, min(start + settings.batch_size, count)))
        batch = dataset.__getitems__(idx)
        gt_joints, gt_markers = batch["joints"], batch["markers"]  # (B, T, 22, 3), (B, T, 143, 3)
        s, e = batch["start_joints"].to(device), batch["end_joints"].to(device)
        model_joints = infill.infill(s, e)
        rows["model"].update(MotionCandidate(model_joints[:, None], _unsqueeze(lifted(liftup, model_joints))), gt_joints, gt_markers)
        linear = linear_baseline(s, e, num_frames)
        rows["linear"].update(MotionCandidate(linear[:, None], _unsqueeze(lifted(liftup, linear))), gt_joints, gt_markers)
        if liftup is not None:
            rows["lift_gt"].update(MotionCandidate(gt_joints[:, None], _unsqueeze(lifted(liftup, gt_joints.to(device)))), gt_joints, gt_markers)
        rows["gt"].update(ground_truth(gt_joints, gt_markers), gt_joints, gt_markers)
        if pipeline:
            canon = FloorTransform.from_yaw_translation(batch["yaw"], batch["translation"])
            last = dataset.index[idx] + num_frames - 1
            rot = torch.from_numpy(np.array(cache.object_rotation[last]))  # (B, 3, 3) mesh → world
            normals = normals_table[batch["object_id"]] @ rot.transpose(1, 2) @ canon.rotation.transpose(1, 2)
            motions = [
                chain.generate((batch["object_points"][i], normals[i]), batch["start_joints"][i], num_samples=k, generator=generator, warn=False)
                for i in range(len(idx))
            ]
            plausibility += [r for m in motions for r in m.metadata["plausibility"]]
            joints = torch.stack([m.joints for m in motions])  # (B, K, T, 22, 3)
            markers = torch.stack([m.markers for m in motions]) if liftup is not None else None
            rows["pipeline"].update(MotionCandidate(joints, markers), gt_joints, gt_markers)
            ends = torch.stack([m.grasp_joints for m in motions])  # (B, K, 22, 3)
            lin = linear_baseline(s.repeat_interleave(k, 0), ends.flatten(0, 1).to(device), num_frames)
            lin = lin.reshape(len(idx), k, *lin.shape[1:])
            rows["pipeline_linear"].update(MotionCandidate(lin, lifted(liftup, lin)), gt_joints, gt_markers)
        bar.update(len(idx))
    bar.close()
    return {
        "num_clips": count,
        "num_frames": num_frames,
        "fps": fps,
        "num_samples": k if pipeline else 1,
        "end_pose": "ground-truth start and end joints of each test clip"
        + ("; pipeline rows: sampled grasp poses (placed facing the start, best of 4 by physical score) → regressor" if pipeline else ""),
        "rows": [r.row() for r in rows.values()],
        "plausibility": summarise_plausibility(plausibility) if pipeline else None,
    }


def summarise_plausibility(reports: list[dict]) -> dict:
    """Means over the pipeline's samples of :func:`graspgen.metrics.plausibility.check_motion`
    reports, and the fraction of samples failing each check (and any)."""
    if not reports:
        return {}
    n = len(reports)
    numeric = ("bone_length_error", "shoulder_width_error", "foot_height_start", "foot_height_end", "peak_pelvis_speed", "final_hand_distance", "body_markers_inside")
    out = {"samples": n, **{f"mean_{key}": sum(r[key] for r in reports) / n for key in numeric}}
    out["fail_any"] = sum(bool(r["failed"]) for r in reports) / n
    names = sorted({f for r in reports for f in r["failed"]})
    out["fail"] = {name: sum(name in r["failed"] for r in reports) / n for name in names}
    return out


class _NoLift(nn.Module):
    """Stands in for LiftUp in the pipeline when none is given (its markers are not used)."""

    def lift(self, joints: Tensor) -> Tensor:
        return joints


def _unsqueeze(x: Tensor | None) -> Tensor | None:
    return None if x is None else x[:, None]


# ----------------------------------------------------------------------------------------------
# The whole run


@dataclass
class EvaluationInputs:
    """What ``graspgen evaluate`` was given (paths as strings; ``None`` = stage left out)."""

    data: str
    out: str
    pose_ckpt: str | None = None
    infill_ckpt: str | None = None
    liftup_ckpt: str | None = None
    regressor: str | None = None
    settings: EvaluationSettings = field(default_factory=EvaluationSettings)


def run_evaluation(inputs: EvaluationInputs) -> dict:
    """Load the given stages, compute the tables that they allow, write ``results.json`` and
    ``results.md`` into ``inputs.out`` atomically, and return the results dict.

    Raises:
        FileNotFoundError: a checkpoint, the data folder or a needed cache is missing.
        EvaluationError: no stage given, a wrong checkpoint, an empty test split.
    """
    from graspgen.data.cache import CacheFormatError, atomic_write_json, atomic_write_text
    from graspgen.data.datamodules import resolve_cache_dir
    from graspgen.evaluate.tables import render_markdown
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

    s = inputs.settings
    if not (inputs.pose_ckpt or inputs.infill_ckpt):
        raise EvaluationError("nothing to evaluate: give --pose-ckpt (grasp-pose table) and/or --infill-ckpt (motion table)")
    root = Path(inputs.data)
    if not root.is_dir():
        raise FileNotFoundError(f"--data {root}: no such folder")

    def cache_dir(kind: str, flag: str) -> Path:
        try:
            return resolve_cache_dir(root, (kind,))
        except CacheFormatError as e:
            raise FileNotFoundError(f"--data {root}: {flag} needs a finished {kind} cache ({e})") from e

    # Resolve every input before the slow work, so a bad path fails at once.
    pose_dir = cache_dir("grasp_pose", "--pose-ckpt") if inputs.pose_ckpt else None
    motion_dir = cache_dir("grasp_motion", "--infill-ckpt") if inputs.infill_ckpt else None
    torch.manual_seed(s.seed)
    np.random.seed(s.seed)
    pose = load_stage(GraspPoseVAE, inputs.pose_ckpt, "--pose-ckpt", s.device) if inputs.pose_ckpt else None
    infill = load_stage(TemporalInfilling, inputs.infill_ckpt, "--infill-ckpt", s.device) if inputs.infill_ckpt else None
    liftup = load_stage(LiftUp, inputs.liftup_ckpt, "--liftup-ckpt", s.device) if inputs.liftup_ckpt else None

    skipped: dict[str, str] = {}
    grasp = evaluate_grasp_pose(pose, pose_dir, s) if pose is not None else None
    if grasp is None:
        skipped["grasp_pose"] = "no --pose-ckpt"
    motion = None
    regressor_source = None
    if infill is not None:
        regressor = None
        if pose is not None:
            regressor, regressor_source = resolve_regressor(root, inputs.regressor)
        motion = evaluate_motion(infill, liftup, motion_dir, s, pose=pose, regressor=regressor)
        if liftup is None:
            skipped["motion_markers"] = "no --liftup-ckpt: joints-only rows"
    else:
        skipped["motion"] = "no --infill-ckpt"
    results = {
        "format": "graspgen-evaluation/1",
        "data": str(root),
        "checkpoints": {"pose": inputs.pose_ckpt, "infill": inputs.infill_ckpt, "liftup": inputs.liftup_ckpt},
        "regressor": regressor_source,
        "settings": asdict(s),
        "grasp_pose": grasp,
        "motion": motion,
        "skipped": skipped,
    }
    out = Path(inputs.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "results.json", results)
    atomic_write_text(out / "results.md", render_markdown(results))
    return results
