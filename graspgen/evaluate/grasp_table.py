"""The grasp-pose table of ``graspgen evaluate`` (docs/metrics.md, "Evaluation harness").

For every test grasp of the ``grasp_pose`` cache (held-out objects), the object posed as in the
cache is put in the VAE's grasp frame as :class:`graspgen.data.GraspPoseDataset` does with
``approach_from="random"`` (a seeded random approach direction, never the recorded body's side),
K grasps are sampled, and their right-hand markers (the grasping hand, docs/conventions.md) are
measured against the object's mesh (a :class:`graspgen.geometry.MeshSDF` in the mesh frame; hand
points are moved into it). Rows: the model, the model's grasps refined on the procedural body
(with a marker→joint regressor; :func:`graspgen.refine.refine_grasps`, each on the body of its
own proportions, as ``generate`` refines them on the start pose's; also measured on that body's
hand skin) and the recorded (ground-truth) grasps; per object and overall.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen.body.markers import load_marker_set
from graspgen.body.procedural import ProceduralBody
from graspgen.evaluate.common import EvaluationError, EvaluationSettings, _bar, _float, _mesh_sdf

__all__ = ["evaluate_grasp_pose"]


def _grasp_metrics(threshold: float) -> dict:
    from graspgen.metrics import APD, ContactRatio, PenetrationDepth

    return {
        "apd": APD(),
        "contact": ContactRatio(threshold=threshold),
        "penetration": PenetrationDepth(),
        "conditions": 0,
        "samples": 0,
    }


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


def _batches_by_object(
    rows: Sequence[int], object_ids: np.ndarray, batch_size: int
) -> Iterator[tuple[int, np.ndarray]]:
    """Consecutive runs of ``rows`` (sorted by object) of one object each, at most ``batch_size``
    long: ``(object id, rows (n,) int64)`` — one object per batch, so one SDF per batch."""
    for oid, run in itertools.groupby(rows, key=lambda r: int(object_ids[r])):
        run = np.asarray(list(run), np.int64)
        for start in range(0, len(run), batch_size):
            yield oid, run[start : start + batch_size]


def _refined(
    body, regressor: nn.Module, samples: Tensor, contact: Tensor, batch: dict, device: str
) -> tuple[Tensor, Tensor]:
    """``samples (B, K, 143, 3)`` (object frame, floor at z = 0) refined on the procedural body,
    each with the shape of its own regressed joints: markers ``(B, K, 143, 3)`` and the right
    hand's skin vertices ``(B, K, H, 3)`` of those bodies."""
    from graspgen.fitting import fit_betas
    from graspgen.refine import refine_grasps

    out, hands = [], []
    hand = body.hand_vertices("right")
    for i in range(samples.shape[0]):
        markers = samples[i].to(device)
        joints = regressor.to(device)(markers)
        refined = refine_grasps(
            body, markers, joints, contact[i].to(device), batch["object_points"][i].to(device),
            batch["object_normals"][i].to(device), fit_betas(joints, body),
        )  # fmt: skip
        out.append(refined.markers.float().cpu())
        posed = refined.pose.forward(body)
        skin = body.skin_vertices(posed.all_joints, posed.rotations, refined.pose.betas)
        hands.append(skin[:, hand].float().cpu())
    return torch.stack(out), torch.stack(hands)


def _hand_distances(frames, points: Tensor, sdf: nn.Module, device: str) -> tuple[Tensor, Tensor]:
    """Points ``(B, M, 3)`` of a batch's grasp frame in the object's mesh frame ``(B, M, 3)`` and
    their signed distances ``(B, M)`` (metres), ``frames`` the batch's
    :class:`graspgen.data.datamodules.GraspFrames`."""
    mesh_frame = frames.to_mesh(points.cpu().float())
    return mesh_frame, sdf(mesh_frame.to(device)).cpu()


@torch.no_grad()
def evaluate_grasp_pose(
    vae: nn.Module, pose_dir: str | os.PathLike, settings: EvaluationSettings, regressor: nn.Module | None = None
) -> dict:
    """The grasp-pose table on the test split of a ``grasp_pose`` cache.

    Per test grasp (a condition: an object in the pose it has in the cache), ``K = num_samples``
    grasps ``(K, 143, 3)`` are drawn; APD is over all 143 markers, contact ratio and
    interpenetration over the 37 right-hand markers against the object mesh. With ``regressor``
    (the marker→joint map) the samples are also refined on the procedural body and measured as
    the row ``GraspPoseVAE + refinement``.

    Returns:
        ``{"num_samples", "hand_points", "hand_surface", "contact_threshold_m", "objects", "frame",
        "frame_source", "rows"}``; each row has ``method``, ``object`` (a name or ``"overall"``),
        ``conditions``, ``samples``, ``apd`` (m), ``contact_ratio_pct``, ``penetration_cm`` (sum over
        hand points, mean over samples), ``penetration_mean_cm``, ``penetration_max_cm`` and, on the
        hand skin of the refined rows (``None`` elsewhere), ``surface_contact_pct``,
        ``surface_penetration_cm``, ``surface_max_depth_cm``. Overall = over all samples (not the
        mean of the per-object rows).
    """
    from graspgen.data.cache import GraspPoseCache
    from graspgen.data.datamodules import GraspPoseDataset

    pose_dir = Path(pose_dir)
    cache = GraspPoseCache.open(pose_dir)
    rows = [i for i, g in enumerate(cache.grasps) if g["split"] == "test"]
    rows = rows[: settings.limit] if settings.limit else rows
    if not rows:
        raise EvaluationError(f"{pose_dir / 'grasps.json'}: no grasps in the test split")
    object_ids = np.asarray(cache.object_id)
    rows = sorted(rows, key=lambda r: (int(object_ids[r]), r))  # one object per batch: one SDF
    frame = getattr(vae, "grasp_frame", "object")
    # The condition is the object alone: never the side the recorded person stood on.
    dataset = GraspPoseDataset(
        pose_dir, np.asarray(rows, np.int64), train=False, frame=frame, approach_from="random",
        direction_seed=settings.seed,
    )  # fmt: skip
    objects = dataset.objects
    hand = load_marker_set(cache.manifest["marker_set"]).right_hand
    device, k = settings.device, settings.num_samples
    generator = torch.Generator().manual_seed(settings.seed)

    methods = (
        ("GraspPoseVAE", "GraspPoseVAE + refinement", "ground truth")
        if regressor is not None
        else (
            "GraspPoseVAE",
            "ground truth",
        )
    )
    body = ProceduralBody().to(device) if regressor is not None else None
    names = [objects.names[i] for i in sorted({int(object_ids[r]) for r in rows})]
    metrics = {(m, o): _grasp_metrics(settings.contact_threshold) for m in methods for o in (*names, "overall")}
    # the refined grasps are bodies: their hand's skin is measured too (the paper's hand vertices)
    surface = {o: _grasp_metrics(settings.contact_threshold) for o in (*names, "overall")}
    bar = _bar(len(rows), "grasp poses", settings.progress)
    for oid, batch_rows in _batches_by_object(rows, object_ids, settings.batch_size):
        batch, frames = dataset.fetch_with_frames(batch_rows)
        sdf = _mesh_sdf(objects.meshes[oid], objects.names[oid], device)
        out = vae.sample(
            batch["object_points"].to(device), batch["object_normals"].to(device), batch["object_height"].to(device),
            num_samples=k, generator=generator,
        )  # fmt: skip
        samples = out.markers.float().cpu()  # (B, K, 143, 3) object frame
        b = samples.shape[0]
        sample_p, sample_d = _hand_distances(frames, samples[:, :, hand].reshape(b, k * len(hand), 3), sdf, device)
        sample_p, sample_d = sample_p.reshape(b * k, len(hand), 3), sample_d.reshape(b * k, len(hand))
        gt_p, gt_d = _hand_distances(frames, batch["markers"][:, hand], sdf, device)
        measured = [("GraspPoseVAE", sample_p, sample_d, samples)]
        if regressor is not None:
            refined, skin = _refined(body, regressor, samples, out.marker_contact.float().cpu(), batch, device)
            ref_p, ref_d = _hand_distances(frames, refined[:, :, hand].reshape(b, k * len(hand), 3), sdf, device)
            measured.append(
                ("GraspPoseVAE + refinement", ref_p.reshape(b * k, len(hand), 3), ref_d.reshape(b * k, -1), refined)
            )
            h = skin.shape[2]
            skin_p, skin_d = _hand_distances(frames, skin.reshape(b, k * h, 3), sdf, device)
            for obj in (objects.names[oid], "overall"):
                m = surface[obj]
                m["contact"].update(skin_p.reshape(b * k, h, 3), skin_d.reshape(b * k, h))
                m["penetration"].update(skin_p.reshape(b * k, h, 3), skin_d.reshape(b * k, h))
                m["samples"] += b * k
        measured.append(("ground truth", gt_p, gt_d, None))
        for obj in (objects.names[oid], "overall"):
            for method, p, d, _ in measured:
                m = metrics[(method, obj)]
                m["contact"].update(p, d)  # signed distances precomputed once for both metrics
                m["penetration"].update(p, d)
                m["conditions"] += b
                m["samples"] += d.shape[0]
            if k >= 2:
                for method, _, _, markers in measured[:-1]:
                    metrics[(method, obj)]["apd"].update(markers)
        bar.update(b)
    bar.close()
    table = [
        _grasp_row(m, o, metrics[(m, o)], with_apd=(m != "ground truth" and k >= 2))
        for m in methods
        for o in (*names, "overall")
    ]
    for row in table:
        s = surface.get(row["object"]) if row["method"] == "GraspPoseVAE + refinement" else None
        pen = s["penetration"].compute() if s and s["samples"] else None
        row["surface_contact_pct"] = _float(s["contact"].compute() * 100) if pen else None
        row["surface_penetration_cm"] = _float(pen["depth"] * 100) if pen else None
        row["surface_max_depth_cm"] = _float(pen["max_depth"] * 100) if pen else None
    return {
        "num_samples": k,
        "hand_points": f"right-hand markers ({len(hand)})",
        "hand_surface": (
            f"the right hand's skin of the refined bodies ({len(body.hand_vertices('right'))} vertices of the "
            "procedural body's palm and finger capsules)"
            if body is not None
            else None
        ),
        "contact_threshold_m": settings.contact_threshold,
        "objects": names,
        "frame": frame,
        "frame_source": (
            "a random approach direction per test grasp (seeded), not the recorded body's side"
            if frame == "approach"
            else "the object's world orientation"
        ),
        "rows": table,
    }
