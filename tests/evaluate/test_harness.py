"""``graspgen evaluate`` on tiny checkpoints and the tiny synthetic cache.

The whole-run fixture uses ``--limit 1`` (one test grasp, of one object, so one MeshSDF build,
reused in-process by the later runs) and ``--limit``-ed motion clips; the baseline rows are then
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

GRASP_KEYS = {"method", "object", "conditions", "samples", "apd", "contact_ratio_pct", "penetration_cm", "penetration_mean_cm", "penetration_max_cm"}
MOTION_KEYS = {"method", "clips", "samples_per_clip", "ade_markers_m", "ade_joints_m", "skating_heels", "skating_foot_joints", "pskl_j_pred_to_gt", "pskl_j_gt_to_pred"}
LIMIT, K = 1, 2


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
    found = [r for r in rows if r["method"].startswith(method_prefix) and (obj is None or r["object"] == obj)]
    assert len(found) == 1, [r["method"] for r in rows]
    return found[0]


def test_full_run_writes_both_tables_with_documented_keys(full_run, capsys):
    out, res = full_run
    assert set(res) >= {"format", "data", "checkpoints", "regressor", "settings", "grasp_pose", "motion", "skipped"}
    assert res["skipped"] == {}
    grasp, motion = res["grasp_pose"], res["motion"]
    assert grasp["num_samples"] == K and grasp["hand_points"] == "right-hand markers (37)"
    assert all(set(r) == GRASP_KEYS for r in grasp["rows"])
    assert {(r["method"], r["object"]) for r in grasp["rows"]} == {(m, o) for m in ("GraspPoseVAE", "ground truth") for o in (*grasp["objects"], "overall")}
    model = _row(grasp["rows"], "GraspPoseVAE", "overall")
    assert model["conditions"] == LIMIT and model["samples"] == LIMIT * K and model["apd"] > 0
    assert 0 <= model["contact_ratio_pct"] <= 100 and model["penetration_max_cm"] >= model["penetration_mean_cm"] >= 0
    assert _row(grasp["rows"], "ground truth", "overall")["apd"] is None  # one sample per condition

    assert motion["num_clips"] == LIMIT and motion["num_frames"] == 61 and motion["num_samples"] == K
    assert all(set(r) == MOTION_KEYS for r in motion["rows"])
    methods = [r["method"] for r in motion["rows"]]
    assert methods[:4] == ["TemporalInfilling + LiftUp", "linear interpolation + LiftUp", "LiftUp of ground-truth joints", "ground truth"]
    assert len(methods) == 6 and methods[4].startswith("pipeline:") and methods[5].startswith("linear interpolation to the sampled")
    gt = _row(motion["rows"], "ground truth")
    assert gt["ade_joints_m"] is None and gt["pskl_j_pred_to_gt"] is None and gt["skating_heels"] is not None
    for r in motion["rows"][:2] + motion["rows"][4:]:  # the model rows' values: see test_model_row_*
        assert r["ade_markers_m"] > 0 and r["ade_joints_m"] > 0
    # both pipeline rows score the same K sampled end poses per clip (min-ADE over K)
    assert motion["rows"][4]["samples_per_clip"] == motion["rows"][5]["samples_per_clip"] == K
    assert res["regressor"] == str(Path(res["data"]) / "motion" / "joint_regressor.npy")  # graspgen synth saves one
    plaus = motion["plausibility"]
    assert plaus["samples"] == LIMIT * K and 0 <= plaus["fail_any"] <= 1
    assert plaus["mean_bone_length_error"] >= 0 and plaus["mean_final_hand_distance"] >= 0
    assert all(0 < f <= plaus["fail_any"] for f in plaus["fail"].values())

    md = (out / "results.md").read_text()
    assert "## Grasp pose" in md and "## Motion" in md and "| GraspPoseVAE | overall |" in md
    assert "| linear interpolation + LiftUp |" in md and "skipped" not in md
    assert "### Plausibility of the pipeline's samples" in md


def test_cli_prints_the_tables(tiny_checkpoints, synthetic_cache_dir, tmp_path, capsys):
    assert _cli(tiny_checkpoints, synthetic_cache_dir, tmp_path / "o", stages=("infill",)) == 0
    printed = capsys.readouterr().out
    assert "| TemporalInfilling |" in printed and "results.json" in printed


def test_same_seed_gives_identical_results_and_another_seed_other_samples(full_run, tiny_checkpoints, synthetic_cache_dir, tmp_path):
    out, first = full_run
    assert _cli(tiny_checkpoints, synthetic_cache_dir, tmp_path / "again") == 0
    again = json.loads((tmp_path / "again" / "results.json").read_text())
    assert again["grasp_pose"] == first["grasp_pose"] and again["motion"] == first["motion"]
    assert (tmp_path / "again" / "results.md").read_text() == (out / "results.md").read_text()

    assert _cli(tiny_checkpoints, synthetic_cache_dir, tmp_path / "seed1", "--seed", "1", stages=("pose",)) == 0
    other = json.loads((tmp_path / "seed1" / "results.json").read_text())
    assert _row(other["grasp_pose"]["rows"], "GraspPoseVAE", "overall")["apd"] != _row(first["grasp_pose"]["rows"], "GraspPoseVAE", "overall")["apd"]
    # the ground-truth rows do not depend on the seed
    assert _row(other["grasp_pose"]["rows"], "ground truth", "overall") == _row(first["grasp_pose"]["rows"], "ground truth", "overall")


def test_leaving_out_stages_skips_their_tables(tiny_checkpoints, synthetic_cache_dir, tmp_path):
    settings = EvaluationSettings(num_samples=K, limit=LIMIT, progress=False)
    joints_only = run_evaluation(EvaluationInputs(data=synthetic_cache_dir, out=str(tmp_path / "a"), infill_ckpt=tiny_checkpoints["infill"], settings=settings))
    assert joints_only["grasp_pose"] is None and "grasp_pose" in joints_only["skipped"] and "motion_markers" in joints_only["skipped"]
    rows = joints_only["motion"]["rows"]
    assert [r["method"] for r in rows] == ["TemporalInfilling", "linear interpolation", "ground truth"]  # no pipeline without a pose stage
    assert all(r["ade_markers_m"] is None and r["skating_heels"] is None for r in rows[:2])
    assert rows[2]["skating_heels"] is not None  # the recorded markers need no LiftUp
    assert rows[0]["ade_joints_m"] is not None and rows[0]["pskl_j_pred_to_gt"] is not None
    md = (tmp_path / "a" / "results.md").read_text()
    assert "skipped: no --pose-ckpt" in md and "| GraspPoseVAE |" not in md

    pose_only = run_evaluation(EvaluationInputs(data=synthetic_cache_dir, out=str(tmp_path / "b"), pose_ckpt=tiny_checkpoints["pose"], settings=settings))
    assert pose_only["motion"] is None and pose_only["grasp_pose"] is not None and pose_only["regressor"] is None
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
    assert row["skating_foot_joints"] == pytest.approx(float(F.foot_skating(linear[:, :, list(FOOT_JOINTS)])), abs=1e-12)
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
    assert gt["skating_foot_joints"] == pytest.approx(float(F.foot_skating(joints[:, :, list(FOOT_JOINTS)])), abs=1e-12)


def test_model_row_equals_a_direct_computation(full_run, tiny_checkpoints, synthetic_cache_dir):
    """The "TemporalInfilling + LiftUp" row recomputed from the raw clips: canonicalised here with
    graspgen.geometry.frames, infilled by the checkpoint's own module, scored with F.ade."""
    from graspgen.geometry.frames import canonicalize_motion
    from graspgen.stages import LiftUp, TemporalInfilling

    _, res = full_run
    joints, markers = _test_clips(Path(synthetic_cache_dir), LIMIT)
    canon, transform = canonicalize_motion(joints.double())
    canon_markers = transform.apply(markers.double().flatten(1, 2)).reshape(markers.shape)
    infill = TemporalInfilling.load_from_checkpoint(tiny_checkpoints["infill"], map_location="cpu", weights_only=True).eval()
    liftup = LiftUp.load_from_checkpoint(tiny_checkpoints["liftup"], map_location="cpu", weights_only=True).eval()
    with torch.no_grad():
        pred = infill.infill(canon[:, 0].float(), canon[:, -1].float())
        lifted = liftup.lift(pred)
    row = _row(res["motion"]["rows"], "TemporalInfilling + LiftUp")
    assert row["ade_joints_m"] == pytest.approx(float(F.ade(pred.double(), canon)), abs=1e-5)
    assert row["ade_markers_m"] == pytest.approx(float(F.ade(lifted.double(), canon_markers)), abs=1e-5)
    assert row["skating_foot_joints"] == pytest.approx(float(F.foot_skating(pred[:, :, list(FOOT_JOINTS)].double())), abs=1e-6)
    kl = F.pskl(pred.double(), canon)
    assert row["pskl_j_pred_to_gt"] == pytest.approx(float(kl[0]), rel=1e-3)
    # and it is not the linear row: the checkpoint's infilling changed the interpolation
    assert row["ade_joints_m"] != pytest.approx(_row(res["motion"]["rows"], "linear interpolation + LiftUp")["ade_joints_m"], abs=1e-6)


def test_ground_truth_grasp_row_equals_exact_trimesh_distances(full_run, synthetic_cache_dir):
    import trimesh

    from graspgen.geometry.mesh import signed_distance

    _, res = full_run
    pose = GraspPoseCache.open(Path(synthetic_cache_dir) / "grasp_pose")
    rows = [i for i, g in enumerate(pose.grasps) if g["split"] == "test"][:LIMIT]
    hand = load_marker_set("f15_p22").right_hand
    for i in rows:
        oid = int(pose.object_id[i])
        mesh = trimesh.load(pose.path / pose.objects[oid]["mesh"], force="mesh", process=False)
        # world = R v + t  ⇒  mesh frame v = Rᵀ (world − t), written with numpy on the raw arrays
        m = np.array(pose.markers[i])[hand].astype(np.float64)
        local = (m - np.array(pose.object_transl[i])) @ np.array(pose.object_rotation[i]).astype(np.float64)
        d = torch.from_numpy(np.asarray(signed_distance(mesh, local)))[None]
        pts = torch.from_numpy(local)[None]
        row = _row(res["grasp_pose"]["rows"], "ground truth", pose.objects[oid]["name"])
        assert row["contact_ratio_pct"] == pytest.approx(float(F.contact_ratio(pts, d)) * 100, abs=1e-9)
        assert row["penetration_cm"] == pytest.approx(float(F.penetration_depth(pts, d)) * 100, abs=1e-3)
        assert row["penetration_max_cm"] == pytest.approx(float(F.max_penetration_depth(pts, d)) * 100, abs=1e-3)


def test_bad_inputs_give_clear_errors(tiny_checkpoints, synthetic_cache_dir, tmp_path, capsys):
    data = synthetic_cache_dir
    missing = str(tmp_path / "nope.ckpt")
    assert run_tool("evaluate", ["--data", data, "--out", str(tmp_path / "o"), "--pose-ckpt", missing]) == 2
    assert f"--pose-ckpt {missing}: no such checkpoint file" in capsys.readouterr().err

    assert run_tool("evaluate", ["--data", str(tmp_path / "nodata"), "--out", str(tmp_path / "o"), "--infill-ckpt", tiny_checkpoints["infill"]]) == 2
    assert "--data" in capsys.readouterr().err

    empty = tmp_path / "empty_root"
    empty.mkdir()
    assert run_tool("evaluate", ["--data", str(empty), "--out", str(tmp_path / "o"), "--infill-ckpt", tiny_checkpoints["infill"]]) == 2
    assert "needs a finished grasp_motion cache" in capsys.readouterr().err

    settings = EvaluationSettings(limit=1, progress=False)
    with pytest.raises(EvaluationError, match="--infill-ckpt .*not a loadable TemporalInfilling checkpoint"):
        run_evaluation(EvaluationInputs(data=data, out=str(tmp_path / "o"), infill_ckpt=tiny_checkpoints["liftup"], settings=settings))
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
