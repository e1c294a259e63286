"""The motion table of ``graspgen evaluate`` (docs/metrics.md, "Evaluation harness").

Needs a TemporalInfilling; LiftUp adds the marker columns. For every test clip of the
``grasp_motion`` cache, the model infills the motion between the clip's **ground-truth** start
and end joints and LiftUp lifts it to markers. Rows: the model, linear interpolation (joints and
lifted by the same LiftUp), LiftUp of the ground-truth joints, the ground truth itself, and — only
when a GraspPoseVAE is also given — the full pipeline, where K grasp poses sampled for the clip's
object go through the marker→joint regressor to give the end poses (best of K: min-ADE), on the
test clips whose end grasp is not in the VAE's training split (:mod:`graspgen.evaluate.leakage`).
Every row also gets the plausibility-over-the-motion columns (foot height, whole-body–object
penetration, bone-length consistency).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen.body.joints import FOOT_JOINTS, NUM_JOINTS
from graspgen.body.markers import load_marker_set
from graspgen.evaluate.baselines import MotionCandidate, ground_truth, lifted, linear_baseline
from graspgen.evaluate.common import EvaluationError, EvaluationSettings, _bar, _float, _mesh_sdf

__all__ = ["ALL_MOTION_COLUMNS", "evaluate_motion", "resolve_regressor", "summarise_plausibility"]


@dataclass
class _MotionSetup:
    """What every motion row of one evaluation shares."""

    num_frames: int
    fps: float
    heels: Tensor  # heel-marker indices (skating)
    feet: Tensor  # foot-marker indices (foot height: heels, toes, MT1/5)
    foot_source: str  # "markers" (a LiftUp is given) or "joints": where every row takes its foot height from


# The metric families a row can have (``_MotionRow(columns=...)``).
ALL_MOTION_COLUMNS = (
    "ade_markers",
    "ade_joints",
    "skating_heels",
    "skating_foot_joints",
    "pskl",
    "foot_height",
    "body_penetration",
    "bones",
)
SINGLE_OUTPUT = "single deterministic output"


class _MotionRow:
    """Accumulates one motion-table row over batches of clips."""

    def __init__(
        self,
        method: str,
        setup: _MotionSetup,
        columns: tuple[str, ...],
        num_samples: int = 1,
        protocol: str | None = SINGLE_OUTPUT,
    ) -> None:
        from graspgen.metrics import (
            PSKL,
            BodyObjectPenetration,
            BoneLengthConsistency,
            FootHeight,
            FootSkating,
            MinADE,
        )

        self.method, self.columns, self.num_samples, self.setup, self.protocol = (
            method,
            columns,
            num_samples,
            setup,
            protocol,
        )
        self.clips = 0
        self.has_markers = False
        self.ade_markers, self.ade_joints = MinADE(), MinADE()
        self.skating_heels, self.skating_joints = FootSkating(fps=setup.fps), FootSkating(fps=setup.fps)
        self.pskl = PSKL(num_frames=setup.num_frames, num_joints=NUM_JOINTS)
        self.foot_height, self.body, self.bones = FootHeight(), BodyObjectPenetration(), BoneLengthConsistency()
        self.has = {"foot_height": False, "body_penetration": False, "bones": False}

    def update(self, cand: MotionCandidate, gt_joints: Tensor, gt_markers: Tensor, body_distance=None) -> None:
        """``cand`` ``(B, K, T, ·, 3)``; ``gt_joints (B, T, 22, 3)``, ``gt_markers (B, T, 143, 3)``;
        ``body_distance``: markers ``(B, K, T, 143, 3)`` → non-hand marker points and their signed
        distances to the clips' objects ``(B·K·T, P, 3)``, ``(B·K·T, P)`` (:func:`_body_distances`)."""
        j = cand.joints.float().cpu()
        b, k = j.shape[:2]
        self.clips += b
        flat = j.flatten(0, 1)
        if "ade_joints" in self.columns:
            self.ade_joints.update(j, gt_joints)
        if "skating_foot_joints" in self.columns:
            self.skating_joints.update(flat[:, :, list(FOOT_JOINTS)])
        if "pskl" in self.columns:
            self.pskl.update(flat, gt_joints.repeat_interleave(k, dim=0))
        if "bones" in self.columns:
            self.bones.update(flat)
            self.has["bones"] = True
        if "foot_height" in self.columns and self.setup.foot_source == "joints":
            self.foot_height.update(flat[:, :, list(FOOT_JOINTS)])
            self.has["foot_height"] = True
        if cand.markers is not None:
            m = cand.markers.float().cpu()
            self.has_markers = True
            if "ade_markers" in self.columns:
                self.ade_markers.update(m, gt_markers)
            if "skating_heels" in self.columns:
                self.skating_heels.update(m.flatten(0, 1)[:, :, self.setup.heels])
            if "foot_height" in self.columns and self.setup.foot_source == "markers":
                self.foot_height.update(m.flatten(0, 1)[:, :, self.setup.feet])
                self.has["foot_height"] = True
            if "body_penetration" in self.columns and body_distance is not None:
                self.body.update(*body_distance(m))
                self.has["body_penetration"] = True

    def row(self) -> dict:
        has = self.clips > 0
        cols = self.columns

        def value(metric, column: str, ok: bool = True):
            return _float(metric.compute()) if has and ok and column in cols else None

        def scaled(metric, column: str, key: str, factor: float):
            return _float(metric.compute()[key] * factor) if has and self.has[column] else None

        pskl = self.pskl.compute() if has and "pskl" in cols else (None, None)
        has_ade = has and (("ade_markers" in cols and self.has_markers) or "ade_joints" in cols)
        return {
            "method": self.method,
            "clips": self.clips,
            "samples_per_clip": self.num_samples,
            "ade_protocol": self.protocol if has_ade else None,
            "ade_markers_m": value(self.ade_markers, "ade_markers", self.has_markers),
            "ade_joints_m": value(self.ade_joints, "ade_joints"),
            "skating_heels": value(self.skating_heels, "skating_heels", self.has_markers),
            "skating_foot_joints": value(self.skating_joints, "skating_foot_joints"),
            "pskl_j_pred_to_gt": _float(pskl[0]),
            "pskl_j_gt_to_pred": _float(pskl[1]),
            "foot_height_cm": scaled(self.foot_height, "foot_height", "mean_height", 100),
            "floating_pct": scaled(self.foot_height, "foot_height", "floating", 100),
            "sinking_pct": scaled(self.foot_height, "foot_height", "sinking", 100),
            "body_penetration_cm": scaled(self.body, "body_penetration", "depth", 100),
            "body_markers_inside": scaled(self.body, "body_penetration", "inside", 1),
            "bone_length_std_cm": scaled(self.bones, "bones", "std", 100),
            "bone_length_max_dev_pct": scaled(self.bones, "bones", "max_deviation", 100),
        }


def _pruned_sdf(sdf: nn.Module, low: Tensor, high: Tensor, points: Tensor, device: str) -> Tensor:
    """Signed distances ``(Q,)`` of ``points (Q, 3)`` (mesh frame). Points outside the mesh's
    bounding box get their distance to the box — positive like the true one and a lower bound of
    it, which is all the penetration metrics use (their depth and inside count are exactly those
    of the exact distances); only points in the box are measured with the ``MeshSDF``."""
    gap = torch.maximum(low - points, points - high).clamp_min(0).norm(dim=-1)
    near = gap <= 0
    if bool(near.any()):
        gap[near] = sdf(points[near].to(device)).float().cpu()
    return gap


def _body_distances(canon, rot: Tensor, transl: Tensor, sdfs: list, body: Tensor, device: str):
    """A ``body_distance`` for :meth:`_MotionRow.update` over a batch of B clips.

    Args:
        canon: the clips' canonical frames (``FloorTransform``, B); rot ``(B, T, 3, 3)`` and
            transl ``(B, T, 3)``: the object's pose in every frame (mesh → world);
        sdfs: per clip ``(MeshSDF, low (3,), high (3,))`` of its object in the mesh frame;
        body: indices of the non-hand markers.
    """

    def distance(markers: Tensor) -> tuple[Tensor, Tensor]:
        b, k, t = markers.shape[:3]
        pts = markers[..., body, :].float().cpu()  # (B, K, T, P, 3) canonical
        p = pts.shape[3]
        world = canon.invert(pts.reshape(b, -1, 3)).reshape(b, k, t, p, 3)
        mesh = torch.einsum("bktpi,btij->bktpj", world - transl[:, None, :, None, :], rot)  # Rᵀ(x − t) per frame
        d = torch.stack([_pruned_sdf(*sdfs[i], mesh[i].reshape(-1, 3), device) for i in range(b)]).reshape(b, k, t, p)
        return mesh.reshape(-1, p, 3), d.reshape(-1, p)

    return distance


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


def _test_clip_records(cache, index: np.ndarray, clip_length: int) -> list[dict]:
    """The ``sequences.json`` records of the clips whose first rows are ``index`` (the test
    dataset's order; each clip is the ``clip_length`` frames ending at its grasp frame)."""
    by_row = {}
    for q in cache.sequences:
        end = q["start"] + int(q.get("grasp_frame", q["length"] - 1))
        by_row.setdefault(end - clip_length + 1, q)
    return [by_row[int(r)] for r in index]


def _clip_object_sdfs(motion_dir: Path, pose_dir: Path | None, device: str):
    """``name → (MeshSDF, low, high)`` of the objects of a grasp_motion cache (mesh frame), from
    the grasp_pose cache's ``objects.json`` mesh paths, else ``<root>/objects/<name>.ply``."""
    records = {}
    if pose_dir is not None and (pose_dir / "objects.json").is_file():
        from graspgen.data.cache import GraspPoseCache

        records = {o["name"]: o for o in GraspPoseCache.open(pose_dir).objects}
    table: dict[str, tuple] = {}

    def get(name: str) -> tuple:
        if name not in table:
            sdf = (
                _mesh_sdf(pose_dir, records[name], device)
                if name in records
                else _mesh_sdf(motion_dir, {"name": name}, device)
            )
            corners = sdf.corners.reshape(-1, 3).float().cpu()
            table[name] = (sdf, corners.amin(0), corners.amax(0))
        return table[name]

    return get


@torch.no_grad()
def evaluate_motion(
    infill: nn.Module,
    liftup: nn.Module | None,
    motion_dir: str | os.PathLike,
    settings: EvaluationSettings,
    pose: nn.Module | None = None,
    regressor: nn.Module | None = None,
    pose_dir: str | os.PathLike | None = None,
) -> dict:
    """The motion table on the test clips of a ``grasp_motion`` cache.

    Clips are read as :class:`graspgen.data.GraspMotionDataModule` gives them: in the canonical
    frame of their first frame (pelvis at x = y = 0, facing +y). ADE and skating are invariant to
    that yaw + floor translation; PSKL-J is not (it treats x and y series separately), so it is
    defined here in that canonical frame, independent of where a clip lies in the world. The model and the linear
    baseline use each clip's ground-truth start and end joints. With ``pose`` and ``regressor``,
    two more rows use K grasp poses sampled for the clip's object instead of the GT end pose
    (ADE: min over K, the other columns over all K motions), on the test clips whose end grasp is
    not in the VAE's training split (``settings.vae_train_splits`` of the grasps of ``pose_dir``,
    default the cache root's ``grasp_pose/``; :func:`graspgen.evaluate.leakage.split_pipeline_clips`).

    Every row also gets the plausibility-over-the-motion columns (docs/metrics.md): the lowest
    foot point's height (foot markers with a LiftUp, else foot joints, for every row alike) and
    the fractions of floating / sinking frames, the non-hand markers' penetration into the object
    over all frames (rows with markers), and the bone-length consistency (rows with joints).

    Returns:
        ``{"num_clips", "num_frames", "fps", "num_samples", "end_pose", "foot_points",
        "body_points", "thresholds", "pipeline_clips", "rows", "plausibility"}``; each row has
        ``method``, ``clips``, ``samples_per_clip``, ``ade_protocol``, ``ade_markers_m``, ``ade_joints_m``,
        ``skating_heels`` (heel markers LHEL/RHEL), ``skating_foot_joints`` (joints 7, 8, 10, 11),
        ``pskl_j_pred_to_gt``, ``pskl_j_gt_to_pred`` (joint accelerations), ``foot_height_cm``,
        ``floating_pct``, ``sinking_pct``, ``body_penetration_cm``, ``body_markers_inside``,
        ``bone_length_std_cm``, ``bone_length_max_dev_pct``; ``None`` where a metric does not
        apply (no LiftUp, or trivially 0 for the ground truth).
    """
    from graspgen.data.datamodules import GraspMotionDataModule
    from graspgen.evaluate.leakage import split_pipeline_clips
    from graspgen.geometry.frames import FloorTransform
    from graspgen.metrics import functional as MF
    from graspgen.metrics.plausibility import non_hand_markers

    motion_dir = Path(motion_dir)
    pose_dir = Path(pose_dir) if pose_dir is not None else motion_dir.parent / "grasp_pose"
    dm = GraspMotionDataModule(str(motion_dir), batch_size=settings.batch_size)
    dm.setup("test")
    dataset = dm.datasets["test"]
    cache = dataset.cache
    count = len(dataset) if not settings.limit else min(settings.limit, len(dataset))
    if count == 0:
        raise EvaluationError(f"{motion_dir / 'sequences.json'}: no clips in the test split")
    num_frames, fps = dataset.clip_length, cache.fps
    marker_set = load_marker_set(cache.manifest["marker_set"])
    body = torch.nonzero(non_hand_markers(cache.manifest["marker_set"])).flatten()
    setup = _MotionSetup(
        num_frames, fps, marker_set.heels, marker_set.feet, "markers" if liftup is not None else "joints"
    )
    device, k = settings.device, settings.num_samples
    generator = torch.Generator().manual_seed(settings.seed)
    object_sdf = _clip_object_sdfs(motion_dir, pose_dir if (pose_dir / "manifest.json").is_file() else None, device)

    lift = " + LiftUp" if liftup is not None else ""
    marker_cols = ("ade_markers", "skating_heels", "body_penetration") if liftup is not None else ()
    joint_cols = ("ade_joints", "skating_foot_joints", "pskl", "foot_height", "bones")
    rows = {
        "model": _MotionRow(f"TemporalInfilling{lift}", setup, marker_cols + joint_cols),
        "linear": _MotionRow(f"linear interpolation{lift}", setup, marker_cols + joint_cols),
    }
    if liftup is not None:
        rows["lift_gt"] = _MotionRow(
            "LiftUp of ground-truth joints", setup, ("ade_markers", "skating_heels", "foot_height", "body_penetration")
        )
    rows["gt"] = _MotionRow(
        "ground truth",
        setup,
        ("skating_heels", "skating_foot_joints", "foot_height", "body_penetration", "bones"),
        protocol=None,
    )
    pipeline = pose is not None and regressor is not None
    clip_records = _test_clip_records(cache, dataset.index[:count], num_frames)
    kept, excluded = list(range(count)), []
    if pipeline:
        from graspgen.data.cache import GraspPoseCache
        from graspgen.metrics.plausibility import BodyReference
        from graspgen.pipeline.pipeline import GraspPipeline

        if not (pose_dir / "manifest.json").is_file():
            raise EvaluationError(
                f"{pose_dir}: no grasp_pose cache to check the pipeline rows' clips against the VAE's training split"
            )
        kept, excluded = split_pipeline_clips(
            clip_records, GraspPoseCache.open(pose_dir).grasps, settings.vae_train_splits
        )
        reference = BodyReference.from_motion_cache(motion_dir, grasp_motion_dir=motion_dir, grasp_pose_dir=pose_dir)
        chain = GraspPipeline(
            pose, infill, liftup if liftup is not None else _NoLift(), regressor.to(device), reference=reference
        ).eval()
        normals_table = torch.from_numpy(_object_normals(motion_dir, dm.object_names, dataset.object_points))
        protocol = f"min over K={k} samples"
        suffix = f" [best of K={k}: min-ADE; other columns over all K]"
        rows["pipeline"] = _MotionRow(
            f"pipeline: GraspPoseVAE → regressor → TemporalInfilling{lift}{suffix}",
            setup,
            marker_cols + joint_cols,
            k,
            protocol,
        )
        rows["pipeline_linear"] = _MotionRow(
            f"linear interpolation to the sampled grasps{lift}{suffix}", setup, marker_cols + joint_cols, k, protocol
        )

    def load(idx: list[int]):
        """The batch of test clips ``idx`` and its ``body_distance``."""
        batch = dataset.__getitems__(idx)
        canon = FloorTransform.from_yaw_translation(batch["yaw"], batch["translation"])
        frames = (dataset.index[idx][:, None] + np.arange(num_frames)).reshape(-1)
        rot = torch.from_numpy(np.array(cache.object_rotation[frames])).float().reshape(len(idx), num_frames, 3, 3)
        transl = torch.from_numpy(np.array(cache.object_transl[frames])).float().reshape(len(idx), num_frames, 3)
        sdfs = [object_sdf(dm.object_names[int(o)]) for o in batch["object_id"]]
        return batch, canon, _body_distances(canon, rot, transl, sdfs, body, device)

    bar = _bar(count + len(kept) * pipeline, "motion clips", settings.progress)
    for start in range(0, count, settings.batch_size):
        idx = list(range(start, min(start + settings.batch_size, count)))
        batch, _, dist = load(idx)
        gt_joints, gt_markers = batch["joints"], batch["markers"]  # (B, T, 22, 3), (B, T, 143, 3)
        s, e = batch["start_joints"].to(device), batch["end_joints"].to(device)
        model_joints = infill.infill(s, e)
        rows["model"].update(
            MotionCandidate(model_joints[:, None], _unsqueeze(lifted(liftup, model_joints))),
            gt_joints,
            gt_markers,
            dist,
        )
        linear = linear_baseline(s, e, num_frames)
        rows["linear"].update(
            MotionCandidate(linear[:, None], _unsqueeze(lifted(liftup, linear))), gt_joints, gt_markers, dist
        )
        if liftup is not None:
            rows["lift_gt"].update(
                MotionCandidate(gt_joints[:, None], _unsqueeze(lifted(liftup, gt_joints.to(device)))),
                gt_joints,
                gt_markers,
                dist,
            )
        rows["gt"].update(ground_truth(gt_joints, gt_markers), gt_joints, gt_markers, dist)
        bar.update(len(idx))
    plausibility: list[dict] = []
    for start in range(0, len(kept) if pipeline else 0, settings.batch_size):
        idx = kept[start : start + settings.batch_size]
        batch, canon, dist = load(idx)
        gt_joints, gt_markers = batch["joints"], batch["markers"]
        s = batch["start_joints"].to(device)
        last = dataset.index[idx] + num_frames - 1
        rot = torch.from_numpy(np.array(cache.object_rotation[last]))  # (B, 3, 3) mesh → world
        normals = normals_table[batch["object_id"]] @ rot.transpose(1, 2) @ canon.rotation.transpose(1, 2)
        motions = [
            chain.generate(
                (batch["object_points"][i], normals[i]),
                batch["start_joints"][i],
                num_samples=k,
                generator=generator,
                warn=False,
            )
            for i in range(len(idx))
        ]
        plausibility += [r for m in motions for r in m.metadata["plausibility"]]
        joints = torch.stack([m.joints for m in motions])  # (B, K, T, 22, 3)
        markers = torch.stack([m.markers for m in motions]) if liftup is not None else None
        rows["pipeline"].update(MotionCandidate(joints, markers), gt_joints, gt_markers, dist)
        ends = torch.stack([m.grasp_joints for m in motions])  # (B, K, 22, 3)
        lin = linear_baseline(s.repeat_interleave(k, 0), ends.flatten(0, 1).to(device), num_frames)
        lin = lin.reshape(len(idx), k, *lin.shape[1:])
        rows["pipeline_linear"].update(MotionCandidate(lin, lifted(liftup, lin)), gt_joints, gt_markers, dist)
        bar.update(len(idx))
    bar.close()
    return {
        "num_clips": count,
        "num_frames": num_frames,
        "fps": fps,
        "num_samples": k if pipeline else 1,
        "end_pose": "ground-truth start and end joints of each test clip"
        + (
            "; pipeline rows: sampled grasp poses (placed facing the start, best of 4 by physical score) → regressor"
            if pipeline
            else ""
        ),
        "foot_points": "foot markers (heels, toes, MT1/5)"
        if setup.foot_source == "markers"
        else "foot joints (7, 8, 10, 11)",
        "body_points": f"non-hand markers ({len(body)})"
        + ("" if liftup is not None else "; ground truth only (no LiftUp)"),
        "thresholds": {
            "floating_m": MF.FLOATING_HEIGHT,
            "sinking_m": MF.SINKING_HEIGHT,
            "inside_margin_m": MF.INSIDE_MARGIN,
            "short_bone_m": MF.SHORT_BONE,
        },
        "pipeline_clips": {
            "used": len(kept),
            "test_clips": count,
            "excluded": len(excluded),
            "excluded_clips": [clip_records[i]["name"] for i in excluded],
            "vae_train_splits": list(settings.vae_train_splits),
            "grasp_pose": str(pose_dir),
        }
        if pipeline
        else None,
        "rows": [r.row() for r in rows.values()],
        "plausibility": summarise_plausibility(plausibility) if pipeline and liftup is not None else None,
    }


def summarise_plausibility(reports: list[dict]) -> dict:
    """Means over the pipeline's samples of :func:`graspgen.metrics.plausibility.check_motion`
    reports, and the fraction of samples failing each check (and any)."""
    if not reports:
        return {}
    n = len(reports)
    numeric = (
        "bone_length_error",
        "shoulder_width_error",
        "foot_height_start",
        "foot_height_end",
        "peak_pelvis_speed",
        "final_hand_distance",
        "body_markers_inside",
    )
    out = {"samples": n, **{f"mean_{key}": sum(r[key] for r in reports) / n for key in numeric}}
    out["fail_any"] = sum(bool(r["failed"]) for r in reports) / n
    names = sorted({f for r in reports for f in r["failed"]})
    out["fail"] = {name: sum(name in r["failed"] for r in reports) / n for name in names}
    return out


class _NoLift(nn.Module):
    """Stands in for LiftUp in the pipeline when none is given: zero markers of the right shape
    (``(..., T, 143, 3)``, so the pipeline's grasp blending runs); they are not used, and the
    marker-based plausibility summary is left out."""

    def lift(self, joints: Tensor) -> Tensor:
        return joints.new_zeros(*joints.shape[:-2], 143, 3)


def _unsqueeze(x: Tensor | None) -> Tensor | None:
    return None if x is None else x[:, None]
