"""GRAB: restricted unpickling (files of today's and of old numpy), preprocessing against ``smplx``,
contacts, object poses, broken files, resume, ``--src GRAB/grab``, worker processes."""

from __future__ import annotations

import codecs
import io
import json
import pickle
import pickletools
import shutil
import zipfile

import numpy as np
import pytest
import smplx
import torch
import trimesh
from scipy.spatial.transform import Rotation

from graspgen.body.markers import load_marker_set
from graspgen.data import GraspMotionDataModule, GraspPoseDataModule
from graspgen.data.amass import SourceFileError
from graspgen.data.cache import GraspPoseCache, GraspPoseCacheWriter, MotionCache, object_seed
from graspgen.data.grab import load_grab_npz, read_grab
from graspgen.data.preprocess import preprocess_grab
from graspgen.geometry.mesh import sample_surface
from tests.data.real_formats import (
    grab_sequence_dict,
    run_preprocess,
    write_grab_sequence,
    write_grab_sequence_legacy,
)

MARKER_IDS = load_marker_set("f15_p22").vertex_ids.numpy()


class _Payload:
    """Unpickling this calls ``open(path, "w")``: a file appears if the pickle ever runs."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_restricted_unpickler_reads_grab_layout(grab_root):
    d = load_grab_npz(grab_root / "grab/s1/mug_lift_1.npz")
    assert d["body"]["params"]["body_pose"].shape == (300, 63) and d["body"]["params"]["body_pose"].dtype == np.float32
    assert d["object"]["object_mesh"] == "tools/object_meshes/contact_meshes/mug.ply"
    assert str(d["gender"]) == "male" and int(d["n_comps"]) == 24
    assert d["contact"]["object"].dtype == np.int32


def test_pickle_that_runs_code_is_refused_and_never_runs(tmp_path, smplx_model_dir):
    marker = tmp_path / "pwned"
    d = grab_sequence_dict(tmp_path, smplx_model_dir, num_frames=20, grasp_start=5, lift_start=6)
    d["body"]["params"]["transl"] = _Payload(marker)
    path = tmp_path / "grab/s1/evil_lift_1.npz"
    path.parent.mkdir(parents=True)
    np.savez(path, **d)
    with pytest.raises(SourceFileError) as info:
        load_grab_npz(path)
    assert (
        str(path) in str(info.value)
        and "key 'body'" in str(info.value)
        and "refusing to load global io.open" in str(info.value)
    )
    with pytest.raises(SourceFileError):
        read_grab(path, tmp_path)
    assert not marker.exists()
    # Control: the payload is real — numpy's own loader with pickles allowed would run it.
    np.load(path, allow_pickle=True)["body"].item()
    assert marker.exists()


class _ObjectArrayFromBytes:
    """Unpickles to ``ndarray((), dtype=object, buffer=...)``: an object array whose "pointers"
    are bytes from the file (reading it would crash the process)."""

    def __reduce__(self):
        return (np.ndarray, ((), np.dtype("O"), b"\x41" * 8))


def test_direct_ndarray_call_with_object_buffer_is_refused(tmp_path):
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "|O", "fortran_order": False, "shape": ()})
    buf.write(pickle.dumps(_ObjectArrayFromBytes(), protocol=4))
    path = tmp_path / "crafted.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("gender.npy", buf.getvalue())
    with pytest.raises(SourceFileError, match="refusing to call numpy.ndarray directly") as info:
        load_grab_npz(path)
    assert str(path) in str(info.value) and "key 'gender'" in str(info.value)


def _smplx_grab(model_dir, root, path, frames):
    d = load_grab_npz(path)
    p = d["body"]["params"]
    gender = str(d["gender"])
    v_template = trimesh.load(root / d["body"]["vtemp"], process=False).vertices
    model = smplx.create(
        model_dir, "smplx", gender=gender, ext="npz", num_pca_comps=24, batch_size=len(frames),
        v_template=torch.tensor(v_template, dtype=torch.float32), num_betas=10, num_expression_coeffs=10,
    )  # fmt: skip
    keys = (
        "transl",
        "global_orient",
        "body_pose",
        "jaw_pose",
        "leye_pose",
        "reye_pose",
        "left_hand_pose",
        "right_hand_pose",
        "expression",
    )
    with torch.no_grad():
        out = model(**{k: torch.from_numpy(p[k][frames]) for k in keys})
    return out.vertices[:, MARKER_IDS].numpy(), out.joints[:, :22].numpy(), d


def test_grasp_poses_match_smplx(grab_root, grab_cache, smplx_model_dir):
    out, summary = grab_cache
    assert summary.ok == 3 and not summary.broken
    cache = GraspPoseCache.open(out / "grasp_pose")
    rows = [i for i, g in enumerate(cache.grasps) if g["sequence"] == "s1/mug_lift_1"]
    frames = np.array([cache.grasps[i]["frame"] for i in rows])
    # Grasp frames: right hand in contact (from 240) and the object lifted > 5 mm (6 mm at frame 255), every 4th.
    assert frames.tolist() == list(range(255, 300, 4))
    markers, joints, d = _smplx_grab(smplx_model_dir, grab_root, grab_root / "grab/s1/mug_lift_1.npz", frames)
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    # Marker contact = GRAB body contact at the marker vertices.
    np.testing.assert_array_equal(cache.marker_contact[rows], d["contact"]["body"][frames][:, MARKER_IDS] > 0)
    assert cache.marker_contact[rows].any()
    # Object pose: GRAB's row-vector convention v @ R(go) + t equals the stored R @ v + t.
    mesh = trimesh.load(grab_root / d["object"]["object_mesh"], process=False)
    go, tr = d["object"]["params"]["global_orient"], d["object"]["params"]["transl"]
    for i, f in zip(rows, frames):
        row_convention = mesh.vertices @ Rotation.from_rotvec(go[f]).as_matrix() + tr[f]
        np.testing.assert_allclose(
            mesh.vertices @ cache.object_rotation[i].T + cache.object_transl[i], row_convention, atol=1e-5
        )
    # Object points: seeded surface samples; their contact = contact of the nearest mesh vertex.
    oid = cache.object_id[rows[0]]
    assert cache.objects[oid]["name"] == "mug" and cache.objects[oid]["split"] == "test"
    points, normals = sample_surface(mesh, 2048, seed=object_seed("mug"))
    np.testing.assert_array_equal(cache.object_points[oid], points)
    np.testing.assert_array_equal(cache.object_normals[oid], normals)
    nearest = np.argmin(((points[:, None] - mesh.vertices[None]) ** 2).sum(-1), axis=1)
    np.testing.assert_array_equal(cache.object_contact[rows], d["contact"]["object"][frames][:, nearest] > 0)
    assert (out / "objects" / "mug.ply").read_bytes() == (grab_root / d["object"]["object_mesh"]).read_bytes()
    # Objects keep their split; the box grasps of the test subject s9 end a test clip: "holdout".
    assert {(g["subject"], g["object"], g["split"]) for g in cache.grasps} == {
        ("s1", "mug", "test"),
        ("s2", "box", "train"),
        ("s9", "box", "holdout"),
    }
    assert {o["name"]: o["split"] for o in cache.objects} == {"mug": "test", "box": "train"}


def test_grasp_motion_clip_ends_at_the_grasp(grab_root, grab_cache, smplx_model_dir):
    out, _ = grab_cache
    cache = MotionCache.open(out / "grasp_motion")
    assert [s["name"] for s in cache.sequences] == ["s1/mug_lift_1", "s2/box_lift_1", "s9/box_lift_1"]
    s1, _, s9 = cache.sequences
    assert s1["length"] == 61 and s1["grasp_frame"] == 60 and s1["source_grasp_frame"] == 255 and s1["object"] == "mug"
    assert s1["split"] == "train" and s9["split"] == "test" and s9["gender"] == "male"
    frames = np.arange(15, 256, 4)  # 2 s at 30 fps ending at the first grasp frame
    markers, joints, d = _smplx_grab(smplx_model_dir, grab_root, grab_root / "grab/s1/mug_lift_1.npz", frames)
    rows = slice(s1["start"], s1["start"] + 61)
    np.testing.assert_allclose(cache.markers[rows], markers, atol=1e-5, rtol=0)
    np.testing.assert_allclose(cache.joints[rows], joints, atol=1e-5, rtol=0)
    go = d["object"]["params"]["global_orient"][frames]
    np.testing.assert_allclose(
        cache.object_rotation[rows], Rotation.from_rotvec(go).as_matrix().transpose(0, 2, 1), atol=1e-6
    )
    np.testing.assert_allclose(cache.object_transl[rows], d["object"]["params"]["transl"][frames], atol=1e-7)
    assert cache.foot_contact.dtype == bool


def test_datamodules_read_the_grab_caches(grab_cache):
    out, _ = grab_cache
    pose = GraspPoseDataModule(str(out), batch_size=4)
    pose.setup()
    batch = next(iter(pose.train_dataloader()))
    assert batch["markers"].shape == (4, 143, 3) and batch["object_points"].shape == (4, 2048, 3)
    assert {pose.datasets["train"].cache.grasps[i]["subject"] for i in pose.datasets["train"].index} == {
        "s2"
    }  # no holdout grasp
    motion = GraspMotionDataModule(str(out), batch_size=2, test_splits=("test",))
    motion.setup()
    batch = next(iter(motion.train_dataloader()))  # one train clip: the other one is carved out for val
    assert batch["joints"].shape == (1, 61, 22, 3) and batch["object_points"].shape == (1, 2048, 3)
    assert motion.object_names == ["box", "mug"]


def _broken(d, case, root):
    if case == "missing key":
        del d["body"]["params"]["body_pose"]
    elif case == "wrong shape":
        d["body"]["params"]["right_hand_pose"] = d["body"]["params"]["right_hand_pose"][:, :12]
    elif case == "nan":
        d["object"]["params"]["transl"][5, 1] = np.nan
    elif case == "gender":
        d["gender"] = "unknown"
    elif case == "mesh":
        d["object"]["object_mesh"] = "tools/object_meshes/contact_meshes/ghost.ply"
    elif case == "subject mesh":
        d["body"]["vtemp"] = "tools/subject_meshes/male/s7.ply"
    elif case == "subject vertices":
        mesh = trimesh.load(root / d["body"]["vtemp"], process=False)
        d["body"]["vtemp"] = "tools/subject_meshes/male/small.ply"
        trimesh.Trimesh(mesh.vertices[:5000], mesh.faces[:100], process=False).export(root / d["body"]["vtemp"])
    elif case == "pickle":
        d["contact"]["object"] = _Payload(root / "pwned")


@pytest.mark.parametrize(
    "case,message",
    [
        ("missing key", "key 'body.params.body_pose': missing"),
        ("wrong shape", r"key 'body.params.right_hand_pose': expected shape \(300, 24\), got \(300, 12\)"),
        ("nan", "key 'object.params.transl': contains NaN or inf"),
        ("gender", "key 'gender': unknown gender 'unknown'"),
        ("mesh", "key 'object.object_mesh': mesh .*ghost.ply is missing"),
        ("subject mesh", "key 'body.vtemp': mesh .*s7.ply is missing"),
        ("subject vertices", "key 'body.vtemp': subject mesh has 5000 vertices, contact.body has 10475"),
        ("pickle", "key 'contact': refused"),
    ],
)
def test_broken_grab_file_is_reported(tmp_path, smplx_model_dir, case, message):
    src = tmp_path / "grab_root"
    write_grab_sequence(src, smplx_model_dir, "s1", "mug")
    d = grab_sequence_dict(src, smplx_model_dir, "s2", obj="box")
    _broken(d, case, src)
    bad = src / "grab/s2/box_lift_1.npz"
    bad.parent.mkdir(parents=True)
    np.savez(bad, **d)
    with pytest.raises(SourceFileError, match=message):
        read_grab(bad, src)
    summary = preprocess_grab(src, smplx_model_dir, tmp_path / "out", progress=False, log=lambda s: None)
    assert list(summary.broken) == ["grab/s2/box_lift_1.npz"] and str(bad) in summary.broken["grab/s2/box_lift_1.npz"]
    assert summary.usable and summary.rows["grasp_pose"] == 12
    assert "grab/s2/box_lift_1.npz" in GraspPoseCache.open(tmp_path / "out" / "grasp_pose").manifest["extra"]["skipped"]
    assert not (src / "pwned").exists()


def test_interrupt_between_the_two_caches_resumes_identically(
    grab_root, grab_cache, smplx_model_dir, tmp_path, monkeypatch
):
    full = grab_cache[0]
    original = GraspPoseCacheWriter.commit
    calls = {"n": 0}

    def flaky(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:  # the second file is in grasp_motion but not yet in grasp_pose
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(GraspPoseCacheWriter, "commit", flaky)
    with pytest.raises(KeyboardInterrupt):
        preprocess_grab(grab_root, smplx_model_dir, tmp_path, progress=False, log=lambda s: None)
    monkeypatch.setattr(GraspPoseCacheWriter, "commit", original)
    summary = preprocess_grab(grab_root, smplx_model_dir, tmp_path, progress=False, log=lambda s: None)
    assert summary.ok == 3
    for kind in ("grasp_motion", "grasp_pose"):
        for f in sorted((full / kind).glob("*.npy")):
            assert f.read_bytes() == (tmp_path / kind / f.name).read_bytes(), f"{kind}/{f.name}"
        for f in sorted((full / kind).glob("*s.json")):
            assert f.read_bytes() == (tmp_path / kind / f.name).read_bytes(), f"{kind}/{f.name}"


def test_no_grasp_is_skipped_and_early_grasp_gives_no_clip(tmp_path, smplx_model_dir, capsys):

    src = tmp_path / "g"
    write_grab_sequence(
        src, smplx_model_dir, "s1", "mug", intent="pass", num_frames=60, grasp_start=20, lift_start=60
    )  # never lifted
    write_grab_sequence(
        src, smplx_model_dir, "s2", "box", intent="lift", num_frames=120, grasp_start=30, lift_start=30
    )  # grasp at 0.3 s
    rc = run_preprocess("grab", src, smplx_model_dir, tmp_path / "out", "--workers", "1", "--no-progress")
    out = capsys.readouterr().out
    assert rc == 0
    assert "skipped: grab/s1/mug_pass_1.npz: no frame where the right hand holds the lifted object" in out
    assert "too early for a 2 s clip" in out
    pose = GraspPoseCache.open(tmp_path / "out" / "grasp_pose")
    assert {g["sequence"] for g in pose.grasps} == {"s2/box_lift_1"} and pose.num_grasps == len(range(35, 120, 4))
    assert not (tmp_path / "out" / "grasp_motion" / "manifest.json").exists()  # no clip at all: not finished


def test_motion_splits_by_subject_and_carve_val_from_train_without_val_subjects(
    grab_root, grab_cache, smplx_model_dir, tmp_path, caplog
):
    out, _ = grab_cache
    sequences = MotionCache.open(out / "grasp_motion").sequences
    splits = {s["subject"]: s["split"] for s in sequences}
    assert splits == {"s1": "train", "s2": "train", "s9": "test"}  # the default val subject s8 is not in this root
    motion = GraspMotionDataModule(str(out), batch_size=2)
    with caplog.at_level("WARNING", logger="graspgen.data.datamodules"):
        motion.setup()
    assert "never on test" in caplog.text and motion.val_carved_from_train
    # Validation is one of the two train clips, never the test clip; training keeps the other.
    start = {s["start"]: s for s in sequences}
    val = {start[int(r)]["name"] for r in motion.datasets["val"].index}
    train = {start[int(r)]["name"] for r in motion.datasets["train"].index}
    assert len(val) == 1 and len(train) == 1 and (val | train) == {"s1/mug_lift_1", "s2/box_lift_1"}
    assert len(motion.datasets["test"]) == 1

    held_out = tmp_path / "with_val"
    preprocess_grab(grab_root, smplx_model_dir, held_out, val_subjects=("s2",), progress=False, log=lambda s: None)
    splits = {s["subject"]: s["split"] for s in MotionCache.open(held_out / "grasp_motion").sequences}
    assert splits == {"s1": "train", "s2": "val", "s9": "test"}
    motion = GraspMotionDataModule(str(held_out), batch_size=2)
    motion.setup()
    assert len(motion.datasets["train"]) == 1 and len(motion.datasets["val"]) == 1


def test_default_val_is_s8_without_test_objects_or_test_subjects(grab_root, smplx_model_dir, tmp_path, caplog):
    """Default GRAB splits: val = s8's clips of non-test objects; s8's clip of a test object trains;
    s9/s10 stay test; a train object's grasps by s9/s10 are "holdout", out of the VAE's train split."""
    from graspgen.data.grab import (
        GRAB_MOTION_TEST_SUBJECTS,
        GRAB_TEST_OBJECTS,
        grab_grasp_split,
        grab_subject_split,
    )

    src = tmp_path / "grab_s8"
    shutil.copytree(grab_root, src)
    write_grab_sequence(src, smplx_model_dir, "s8", "box", gender="male", seed=3)
    write_grab_sequence(src, smplx_model_dir, "s8", "mug", gender="male", seed=4)  # a test object
    out = tmp_path / "out"
    preprocess_grab(src, smplx_model_dir, out, progress=False, log=lambda s: None)
    clips = {s["name"]: s["split"] for s in MotionCache.open(out / "grasp_motion").sequences}
    assert clips == {
        "s1/mug_lift_1": "train",
        "s2/box_lift_1": "train",
        "s8/box_lift_1": "val",
        "s8/mug_lift_1": "train",
        "s9/box_lift_1": "test",
    }
    val = [s for s in MotionCache.open(out / "grasp_motion").sequences if s["split"] == "val"]
    assert val and all(
        s["subject"] not in GRAB_MOTION_TEST_SUBJECTS and s["object"] not in GRAB_TEST_OBJECTS for s in val
    )
    assert json.loads((out / "grasp_motion" / "manifest.json").read_text())["extra"]["val_subjects"] == ["s8"]
    pose = GraspPoseCache.open(out / "grasp_pose")
    split_of = {(g["subject"], g["object"]): g["split"] for g in pose.grasps}
    assert split_of == {
        ("s1", "mug"): "test",
        ("s2", "box"): "train",
        ("s8", "box"): "train",
        ("s8", "mug"): "test",
        ("s9", "box"): "holdout",
    }
    # The grasp-pose VAE never trains on the end grasp of a test clip; every grasp keeps its sequence.
    test_clips = {n for n, sp in clips.items() if sp == "test"}
    dm = GraspPoseDataModule(str(out), batch_size=4, sample_order_length=0)
    with caplog.at_level("WARNING", logger="graspgen.data.datamodules"):
        dm.setup()
    for name in ("train", "val"):
        assert not {pose.grasps[i]["sequence"] for i in dm.datasets[name].index} & test_clips
    motion = GraspMotionDataModule(str(out), batch_size=2)
    motion.setup()
    assert len(motion.datasets["val"]) == 1 and not motion.val_carved_from_train
    # The split functions themselves.
    assert grab_subject_split("s8") == "val" and grab_subject_split("s8", object_name="wineglass") == "train"
    assert (
        grab_subject_split("s10", object_name="apple") == "test"
        and grab_subject_split("s3", object_name="apple") == "train"
    )
    assert (
        grab_grasp_split("apple", "s10") == "holdout"  # a val object's grasp by a test subject chose no checkpoint
        and grab_grasp_split("apple", "s8") == "val"
        and grab_grasp_split("mug", "s9") == "test"
        and grab_grasp_split("cup", "s10") == "holdout"
    )
    assert grab_grasp_split("cup", "s8") == "train"


def test_cli_val_subjects_default_and_none():
    import argparse

    from graspgen.cli.preprocess import add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    base = ["grab", "--src", "x", "--out", "y"]
    assert parser.parse_args(base).val_subjects == ["s8"]
    assert parser.parse_args([*base, "--val-subjects"]).val_subjects == []
    args = parser.parse_args(["amass", "--src", "x", "--out", "y"])
    assert args.amass_preset == "paper" and args.include_grab is False
    args = parser.parse_args(["amass", "--src", "x", "--out", "y", "--amass-preset", "all", "--include-grab"])
    assert args.amass_preset == "all" and args.include_grab is True


# ----------------------------------------------------------------------------------------------
# Files written by old numpy (the published GRAB files): protocol 2 / int dtype flags / numpy.core


def _member_ops(path, key):
    """The opcodes of member ``key``'s pickle: ``[(name, arg)]``."""
    with zipfile.ZipFile(path) as z, z.open(f"{key}.npy") as f:
        fp = io.BufferedReader(f)
        np.lib.format.read_magic(fp)
        np.lib.format.read_array_header_1_0(fp)
        return [(op.name, arg) for op, arg, _ in pickletools.genops(fp.read())]


def _same(a, b):
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    return type(a) is type(b) and a == b


def test_files_written_by_old_numpy_read_and_preprocess_like_todays(tmp_path, smplx_model_dir):
    src = tmp_path / "GRAB"
    modern = write_grab_sequence(src, smplx_model_dir, "s1", "mug", seed=0)  # grab/s1/mug_lift_1.npz
    p2 = write_grab_sequence_legacy(
        src, smplx_model_dir, "s1", "mug", seed=0, protocol=2, name="mug_lift_2.npz"
    )  # numpy < 1.17
    p3 = write_grab_sequence_legacy(
        src, smplx_model_dir, "s1", "mug", seed=0, protocol=3, name="mug_lift_3.npz"
    )  # numpy 1.17–1.18
    # The fixtures really are in the legacy forms: numpy.core names, int dtype flags,
    # _codecs.encode bytes (protocol 2 only).
    for path, proto in ((p2, 2), (p3, 3)):
        ops = _member_ops(path, "body")
        assert ops[0] == ("PROTO", proto) and ("GLOBAL", "numpy.core.multiarray _reconstruct") in ops
        i = ops.index(("GLOBAL", "numpy dtype"))
        assert [op for op in ops[i : i + 7] if op[0] == "BININT1"] == [("BININT1", 0), ("BININT1", 1)]
        assert (("GLOBAL", "_codecs encode") in ops) == (proto == 2)
        assert ("NEWTRUE", None) not in ops[i : i + 7] and ("NEWFALSE", None) not in ops[i : i + 7]
    today = load_grab_npz(modern)
    for path in (p2, p3):
        assert _same(load_grab_npz(path), today), path
    summary = preprocess_grab(
        src, smplx_model_dir, tmp_path / "out", progress=False, log=lambda s: None, fit_regressor=False
    )
    assert summary.ok == 3 and not summary.broken
    pose = GraspPoseCache.open(tmp_path / "out" / "grasp_pose")
    rows = {
        n: [i for i, g in enumerate(pose.grasps) if g["sequence"] == n]
        for n in ("s1/mug_lift_1", "s1/mug_lift_2", "s1/mug_lift_3")
    }
    assert len(rows["s1/mug_lift_1"]) == 12
    motion = MotionCache.open(tmp_path / "out" / "grasp_motion")
    clips = {s["name"]: slice(s["start"], s["start"] + s["length"]) for s in motion.sequences}
    for legacy in ("s1/mug_lift_2", "s1/mug_lift_3"):
        for name in ("markers", "joints", "marker_contact", "object_contact", "object_rotation", "object_transl"):
            np.testing.assert_array_equal(
                getattr(pose, name)[rows[legacy]],
                getattr(pose, name)[rows["s1/mug_lift_1"]],
                err_msg=f"{legacy} {name}",
            )
        for name in ("markers", "joints", "object_rotation", "object_transl"):
            np.testing.assert_array_equal(
                getattr(motion, name)[clips[legacy]],
                getattr(motion, name)[clips["s1/mug_lift_1"]],
                err_msg=f"{legacy} {name}",
            )


class _Reduce:
    """Pickles as ``func(*args)``."""

    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return (self.func, self.args)


@pytest.mark.parametrize(
    "payload,message",
    [
        (_Reduce(codecs.encode, "abc", "utf-8"), "only \\(str, 'latin1'\\) is accepted"),
        (_Reduce(codecs.encode, "abc", "rot13"), "only \\(str, 'latin1'\\) is accepted"),
        (_Reduce(codecs.encode, b"abc", "latin1"), "only \\(str, 'latin1'\\) is accepted"),
        (_Reduce(codecs.encode, "abc", "latin1", "strict"), "only \\(str, 'latin1'\\) is accepted"),
        (_Reduce(codecs.encode, "\u20ac", "latin1"), "non-latin-1 string"),
        (_Reduce(codecs.decode, b"abc", "latin1"), "refusing to load global _codecs.decode"),
        (_Reduce(bytes, 10**9), "refusing builtins.bytes with arguments"),
        (_Reduce(np.dtype, "f4", 2, 1), "refusing dtype flag 2"),
        (_Reduce(np.dtype, "f4", 0.0, 1), "refusing dtype flag 0.0"),
        (_Reduce(np.dtype, "f4", 0, 1, 0), "refusing dtype arguments"),
        (_Payload("/nonexistent/pwned"), "refusing to load global io.open"),
    ],
)
@pytest.mark.parametrize("protocol", [2, 4])
def test_legacy_forms_are_accepted_only_with_their_exact_arguments(tmp_path, payload, message, protocol):
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "|O", "fortran_order": False, "shape": ()})
    buf.write(pickle.dumps(np.array({"x": payload}, dtype=object), protocol=protocol))
    path = tmp_path / "crafted.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("body.npy", buf.getvalue())
    with pytest.raises(SourceFileError, match=message) as info:
        load_grab_npz(path)
    assert str(path) in str(info.value) and "key 'body'" in str(info.value) and "refused" in str(info.value)


def test_src_grab_folder_verts_files_and_two_workers(grab_root, grab_cache, smplx_model_dir, tmp_path, capsys):
    """``--src GRAB/grab`` gives the cache of ``--src GRAB``; save_grab_vertices.py's files are
    skipped as not sequences; two worker processes give the same bytes as one."""

    src = tmp_path / "GRAB"
    shutil.copytree(grab_root, src)
    for part in ("body", "object"):  # as GRAB's save_grab_vertices.py writes them, beside the sequences
        np.savez_compressed(src / f"grab/s1/mug_lift_1_verts_{part}.npz", verts=np.zeros((3, 10, 3), dtype=np.float32))
    out = tmp_path / "out"
    rc = run_preprocess("grab", src / "grab", smplx_model_dir, out, "--workers", "2", "--no-progress")
    text = capsys.readouterr().out
    assert rc == 0 and "5 source files: 3 used, 2 skipped, 0 broken" in text
    assert "skipped: grab/s1/mug_lift_1_verts_body.npz: not a sequence" in text
    full = grab_cache[0]
    for kind in ("grasp_motion", "grasp_pose"):
        for f in sorted((full / kind).glob("*.npy")) + sorted((full / kind).glob("*s.json")):
            assert f.read_bytes() == (out / kind / f.name).read_bytes(), f"{kind}/{f.name}"
        assert (
            json.loads((out / kind / "manifest.json").read_text())["sources"]
            == json.loads((full / kind / "manifest.json").read_text())["sources"]
        )
    assert (out / "objects" / "mug.ply").read_bytes() == (full / "objects" / "mug.ply").read_bytes()
