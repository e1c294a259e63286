"""AMASS: both variants read, resampled to 30 fps, preprocessed to markers/joints equal to ``smplx``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import smplx
import torch
from scipy.spatial.transform import Rotation, Slerp

from graspgen.body.markers import load_marker_set
from graspgen.data.amass import (
    SourceFileError,
    amass_split,
    read_amass,
    resample_indices,
    resample_params,
)
from graspgen.data.cache import MotionCache, MotionCacheWriter
from graspgen.data.preprocess import SMPLH_SHAPE_WARNING, preprocess_amass
from tests.data.real_formats import run_preprocess, write_amass_smplh, write_amass_smplx

MARKER_IDS = load_marker_set("f15_p22").vertex_ids


def _smplx_reference(model_dir, path, frames=None, times=None, num_betas=10):
    """Markers and joints of an AMASS file by a direct ``smplx`` forward pass (at source frames, or
    at ``times`` in seconds with rotations slerped by scipy), with its first ``num_betas`` betas
    (or, without betas, its ``v_template``)."""
    d = dict(np.load(path))
    fps = float(d.get("mocap_framerate", d.get("mocap_frame_rate")))
    if d["poses"].shape[1] == 156:
        p = d["poses"]
        parts = {
            "global_orient": p[:, :3],
            "body_pose": p[:, 3:66],
            "left_hand_pose": p[:, 66:111],
            "right_hand_pose": p[:, 111:],
        }
    else:
        parts = {
            "global_orient": d["root_orient"],
            "body_pose": d["pose_body"],
            "jaw_pose": d["pose_jaw"],
            "leye_pose": d["pose_eye"][:, :3],
            "reye_pose": d["pose_eye"][:, 3:],
        }
        parts |= {"left_hand_pose": d["pose_hand"][:, :45], "right_hand_pose": d["pose_hand"][:, 45:]}
    parts["transl"] = d["trans"]
    src_t = np.arange(len(d["trans"])) / fps
    out = {}
    for k, v in parts.items():
        if frames is not None:
            out[k] = v[frames]
        elif k == "transl":
            out[k] = np.stack([np.interp(times, src_t, v[:, c]) for c in range(3)], 1)
        else:
            joints = v.reshape(len(v), -1, 3)
            out[k] = np.stack(
                [Slerp(src_t, Rotation.from_rotvec(joints[:, j]))(times).as_rotvec() for j in range(joints.shape[1])], 1
            ).reshape(len(times), -1)
    b = len(out["transl"])
    gender = str(d["gender"])
    shape = {"v_template": torch.tensor(d["v_template"], dtype=torch.float32)} if "betas" not in d else {}
    model = smplx.create(
        model_dir,
        "smplx",
        gender=gender,
        ext="npz",
        use_pca=False,
        flat_hand_mean=True,
        batch_size=b,
        num_betas=num_betas,
        num_expression_coeffs=10,
        **shape,
    )
    assert model.num_betas == num_betas
    betas = d["betas"][None, :num_betas] if "betas" in d else np.zeros((1, num_betas))
    with torch.no_grad():
        res = model(
            betas=torch.tensor(betas, dtype=torch.float32).expand(b, -1),
            **{k: torch.tensor(v, dtype=torch.float32) for k, v in out.items()},
        )
    return res.vertices[:, MARKER_IDS].numpy(), res.joints[:, :22].numpy()


def _rows(cache, name):
    s = next(s for s in cache.sequences if s["name"] == name)
    return slice(s["start"], s["start"] + s["length"]), s


def test_resample_indices():
    i0, i1, w = resample_indices(41, 120.0)
    assert i0.tolist() == list(range(0, 41, 4)) and (w == 0).all()
    i0, i1, w = resample_indices(25, 100.0)  # 0.24 s → 8 frames at 30 fps
    np.testing.assert_allclose(i0 + w, np.arange(8) * 100 / 30)
    i0, i1, w = resample_indices(300, 120.0, end_time=256 / 120, num_out=61)
    assert i0[-1] == 256 and i0[0] == 16 and (w == 0).all()
    with pytest.raises(ValueError, match="leaves"):
        resample_indices(100, 120.0, end_time=100 / 120, num_out=61)


def test_slerp_resampling_follows_a_constant_rotation(tmp_path):
    # A root turning at constant angular velocity about a fixed axis: slerp must give the exact angle.
    path = write_amass_smplh(tmp_path / "a.npz", num_frames=11, fps=50.0)
    params = read_amass(path)
    axis = np.array([0.0, 0.6, 0.8])
    params.global_orient = np.arange(11)[:, None] * 0.1 * axis
    i0, i1, w = resample_indices(11, 50.0, 30.0)
    out = resample_params(params, i0, i1, w)
    np.testing.assert_allclose(out.global_orient, (i0 + w)[:, None] * 0.1 * axis, atol=1e-9)
    np.testing.assert_allclose(out.transl, (1 - w)[:, None] * params.transl[i0] + w[:, None] * params.transl[i1])


def test_read_both_variants(amass_root):
    g = read_amass(amass_root / "CMU/01/01_01_poses.npz")
    n = read_amass(amass_root / "KIT/3/walk_stageii.npz")
    assert (
        g.fps == 120.0 and g.gender == "male" and g.body_pose.shape == (40, 63) and g.left_hand_pose.shape == (40, 45)
    )
    assert not g.jaw_pose.any() and g.betas.shape == (10,)
    raw = np.load(amass_root / "KIT/3/walk_stageii.npz")
    assert n.fps == 60.0 and n.gender == "female"
    np.testing.assert_array_equal(n.jaw_pose, raw["pose_jaw"])
    np.testing.assert_array_equal(n.right_hand_pose, raw["pose_hand"][:, 45:])
    assert read_amass(amass_root / "CMU/01/shape.npz") is None


def test_preprocess_matches_smplx(amass_root, amass_cache, smplx_model_dir):
    out, summary = amass_cache
    cache = MotionCache.open(out / "motion")
    assert cache.fps == 30.0 and cache.manifest["source"] == "amass" and cache.manifest["marker_set"] == "f15_p22"
    # SMPL+H at 120 fps: every 4th frame, exactly.
    rows, seq = _rows(cache, "CMU/01/01_01_poses")
    markers, joints = _smplx_reference(
        smplx_model_dir, amass_root / "CMU/01/01_01_poses.npz", frames=np.arange(0, 40, 4)
    )
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    assert (
        seq["gender"] == "male"
        and seq["split"] == "train"
        and seq["subject"] == "CMU/01"
        and seq["source"] == "amass/CMU/01/01_01_poses.npz"
    )
    # SMPL-X at 60 fps (jaw and eyes used): every 2nd frame; KIT is a val dataset.
    rows, seq = _rows(cache, "KIT/3/walk_stageii")
    markers, joints = _smplx_reference(
        smplx_model_dir, amass_root / "KIT/3/walk_stageii.npz", frames=np.arange(0, 30, 2)
    )
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    assert seq["split"] == "val" and seq["gender"] == "female"
    # 16 betas in the file; the female test model has 10 shape components (like SMPL-X v1.0), so 10 are used.
    assert (
        seq["body_model"] == "smplx"
        and seq["num_betas"] == 10
        and read_amass(amass_root / "KIT/3/walk_stageii.npz").betas.shape == (16,)
    )
    # 100 fps is not a stride: compare with scipy's slerp at the 30 fps times.
    rows, seq = _rows(cache, "ACCAD/Female1/jump_poses")
    assert seq["length"] == 8
    markers, joints = _smplx_reference(
        smplx_model_dir, amass_root / "ACCAD/Female1/jump_poses.npz", times=np.arange(8) / 30
    )
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    # Skips: the motion-less file and AMASS's copy of GRAB (all of it by default: the test objects).
    names = [s["name"] for s in cache.sequences]
    assert not any(n.startswith("GRAB/") for n in names)
    assert set(summary.skipped) == {"CMU/01/shape.npz", "GRAB/s1/apple_lift_poses.npz", "GRAB/s9/mug_drink_poses.npz"}
    assert summary.skipped["CMU/01/shape.npz"] == "no motion (shape-only file)"
    assert "GRAB test subject" in summary.skipped["GRAB/s9/mug_drink_poses.npz"]
    assert (
        "AMASS copy of GRAB" in summary.skipped["GRAB/s1/apple_lift_poses.npz"]
        and "--include-grab" in summary.skipped["GRAB/s1/apple_lift_poses.npz"]
    )
    assert set(cache.manifest["sources"]) == {
        "CMU/01/01_01_poses.npz",
        "KIT/3/walk_stageii.npz",
        "ACCAD/Female1/jump_poses.npz",
    }
    extra = cache.manifest["extra"]
    assert extra["preset"] == "paper" and extra["val_datasets"] == ["HUMAN4D", "KIT"] and extra["include_grab"] is False
    assert set(cache.manifest["extra"]["skipped"]) == set(summary.skipped)
    # Foot contact is stored per frame.
    assert cache.foot_contact.shape == (cache.num_frames, 4)
    # The regressor was fitted and stored with the cache.
    assert (out / "motion" / "joint_regressor.npy").is_file()
    assert json.loads((out / "motion" / "joint_regressor.json").read_text())["errors"]["train_mpjpe"] >= 0


def _break(path, **changes):
    d = dict(np.load(path))
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    np.savez(path, **d)


@pytest.mark.parametrize(
    "changes,message",
    [
        ({"trans": None}, "key 'trans': missing"),
        ({"poses": np.zeros((40, 100))}, r"key 'poses': expected shape \(T, 156\) \(SMPL\+H\) or \(T, 165\)"),
        ({"trans": np.full((40, 3), np.nan)}, "key 'trans': contains NaN or inf"),
        ({"gender": np.array("robot")}, "key 'gender': unknown gender 'robot'"),
        ({"mocap_framerate": None}, "key 'mocap_framerate': missing"),
        ({"trans": np.array([{"a": 1}], dtype=object)}, "key 'trans': holds pickled objects, refused"),
        ({"betas": None}, r"key 'betas': missing \(nor a 'v_template'\)"),
        (
            {"betas": None, "v_template": np.zeros((6890, 3))},
            r"key 'v_template': expected shape \(10475, 3\), got \(6890, 3\)",
        ),
    ],
)
def test_broken_amass_file_is_reported(tmp_path, smplx_model_dir, changes, message):
    src = tmp_path / "amass"
    good = write_amass_smplh(src / "CMU/01/good_poses.npz", 12)
    bad = write_amass_smplh(src / "CMU/01/bad_poses.npz", 40)
    _break(bad, **changes)
    with pytest.raises(SourceFileError, match=message):
        read_amass(bad)
    summary = preprocess_amass(src, smplx_model_dir, tmp_path / "out", progress=False, log=lambda s: None)
    assert list(summary.broken) == ["CMU/01/bad_poses.npz"] and str(bad) in summary.broken["CMU/01/bad_poses.npz"]
    assert summary.ok == 1 and good.name
    assert [s["name"] for s in MotionCache.open(tmp_path / "out" / "motion").sequences] == ["CMU/01/good_poses"]


def test_cli_exit_codes_and_summary(tmp_path, smplx_model_dir, capsys):
    src = tmp_path / "amass"
    bad = write_amass_smplx(src / "KIT/1/bad.npz", 10)
    _break(bad, gender=np.array("robot"))
    rc = run_preprocess("amass", src, smplx_model_dir, tmp_path / "out", "--workers", "1", "--no-progress")
    out = capsys.readouterr()
    assert rc == 1 and "nothing usable" in out.err and "BROKEN" in out.out and "unknown gender 'robot'" in out.out
    assert not (tmp_path / "out" / "motion" / "manifest.json").exists()
    write_amass_smplx(src / "KIT/1/good.npz", 10)
    rc = run_preprocess("amass", src, smplx_model_dir, tmp_path / "out", "--workers", "1", "--no-progress")
    out = capsys.readouterr()
    assert rc == 0 and "1 used" in out.out and "1 broken" in out.out
    assert MotionCache.open(tmp_path / "out" / "motion").num_frames == 5
    rc = run_preprocess("amass", tmp_path / "nope", smplx_model_dir, tmp_path / "o2")
    assert rc == 2


def test_interrupt_and_resume_is_byte_identical(amass_root, amass_cache, smplx_model_dir, tmp_path, monkeypatch):
    full = amass_cache[0] / "motion"
    original = MotionCacheWriter.commit
    calls = {"n": 0}

    def flaky(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(MotionCacheWriter, "commit", flaky)
    with pytest.raises(KeyboardInterrupt):
        preprocess_amass(amass_root, smplx_model_dir, tmp_path, progress=False, log=lambda s: None)
    assert (tmp_path / "motion" / "progress.json").exists() and not (tmp_path / "motion" / "manifest.json").exists()
    monkeypatch.setattr(MotionCacheWriter, "commit", original)
    summary = preprocess_amass(amass_root, smplx_model_dir, tmp_path, progress=False, log=lambda s: None)
    assert summary.files == 6 and summary.ok == 3  # GRAB/s1 is excluded by default too
    for name in ("markers", "joints", "foot_contact", "joint_regressor"):
        assert (full / f"{name}.npy").read_bytes() == (tmp_path / "motion" / f"{name}.npy").read_bytes(), name
    assert (full / "sequences.json").read_bytes() == (tmp_path / "motion" / "sequences.json").read_bytes()


def test_worker_processes_give_the_same_bytes(amass_root, amass_cache, smplx_model_dir, tmp_path):
    summary = preprocess_amass(amass_root, smplx_model_dir, tmp_path, workers=2, progress=False, log=lambda s: None)
    assert summary.ok == 3 and summary.skipped == amass_cache[1].skipped
    for name in ("markers", "joints", "foot_contact", "joint_regressor"):
        assert (amass_cache[0] / "motion" / f"{name}.npy").read_bytes() == (
            tmp_path / "motion" / f"{name}.npy"
        ).read_bytes(), name
    assert (amass_cache[0] / "motion" / "sequences.json").read_bytes() == (
        tmp_path / "motion" / "sequences.json"
    ).read_bytes()


@pytest.mark.parametrize(
    "path,expected",
    [
        ("CMU/01/01_01_poses.npz", "train"),
        ("KIT/3/walk_01.npz", "val"),
        ("HUMAN4D/s1/a.npz", "val"),
        ("GRAB/s9/mug_lift.npz", None),
        ("GRAB/s1/mug_lift.npz", None),  # AMASS's GRAB is excluded by default (it holds the test objects)
        # a --src one level above the sub-datasets still splits by sub-dataset
        ("SMPL-X N/GRAB/s10/mug_lift.npz", None),
        ("amass_smplx/KIT/1/a.npz", "val"),
        ("amass/kit/1/a.npz", "val"),
        ("CMU/GRAB_like/s9.npz", "train"),  # a file name is not a subject folder
    ],
)
def test_amass_split_finds_the_sub_dataset_in_any_folder(path, expected):
    assert amass_split(path) == expected


@pytest.mark.parametrize(
    "path,paper,everything",
    [
        ("HumanEva/S1/a.npz", "train", "train"),
        ("HUMANEVA/S1/a.npz", "train", "train"),
        ("ACCAD/Female1/a.npz", "train", "train"),
        ("DanceDB/20120731/a.npz", "train", "train"),
        ("Eyes_Japan_Dataset/aita/a.npz", "train", "train"),
        ("eyes-japan-dataset/aita/a.npz", "train", "train"),
        ("SMPL-X N/CMU/01/a.npz", "train", "train"),
        ("HUMAN4D/s1/a.npz", "val", "val"),
        ("kit/3/a.npz", "val", "val"),
        ("BMLmovi/Subject_1/a.npz", None, "train"),
        ("SMPL-X N/TotalCapture/s1/a.npz", None, "train"),
        ("GRAB/s1/a.npz", None, None),
        ("GRAB/s10/a.npz", None, None),
    ],
)
def test_amass_presets(path, paper, everything):
    from graspgen.data.amass import amass_split_reason

    assert amass_split(path) == amass_split(path, preset="paper") == paper
    assert amass_split(path, preset="all") == everything
    split, reason = amass_split_reason(path)
    assert (split is None) == (reason is not None)
    if path.startswith("BMLmovi"):
        assert "'BMLmovi' is not in the AMASS preset 'paper'" in reason
    # include_grab admits AMASS's GRAB subjects, never the GRAB test subjects s9/s10.
    grab = "train" if path == "GRAB/s1/a.npz" else None if path.startswith("GRAB/") else everything
    assert amass_split(path, preset="all", include_grab=True) == grab
    assert amass_split(path, preset="all", include_grab=True, exclude_grab_subjects=()) == grab
    with pytest.raises(ValueError, match="unknown AMASS preset 'most'"):
        amass_split(path, preset="most")


def test_preprocess_amass_presets(tmp_path, smplx_model_dir):
    src = tmp_path / "amass"
    write_amass_smplh(src / "BMLmovi/Subject_1/walk_poses.npz", 12, 120.0, "male", seed=0)
    write_amass_smplh(src / "CMU/01/01_01_poses.npz", 12, 120.0, "male", seed=1)
    write_amass_smplh(src / "GRAB/s1/apple_lift_poses.npz", 12, 120.0, "male", seed=2)
    write_amass_smplh(src / "GRAB/s10/mug_lift_poses.npz", 12, 120.0, "male", seed=3)
    paper = preprocess_amass(
        src, smplx_model_dir, tmp_path / "paper", progress=False, fit_regressor=False, log=lambda s: None
    )
    assert set(paper.skipped) == {
        "BMLmovi/Subject_1/walk_poses.npz",
        "GRAB/s1/apple_lift_poses.npz",
        "GRAB/s10/mug_lift_poses.npz",
    }
    assert "preset 'paper'" in paper.skipped["BMLmovi/Subject_1/walk_poses.npz"]
    assert [s["name"] for s in MotionCache.open(tmp_path / "paper" / "motion").sequences] == ["CMU/01/01_01_poses"]
    everything = preprocess_amass(
        src,
        smplx_model_dir,
        tmp_path / "all",
        preset="all",
        include_grab=True,
        progress=False,
        fit_regressor=False,
        log=lambda s: None,
    )
    assert set(everything.skipped) == {"GRAB/s10/mug_lift_poses.npz"}
    cache = MotionCache.open(tmp_path / "all" / "motion")
    assert {s["name"]: s["split"] for s in cache.sequences} == {
        "BMLmovi/Subject_1/walk_poses": "train",
        "CMU/01/01_01_poses": "train",
        "GRAB/s1/apple_lift_poses": "train",
    }
    assert cache.manifest["extra"]["preset"] == "all" and cache.manifest["extra"]["include_grab"] is True
    assert set(cache.manifest["extra"]["excluded_grab_subjects"]) == {"s9", "s10"}


def test_frame_rates_within_1e4_of_a_stride_pick_source_frames_exactly():
    for fps in (120.00004577636719, 119.99999237060547, 59.999996185302734, 30.000001907348633):
        i0, i1, w = resample_indices(41, fps)
        stride = round(fps / 30)
        assert i0.tolist() == list(range(0, 41, stride)) and (w == 0).all(), fps
        i0, i1, w = resample_indices(300, fps, end_time=256 / fps, num_out=61)
        assert i0[-1] == 256 and (np.diff(i0) == stride).all() and (w == 0).all(), fps
    i0, i1, w = resample_indices(41, 119.99)  # 3.9997 frames per output frame: 3.3e-4 off, interpolated
    assert (w[1:] > 0).all()
    np.testing.assert_allclose(i0 + w, np.arange(len(i0)) * 119.99 / 30)


def _write_neutral_files(src, smplx_model_dir):
    """SMPL-X (16 betas), SMPL-X with a ``v_template`` and no betas, and two SMPL+H files, all neutral."""
    n = write_amass_smplx(src / "KIT/1/n16.npz", 20, 60.0, "neutral", seed=5)
    t = write_amass_smplx(src / "KIT/1/template.npz", 20, 60.0, "neutral", seed=6)
    template = np.load(f"{smplx_model_dir}/smplx/SMPLX_NEUTRAL.npz")["v_template"]
    _break(
        t,
        betas=None,
        num_betas=None,
        v_template=template + np.random.default_rng(0).normal(scale=0.01, size=template.shape),
    )
    g = [
        write_amass_smplh(src / f"CMU/01/g{i}_poses.npz", 20, 120.00004577636719, "neutral", seed=7 + i)
        for i in range(2)
    ]
    return n, t, g


def test_smplx_files_use_all_16_betas_and_smplh_files_10(tmp_path, smplx_model_dir):
    src = tmp_path / "amass"
    n, t, g = _write_neutral_files(src, smplx_model_dir)
    params = read_amass(n)
    assert params.body_model == "smplx" and params.betas.shape == (16,) and params.v_template is None
    np.testing.assert_array_equal(params.betas, np.load(n)["betas"])
    assert read_amass(g[0]).body_model == "smplh" and read_amass(g[0]).betas.shape == (10,)
    assert read_amass(t).v_template.shape == (10475, 3) and not read_amass(t).betas.any()
    logs = []
    summary = preprocess_amass(
        src, smplx_model_dir, tmp_path / "out", progress=False, log=logs.append, fit_regressor=False
    )
    assert summary.ok == 4 and not summary.broken
    cache = MotionCache.open(tmp_path / "out" / "motion")
    # SMPL-X: the neutral test model has 300 shape components, so all 16 betas are used.
    rows, seq = _rows(cache, "KIT/1/n16")
    assert seq["body_model"] == "smplx" and seq["num_betas"] == 16 and seq["shape"] == "betas"
    markers, joints = _smplx_reference(smplx_model_dir, n, frames=np.arange(0, 20, 2), num_betas=16)
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    assert (
        np.abs(
            cache.markers[rows] - _smplx_reference(smplx_model_dir, n, frames=np.arange(0, 20, 2), num_betas=10)[0]
        ).max()
        > 1e-3
    )
    # v_template without betas: posed with that template.
    rows, seq = _rows(cache, "KIT/1/template")
    assert seq["shape"] == "v_template" and seq["num_betas"] == 0
    markers, joints = _smplx_reference(smplx_model_dir, t, frames=np.arange(0, 20, 2))
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    # SMPL+H: 10 betas; 120.00004577636719 fps is read as every 4th frame; one warning per run.
    rows, seq = _rows(cache, "CMU/01/g0_poses")
    assert seq["body_model"] == "smplh" and seq["num_betas"] == 10 and seq["source_fps"] == 120.00004577636719
    markers, joints = _smplx_reference(smplx_model_dir, g[0], frames=np.arange(0, 20, 4))
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    warnings = [m for m in logs if "SMPL+H" in m]
    assert len(warnings) == 1 and "shape space" in warnings[0]
    assert summary.warnings == [SMPLH_SHAPE_WARNING] and "warning: SMPL+H" in summary.text()
    assert cache.manifest["extra"]["warnings"] == [SMPLH_SHAPE_WARNING]


def test_body_model_of_files_without_surface_model_type(tmp_path):
    path = write_amass_smplx(tmp_path / "a.npz", 10)
    _break(path, surface_model_type=None)
    assert read_amass(path).body_model == "smplx"
    _break(path, surface_model_type=np.array(b"SMPLX"))
    assert read_amass(path).body_model == "smplx"
    _break(path, surface_model_type=np.zeros(3))
    with pytest.raises(SourceFileError, match="key 'surface_model_type': expected a model name"):
        read_amass(path)
    _break(path, surface_model_type=np.array("smplx"), num_betas=np.array(40))
    with pytest.raises(SourceFileError, match="key 'num_betas': is 40 but 'betas' has 16"):
        read_amass(path)
