"""The motion table of ``graspgen evaluate`` (docs/metrics.md, "Evaluation harness").

Needs a TemporalInfilling; LiftUp adds the marker columns. For every test clip of the
``grasp_motion`` cache, the model infills the motion between the clip's **ground-truth** start
and end joints and LiftUp lifts it to markers. Rows come in two paths, each with its linear
interpolation baseline post-processed exactly like the model:

- the **marker path** (the paper's protocol): the model, linear interpolation (joints and lifted
  by the same LiftUp), LiftUp of the ground-truth joints, and — only when a GraspPoseVAE is also
  given — the full pipeline with ``body="markers"``, where K grasp poses sampled for the clip's
  object give the end poses (best of K: min-ADE);
- the **body path** (what ``generate`` returns by default): the same motions carried by one
  procedural body with planted feet (:func:`graspgen.refine.compose_motion`; start and end poses
  fitted to the clip's, one shape), and the pipeline with ``body="procedural"`` (grasps refined
  on the start pose's body before the ranking).

The ground truth is a row of both. Pipeline rows use the test clips whose end grasp is not in the
VAE's training split (:mod:`graspgen.evaluate.leakage`). Every row also gets the heel-contact
columns (floor contact, median heel speed, steps per clip) and the plausibility-over-the-motion
columns (foot height, whole-body–object penetration, bone-length consistency).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor, nn

from graspgen.body.joints import FOOT_JOINTS, NUM_JOINTS
from graspgen.body.markers import load_marker_set
from graspgen.body.procedural import ProceduralBody
from graspgen.evaluate.baselines import MotionCandidate, ground_truth, lifted, linear_baseline
from graspgen.evaluate.common import EvaluationError, EvaluationSettings, _bar, _float, _mesh_sdf
from graspgen.metrics import functional as MF
from graspgen.metrics.plausibility import BodyReference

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
    "heel_contact",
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
        path: str = "markers",
    ) -> None:
        from graspgen.metrics import (
            PSKL,
            BodyObjectPenetration,
            BoneLengthConsistency,
            FootContact,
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
        self.path = path
        self.contact = FootContact(fps=setup.fps)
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
            # each joint's floor: its planted height in the recorded clip (an ankle stands ≈ 8 cm up)
            planted = MF.planted_heights(gt_joints.float().cpu()[:, :, list(FOOT_JOINTS)]).repeat_interleave(k, 0)
            self.skating_joints.update(flat[:, :, list(FOOT_JOINTS)], planted)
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
            if "heel_contact" in self.columns:
                self.contact.update(m.flatten(0, 1)[:, :, self.setup.heels])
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
        contact = self.contact.compute() if has and self.has_markers and "heel_contact" in cols else None
        has_ade = has and (("ade_markers" in cols and self.has_markers) or "ade_joints" in cols)
        return {
            "method": self.method,
            "path": self.path,
            "clips": self.clips,
            "samples_per_clip": self.num_samples,
            "ade_protocol": self.protocol if has_ade else None,
            "ade_markers_m": value(self.ade_markers, "ade_markers", self.has_markers),
            "ade_joints_m": value(self.ade_joints, "ade_joints"),
            "skating_heels": value(self.skating_heels, "skating_heels", self.has_markers),
            "skating_foot_joints": value(self.skating_joints, "skating_foot_joints"),
            "heel_contact_pct": _float(contact["contact"] * 100) if contact else None,
            "median_heel_speed": _float(contact["median_speed"]) if contact else None,
            "steps_per_clip": _float(contact["steps"]) if contact else None,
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
    from graspgen.body.regressor import MarkerToJoints
    from graspgen.data.regressor import REGRESSOR_FILE, fit_joint_regressor, load_marker_to_joints

    if regressor is not None:
        p = Path(regressor)
        folder = p.parent if p.is_file() else p
        if not (folder / REGRESSOR_FILE).is_file():
            raise FileNotFoundError(f"--regressor {p}: no {REGRESSOR_FILE} there")
        return load_marker_to_joints(folder), str(folder / REGRESSOR_FILE)
    for kind in ("grasp_motion", "motion", "grasp_pose"):
        if (data_root / kind / REGRESSOR_FILE).is_file():
            return load_marker_to_joints(data_root / kind), str(data_root / kind / REGRESSOR_FILE)
    for kind in ("motion", "grasp_motion"):
        if (data_root / kind / "manifest.json").is_file():
            fitted = fit_joint_regressor(data_root / kind)
            return MarkerToJoints(fitted.weights), f"fitted on {data_root / kind} (train split, not saved)"
    raise EvaluationError(f"--data {data_root}: no marker→joint regressor and no motion cache to fit one on")


def _clip_object_sdfs(objects, device: str) -> Callable[[int], tuple]:
    """Object-table row → ``(MeshSDF, low (3,), high (3,))`` of that object in its mesh frame (and
    its bounding box), built on first use from the mesh its points were sampled from (``objects``
    is a :class:`graspgen.data.objects.ObjectTable`)."""
    table: dict[int, tuple] = {}

    def get(oid: int) -> tuple:
        if oid not in table:
            sdf = _mesh_sdf(objects.meshes[oid], objects.names[oid], device)
            corners = sdf.corners.reshape(-1, 3).float().cpu()
            table[oid] = (sdf, corners.amin(0), corners.amax(0))
        return table[oid]

    return get


def _fetch(dataset, idx: list[int], object_sdf: Callable[[int], tuple], body: Tensor, device: str):
    """The batch of test clips ``idx``, its :class:`graspgen.data.datamodules.ClipPoses` and its
    ``body_distance`` (:func:`_body_distances`)."""
    batch, poses = dataset.fetch_clips(idx)
    sdfs = [object_sdf(int(o)) for o in batch["object_id"]]
    dist = _body_distances(poses.canonical, poses.object_rotation, poses.object_translation, sdfs, body, device)
    return batch, poses, dist


def _baseline_rows(setup: _MotionSetup, liftup: nn.Module | None, columns: tuple[str, ...]) -> dict[str, _MotionRow]:
    """The rows computed from each clip's ground-truth start and end: the model, linear
    interpolation, LiftUp of the ground-truth joints (with a LiftUp) and the ground truth; with a
    LiftUp also the model and linear interpolation carried by the body."""
    lift = " + LiftUp" if liftup is not None else ""
    rows = {
        "model": _MotionRow(f"TemporalInfilling{lift}", setup, columns),
        "linear": _MotionRow(f"linear interpolation{lift}", setup, columns),
    }
    if liftup is not None:
        rows["lift_gt"] = _MotionRow(
            "LiftUp of ground-truth joints",
            setup,
            ("ade_markers", "skating_heels", "heel_contact", "foot_height", "body_penetration"),
        )
    gt_columns = ("skating_heels", "heel_contact", "skating_foot_joints", "foot_height", "body_penetration", "bones")
    rows["gt"] = _MotionRow("ground truth", setup, gt_columns, protocol=None, path="both")
    if liftup is not None:
        rows["model_body"] = _MotionRow(f"TemporalInfilling{lift} → body", setup, columns, path="body")
        rows["linear_body"] = _MotionRow(f"linear interpolation{lift} → body", setup, columns, path="body")
    return rows


def _update_baseline_rows(
    rows: dict[str, _MotionRow],
    batch: dict,
    dist,
    infill: nn.Module,
    liftup: nn.Module | None,
    device: str,
    body: nn.Module | None = None,
    gait=None,
) -> None:
    """One batch of clips into the :func:`_baseline_rows` (``body``: the procedural body of the
    body-path rows)."""
    from graspgen.refine import compose_motion, person_poses

    gt_joints, gt_markers = batch["joints"], batch["markers"]  # (B, T, 22, 3), (B, T, 143, 3)
    s, e = batch["start_joints"].to(device), batch["end_joints"].to(device)
    num_frames = gt_joints.shape[1]
    model_joints = infill.infill(s, e)
    model_markers = lifted(liftup, model_joints)
    rows["model"].update(MotionCandidate(model_joints[:, None], _unsqueeze(model_markers)), gt_joints, gt_markers, dist)
    linear = linear_baseline(s, e, num_frames)
    linear_markers = lifted(liftup, linear)
    rows["linear"].update(MotionCandidate(linear[:, None], _unsqueeze(linear_markers)), gt_joints, gt_markers, dist)
    if "model_body" in rows and body is not None:
        m = gt_markers.to(device)
        start, end = person_poses(body, s, m[:, 0], e, m[:, -1])
        for key, joints, markers in (
            ("model_body", model_joints, model_markers),
            ("linear_body", linear, linear_markers),
        ):
            carried = compose_motion(body, joints, start, end, markers=markers, gait=gait)
            rows[key].update(
                MotionCandidate(carried.joints[:, None], carried.markers[:, None]), gt_joints, gt_markers, dist
            )
    if liftup is not None:
        rows["lift_gt"].update(
            MotionCandidate(gt_joints[:, None], _unsqueeze(lifted(liftup, gt_joints.to(device)))),
            gt_joints,
            gt_markers,
            dist,
        )
    rows["gt"].update(ground_truth(gt_joints, gt_markers), gt_joints, gt_markers, dist)


class _PipelineRows:
    """The pipeline rows, on both paths: K grasp poses sampled by the GraspPoseVAE for each clip's
    object, from the clip's ground-truth start pose (its markers), by ``GraspPipeline.generate``
    with ``body="markers"`` (the paper's protocol) and with ``body="procedural"`` (the default);
    beside each, linear interpolation to the same grasps, post-processed as that path does (the
    end blend into the sampled grasp; the body with planted feet, the same first foot). Only on
    the test clips whose end grasp is not in the VAE's training split
    (:func:`graspgen.evaluate.leakage.split_pipeline_clips`).

    Raises:
        EvaluationError: ``pose_dir`` holds no grasp_pose cache to check the clips against.
    """

    def __init__(
        self,
        pose: nn.Module,
        infill: nn.Module,
        liftup: nn.Module | None,
        regressor: nn.Module,
        motion_dir: Path,
        pose_dir: Path,
        clip_records: list[dict],
        setup: _MotionSetup,
        columns: tuple[str, ...],
        settings: EvaluationSettings,
    ) -> None:
        from graspgen.data.cache import GraspPoseCache
        from graspgen.evaluate.leakage import split_pipeline_clips
        from graspgen.metrics.plausibility import BodyReference
        from graspgen.pipeline.pipeline import GraspPipeline

        if not (pose_dir / "manifest.json").is_file():
            raise EvaluationError(
                f"{pose_dir}: no grasp_pose cache to check the pipeline rows' clips against the VAE's training split"
            )
        self.kept, self.excluded = split_pipeline_clips(
            clip_records, GraspPoseCache.open(pose_dir).grasps, settings.vae_train_splits
        )
        reference = BodyReference.from_motion_cache(motion_dir, grasp_motion_dir=motion_dir, grasp_pose_dir=pose_dir)
        self.device, self.k, self.batch_size = settings.device, settings.num_samples, settings.batch_size
        self.seed = settings.seed
        self.liftup = liftup
        self.chain = GraspPipeline(
            pose, infill, liftup if liftup is not None else _NoLift(), regressor.to(self.device), reference=reference
        ).eval()
        self.paths = ("markers", "procedural") if liftup is not None else ("markers",)
        k, lift = self.k, " + LiftUp" if liftup is not None else ""
        protocol = f"min over K={k} samples"
        suffix = f" [best of K={k}: min-ADE; other columns over all K]"
        self.rows = {
            "pipeline": _MotionRow(
                f"pipeline, marker path: GraspPoseVAE → regressor → TemporalInfilling{lift}{suffix}",
                setup, columns, k, protocol,
            ),
            "pipeline_linear": _MotionRow(
                f"linear interpolation to the sampled grasps{lift}{suffix}", setup, columns, k, protocol
            ),
        }  # fmt: skip
        if "procedural" in self.paths:
            self.rows["pipeline_body"] = _MotionRow(
                f"pipeline: GraspPoseVAE → refined on the body → TemporalInfilling{lift} → body{suffix}",
                setup, columns, k, protocol, path="body",
            )  # fmt: skip
            self.rows["pipeline_linear_body"] = _MotionRow(
                f"linear interpolation to the refined grasps{lift} → body{suffix}",
                setup, columns, k, protocol, path="body",
            )  # fmt: skip

    def run(self, dataset, objects, object_sdf, body: Tensor, bar) -> dict[str, list[dict]]:
        """Generate for the kept clips of ``dataset`` (a :class:`graspgen.data.datamodules.GraspMotionDataset`)
        and update the rows; returns each path's plausibility reports (one per sample)."""
        from graspgen.pipeline.placement import blend_into
        from graspgen.refine import compose_motion

        k, device = self.k, self.device
        normals_table = torch.from_numpy(objects.normals)  # (O, P, 3) mesh frame, as sampled with the points
        generators = {path: torch.Generator().manual_seed(self.seed) for path in self.paths}
        plausibility: dict[str, list[dict]] = {path: [] for path in self.paths}
        for start in range(0, len(self.kept), self.batch_size):
            idx = self.kept[start : start + self.batch_size]
            batch, poses, dist = _fetch(dataset, idx, object_sdf, body, device)
            gt_joints, gt_markers = batch["joints"], batch["markers"]
            num_frames = gt_joints.shape[1]
            rot = poses.object_rotation[:, -1].contiguous()  # (B, 3, 3) mesh → world at the grasp frame
            normals = normals_table[batch["object_id"]] @ rot.transpose(1, 2) @ poses.canonical.rotation.transpose(1, 2)
            for path in self.paths:
                motions = [
                    self.chain.generate(
                        (batch["object_points"][i], normals[i]),
                        gt_markers[i, 0],
                        num_samples=k,
                        generator=generators[path],
                        warn=False,
                        body=path,
                        support=None,  # the recorded clips have no table: the paper's setting
                    )
                    for i in range(len(idx))
                ]
                plausibility[path] += [r for m in motions for r in m.metadata["plausibility"]]
                suffix = "_body" if path == "procedural" else ""
                joints = torch.stack([m.joints for m in motions])  # (B, K, T, 22, 3)
                markers = torch.stack([m.markers for m in motions]) if self.liftup is not None else None
                self.rows["pipeline" + suffix].update(MotionCandidate(joints, markers), gt_joints, gt_markers, dist)
                lin_joints, lin_markers = [], []
                for m in motions:
                    lin = linear_baseline(m.joints[:, 0], m.joints[:, -1], num_frames)
                    lin_m = lifted(self.liftup, lin)
                    if path == "markers" and lin_m is not None:
                        lin_m = blend_into(lin_m, m.grasp_markers, self.chain.blend_frames, at="end")
                        lin_m = blend_into(lin_m, m.markers[:, 0], self.chain.blend_frames, at="start")
                    elif path == "procedural":
                        bp = m.body_params
                        first, last = _pose_at(bp, 0), _pose_at(bp, -1)
                        feet = [["left", "right"].index(st["first_foot"]) if st["first_foot"] else None
                                for st in m.metadata["steps"]]  # fmt: skip
                        carried = compose_motion(
                            self.chain.procedural, lin, first, last, markers=lin_m,
                            gait=self.chain.reference.gait, blend_frames=self.chain.blend_frames, first_foot=feet,
                        )  # fmt: skip
                        lin, lin_m = carried.joints, carried.markers
                    lin_joints.append(lin)
                    lin_markers.append(lin_m)
                self.rows["pipeline_linear" + suffix].update(
                    MotionCandidate(
                        torch.stack(lin_joints), None if lin_markers[0] is None else torch.stack(lin_markers)
                    ),
                    gt_joints,
                    gt_markers,
                    dist,
                )
            bar.update(len(idx))
        return plausibility


def _pose_at(params: dict, frame: int):
    """The :class:`graspgen.fitting.ProceduralPose` of every motion at ``frame`` from a
    GraspMotion's procedural ``body_params``."""
    from graspgen.fitting.procedural_ik import ProceduralPose

    return ProceduralPose(params["angles"][:, frame], params["transl"][:, frame], params["betas"])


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
    The objects (points, the normals sampled with them, meshes) are the DataModule's
    :class:`graspgen.data.objects.ObjectTable`, read from ``pose_dir`` when it holds a cache.

    Every row also gets the plausibility-over-the-motion columns (docs/metrics.md): the lowest
    foot point's height (foot markers with a LiftUp, else foot joints, for every row alike) and
    the fractions of floating / sinking frames, the non-hand markers' penetration into the object
    over all frames (rows with markers), and the bone-length consistency (rows with joints).

    Returns:
        ``{"num_clips", "num_frames", "fps", "num_samples", "end_pose", "foot_points",
        "body_points", "thresholds", "pipeline_clips", "rows", "plausibility"}``; each row has
        ``method``, ``clips``, ``samples_per_clip``, ``ade_protocol``, ``ade_markers_m``, ``ade_joints_m``,
        ``skating_heels`` (heel markers LHEL/RHEL), ``skating_foot_joints`` (joints 7, 8, 10, 11,
        each measured above its planted height in the clip),
        ``pskl_j_pred_to_gt``, ``pskl_j_gt_to_pred`` (joint accelerations), ``foot_height_cm``,
        ``floating_pct``, ``sinking_pct``, ``body_penetration_cm``, ``body_markers_inside``,
        ``bone_length_std_cm``, ``bone_length_max_dev_pct``; ``None`` where a metric does not
        apply (no LiftUp, or trivially 0 for the ground truth).
    """
    from graspgen.data.cache import MotionCache
    from graspgen.data.datamodules import GraspMotionDataModule
    from graspgen.metrics.plausibility import non_hand_markers

    motion_dir = Path(motion_dir)
    pose_dir = Path(pose_dir) if pose_dir is not None else motion_dir.parent / "grasp_pose"
    has_pose_cache = (pose_dir / "manifest.json").is_file()
    dm = GraspMotionDataModule(
        str(motion_dir), batch_size=settings.batch_size, objects_cache=str(pose_dir) if has_pose_cache else None
    )
    dm.setup("test")
    dataset, objects = dm.datasets["test"], dm.objects()
    manifest = MotionCache.open(dm.cache_path, kinds=("grasp_motion",)).manifest
    count = len(dataset) if not settings.limit else min(settings.limit, len(dataset))
    if count == 0:
        raise EvaluationError(f"{motion_dir / 'sequences.json'}: no clips in the test split")
    num_frames, fps = dataset.clip_length, float(manifest["fps"])
    marker_set = load_marker_set(manifest["marker_set"])
    body = torch.nonzero(non_hand_markers(manifest["marker_set"])).flatten()
    setup = _MotionSetup(
        num_frames, fps, marker_set.heels, marker_set.feet, "markers" if liftup is not None else "joints"
    )
    device, k = settings.device, settings.num_samples
    object_sdf = _clip_object_sdfs(objects, device)
    procedural = ProceduralBody().to(device) if liftup is not None else None
    gait = BodyReference.from_motion_cache(motion_dir, grasp_motion_dir=motion_dir).gait

    marker_cols = ("ade_markers", "skating_heels", "heel_contact", "body_penetration") if liftup is not None else ()
    joint_cols = ("ade_joints", "skating_foot_joints", "pskl", "foot_height", "bones")
    rows = _baseline_rows(setup, liftup, marker_cols + joint_cols)
    clip_records = dataset.clip_sequences(range(count))
    branch = None
    if pose is not None and regressor is not None:
        branch = _PipelineRows(
            pose,
            infill,
            liftup,
            regressor,
            motion_dir,
            pose_dir,
            clip_records,
            setup,
            marker_cols + joint_cols,
            settings,
        )
        rows.update(branch.rows)
    kept, excluded = (branch.kept, branch.excluded) if branch is not None else (list(range(count)), [])

    bar = _bar(count + (len(kept) if branch is not None else 0), "motion clips", settings.progress)
    for start in range(0, count, settings.batch_size):
        idx = list(range(start, min(start + settings.batch_size, count)))
        batch, _, dist = _fetch(dataset, idx, object_sdf, body, device)
        _update_baseline_rows(rows, batch, dist, infill, liftup, device, procedural, gait)
        bar.update(len(idx))
    plausibility = branch.run(dataset, objects, object_sdf, body, bar) if branch is not None else {}
    bar.close()
    pipeline = branch is not None
    return {
        "num_clips": count,
        "num_frames": num_frames,
        "fps": fps,
        "num_samples": k if pipeline else 1,
        "end_pose": "ground-truth start and end joints of each test clip (body rows: the body fitted to the clip's "
        "start and end poses, one shape)"
        + (
            "; pipeline rows: from the clip's start markers, K grasp poses sampled (placed facing the start; "
            "on the body path refined on the start pose's body) and the best K of 4·K by physical score kept"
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
        "plausibility": {path: summarise_plausibility(r) for path, r in plausibility.items()}
        if pipeline and liftup is not None
        else None,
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
        "hand_depth",
        "heel_skating",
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
