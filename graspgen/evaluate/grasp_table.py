"""The grasp-pose table of ``graspgen evaluate`` (docs/metrics.md, "Evaluation harness").

For every test grasp of the ``grasp_pose`` cache (held-out objects), the object posed as in the
cache is put in the object frame exactly as :class:`graspgen.data.GraspPoseDataset` does, K grasps
are sampled, and their right-hand markers (the grasping hand, docs/conventions.md) are measured
against the object's mesh (a :class:`graspgen.geometry.MeshSDF` in the mesh frame; hand points are
moved into it). Rows: the model and the recorded (ground-truth) grasps; per object and overall.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from graspgen.body.markers import load_marker_set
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
    start = 0
    while start < len(rows):
        oid = int(object_ids[rows[start]])
        stop = start + 1
        while stop < len(rows) and stop - start < batch_size and int(object_ids[rows[stop]]) == oid:
            stop += 1
        yield oid, np.asarray(rows[start:stop], np.int64)
        start = stop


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
    dataset = GraspPoseDataset(
        pose_dir, np.asarray(rows, np.int64), train=False, frame=getattr(vae, "grasp_frame", "object")
    )
    hand = load_marker_set(cache.manifest["marker_set"]).right_hand
    device, k = settings.device, settings.num_samples
    generator = torch.Generator().manual_seed(settings.seed)

    methods = ("GraspPoseVAE", "ground truth")
    names = [cache.objects[i]["name"] for i in sorted({int(object_ids[r]) for r in rows})]
    metrics = {(m, o): _grasp_metrics(settings.contact_threshold) for m in methods for o in (*names, "overall")}
    sdfs: dict[int, nn.Module] = {}
    bar = _bar(len(rows), "grasp poses", settings.progress)
    for oid, batch_rows in _batches_by_object(rows, object_ids, settings.batch_size):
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
    bar.close()
    table = [
        _grasp_row(m, o, metrics[(m, o)], with_apd=(m == "GraspPoseVAE" and k >= 2))
        for m in methods
        for o in (*names, "overall")
    ]
    return {"num_samples": k, "hand_points": f"right-hand markers ({len(hand)})", "objects": names, "rows": table}
