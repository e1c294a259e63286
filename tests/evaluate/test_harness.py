"""``graspgen evaluate`` on tiny checkpoints and the tiny synthetic cache.

The whole-run fixture uses ``--limit 3`` (the first test grasps and motion clips; the MeshSDFs
are built once and reused in-process by the later runs); the baseline rows are then
recomputed here from the raw cache arrays with :mod:`graspgen.metrics.functional`, numpy
interpolation and trimesh's exact signed distance — none of the harness's code paths.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from graspgen.body import FOOT_JOINTS, load_marker_set
from graspgen.cli.main import run_tool
from graspgen.data.cache import GraspPoseCache, MotionCache
from graspgen.evaluate import EvaluationError, EvaluationInputs, EvaluationSettings, run_evaluation
from graspgen.metrics import functional as F

GRASP_KEYS = {
    "method",
    "object",
    "conditions",
    "samples",
    "apd",
    "contact_ratio_pct",
    "penetration_cm",
    "penetration_mean_cm",
    "penetration_max_cm",
    "surface_contact_pct",
    "surface_penetration_cm",
    "surface_max_depth_cm",
}
MOTION_KEYS = {
    "method",
    "path",
    "clips",
    "samples_per_clip",
    "ade_markers_m",
    "ade_joints_m",
    "skating_heels",
    "heel_contact_pct",
    "median_heel_speed",
    "steps_per_clip",
    "skating_foot_joints",
    "pskl_j_pred_to_gt",
    "pskl_j_gt_to_pred",
}
PLAUSIBILITY_KEYS = {
    "ade_protocol",
    "foot_height_cm",
    "floating_pct",
    "sinking_pct",
    "body_penetration_cm",
    "body_markers_inside",
    "bone_length_std_cm",
    "bone_length_max_dev_pct",
}
# three test items per table: the tiny cache's first test clips include some whose end grasp is in
# the VAE's training split (excluded from the pipeline rows) and at least one that is not
LIMIT, K = 3, 2


def _cli(ckpts: dict, data: str, out: Path, *extra: str, stages=("pose", "infill", "liftup")) -> int:
    args = ["--data", data, "--out", str(out), "--num-samples", str(K), "--limit", str(LIMIT), "--no-progress", *extra]
    for stage in stages:
        args += [f"--{stage}-ckpt", ckpts[stage]]
    return run_tool("evaluate", args)


@pytest.fixture(scope="module")
def full_run(tiny_checkpoints, synthetic_cache_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval_full")
    assert _cli(tiny_checkpoints, synthetic_cache_dir, out) == 0
    return out, json.loads((out / "results.json").read_text())


def _row(rows: list[dict], method_prefix: str, obj: str | None = None) -> dict:
    """The row whose method is ``method_prefix`` (or, when none is, starts with it)."""
    rows = [r for r in rows if obj is None or r["object"] == obj]
    found = [r for r in rows if r["method"] == method_prefix] or [
        r for r in rows if r["method"].startswith(method_prefix)
    ]
    assert len(found) == 1, [r["method"] for r in rows]
    return found[0]


def test_full_run_writes_both_tables_with_documented_keys(full_run, capsys):
    out, res = full_run
    assert set(res) >= {"format", "data", "checkpoints", "regressor", "settings", "grasp_pose", "motion", "skipped"}
    assert res["skipped"] == {}
    grasp, motion = res["grasp_pose"], res["motion"]
    assert grasp["num_samples"] == K and grasp["hand_points"] == "right-hand markers (37)"
    assert all(set(r) == GRASP_KEYS for r in grasp["rows"])
    assert {(r["method"], r["object"]) for r in grasp["rows"]} == {
        (m, o)
        for m in ("GraspPoseVAE", "GraspPoseVAE + refinement", "ground truth")
        for o in (*grasp["objects"], "overall")
    }
    model = _row(grasp["rows"], "GraspPoseVAE", "overall")
    n_grasps = min(
        LIMIT, sum(g["split"] == "test" for g in GraspPoseCache.open(Path(res["data"]) / "grasp_pose").grasps)
    )
    assert model["conditions"] == n_grasps and model["samples"] == n_grasps * K and model["apd"] > 0
    assert 0 <= model["contact_ratio_pct"] <= 100 and model["penetration_max_cm"] >= model["penetration_mean_cm"] >= 0
    refined = _row(grasp["rows"], "GraspPoseVAE + refinement", "overall")
    assert refined["samples"] == model["samples"] and refined["apd"] > 0
    # the refined grasps are bodies: their hand skin is measured; marker-only rows have no surface
    assert 0 <= refined["surface_contact_pct"] <= 100 and refined["surface_max_depth_cm"] >= 0
    assert all(r["surface_contact_pct"] is None for r in grasp["rows"] if r["method"] != "GraspPoseVAE + refinement")
    assert grasp["frame"] == "approach" and "random approach direction" in grasp["frame_source"]
    assert grasp["contact_threshold_m"] == 0.003 and "vertices" in grasp["hand_surface"]
    assert _row(grasp["rows"], "ground truth", "overall")["apd"] is None  # one sample per condition

    assert motion["num_clips"] == LIMIT and motion["num_frames"] == 61 and motion["num_samples"] == K
    assert all(set(r) == MOTION_KEYS | PLAUSIBILITY_KEYS for r in motion["rows"])
    by_path = {path: [r["method"] for r in motion["rows"] if r["path"] == path] for path in ("markers", "body", "both")}
    assert by_path["both"] == ["ground truth"]
    assert by_path["markers"][:3] == [
        "TemporalInfilling + LiftUp",
        "linear interpolation + LiftUp",
        "LiftUp of ground-truth joints",
    ]
    assert by_path["markers"][3].startswith("pipeline, marker path:")
    assert by_path["markers"][4].startswith("linear interpolation to the sampled")
    assert by_path["body"][:2] == ["TemporalInfilling + LiftUp → body", "linear interpolation + LiftUp → body"]
    assert by_path["body"][2].startswith("pipeline: GraspPoseVAE → refined on the body")
    assert by_path["body"][3].startswith("linear interpolation to the refined grasps")
    gt = _row(motion["rows"], "ground truth")
    assert gt["ade_joints_m"] is None and gt["pskl_j_pred_to_gt"] is None and gt["skating_heels"] is not None
    kept, leaked = _expected_pipeline_clips(Path(res["data"]), LIMIT)
    pc = motion["pipeline_clips"]
    assert pc == {"used": len(kept), "test_clips": LIMIT, "excluded": len(leaked), "excluded_clips": leaked,
                  "vae_train_splits": ["train", "val"],
                  "grasp_pose": str(Path(res["data"]) / "grasp_pose")}  # fmt: skip
    pipeline_rows = [r for r in motion["rows"] if r["samples_per_clip"] == K]
    assert len(pipeline_rows) == 4 and all(r["clips"] == len(kept) >= 1 for r in pipeline_rows)
    for r in motion["rows"]:
        if r["method"] not in ("ground truth", "LiftUp of ground-truth joints"):
            assert r["ade_markers_m"] > 0 and r["ade_joints_m"] > 0
    # the pipeline rows score the same K sampled end poses per clip (min-ADE over K)
    assert all(r["ade_protocol"] == f"min over K={K} samples" for r in pipeline_rows)
    assert all(
        r["ade_protocol"] == "single deterministic output"
        for r in motion["rows"]
        if r not in pipeline_rows and r is not gt
    )
    assert gt["ade_protocol"] is None and all("[best of K=2: min-ADE" in r["method"] for r in pipeline_rows)
    # the plausibility-over-the-motion columns are there for every row, ground truth and linear interpolation included
    for r in motion["rows"]:
        assert r["foot_height_cm"] is not None and 0 <= r["floating_pct"] <= 100 and 0 <= r["sinking_pct"] <= 100
        assert r["body_penetration_cm"] >= 0 and r["body_markers_inside"] >= 0
        assert 0 <= r["heel_contact_pct"] <= 100 and r["median_heel_speed"] >= 0 and r["steps_per_clip"] >= 0
    for r in motion["rows"]:
        if r["method"] != "LiftUp of ground-truth joints":
            assert r["bone_length_std_cm"] >= 0 and r["bone_length_max_dev_pct"] >= 0
    assert _row(motion["rows"], "LiftUp of ground-truth joints")["bone_length_std_cm"] is None
    assert (
        gt["bone_length_std_cm"] == pytest.approx(0, abs=0.05) and gt["floating_pct"] == 0
    )  # recorded bodies are rigid and on the floor
    for r in motion["rows"]:  # the body path: one body from start to grasp whose heels are on the floor
        if r["path"] == "body":
            assert r["bone_length_max_dev_pct"] == pytest.approx(0, abs=0.05), r["method"]
            assert r["heel_contact_pct"] == 100, (r["method"], r["heel_contact_pct"])
    assert motion["foot_points"].startswith("foot markers") and motion["thresholds"]["floating_m"] == 0.10
    assert res["regressor"] == str(Path(res["data"]) / "motion" / "joint_regressor.npy")  # graspgen synth saves one
    assert set(motion["plausibility"]) == {"markers", "procedural"}
    for plaus in motion["plausibility"].values():
        assert plaus["samples"] == len(kept) * K and 0 <= plaus["fail_any"] <= 1
        assert plaus["mean_bone_length_error"] >= 0 and plaus["mean_final_hand_distance"] >= 0
        assert plaus["mean_hand_depth"] >= 0 and 0 <= plaus["mean_heel_skating"] <= 1
        assert all(0 < f <= plaus["fail_any"] for f in plaus["fail"].values())

    md = (out / "results.md").read_text()
    assert "## Grasp pose" in md and "## Motion" in md and "| GraspPoseVAE | overall |" in md
    assert "| linear interpolation + LiftUp |" in md and "skipped" not in md
    assert "### Plausibility of the pipeline's samples" in md
    # each table states its protocol: frame source, splits seen, post-processing, surfaces and thresholds
    for line in ("- frame: approach; condition: the object alone, turned by a random approach direction",
                 "checkpoint was chosen on `val`", "- post-processing: `GraspPoseVAE` = the decoder's markers",
                 "Contact: |signed distance| < 3 mm", "- frame: each clip in its canonical frame",
                 "get the same blends", "foot joints measured above their planted height"):  # fmt: skip
        assert line in md, line
    assert "### Marker path (the paper's protocol)" in md and "### Body path (what `generate` returns)" in md
    assert "| heel on floor (%) | median heel speed (m/s) ↓ | steps / clip |" in md
    assert (
        f"pipeline rows: {len(kept)} of {LIMIT} test clips; {len(leaked)} excluded because their end grasp "
        "is in a split the VAE has seen in training or checkpoint selection (train, val)" in md
    )
    assert (
        "| foot height (cm) | floating (%) ↓ | sinking (%) ↓ | body in object (cm) ↓ |" in md
        and "| min over K=2 samples |" in md
    )


def _expected_pipeline_clips(root: Path, limit: int, train_splits=("train", "val")) -> tuple[list[str], list[str]]:
    """Names of the first ``limit`` test clips whose end grasp (the grasp of the same source
    sequence) is / is not in the VAE's training split, from the raw JSON records."""
    seen = {g["sequence"] for g in GraspPoseCache.open(root / "grasp_pose").grasps if g["split"] in train_splits}
    clips = [q for q in MotionCache.open(root / "grasp_motion").sequences if q["split"] == "test"][:limit]
    return [q["name"] for q in clips if q["name"] not in seen], [q["name"] for q in clips if q["name"] in seen]


def test_cli_prints_the_tables(tiny_checkpoints, synthetic_cache_dir, tmp_path, capsys):
    assert _cli(tiny_checkpoints, synthetic_cache_dir, tmp_path / "o", stages=("infill",)) == 0
    printed = capsys.readouterr().out
    assert "| TemporalInfilling |" in printed and "results.json" in printed


def test_same_seed_gives_identical_results_and_another_seed_other_samples(
    full_run, tiny_checkpoints, synthetic_cache_dir, tmp_path
):
    out, first = full_run
    assert _cli(tiny_checkpoints, synthetic_cache_dir, tmp_path / "again") == 0
    again = json.loads((tmp_path / "again" / "results.json").read_text())
    assert again["grasp_pose"] == first["grasp_pose"] and again["motion"] == first["motion"]
    assert (tmp_path / "again" / "results.md").read_text() == (out / "results.md").read_text()

    assert _cli(tiny_checkpoints, synthetic_cache_dir, tmp_path / "seed1", "--seed", "1", stages=("pose",)) == 0
    other = json.loads((tmp_path / "seed1" / "results.json").read_text())
    assert (
        _row(other["grasp_pose"]["rows"], "GraspPoseVAE", "overall")["apd"]
        != _row(first["grasp_pose"]["rows"], "GraspPoseVAE", "overall")["apd"]
    )
    # the ground-truth rows do not depend on the seed (which turns the random approach frames: the
    # grasps are measured back in the mesh frame, equal up to round-off)
    gt_other = _row(other["grasp_pose"]["rows"], "ground truth", "overall")
    gt_first = _row(first["grasp_pose"]["rows"], "ground truth", "overall")
    assert gt_other.keys() == gt_first.keys()
    for key, value in gt_first.items():
        assert gt_other[key] == (value if not isinstance(value, float) else pytest.approx(value, abs=1e-5)), key


def test_leaving_out_stages_skips_their_tables(tiny_checkpoints, synthetic_cache_dir, tmp_path):
    settings = EvaluationSettings(num_samples=K, limit=LIMIT, progress=False)
    joints_only = run_evaluation(
        EvaluationInputs(
            data=synthetic_cache_dir, out=str(tmp_path / "a"), infill_ckpt=tiny_checkpoints["infill"], settings=settings
        )
    )
    assert (
        joints_only["grasp_pose"] is None
        and "grasp_pose" in joints_only["skipped"]
        and "motion_markers" in joints_only["skipped"]
    )
    rows = joints_only["motion"]["rows"]
    assert [r["method"] for r in rows] == [
        "TemporalInfilling",
        "linear interpolation",
        "ground truth",
    ]  # no pipeline without a pose stage
    assert all(r["ade_markers_m"] is None and r["skating_heels"] is None for r in rows[:2])
    assert rows[2]["skating_heels"] is not None  # the recorded markers need no LiftUp
    assert rows[0]["ade_joints_m"] is not None and rows[0]["pskl_j_pred_to_gt"] is not None
    md = (tmp_path / "a" / "results.md").read_text()
    assert "skipped: no --pose-ckpt" in md and "| GraspPoseVAE |" not in md

    pose_only = run_evaluation(
        EvaluationInputs(
            data=synthetic_cache_dir, out=str(tmp_path / "b"), pose_ckpt=tiny_checkpoints["pose"], settings=settings
        )
    )
    assert pose_only["motion"] is None and pose_only["grasp_pose"] is not None
    assert pose_only["regressor"].endswith("joint_regressor.npy")  # the grasp table's refinement row uses it
    assert "skipped: no --infill-ckpt" in (tmp_path / "b" / "results.md").read_text()


def _test_clips(root: Path, limit: int):
    """World GT joints/markers ``(C, 61, ·, 3)`` of the first ``limit`` test clips, read raw."""
    cache = MotionCache.open(root / "grasp_motion")
    clips = [s for s in cache.sequences if s["split"] == "test"][:limit]
    rows = [np.arange(s["start"], s["start"] + s["length"]) for s in clips]
    return (torch.from_numpy(np.stack([np.array(cache.joints[r]) for r in rows])),
            torch.from_numpy(np.stack([np.array(cache.markers[r]) for r in rows])))  # fmt: skip


def test_baseline_rows_equal_a_direct_computation(full_run, tiny_checkpoints, synthetic_cache_dir):
    _, res = full_run
    root = Path(synthetic_cache_dir)
    joints, markers = _test_clips(root, LIMIT)
    # linear interpolation written out with numpy, in world coordinates (the harness works in the
    # clips' canonical frames: ADE and skating are invariant to that yaw + floor shift)
    w = np.linspace(0.0, 1.0, joints.shape[1])[None, :, None, None]
    j0, j1 = joints[:, :1].double().numpy(), joints[:, -1:].double().numpy()
    linear = torch.from_numpy((1 - w) * j0 + w * j1)
    row = _row(res["motion"]["rows"], "linear interpolation + LiftUp")
    assert row["ade_joints_m"] == pytest.approx(float(F.ade(linear, joints)), abs=1e-6)
    planted = F.planted_heights(joints[:, :, list(FOOT_JOINTS)].double())  # the recorded clip's floors
    assert row["skating_foot_joints"] == pytest.approx(
        float(F.foot_skating(linear[:, :, list(FOOT_JOINTS)], floor_offsets=planted)), abs=1e-12
    )
    # PSKL is not rotation invariant (x and y series mix): the harness takes it in each clip's
    # canonical frame (frame-0 pelvis at the origin, facing +y), documented in docs/metrics.md
    from graspgen.geometry.frames import canonicalize_motion

    canon, transform = canonicalize_motion(joints.double())
    kl = F.pskl(transform.apply(linear.flatten(1, 2)).reshape(linear.shape), canon)
    assert row["pskl_j_pred_to_gt"] == pytest.approx(float(kl[0]), rel=1e-4)
    assert row["pskl_j_gt_to_pred"] == pytest.approx(float(kl[1]), rel=1e-4)
    # lifted by the same LiftUp, in world coordinates
    from graspgen.stages import LiftUp

    liftup = LiftUp.load_from_checkpoint(tiny_checkpoints["liftup"], map_location="cpu", weights_only=True).eval()
    with torch.no_grad():
        lifted = liftup.lift(linear.float())
    assert row["ade_markers_m"] == pytest.approx(float(F.ade(lifted, markers)), abs=1e-5)

    heels = load_marker_set("f15_p22").heels
    gt = _row(res["motion"]["rows"], "ground truth")
    assert gt["skating_heels"] == pytest.approx(float(F.foot_skating(markers[:, :, heels])), abs=1e-12)
    feet = joints[:, :, list(FOOT_JOINTS)]
    assert gt["skating_foot_joints"] == pytest.approx(
        float(F.foot_skating(feet, floor_offsets=F.planted_heights(feet))), abs=1e-12
    )


def test_model_row_equals_a_direct_computation(full_run, tiny_checkpoints, synthetic_cache_dir):
    """The "TemporalInfilling + LiftUp" row recomputed from the raw clips: canonicalised here with
    graspgen.geometry.frames, infilled by the checkpoint's own module, scored with F.ade."""
    from graspgen.geometry.frames import canonicalize_motion
    from graspgen.stages import LiftUp, TemporalInfilling

    _, res = full_run
    joints, markers = _test_clips(Path(synthetic_cache_dir), LIMIT)
    canon, transform = canonicalize_motion(joints.double())
    canon_markers = transform.apply(markers.double().flatten(1, 2)).reshape(markers.shape)
    infill = TemporalInfilling.load_from_checkpoint(
        tiny_checkpoints["infill"], map_location="cpu", weights_only=True
    ).eval()
    liftup = LiftUp.load_from_checkpoint(tiny_checkpoints["liftup"], map_location="cpu", weights_only=True).eval()
    with torch.no_grad():
        pred = infill.infill(canon[:, 0].float(), canon[:, -1].float())
        lifted = liftup.lift(pred)
    row = _row(res["motion"]["rows"], "TemporalInfilling + LiftUp")
    assert row["ade_joints_m"] == pytest.approx(float(F.ade(pred.double(), canon)), abs=1e-5)
    assert row["ade_markers_m"] == pytest.approx(float(F.ade(lifted.double(), canon_markers)), abs=1e-5)
    planted = F.planted_heights(canon[:, :, list(FOOT_JOINTS)])  # each joint's floor: the recorded clip's
    assert row["skating_foot_joints"] == pytest.approx(
        float(F.foot_skating(pred[:, :, list(FOOT_JOINTS)].double(), floor_offsets=planted)), abs=1e-6
    )
    kl = F.pskl(pred.double(), canon)
    assert row["pskl_j_pred_to_gt"] == pytest.approx(float(kl[0]), rel=1e-3)
    # and it is not the linear row: the checkpoint's infilling changed the interpolation
    assert row["ade_joints_m"] != pytest.approx(
        _row(res["motion"]["rows"], "linear interpolation + LiftUp")["ade_joints_m"], abs=1e-6
    )


def test_ground_truth_grasp_row_equals_exact_trimesh_distances(full_run, synthetic_cache_dir):
    import trimesh

    from graspgen.geometry.mesh import signed_distance

    _, res = full_run
    pose = GraspPoseCache.open(Path(synthetic_cache_dir) / "grasp_pose")
    rows = [i for i, g in enumerate(pose.grasps) if g["split"] == "test"][:LIMIT]
    hand = load_marker_set("f15_p22").right_hand
    by_object: dict[int, list] = {}
    for i in rows:
        oid = int(pose.object_id[i])
        mesh = trimesh.load(pose.path / pose.objects[oid]["mesh"], force="mesh", process=False)
        # world = R v + t  ⇒  mesh frame v = Rᵀ (world − t), written with numpy on the raw arrays
        m = np.array(pose.markers[i])[hand].astype(np.float64)
        local = (m - np.array(pose.object_transl[i])) @ np.array(pose.object_rotation[i]).astype(np.float64)
        d = torch.from_numpy(np.asarray(signed_distance(mesh, local)))
        by_object.setdefault(oid, []).append((torch.from_numpy(local), d))
    for oid, grasps in by_object.items():  # a per-object row is over all its test grasps
        pts, d = torch.stack([g[0] for g in grasps]), torch.stack([g[1] for g in grasps])
        row = _row(res["grasp_pose"]["rows"], "ground truth", pose.objects[oid]["name"])
        assert row["contact_ratio_pct"] == pytest.approx(float(F.contact_ratio(pts, d)) * 100, abs=1e-9)
        assert row["penetration_cm"] == pytest.approx(float(F.penetration_depth(pts, d)) * 100, abs=1e-3)
        assert row["penetration_max_cm"] == pytest.approx(float(F.max_penetration_depth(pts, d)) * 100, abs=1e-3)


def test_vae_grasp_row_equals_a_direct_computation(full_run, tiny_checkpoints, synthetic_cache_dir):
    """The "GraspPoseVAE" rows recomputed: the checkpoint sampled on the test grasps' objects in
    random approach frames (seed 0, one object per batch, in object order, as the table says), its
    right-hand markers measured against the mesh with trimesh's exact distances."""
    import trimesh

    from graspgen.data.datamodules import GraspPoseDataset
    from graspgen.geometry.mesh import signed_distance
    from graspgen.stages import GraspPoseVAE

    _, res = full_run
    root = Path(synthetic_cache_dir) / "grasp_pose"
    pose = GraspPoseCache.open(root)
    rows = [i for i, g in enumerate(pose.grasps) if g["split"] == "test"][:LIMIT]
    rows = sorted(rows, key=lambda r: (int(pose.object_id[r]), r))
    vae = GraspPoseVAE.load_from_checkpoint(tiny_checkpoints["pose"], map_location="cpu", weights_only=True).eval()
    ds = GraspPoseDataset(root, np.asarray(rows), frame=vae.grasp_frame, approach_from="random", direction_seed=0)
    hand = load_marker_set("f15_p22").right_hand
    generator = torch.Generator().manual_seed(0)
    per_object, all_pts, all_d = {}, [], []
    for oid in sorted({int(pose.object_id[r]) for r in rows}):
        batch_rows = np.asarray([r for r in rows if int(pose.object_id[r]) == oid])
        batch, frames = ds.fetch_with_frames(batch_rows)
        with torch.no_grad():
            out = vae.sample(batch["object_points"], batch["object_normals"], batch["object_height"], num_samples=K,
                             generator=generator)  # fmt: skip
        pts = frames.to_mesh(out.markers[:, :, hand].reshape(len(batch_rows), -1, 3).float()).double()
        mesh = trimesh.load(pose.path / pose.objects[oid]["mesh"], force="mesh", process=False)
        d = torch.from_numpy(np.asarray(signed_distance(mesh, pts.reshape(-1, 3).numpy()))).reshape(-1, len(hand))
        pts = pts.reshape(-1, len(hand), 3)
        per_object[pose.objects[oid]["name"]] = (pts, d)
        all_pts.append(pts), all_d.append(d)
    per_object["overall"] = (torch.cat(all_pts), torch.cat(all_d))
    for name, (pts, d) in per_object.items():
        row = _row(res["grasp_pose"]["rows"], "GraspPoseVAE", name)
        assert row["samples"] == len(d)
        assert row["contact_ratio_pct"] == pytest.approx(float(F.contact_ratio(pts, d)) * 100, abs=1e-6)
        assert row["penetration_cm"] == pytest.approx(float(F.penetration_depth(pts, d)) * 100, abs=2e-3)


def test_pipeline_row_equals_a_direct_computation(full_run, tiny_checkpoints, synthetic_cache_dir):
    """The marker-path pipeline row recomputed through the public API: a GraspPipeline of the same
    checkpoints generates K motions from each kept test clip's start markers (seed 0, clips in
    order), and min-ADE over K is taken against the recorded clip here."""
    from graspgen.data.datamodules import GraspMotionDataModule
    from graspgen.evaluate.harness import resolve_regressor
    from graspgen.metrics.plausibility import BodyReference
    from graspgen.pipeline.pipeline import GraspPipeline
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

    _, res = full_run
    root = Path(synthetic_cache_dir)
    kept, _ = _expected_pipeline_clips(root, LIMIT)
    load = {"map_location": "cpu", "weights_only": True}
    regressor, _ = resolve_regressor(root, None)
    reference = BodyReference.from_motion_cache(
        root / "grasp_motion", grasp_motion_dir=root / "grasp_motion", grasp_pose_dir=root / "grasp_pose"
    )
    chain = GraspPipeline(
        GraspPoseVAE.load_from_checkpoint(tiny_checkpoints["pose"], **load),
        TemporalInfilling.load_from_checkpoint(tiny_checkpoints["infill"], **load),
        LiftUp.load_from_checkpoint(tiny_checkpoints["liftup"], **load),
        regressor, reference=reference,
    ).eval()  # fmt: skip
    dm = GraspMotionDataModule(str(root), batch_size=8)
    dm.setup("test")
    test = dm.datasets["test"]
    names = [q["name"] for q in test.clip_sequences(range(len(test)))]
    idx = [names.index(n) for n in kept]
    batch, poses = test.fetch_clips(idx)
    rot = poses.object_rotation[:, -1]
    normals = torch.from_numpy(dm.objects().normals)[batch["object_id"]] @ rot.transpose(1, 2)
    normals = normals @ poses.canonical.rotation.transpose(1, 2)
    generator = torch.Generator().manual_seed(0)
    ade_joints, ade_markers = [], []
    with torch.no_grad():
        for i in range(len(idx)):
            m = chain.generate((batch["object_points"][i], normals[i]), batch["markers"][i, 0], num_samples=K,
                               generator=generator, warn=False, body="markers", support=None)  # fmt: skip
            ade_joints.append(F.min_ade(m.joints[None].double(), batch["joints"][i : i + 1].double()))
            ade_markers.append(F.min_ade(m.markers[None].double(), batch["markers"][i : i + 1].double()))
    row = _row(res["motion"]["rows"], "pipeline, marker path")
    assert row["clips"] == len(kept)
    assert row["ade_joints_m"] == pytest.approx(float(torch.stack(ade_joints).mean()), abs=1e-5)
    assert row["ade_markers_m"] == pytest.approx(float(torch.stack(ade_markers).mean()), abs=1e-5)


def test_bad_inputs_give_clear_errors(tiny_checkpoints, synthetic_cache_dir, tmp_path, capsys):
    data = synthetic_cache_dir
    missing = str(tmp_path / "nope.ckpt")
    assert run_tool("evaluate", ["--data", data, "--out", str(tmp_path / "o"), "--pose-ckpt", missing]) == 2
    assert f"--pose-ckpt {missing}: no such checkpoint file" in capsys.readouterr().err

    assert (
        run_tool(
            "evaluate",
            [
                "--data",
                str(tmp_path / "nodata"),
                "--out",
                str(tmp_path / "o"),
                "--infill-ckpt",
                tiny_checkpoints["infill"],
            ],
        )
        == 2
    )
    assert "--data" in capsys.readouterr().err

    empty = tmp_path / "empty_root"
    empty.mkdir()
    assert (
        run_tool(
            "evaluate",
            ["--data", str(empty), "--out", str(tmp_path / "o"), "--infill-ckpt", tiny_checkpoints["infill"]],
        )
        == 2
    )
    assert "needs a finished grasp_motion cache" in capsys.readouterr().err

    settings = EvaluationSettings(limit=1, progress=False)
    with pytest.raises(EvaluationError, match="--infill-ckpt .*not a loadable TemporalInfilling checkpoint"):
        run_evaluation(
            EvaluationInputs(
                data=data, out=str(tmp_path / "o"), infill_ckpt=tiny_checkpoints["liftup"], settings=settings
            )
        )
    with pytest.raises(EvaluationError, match="nothing to evaluate"):
        run_evaluation(EvaluationInputs(data=data, out=str(tmp_path / "o"), liftup_ckpt=tiny_checkpoints["liftup"]))
    with pytest.raises(EvaluationError, match="num_samples must be >= 1"):
        EvaluationSettings(num_samples=0)
    assert not (tmp_path / "o" / "results.json").exists()  # nothing written on failure


def test_regressor_sources(synthetic_cache_dir, tmp_path):
    from graspgen.data.regressor import fit_joint_regressor
    from graspgen.evaluate import resolve_regressor

    root = Path(synthetic_cache_dir)
    import shutil

    fitted = fit_joint_regressor(root / "motion")
    module, source = resolve_regressor(root, None)  # graspgen synth saved one in motion/: used as is
    assert source == str(root / "motion" / "joint_regressor.npy")
    assert torch.allclose(module.weights, torch.as_tensor(fitted.weights, dtype=torch.float32), atol=1e-6)
    bare = tmp_path / "bare"  # a cache without a saved regressor: fitted in memory, not written
    shutil.copytree(root / "motion", bare / "motion", ignore=shutil.ignore_patterns("joint_regressor.*"))
    module, source = resolve_regressor(bare, None)
    assert source.startswith("fitted on") and not (bare / "motion" / "joint_regressor.npy").exists()
    assert torch.allclose(module.weights, torch.as_tensor(fitted.weights, dtype=torch.float32))
    fitted.weights = fitted.weights[::-1].copy()  # a different map, saved elsewhere, is used as given
    fitted.save(tmp_path)
    module, source = resolve_regressor(root, tmp_path / "joint_regressor.npy")
    assert source == str(tmp_path / "joint_regressor.npy")
    assert torch.allclose(module.weights, torch.as_tensor(fitted.weights, dtype=torch.float32))
    with pytest.raises(FileNotFoundError, match="--regressor .*no joint_regressor.npy"):
        resolve_regressor(root, tmp_path / "missing")


def test_leak_filter_matches_synthetic_and_grab_records():
    from graspgen.evaluate.leakage import clip_keys, split_pipeline_clips

    grasps = [
        {"sequence": "synth_s9/can_00_grasp_0000_013", "split": "train"},  # synthetic: same name as the clip
        {"sequence": "synth_s9/camera_00_grasp_0000_030", "split": "val"},
        {"sequence": "s1/apple_eat_1", "split": "train"},  # GRAB: the sequence's path without .npz
        {"sequence": "s2/mug_drink_2", "split": "holdout"},
    ]
    clips = [
        {"name": "synth_s9/can_00_grasp_0000_013", "source": "synthetic/approach", "split": "test"},
        {"name": "synth_s9/camera_00_grasp_0000_030", "source": "synthetic/approach", "split": "test"},
        {"name": "s1/apple_eat_1", "source": "grab/s1/apple_eat_1.npz", "split": "test"},
        {"name": "renamed", "source": "grab/s1/apple_eat_1.npz", "split": "test"},  # matched by its source file
        {"name": "s2/mug_drink_2", "source": "grab/s2/mug_drink_2.npz", "split": "test"},
    ]
    assert clip_keys(clips[3]) == {"renamed", "s1/apple_eat_1"} and clip_keys(clips[0]) == {clips[0]["name"]}
    assert split_pipeline_clips(clips, grasps, ("train",)) == ([1, 4], [0, 2, 3])
    # by default val counts as seen: the VAE's checkpoint was chosen on it
    assert (
        split_pipeline_clips(clips, grasps)
        == split_pipeline_clips(clips, grasps, ("train", "val"))
        == ([4], [0, 1, 2, 3])
    )
    assert split_pipeline_clips(clips, grasps, ("test",)) == ([0, 1, 2, 3, 4], [])


def test_pipeline_rows_use_no_clip_whose_end_grasp_the_vae_trained_on(
    tiny_checkpoints, synthetic_cache_dir, tmp_path, monkeypatch
):
    """Make sure a leak exists (the first test clip's end grasp counts as training data), record
    the start poses the pipeline is asked to generate from, and match them to the test clips."""
    from graspgen.data.datamodules import GraspMotionDataModule
    from graspgen.pipeline.pipeline import GraspPipeline

    root = Path(synthetic_cache_dir)
    first = [q for q in MotionCache.open(root / "grasp_motion").sequences if q["split"] == "test"][0]
    split = next(g["split"] for g in GraspPoseCache.open(root / "grasp_pose").grasps if g["sequence"] == first["name"])
    splits = tuple(sorted({"train", split}))
    kept, leaked = _expected_pipeline_clips(root, LIMIT, splits)
    assert first["name"] in leaked

    starts = []
    generate = GraspPipeline.generate

    def recording(self, obj, start_pose, *args, **kwargs):
        starts.append(start_pose.clone())
        return generate(self, obj, start_pose, *args, **kwargs)

    monkeypatch.setattr(GraspPipeline, "generate", recording)
    settings = EvaluationSettings(num_samples=1, limit=LIMIT, progress=False, vae_train_splits=splits)
    res = run_evaluation(
        EvaluationInputs(
            data=str(root),
            out=str(tmp_path / "o"),
            pose_ckpt=tiny_checkpoints["pose"],
            infill_ckpt=tiny_checkpoints["infill"],
            settings=settings,
        )
    )
    pc = res["motion"]["pipeline_clips"]
    assert pc["excluded_clips"] == leaked and pc["used"] == len(kept) and pc["vae_train_splits"] == list(splits)
    dm = GraspMotionDataModule(str(root / "grasp_motion"))
    dm.setup("test")
    test_starts = dm.datasets["test"].__getitems__(list(range(LIMIT)))["markers"][:, 0]  # the start, as markers
    names = [q["name"] for q in MotionCache.open(root / "grasp_motion").sequences if q["split"] == "test"][:LIMIT]
    used = [names[next(i for i in range(LIMIT) if torch.allclose(s, test_starts[i]))] for s in starts]
    assert used == kept and not set(used) & set(leaked)
    assert all(
        r["clips"] == len(kept)
        for r in res["motion"]["rows"]
        if r["method"].startswith(("pipeline", "linear interpolation to"))
    )
    md = (tmp_path / "o" / "results.md").read_text()
    assert f"pipeline rows: {len(kept)} of {LIMIT} test clips; {len(leaked)} excluded" in md

    # every split counted as training data: no clip is left, the pipeline rows are empty ("—")
    settings = EvaluationSettings(
        num_samples=1, limit=LIMIT, progress=False, vae_train_splits=("train", "val", "test", "holdout")
    )
    res = run_evaluation(
        EvaluationInputs(
            data=str(root),
            out=str(tmp_path / "all"),
            pose_ckpt=tiny_checkpoints["pose"],
            infill_ckpt=tiny_checkpoints["infill"],
            settings=settings,
        )
    )
    pipe = [r for r in res["motion"]["rows"] if r["method"].startswith("pipeline")][0]
    assert pipe["clips"] == 0 and pipe["ade_joints_m"] is None and res["motion"]["pipeline_clips"]["used"] == 0


def test_body_distances_follow_the_clip_and_object_frames():
    """A marker put at the centre of a 20 cm box (object posed differently in every frame, clip in
    a turned canonical frame) is 10 cm deep; markers outside the box's bounds are not measured."""
    import trimesh

    from graspgen.evaluate.harness import _body_distances, _pruned_sdf
    from graspgen.geometry.frames import FloorTransform
    from graspgen.geometry.rotations import rotation_about_z
    from graspgen.geometry.sdf import MeshSDF
    from graspgen.metrics.plausibility import non_hand_markers

    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    sdf = MeshSDF.from_trimesh(box)
    corners = sdf.corners.reshape(-1, 3)
    entry = (sdf, corners.amin(0), corners.amax(0))
    t = 4
    canon = FloorTransform.from_yaw_translation(torch.tensor([0.7]), torch.tensor([[1.0, -2.0, 0.0]]))
    rot = rotation_about_z(torch.linspace(0, 1, t))[None]  # (1, T, 3, 3) mesh → world
    transl = torch.tensor([0.5, 0.3, 0.8]) + torch.linspace(0, 0.2, t)[:, None]  # (T, 3)
    body = torch.nonzero(non_hand_markers()).flatten()
    world = torch.full((1, 1, t, 143, 3), 5.0)
    world[0, 0, :, body[0]] = transl  # the box centre in every frame
    world[0, 0, 2, body[1]] = transl[2] + rot[0, 2] @ torch.tensor([0.09, 0.0, 0.0])  # 1 cm inside, frame 2
    markers = canon.apply(world.reshape(1, -1, 3)).reshape(world.shape)
    points, d = _body_distances(canon, rot, transl[None], [entry], body, "cpu")(markers)
    assert points.shape == (t, len(body), 3) and d.shape == (t, len(body))
    depth, inside = F.body_object_penetration(points, d)
    assert float(depth) == pytest.approx((4 * 0.1 + 0.01) / 4, abs=1e-5)
    assert float(inside) == pytest.approx(5 / 4)
    # the pruned distances have the exact ones' signs, and equal them inside the bounds
    q = torch.rand(2000, 3) * 0.6 - 0.3
    exact, pruned = sdf(q), _pruned_sdf(*entry, q, "cpu")
    assert torch.equal(exact < 0, pruned < 0) and torch.equal(exact.clamp_max(0), pruned.clamp_max(0))
    within = (q.abs() <= 0.1).all(-1)
    assert torch.allclose(pruned[within], exact[within]) and (pruned[~within] <= exact[~within] + 1e-6).all()


def test_grasp_batches_hold_one_object_each_and_at_most_batch_size_rows():
    from graspgen.evaluate.harness import _batches_by_object

    object_ids = np.array([5, 0, 0, 0, 1, 1, 0, 2])
    rows = sorted(range(len(object_ids)), key=lambda r: (int(object_ids[r]), r))  # as evaluate_grasp_pose sorts them
    batches = [(oid, b.tolist()) for oid, b in _batches_by_object(rows, object_ids, 2)]
    assert batches == [(0, [1, 2]), (0, [3, 6]), (1, [4, 5]), (2, [7]), (5, [0])]
    assert [b for _, b in _batches_by_object(rows, object_ids, 8)] and list(_batches_by_object([], object_ids, 2)) == []


def test_the_pipeline_rows_take_the_normals_sampled_with_the_points(
    tiny_checkpoints, synthetic_cache_dir, tmp_path, monkeypatch
):
    """The object table's normals come from the grasp_pose cache: no mesh is sampled again."""
    import graspgen.geometry.mesh

    def refuse(*args, **kwargs):
        raise AssertionError("a mesh was resampled")

    monkeypatch.setattr(graspgen.geometry.mesh, "sample_surface", refuse)
    settings = EvaluationSettings(num_samples=1, limit=1, progress=False)
    res = run_evaluation(
        EvaluationInputs(
            data=synthetic_cache_dir,
            out=str(tmp_path / "o"),
            pose_ckpt=tiny_checkpoints["pose"],
            infill_ckpt=tiny_checkpoints["infill"],
            settings=settings,
        )
    )
    assert res["motion"]["pipeline_clips"] is not None and res["grasp_pose"]["rows"]
