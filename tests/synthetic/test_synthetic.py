"""The built-in synthetic data: objects, motions, grasps, approaches, the builder and its caches."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from graspgen.body import body_forward
from graspgen.body.procedural import ProceduralBody
from graspgen.data.cache import GraspPoseCache, MotionCache
from graspgen.geometry.interpolation import linear_interpolation
from graspgen.geometry.mesh import signed_distance
from graspgen.synthetic import (
    OBJECT_KINDS,
    build_objects,
    build_synthetic,
    make_object,
    marching_tetrahedra,
)
from graspgen.synthetic.approach import (
    CLIP_FRAMES,
    GraspPose,
    approach_motion,
    render_grasp_pose,
)
from graspgen.synthetic.builder import TEST_OBJECTS, VAL_OBJECTS
from graspgen.synthetic.grasps import (
    MARKER_CONTACT_THRESHOLD,
    MAX_PENETRATION,
    finger_marker_groups,
)
from graspgen.synthetic.motions import MOTION_KINDS, generate_motion

FOOT_MARKERS = ("LHEL", "LTOE", "RHEL", "RTOE")


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody()


# ---------------------------------------------------------------------------------------------
# objects


def test_marching_tetrahedra_sphere_is_closed_and_accurate():
    r = 0.05

    def sdf(p):
        return p.norm(dim=-1) - r

    mesh = marching_tetrahedra(sdf, [-0.06] * 3, [0.06] * 3, 0.004)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * r**3, rel=0.03)
    assert np.abs(np.linalg.norm(mesh.vertices, axis=1) - r).max() < 0.002


def test_objects_are_watertight_real_sized_and_match_their_sdf():
    rng = np.random.default_rng(0)
    for kind in OBJECT_KINDS:
        obj = make_object(kind, f"{kind}_t", rng)
        mesh = obj.mesh()
        assert mesh.is_watertight and mesh.is_winding_consistent, kind
        assert len(mesh.split(only_watertight=False)) == 1, kind
        assert 0.02 < mesh.extents.max() < 0.26 and mesh.volume > 5e-5, kind
        assert abs(mesh.bounds[0, 2]) < 0.003, kind  # rests on z = 0
        # The analytic SDF and the mesh agree near the surface (exact trimesh reference); the
        # 2.5–3 mm voxels cut sharp edges by up to ~3 mm.
        pts = mesh.sample(40) + np.random.default_rng(1).normal(0, 0.002, (40, 3))
        exact = signed_distance(mesh, pts)
        analytic = obj.sdf(torch.from_numpy(pts)).numpy()
        assert np.median(np.abs(exact - analytic)) < 0.001, kind
        assert np.abs(exact - analytic).max() < 0.004, kind
    with pytest.raises(KeyError, match="unknown object kind"):
        make_object("teapot", "x", rng)


def test_object_has_its_features():
    rng = np.random.default_rng(2)
    mug = make_object("mug", "mug", rng)
    # A hollow mug: the centre near the top is outside (air), the wall inside; the handle is solid.
    r, h = mug.params["radius"], mug.params["height"]
    probe = torch.tensor(
        [[0.0, 0.0, 0.8 * h], [r - 0.0035, 0.0, 0.5 * h], [r + 0.012 + 0.3 * h, 0.0, 0.5 * h]], dtype=torch.float64
    )
    d = mug.sdf(probe)
    assert d[0] > 0 and d[1] < 0 and d[2] < 0
    glass = make_object("wineglass", "g", rng)
    assert float(glass.sdf(torch.tensor([[0.0, 0.0, 0.3 * glass.params["height"]]], dtype=torch.float64))) < 0  # stem


# ---------------------------------------------------------------------------------------------
# motions


@pytest.mark.parametrize("kind", MOTION_KINDS)
def test_motions_keep_planted_feet_still_and_respect_limits(body, kind):
    rng = np.random.default_rng(11)
    ms = body.marker_set
    idx = [ms.index(n) for n in FOOT_MARKERS]
    for _ in range(2):
        m = generate_motion(body, kind, rng, rng.normal(0, 1, 4))
        t = len(m.joints)
        assert t >= 90 and m.markers.shape == (t, 143, 3)
        feet = m.markers[:, idx].reshape(t, 2, 2, 3)
        still = m.planted[1:] & m.planted[:-1]
        step = np.linalg.norm(np.diff(feet, axis=0), axis=-1).max(-1)
        assert step[still].max(initial=0) < 1e-4  # < 0.1 mm per frame while planted
        assert bool(body.within_limits(torch.from_numpy(m.angles).float(), tol=1e-3).all())
        assert m.markers[..., 2].min() > 0.0  # nothing below the floor
        assert np.isfinite(m.markers).all()
        if kind == "walk":
            assert (~m.planted).any()
            assert np.linalg.norm(m.joints[-1, 0, :2] - m.joints[0, 0, :2]) > 0.5
        if kind == "squat":
            assert m.joints[:, 0, 2].min() < m.joints[0, 0, 2] - 0.15


# ---------------------------------------------------------------------------------------------
# the tiny build (session fixture)


def _sequence_rows(cache: MotionCache, name: str) -> slice:
    seq = next(s for s in cache.sequences if s["name"] == name)
    return slice(seq["start"], seq["start"] + seq["length"])


def test_tiny_build_has_every_cache_and_split(synthetic_cache_dir):
    root = Path(synthetic_cache_dir)
    for sub in ("motion", "grasp_motion", "grasp_pose"):
        manifest = json.loads((root / sub / "manifest.json").read_text())
        assert manifest["source"] == "synthetic" and manifest["marker_set"] == "f15_p22"
    motion = MotionCache.open(root / "motion")
    assert {s["split"] for s in motion.sequences} == {"train", "val", "test"}
    assert {s["subject"] for s in motion.sequences if s["split"] == "test"} <= {"synth_s9", "synth_s10"}
    assert {s["kind"] for s in motion.sequences} == set(MOTION_KINDS)
    gp = GraspPoseCache.open(root / "grasp_pose")
    for o in gp.objects:
        kind = o["name"].rsplit("_", 1)[0]
        assert o["split"] == ("test" if kind in TEST_OBJECTS else "val" if kind in VAL_OBJECTS else "train")
        mesh = trimesh.load(root / "grasp_pose" / o["mesh"], force="mesh", process=False)
        assert mesh.is_watertight
    assert len(gp.grasps) >= 5
    extra = json.loads((root / "grasp_pose" / "manifest.json").read_text())["extra"]
    assert 0 < extra["acceptance_rate"] <= 1 and extra["accepted"] == len(gp.grasps)


def test_val_has_no_test_object_and_test_subject_grasps_are_held_out(synthetic_cache_dir):
    """Approaches: synth_s8 is val except its approaches to test objects (train); grasp poses: a
    train or val object's grasp by synth_s9/synth_s10 ends a test approach, so it is "holdout"."""
    from graspgen.synthetic.builder import approach_split, grasp_split

    assert (
        approach_split(8, "mug") == "train"
        and approach_split(8, "camera") == "val"
        and approach_split(9, "mug") == "test"
    )
    assert approach_split(3, "wineglass") == "train" and approach_split(10, "camera") == "test"
    train_kind = next(k for k in OBJECT_KINDS if k not in TEST_OBJECTS and k not in VAL_OBJECTS)
    assert (
        grasp_split(9, train_kind) == grasp_split(10, train_kind) == "holdout" and grasp_split(8, train_kind) == "train"
    )
    # a val object's grasp by a test subject would choose the VAE's checkpoint on a test clip's end grasp
    assert (
        grasp_split(9, "mug") == "test" and grasp_split(10, "camera") == "holdout" and grasp_split(8, "camera") == "val"
    )
    root = Path(synthetic_cache_dir)
    kind_of = {o["name"]: o["kind"] for o in GraspPoseCache.open(root / "grasp_pose").objects}
    for s in MotionCache.open(root / "grasp_motion").sequences:
        assert s["split"] == approach_split(int(s["subject"][len("synth_s") :]), kind_of[s["object"]]), s["name"]
        if s["split"] == "val":
            assert s["subject"] == "synth_s8" and kind_of[s["object"]] not in TEST_OBJECTS
    gp = GraspPoseCache.open(root / "grasp_pose")
    for g in gp.grasps:
        assert g["split"] == grasp_split(int(g["subject"][len("synth_s") :]), kind_of[g["object"]]), g["sequence"]
        assert g["sequence"]  # kept per grasp, so the leak can be checked
        if g["subject"] in ("synth_s9", "synth_s10"):
            assert g["split"] in ("test", "holdout")  # neither trains nor chooses the VAE
    assert {o["split"] for o in gp.objects} <= {"train", "val", "test"}  # objects keep their split


def test_accepted_grasps_have_consistent_contacts(synthetic_cache_dir, body):
    root = Path(synthetic_cache_dir)
    gp = GraspPoseCache.open(root / "grasp_pose")
    objects = {o.name: o for o in build_objects(0, 1)}  # the same objects the tiny build made
    names = [o["name"] for o in gp.objects]
    fingers = finger_marker_groups(body)
    right = body.marker_set.right_hand.numpy()
    for g in range(len(gp.grasps)):
        oid = int(gp.object_id[g])
        r, t = np.asarray(gp.object_rotation[g], np.float64), np.asarray(gp.object_transl[g], np.float64)
        markers = np.asarray(gp.markers[g], np.float64)
        local = (markers - t) @ r
        d = objects[names[oid]].sdf(torch.from_numpy(local)).numpy()
        contact = np.asarray(gp.marker_contact[g])
        np.testing.assert_array_equal(contact, np.abs(d) < MARKER_CONTACT_THRESHOLD)
        assert d.min() > -MAX_PENETRATION  # no marker deeper than 5 mm
        assert contact[fingers["thumb"]].any()
        assert sum(contact[fingers[f]].any() for f in ("index", "middle", "ring", "pinky")) >= 2
        # Object contact points lie next to the hand.
        oc = np.asarray(gp.object_contact[g])
        assert oc.any()
        pts = np.asarray(gp.object_points[oid], np.float64)[oc] @ r.T + t
        nearest = np.linalg.norm(pts[:, None] - markers[right][None], axis=-1).min(1)
        assert nearest.max() < 0.04
    # Feet flat on the floor, the object on a table 0.6–1.2 m high.
    ms = body.marker_set
    feet = np.asarray(gp.markers)[:, [ms.index(n) for n in FOOT_MARKERS]].reshape(-1, 2, 2, 3)
    rest = body.forward_angles(torch.zeros(1, 52, 3)).markers[0, [ms.index("LHEL"), ms.index("LTOE")], 2].numpy()
    # Toe marker above heel marker by the rest-pose offset (±4 mm for body shape): flat feet.
    assert np.abs((feet[..., 1, 2] - feet[..., 0, 2]) - (rest[1] - rest[0])).max() < 0.004
    assert np.abs(feet[:, 0, :, 2] - feet[:, 1, :, 2]).max() < 1e-4  # both feet at the same height
    assert 0.015 < feet[..., 2].min() and feet[..., 2].max() < 0.07
    heights = np.asarray(gp.object_transl)[:, 2]
    assert heights.min() >= 0.6 and heights.max() <= 1.2
    # Against the saved mesh (exact, trimesh) for the first grasps' right-hand markers: labels
    # agree except within the mesh's discretisation band around the threshold.
    for g in range(min(2, len(gp.grasps))):
        oid = int(gp.object_id[g])
        r, t = np.asarray(gp.object_rotation[g], np.float64), np.asarray(gp.object_transl[g], np.float64)
        mesh = trimesh.load(root / "grasp_pose" / gp.objects[oid]["mesh"], force="mesh", process=False)
        local = (np.asarray(gp.markers[g], np.float64)[right] - t) @ r
        exact = signed_distance(mesh, local)
        assert exact.min() > -MAX_PENETRATION - 0.0015
        label = np.asarray(gp.marker_contact[g])[right]
        clear = np.abs(np.abs(exact) - MARKER_CONTACT_THRESHOLD) > 0.002
        np.testing.assert_array_equal(label[clear], (np.abs(exact) < MARKER_CONTACT_THRESHOLD)[clear])


def test_approach_clips_end_exactly_at_their_grasp(synthetic_cache_dir):
    root = Path(synthetic_cache_dir)
    gm = MotionCache.open(root / "grasp_motion")
    gp = GraspPoseCache.open(root / "grasp_pose")
    by_name = {g["sequence"]: i for i, g in enumerate(gp.grasps)}
    assert len(gm.sequences) == len(gp.grasps)
    deviations = []
    for s in gm.sequences:
        assert s["length"] == CLIP_FRAMES and s["grasp_frame"] == CLIP_FRAMES - 1
        rows = _sequence_rows(gm, s["name"])
        joints = np.array(gm.joints[rows])
        markers = np.array(gm.markers[rows])
        g = by_name[s["name"]]
        np.testing.assert_array_equal(markers[-1], np.asarray(gp.markers[g]))
        np.testing.assert_array_equal(joints[-1], np.asarray(gp.joints[g]))
        obj = np.asarray(gm.object_transl[rows][0])
        assert 0.45 < np.linalg.norm(joints[0, 0, :2] - obj[:2]) < 1.6
        lin = linear_interpolation(torch.from_numpy(joints[:1]), torch.from_numpy(joints[-1:]), CLIP_FRAMES)[0].numpy()
        deviations.append(np.linalg.norm(joints - lin, axis=-1).mean())
    # The approaches are far from a linear interpolation of joint positions (measured ≈ 0.1 m).
    assert np.mean(deviations) > 0.05


def test_approach_motion_plants_feet_and_starts_facing_the_object(body):
    rng = np.random.default_rng(5)
    ms = body.marker_set
    idx = [ms.index(n) for n in FOOT_MARKERS]
    a = body.neutral_angles(1)[0].double().numpy()
    a[0, 2] = 0.4
    a[body.joint_index("right_shoulder")] = (0.0, 0.3, 1.2)
    ankles = np.array([[-0.2, 0.0, 0.08], [-0.05, 0.05, 0.08]])
    pelvis = np.array([-0.12, 0.0, 0.9])
    g = GraspPose(a, pelvis, ankles, np.array([0.4, 0.4]), np.zeros(4))
    obj = np.array([-0.35, 0.45])
    for _ in range(4):
        m, info = approach_motion(body, g, obj, rng)
        feet = m.markers[:, idx].reshape(CLIP_FRAMES, 2, 2, 3)
        still = m.planted[1:] & m.planted[:-1]
        assert still.sum() >= 20  # both feet planted on many frame pairs: the check below is not vacuous
        # A planted foot does not move: measured < 1e-6 m/frame (float32 rounding of ~1 m
        # coordinates); 1e-5 m/frame = 0.3 mm/s, far below the 75 mm/s skating threshold.
        assert np.linalg.norm(np.diff(feet, axis=0), axis=-1).max(-1)[still].max() < 1e-5
        np.testing.assert_array_equal(m.markers[-1], render_grasp_pose(body, g).markers[0])
        assert abs(info["facing_error_deg"]) <= 30
        assert 0.5 <= info["distance"] <= 1.5  # from the object (the stance here is 0.5 m from it)
        assert info["walk"] > 0.1
        # It starts at the start pose: standing there, both feet planted, facing the object ± 30°.
        pelvis0 = m.joints[0, 0]
        assert np.linalg.norm(pelvis0[:2] - obj) == pytest.approx(info["distance"], abs=1e-4)
        assert m.planted[0].all() and m.planted[:3].all()
        facing = body_forward(torch.from_numpy(m.joints[:1]))[0, :2].numpy()
        to_obj = (obj - pelvis0[:2]) / np.linalg.norm(obj - pelvis0[:2])
        angle = np.degrees(np.arctan2(facing[0] * to_obj[1] - facing[1] * to_obj[0], facing @ to_obj))
        assert abs(angle) <= 30.5 and angle == pytest.approx(-info["facing_error_deg"], abs=2.0)


def test_datamodules_read_the_synthetic_caches(synthetic_cache_dir):
    from graspgen.data.datamodules import (
        FramesDataModule,
        GraspMotionDataModule,
        GraspPoseDataModule,
        MotionClipsDataModule,
    )

    expected = {
        FramesDataModule: {"markers": (2, 143, 3), "joints": (2, 22, 3)},
        MotionClipsDataModule: {"joints": (2, 61, 22, 3), "tokens": (2, 61, 23, 3), "foot_contact": (2, 61, 4)},
        GraspPoseDataModule: {
            "markers": (2, 143, 3),
            "marker_contact": (2, 143),
            "object_points": (2, 2048, 3),
            "object_contact": (2, 2048),
        },
        GraspMotionDataModule: {"start_joints": (2, 22, 3), "end_markers": (2, 143, 3), "object_points": (2, 2048, 3)},
    }
    for cls, shapes in expected.items():
        dm = cls(cache_dir=synthetic_cache_dir, batch_size=2)
        dm.setup("fit")
        batch = next(iter(dm.train_dataloader()))
        for key, shape in shapes.items():
            assert tuple(batch[key].shape) == shape, (cls.__name__, key)
        assert len(dm.val_dataloader()) > 0


def test_same_seed_gives_identical_caches_and_resume_is_exact(synthetic_cache_dir, tmp_path, monkeypatch):
    import graspgen.synthetic.builder as builder

    ref = Path(synthetic_cache_dir)
    # An interrupted motion build (crash after 5 sequences) resumed to the end …
    calls = {"n": 0}
    real = builder.generate_motion

    def crashing(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 6:
            raise RuntimeError("simulated crash")
        return real(*args, **kwargs)

    monkeypatch.setattr(builder, "generate_motion", crashing)
    with pytest.raises(RuntimeError, match="simulated crash"):
        build_synthetic(tmp_path, size="tiny", seed=0, parts=("motions",), progress=False)
    assert (tmp_path / "motion" / "progress.json").is_file()
    monkeypatch.setattr(builder, "generate_motion", real)
    # … then a grasp build interrupted in the middle of writing its batch (some grasps appended,
    # not committed) …
    approaches = {"n": 0}
    real_approach = builder.approach_motion

    def crashing_approach(*args, **kwargs):
        approaches["n"] += 1
        if approaches["n"] == 3:
            raise RuntimeError("simulated crash in grasps")
        return real_approach(*args, **kwargs)

    monkeypatch.setattr(builder, "approach_motion", crashing_approach)
    with pytest.raises(RuntimeError, match="simulated crash in grasps"):
        build_synthetic(tmp_path, size="tiny", seed=0, progress=False)
    assert (tmp_path / "motion" / "manifest.json").is_file() and not (
        tmp_path / "grasp_pose" / "manifest.json"
    ).exists()
    monkeypatch.setattr(builder, "approach_motion", real_approach)
    # … resumed, crashing again after every batch is committed (statistics then come from the
    # commit notes) …
    real_finish = builder.GraspPoseCacheWriter.finish

    def crashing_finish(self, *args, **kwargs):
        raise RuntimeError("simulated crash in finish")

    monkeypatch.setattr(builder.GraspPoseCacheWriter, "finish", crashing_finish)
    with pytest.raises(RuntimeError, match="simulated crash in finish"):
        build_synthetic(tmp_path, size="tiny", seed=0, progress=False)
    monkeypatch.setattr(builder.GraspPoseCacheWriter, "finish", real_finish)
    # … and resumed to the end give byte-identical arrays and records.
    build_synthetic(tmp_path, size="tiny", seed=0, progress=False)
    for sub in ("motion", "grasp_motion", "grasp_pose"):
        for f in sorted((ref / sub).glob("*.npy")):
            assert f.read_bytes() == (tmp_path / sub / f.name).read_bytes(), f"{sub}/{f.name}"
        for f in sorted((ref / sub).glob("*.json")):
            if f.name != "manifest.json":
                assert f.read_text() == (tmp_path / sub / f.name).read_text(), f"{sub}/{f.name}"
    for f in sorted((ref / "objects").glob("*.ply")):
        assert f.read_bytes() == (tmp_path / "objects" / f.name).read_bytes()
    # The resumed build's statistics match the uninterrupted one's.
    for sub in ("grasp_pose", "motion"):
        a = json.loads((ref / sub / "manifest.json").read_text())["extra"]
        b = json.loads((tmp_path / sub / "manifest.json").read_text())["extra"]
        for key in ("attempts", "accepted", "per_kind_attempts_accepted", "mean_penetration_mm", "frames", "sequences"):
            assert a.get(key) == b.get(key), (sub, key)
    # A finished build is kept, not redone.
    stats = build_synthetic(tmp_path, size="tiny", seed=0, progress=False)
    assert stats["motions"] == {"skipped": "already built"} and stats["grasps"] == {"skipped": "already built"}
    assert stats["regressor"] == {"skipped": "already fitted"}


def test_build_fits_the_marker_to_joint_regressor(synthetic_cache_dir):
    """``<out>/motion/joint_regressor.npy`` is what ``regressor="<out>/motion"`` loads (the
    synth → fit → GraspPipeline path); it maps the cached markers of every cache to their joints."""
    from graspgen.data.regressor import JointRegressor
    from graspgen.pipeline import load_regressor

    root = Path(synthetic_cache_dir)
    reg = JointRegressor.load(root / "motion")
    assert reg.weights.shape == (22, 143) and reg.rows > 0
    np.testing.assert_allclose(reg.weights.sum(1), 1.0, atol=1e-5)
    info = json.loads((root / "motion" / "joint_regressor.json").read_text())
    assert info["errors"]["test_mpjpe"] < 0.005  # measured 0.7 mm on the held-out subjects
    module = load_regressor(str(root / "motion"))
    for sub, cache in (("grasp_pose", GraspPoseCache), ("grasp_motion", MotionCache)):
        c = cache.open(root / sub)
        markers = torch.tensor(np.asarray(c.markers[:50]), dtype=torch.float32)
        err = (module(markers) - torch.tensor(np.asarray(c.joints[:50]), dtype=torch.float32)).norm(dim=-1)
        assert err.mean() < 0.01, (sub, float(err.mean()))  # a wrong or random W is off by decimetres


def test_a_different_seed_differs(tmp_path):
    build_synthetic(tmp_path / "a", size="tiny", seed=1, parts=("motions",), progress=False)
    build_synthetic(tmp_path / "b", size="tiny", seed=2, parts=("motions",), progress=False)
    assert (tmp_path / "a/motion/markers.npy").read_bytes() != (tmp_path / "b/motion/markers.npy").read_bytes()


def test_cli_builds_a_part(tmp_path, capsys):
    from graspgen.cli.main import main

    assert main(["synth", "motions", "--out", str(tmp_path), "--size", "tiny", "--seed", "3", "--no-progress"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["motions"]["sequences"] == 12
    assert (tmp_path / "motion" / "manifest.json").is_file() and not (tmp_path / "grasp_pose").exists()
    with pytest.raises(ValueError, match="unknown size"):
        build_synthetic(tmp_path, size="huge")
