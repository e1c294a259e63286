"""The browser viewer (graspgen.viz.viewer): the scene it builds from a motion, its GUI driving the
scene, its server on 127.0.0.1, the recorded .html, dataset clips and ``graspgen view``.

Every motion here is built in the test from the procedural body's FK; servers bind port 0 (or a
free port) on 127.0.0.1 and are stopped by each test.
"""

from __future__ import annotations

import argparse
import base64
import os
import re
import socket
import time
import urllib.error
import urllib.request

import msgspec
import numpy as np
import pytest
import torch
import trimesh
import zstandard

from graspgen.body.joints import JOINT_PARENTS
from graspgen.body.procedural import ProceduralBody
from graspgen.geometry.support import BoxSupport
from graspgen.pipeline import GraspMotion
from graspgen.viz.shapes import contact_colour
from graspgen.viz.viewer import PARTS, MotionViewer, add_scene, clip_motion, show_frame, write_viewer_html
from graspgen.viz.viewer_scene import build_scene, matrix_to_wxyz, skeleton_segments

K, T = 2, 6
TABLE = BoxSupport((0.0, 0.6), size=(0.5, 0.4), height=0.7)


def _procedural_motion(k: int = K, t: int = T, seed: int = 0, body: bool = True) -> GraspMotion:
    """K motions of the procedural body (random angles within its limits, walking along +y),
    a 10 cm box on a table, contact rising from 0 (first marker) to 1 (last)."""
    pb = ProceduralBody()
    g = torch.Generator().manual_seed(seed)
    lo, hi = pb.angle_limits[..., 0], pb.angle_limits[..., 1]
    angles = lo + (hi - lo) * torch.rand(k, t, 52, 3, generator=g)
    transl = torch.zeros(k, t, 3)
    transl[..., 1] = torch.linspace(0.0, 0.3, t)
    betas = 0.5 * torch.randn(k, 4, generator=g)
    with torch.no_grad():
        out = pb.forward_angles(angles.reshape(-1, 52, 3), transl.reshape(-1, 3), betas.repeat_interleave(t, 0))
    markers, joints = out.markers.reshape(k, t, 143, 3), out.joints.reshape(k, t, 22, 3)
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    extra = {}
    if body:
        extra = {"body_model": "procedural", "body_params": {"angles": angles, "transl": transl, "betas": betas}}
    return GraspMotion(
        markers=markers, joints=joints, grasp_markers=markers[:, -1], grasp_joints=joints[:, -1],
        marker_contact=torch.linspace(0, 1, 143).expand(k, -1).clone(), object_contact=torch.zeros(k, 8),
        object_points=torch.zeros(8, 3), start_joints=joints[0, 0],
        object_vertices=torch.tensor(box.vertices + [0.0, 0.6, 0.75], dtype=torch.float32),
        object_faces=torch.from_numpy(np.asarray(box.faces)), support_vertices=TABLE.vertices,
        support_faces=TABLE.faces, metadata={"hand": "right"}, **extra,
    )  # fmt: skip


@pytest.fixture
def motion() -> GraspMotion:
    return _procedural_motion()


@pytest.fixture
def viewer(motion):
    v = MotionViewer(motion, port=0, verbose=False)
    yield v
    v.stop()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> set[str]:
    """IPv4 addresses with a socket listening on ``port`` (Linux ``/proc/net/tcp``)."""
    out = set()
    with open("/proc/net/tcp") as f:
        for line in f.readlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:  # 0A: LISTEN
                out.add(socket.inet_ntoa(bytes.fromhex(addr)[::-1]))
    return out


def _decode_recording(html: str) -> tuple[dict, list[bytes]]:
    """The recording embedded in a viewer .html: its msgpack payload and binary buffers (base64 →
    8-byte size + zstd stream → 8-byte msgpack length, msgpack, 8-byte aligned buffers)."""
    data = re.search(r'__VISER_EMBED_DATA__="([^"]+)"', html).group(1)
    raw = base64.b64decode(data)
    size = int.from_bytes(raw[:8], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[8:], max_output_size=size)
    assert len(inner) == size
    n = int.from_bytes(inner[:8], "little")
    payload = msgspec.msgpack.decode(inner[8 : 8 + n])
    buffers, at = [], 8 + n
    for length in payload["binaryBufferLengths"]:
        at += (8 - at % 8) % 8
        buffers.append(inner[at : at + length])
        at += length
    return payload, buffers


def _array(placeholder: dict, buffers: list[bytes]) -> np.ndarray:
    return np.frombuffer(buffers[placeholder["__binary_index"]], dtype=np.dtype(placeholder["dtype"]))


# ---- scene content -----------------------------------------------------------------------------


def test_matrix_to_wxyz_matches_viser_and_round_trips():
    import viser.transforms as vtf

    from graspgen.geometry.rotations import axis_angle_to_matrix

    g = torch.Generator().manual_seed(1)
    aa = torch.randn(200, 3, generator=g) * torch.tensor([3.0])
    aa[:4] = torch.tensor([[np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi], [0, 0, 0]])  # every pivot
    r = axis_angle_to_matrix(aa.double()).numpy()
    q = matrix_to_wxyz(r)
    ref = np.stack([vtf.SO3.from_matrix(m).wxyz for m in r])
    ref = np.where(ref[:, :1] < 0, -ref, ref)
    np.testing.assert_allclose(np.abs(np.sum(q * ref, 1)), 1.0, atol=1e-9)  # same rotation (±q)
    np.testing.assert_allclose(np.stack([vtf.SO3(x).as_matrix() for x in q]), r, atol=1e-9)
    assert (q[:, 0] >= 0).all()


def test_rigid_skin_is_the_fk_capsule_skin_at_every_frame(motion):
    """The skin posed by bones (what the skinned mesh draws) lies on the FK capsules of each frame,
    each capsule's vertices centred where the FK skin's are."""
    pb = ProceduralBody()
    scene = build_scene(motion)
    track = scene.layers[0].tracks[1]
    fk = motion.sample(1)["body_vertices"]
    p = motion.body_params
    with torch.no_grad():
        out = pb.forward_angles(p["angles"][1], p["transl"][1], p["betas"][1].expand(T, -1))
        start, end, radius = pb.capsules(out.all_joints, out.rotations, p["betas"][1].expand(T, -1))
    per = fk.shape[1] // len(pb.capsule_bones)
    for t in range(T):
        v = track.surface_at(t)
        assert v.shape == fk[t].shape
        np.testing.assert_allclose(v.reshape(-1, per, 3).mean(1), fk[t].reshape(-1, per, 3).mean(1), atol=2e-5)
        # Distance of each vertex to its own capsule's surface.
        a, b, r = (x[t].numpy().repeat(per, 0) for x in (start, end, radius))
        u = np.clip(np.sum((v - a) * (b - a), 1) / np.sum((b - a) ** 2, 1), 0, 1)
        d = np.abs(np.linalg.norm(v - (a + u[:, None] * (b - a)), axis=1) - r)
        assert d.max() < 2e-5
    assert np.abs(track.surface_at(T - 1) - track.surface_at(0)).max() > 0.05  # it does move


def test_scene_content_nodes_and_marker_colours(viewer, motion):
    h = viewer.handles
    names = {x.name for t in h.tracks for x in (t.group, t.surface, t.markers, t.joints, t.skeleton)}
    expected = {f"/sample_{k}{part}" for k in range(K) for part in ("", "/surface", "/markers", "/joints", "/skeleton")}
    assert names == expected
    layer = h.layers[0]
    assert layer.object.name == "/object" and layer.support.name == "/support" and h.floor.name == "/floor"
    assert len(layer.object.vertices) == 8 and len(layer.support.faces) == 12
    assert [len(t.surface.bones) for t in h.tracks] == [52, 52]  # the procedural body: a skinned mesh
    for k, th in enumerate(h.tracks):
        c = th.markers.colors
        assert c.shape == (143, 3) and c.dtype == np.uint8
        ref = np.round(255 * contact_colour(motion.marker_contact[k].numpy()))
        np.testing.assert_array_equal(c, ref)
        assert c[0, 0] == c[0, 1] and c[-1, 0] > 200 and c[-1, 1] < 30  # grey → red
        np.testing.assert_allclose(th.markers.points, motion.markers[k, 0].numpy(), atol=1e-6)
        np.testing.assert_allclose(th.skeleton.points, skeleton_segments(motion.joints[k, 0].numpy()), atol=1e-6)
        assert len(th.skeleton.points) == len(JOINT_PARENTS) - 1
    # Only the first sample shows at first; joints are off, the rest on.
    assert [t.group.visible for t in h.tracks] == [True, False]
    assert all(x.visible == PARTS[p] for p in PARTS for x in h.part(p))


def test_camera_looks_at_the_person_and_object(motion):
    scene = build_scene(motion)
    look, eye = scene.camera_look_at, scene.camera_position
    forward = (look - eye) / np.linalg.norm(look - eye)
    pts = np.concatenate([motion.joints.reshape(-1, 3).numpy(), motion.object_vertices.numpy()])
    to_pts = pts - eye
    cos = (to_pts @ forward) / np.linalg.norm(to_pts, axis=1)
    assert cos.min() > np.cos(0.5 * scene.camera_fov)  # every joint and the object inside the view cone
    assert eye[2] > look[2]  # from above
    assert scene.floor_centre[2] == 0 and scene.floor_size >= 6


def test_a_motion_without_a_body_gets_capsules_on_its_joints():
    motion = _procedural_motion(k=1, body=False)
    scene = build_scene(motion)
    track = scene.layers[0].tracks[0]
    assert track.skin is None and track.surface.shape[0] == T and track.surface_faces.max() < track.surface.shape[1]
    # The capsules wrap the joints of their own frame (each joint within a limb's radius of the
    # surface), not those of another frame.
    joints = motion.joints[0].numpy()

    def gap(surface, j):
        return np.linalg.norm(surface[None] - j[:, None], axis=-1).min(1).max()

    assert max(gap(track.surface[t], joints[t]) for t in range(T)) < 0.16
    assert gap(track.surface[0], joints[-1]) > 0.2


def test_two_motions_side_by_side_and_the_shorter_holds_its_last_frame():
    long, short = _procedural_motion(k=2, t=T), _procedural_motion(k=1, t=3, seed=1)
    # Turn the second motion's world by 90° (walks along -x): the scene turns it back.
    rz = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for key in ("markers", "joints", "object_vertices", "support_vertices"):
        setattr(short, key, getattr(short, key) @ rz.T)
    short.body_model, short.body_params = None, {}
    scene = build_scene([long, short], offset=2.0)
    a, b = scene.layers
    assert (a.name, b.name) == ("/generated", "/motion_1") and [t.name for t in b.tracks] == ["/motion_1/sample_0"]
    assert scene.num_frames == T and scene.layer_frame(b, T - 1) == 2 and scene.layer_frame(b, 1) == 1
    centre = [scene.to_world(layer, layer.object_vertices).mean(0) for layer in (a, b)]
    step = centre[1] - centre[0]
    assert abs(np.linalg.norm(step) - 2.0) < 1e-5 and abs(step[2]) < 1e-6
    view = scene.camera_position - scene.camera_look_at
    assert abs(np.dot(step[:2], view[:2])) < 1e-5  # sideways on the screen
    # Turned back: both walk the same way in the world.
    walk = [scene.to_world(layer, layer.tracks[0].joints[[0, -1], 0]) for layer in (a, b)]
    da, db = (w[1] - w[0] for w in walk)
    assert np.dot(da[:2], db[:2]) / np.linalg.norm(da[:2]) / np.linalg.norm(db[:2]) > 0.99
    with pytest.raises(ValueError, match=r"sample 1 out of range: motion 'motion_1' holds 1 samples \(0\.\.0\)"):
        build_scene([long, short], samples=[None, [1]])


# ---- the live viewer -------------------------------------------------------------------------------


def test_slider_poses_the_body_markers_and_joints_of_frame_t(viewer, motion):
    viewer.checkboxes["joints"].value = True  # the GUI checkbox shows them (and so poses them)
    viewer.slider.value = 4
    assert viewer.frame == 4
    th = viewer.handles.tracks[0]
    skin = th.track.skin
    wxyz = np.stack([b.wxyz for b in th.surface.bones])
    pos = np.stack([b.position for b in th.surface.bones])
    ref_q, ref_p = skin.pose(4)
    np.testing.assert_allclose(np.abs(np.sum(wxyz * ref_q, 1)), 1, atol=1e-6)
    np.testing.assert_allclose(pos, ref_p, atol=1e-6)
    fk = motion.sample(0)["body_vertices"][4]
    per = 82
    np.testing.assert_allclose(
        skin.vertices_at(4).reshape(-1, per, 3).mean(1), fk.reshape(-1, per, 3).mean(1), atol=2e-5
    )
    np.testing.assert_allclose(th.markers.points, motion.markers[0, 4].numpy(), atol=1e-6)
    np.testing.assert_allclose(th.joints.points, motion.joints[0, 4].numpy(), atol=1e-6)
    # The hidden sample is left alone until it is shown, then posed at the current frame.
    hidden = viewer.handles.tracks[1]
    np.testing.assert_allclose(hidden.markers.points, motion.markers[1, 0].numpy(), atol=1e-6)
    viewer.sample_dropdown.value = "1"
    assert [t.group.visible for t in viewer.handles.tracks] == [False, True]
    np.testing.assert_allclose(hidden.markers.points, motion.markers[1, 4].numpy(), atol=1e-6)
    viewer.select_sample("all")
    assert [t.group.visible for t in viewer.handles.tracks] == [True, True]
    viewer.set_frame(99)
    assert viewer.frame == T - 1


def test_checkboxes_toggle_visibility(viewer):
    for part in ("surface", "markers", "object", "support", "floor"):
        nodes = viewer.handles.part(part)
        assert nodes and all(n.visible for n in nodes)
        viewer.checkboxes[part].value = False
        assert not any(n.visible for n in nodes)
        viewer.set_visible(part, True)
        assert all(n.visible for n in nodes) and viewer.checkboxes[part].value
    joints = viewer.handles.part("joints")
    assert len(joints) == 2 * K and not any(n.visible for n in joints)
    viewer.set_visible("joints", True)
    assert all(n.visible for n in joints) and viewer.checkboxes["joints"].value
    with pytest.raises(ValueError, match="unknown part 'hair'"):
        viewer.set_visible("hair", True)


def test_play_advances_at_fps_times_speed_and_pause_stops(viewer):
    viewer.set_speed("0.25×")  # 7.5 frames a second
    assert viewer.speed == 0.25 and viewer.speed_dropdown.value == "0.25×"
    viewer.play()
    assert viewer.playing and viewer.play_button.label == "Pause"
    time.sleep(0.5)
    viewer.pause()
    assert 2 <= viewer.frame <= 5  # 3.75 frames due (it keeps wall-clock time, skipping when late)
    frame = viewer.frame
    time.sleep(0.3)
    assert viewer.frame == frame and viewer.play_button.label == "Play"
    viewer.set_speed(2.0)
    viewer.play()
    time.sleep(0.3)  # 18 frames at 60 a second: loops round the 6-frame motion
    viewer.pause()
    assert viewer.speed == 2.0 and 0 <= viewer.frame < T
    with pytest.raises(ValueError, match="speed '3×'"):
        viewer.set_speed("3×")


def test_server_listens_on_localhost_serves_the_client_and_stops(motion, capsys):
    port = _free_port()
    v = MotionViewer(motion, port=port)
    try:
        assert v.port == port and v.url == f"http://127.0.0.1:{port}"
        assert f"viewer at http://127.0.0.1:{port}" in capsys.readouterr().out
        with urllib.request.urlopen(v.url + "/", timeout=10) as r:
            body = r.read().decode("utf-8", "replace")
        assert r.status == 200 and "<html" in body.lower() and "viser" in body.lower()
        # Bound to 127.0.0.1 only: the kernel's table of listening sockets.
        if os.path.exists("/proc/net/tcp"):
            assert _listening(port) == {"127.0.0.1"}
    finally:
        v.stop()
    v.stop()  # idempotent
    with pytest.raises((urllib.error.URLError, ConnectionError, OSError)):
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2)


def test_a_busy_port_moves_to_the_next_free_one_and_says_so(motion, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with MotionViewer(motion, port=port) as v:
            assert v.port != port
            out = capsys.readouterr().out
            assert f"port {port} is busy; serving on port {v.port} instead" in out and v.url in out


def test_an_unusable_host_is_refused_before_serving(motion):
    with pytest.raises(OSError, match="cannot serve on host '203.0.113.7'"):
        MotionViewer(motion, host="203.0.113.7", port=0, verbose=False)


# ---- the recorded html ------------------------------------------------------------------------------


def test_html_records_one_frame_per_motion_frame(tmp_path, motion):
    path = write_viewer_html(tmp_path / "v.html", motion)
    html = path.read_text()
    assert "__VISER_EMBED_DATA__" in html and not list(tmp_path.glob(".v-*"))
    payload, buffers = _decode_recording(html)
    messages = payload["messages"]
    times = sorted({round(t * 30) for t, _ in messages})
    assert times == list(range(T))  # frame 0 (the scene) and one update per later frame
    assert payload["durationSeconds"] == pytest.approx(T / 30)
    # Every sample is animated (hidden ones too: the scene tree shows them), markers and bones.
    for k in range(K):
        updates = [(t, m) for t, m in messages if m.get("name") == f"/sample_{k}/markers" and "updates" in m]
        assert len(updates) == T - 1
        last = _array(updates[-1][1]["updates"]["points"], buffers).reshape(143, 3)
        np.testing.assert_allclose(last, motion.markers[k, -1].numpy(), atol=1e-6)
        bones = [
            m for _, m in messages if m["type"] == "SetBonePositionMessage" and m["name"] == f"/sample_{k}/surface"
        ]
        assert 0.9 * 52 * (T - 1) <= len(bones) <= 52 * (T - 1)
    vis = {m["name"]: m["visible"] for _, m in messages if m["type"] == "SetSceneNodeVisibilityMessage"}
    assert vis["/sample_1"] is False and vis["/sample_0/joints"] is False
    assert {m["type"] for _, m in messages} >= {"SetCameraPositionMessage", "SkinnedMeshMessage", "GridMessage"}
    assert not any(m["type"].startswith("Gui") for _, m in messages)  # no server-only GUI in the file


def test_html_size_scales_with_frames_not_with_the_skin(tmp_path):
    sizes = {t: write_viewer_html(tmp_path / f"{t}.html", _procedural_motion(k=1, t=t)).stat().st_size
             for t in (4, 24)}  # fmt: skip
    client = 800_000  # the viewer itself
    per_frame = (sizes[24] - sizes[4]) / 20
    assert sizes[4] > client and 1_000 < per_frame < 15_000  # bone poses, not 4756 vertices (57 kB) a frame


def test_html_per_frame_surfaces_over_the_budget_are_thinned(tmp_path):
    motion = _procedural_motion(k=1, t=8, body=False)
    vertices = build_scene(motion).layers[0].tracks[0].surface.shape[1]
    budget = int(8 * vertices * 12 / 2.5)  # a third of every frame's vertices fit
    with pytest.warns(UserWarning, match="updated every 3 frames"):
        path = write_viewer_html(tmp_path / "v.html", motion, surface_budget=budget)
    payload, _ = _decode_recording(path.read_text())
    surface = [t for t, m in payload["messages"] if m.get("name") == "/sample_0/surface" and "updates" in m]
    assert [round(t * 30) for t in surface] == [3, 6, 7]  # every 3rd frame and the last


# ---- dataset clips --------------------------------------------------------------------------------


def test_clip_motion_from_the_synthetic_cache(synthetic_cache_dir):
    from graspgen.data.cache import GraspPoseCache, MotionCache

    cache = MotionCache.open(f"{synthetic_cache_dir}/grasp_motion")
    n = len(cache.sequences)
    rec = cache.sequences[n - 1]
    rows = slice(rec["start"], rec["start"] + rec["length"])
    clip = clip_motion(synthetic_cache_dir, n - 1)
    assert clip.num_samples == 1 and clip.num_frames == rec["length"] and clip.fps == cache.fps
    np.testing.assert_array_equal(clip.markers[0].numpy(), cache.markers[rows])
    np.testing.assert_array_equal(clip.joints[0].numpy(), cache.joints[rows])
    assert clip.metadata["source"] == "dataset clip" and clip.metadata["sequence"]["name"] == rec["name"]
    # The object mesh and points posed as at the grasp: the hand touches it.
    g = rows.start + rec["length"] - 1
    mesh = trimesh.load(f"{synthetic_cache_dir}/objects/{rec['object']}.ply", force="mesh", process=False)
    expected = np.asarray(mesh.vertices) @ cache.object_rotation[g].T.astype(np.float64) + cache.object_transl[g]
    np.testing.assert_allclose(clip.object_vertices.numpy(), expected, atol=1e-5)
    pose = GraspPoseCache.open(f"{synthetic_cache_dir}/grasp_pose")
    hit = next(i for i, x in enumerate(pose.grasps) if x["sequence"] == rec["name"])
    np.testing.assert_array_equal(clip.marker_contact[0].numpy(), pose.marker_contact[hit].astype(np.float32))
    assert clip.marker_contact.sum() > 0
    hot = clip.markers[0, -1][clip.marker_contact[0] > 0.5]
    d = torch.cdist(hot, clip.object_points).min(1).values
    assert d.median() < 0.03
    # The grasp_motion folder itself works the same; the scene draws it as capsules on its joints.
    same = clip_motion(f"{synthetic_cache_dir}/grasp_motion", n - 1)
    assert torch.equal(same.markers, clip.markers)
    scene = build_scene(clip)
    assert scene.layers[0].tracks[0].surface.shape[0] == rec["length"]


def test_clip_motion_without_meshes_or_objects(synthetic_cache_dir, tmp_path):
    import shutil

    # A cache copied without objects/: the object's points (from grasp_pose), with a warning.
    for kind in ("grasp_motion", "grasp_pose"):
        shutil.copytree(f"{synthetic_cache_dir}/{kind}", tmp_path / kind)
    clip = clip_motion(tmp_path, 0)
    assert clip.object_vertices is None and clip.object_points.shape == (2048, 3)
    assert "missing; showing its points" in clip.metadata["warnings"][0]
    assert clip.object_contact.sum() > 0 and clip.marker_contact.sum() > 0
    assert build_scene(clip).layers[0].object_points.shape == (2048, 3)
    # A continuous-motion cache: no object at all.
    walk = clip_motion(f"{synthetic_cache_dir}/motion", 0)
    assert walk.object_points.shape == (0, 3) and walk.marker_contact.sum() == 0
    scene = build_scene(walk)
    assert scene.layers[0].object_points is None and scene.layers[0].object_vertices is None


def test_clip_motion_errors_name_the_folder_and_the_clip_count(synthetic_cache_dir, tmp_path):
    from graspgen.data.cache import MotionCache

    n = len(MotionCache.open(f"{synthetic_cache_dir}/grasp_motion").sequences)
    with pytest.raises(ValueError, match=rf"clip {n} out of range: .*grasp_motion holds {n} clips \(0\.\.{n - 1}\)"):
        clip_motion(synthetic_cache_dir, n)
    with pytest.raises(ValueError, match="clip -1 out of range"):
        clip_motion(synthetic_cache_dir, -1)
    with pytest.raises(ValueError, match="no such cache folder"):
        clip_motion(tmp_path / "nope", 0)
    with pytest.raises(ValueError, match="not a graspgen motion cache"):
        clip_motion(tmp_path, 0)


# ---- graspgen view ------------------------------------------------------------------------------------


def _cli(argv: list[str]) -> int:
    from graspgen.cli import view

    parser = argparse.ArgumentParser(prog="graspgen view")
    view.add_arguments(parser)
    return view.run(parser.parse_args(argv))


def test_cli_html_writes_a_file(tmp_path, motion, capsys):
    path = motion.save(tmp_path / "m.npz")
    assert _cli([str(path), "--html", str(tmp_path / "v.html"), "--sample", "1"]) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'v.html'}" in out and "MB" in out
    payload, _ = _decode_recording((tmp_path / "v.html").read_text())
    names = {m.get("name") for _, m in payload["messages"]}
    assert "/sample_1/surface" in names and "/sample_0/surface" not in names


def test_cli_motion_and_clip_side_by_side(tmp_path, motion, synthetic_cache_dir):
    path = motion.save(tmp_path / "m.npz")
    argv = [str(path), "--cache", synthetic_cache_dir, "--clip", "0", "--html", str(tmp_path / "v.html")]
    assert _cli([*argv, "--offset", "2"]) == 0
    payload, _ = _decode_recording((tmp_path / "v.html").read_text())
    names = {m.get("name") for _, m in payload["messages"]}
    assert {"/generated/sample_0/surface", "/generated/object", "/clip_0/sample_0/markers", "/clip_0/object"} <= names


def test_cli_serves_until_ctrl_c(tmp_path, motion, capsys, monkeypatch):
    path = motion.save(tmp_path / "m.npz")
    seen = {}

    def interrupted(self):
        seen["url"], seen["host"] = self.url, self.host
        with urllib.request.urlopen(self.url, timeout=10) as r:
            seen["status"] = r.status
        raise KeyboardInterrupt

    monkeypatch.setattr(MotionViewer, "wait", interrupted)
    assert _cli([str(path), "--port", str(_free_port())]) == 0
    out = capsys.readouterr().out
    assert seen["status"] == 200 and seen["host"] == "127.0.0.1"
    assert f"viewer at {seen['url']}" in out and "press Ctrl-C to stop" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["missing.npz"], "missing.npz: no such motion file"),
        (["bad.npz"], "bad.npz: not an .npz motion file"),
        (["m.npz", "--sample", "5"], r"--sample 5 out of range: m.npz holds 2 samples \(0..1\)"),
        (["m.npz", "--cache", "CACHE", "--clip", "999"], r"--clip 999: clip 999 out of range: .* holds \d+ clips"),
        (["m.npz", "--cache", "nowhere", "--clip", "0"], "nowhere: no such cache folder"),
        (["m.npz", "--clip", "0"], "--clip needs --cache DIR"),
        ([], "nothing to view"),
        (["m.npz", "--html", "out.png"], "expected a .html file name"),
        (["m.npz", "--port", "70000"], "--port must be in 1..65535"),
        (["--cache", "CACHE", "--clip", "0", "--sample", "0"], "--sample picks a sample of MOTION.npz"),
    ],
)
def test_cli_errors(tmp_path, motion, capsys, synthetic_cache_dir, argv, message):
    motion.save(tmp_path / "m.npz")
    (tmp_path / "bad.npz").write_text("not a zip")
    argv = [synthetic_cache_dir if a == "CACHE" else a for a in argv]
    assert _cli(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("graspgen view: error: ") and re.search(message, err), err


def test_cli_is_reachable_through_the_tool_registry(monkeypatch, tmp_path, motion):
    from graspgen.cli import main, tools

    monkeypatch.setitem(tools.TOOLS, "view", ("graspgen.cli.view", "viewer"))
    path = motion.save(tmp_path / "m.npz")
    assert main.run_tool("view", [str(path), "--html", str(tmp_path / "v.html")]) == 0
    assert (tmp_path / "v.html").stat().st_size > 800_000


def test_add_scene_and_show_frame_on_a_bare_server(motion):
    """The building blocks without the GUI: every sample posed by show_frame(only_visible=False)."""
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        handles = add_scene(server, build_scene(motion), visible_samples="all")
        show_frame(handles, 2, only_visible=False)
        for k, th in enumerate(handles.tracks):
            np.testing.assert_allclose(th.markers.points, motion.markers[k, 2].numpy(), atol=1e-6)
            np.testing.assert_allclose(th.joints.points, motion.joints[k, 2].numpy(), atol=1e-6)
    finally:
        server.stop()


def test_a_recorded_clip_is_drawn_in_its_own_colour(motion, synthetic_cache_dir):
    """Side by side, the clip's body is green-grey and the generated one blue, so they are told apart."""
    import viser

    from graspgen.viz.shapes import BODY_COLOUR
    from graspgen.viz.viewer_scene import RECORDED_COLOUR

    scene = build_scene([motion, clip_motion(synthetic_cache_dir, 0)])
    assert [layer.recorded for layer in scene.layers] == [False, True]
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        handles = add_scene(server, scene, visible_samples="all")
        colours = [tuple(lh.tracks[0].surface.color) for lh in handles.layers]
    finally:
        server.stop()
    expected = [tuple(int(round(255 * c)) for c in colour) for colour in (BODY_COLOUR, RECORDED_COLOUR)]
    assert colours == expected and colours[0] != colours[1]
