"""The animated ``.glb`` export: the Khronos validator's verdict, three.js playing it (bone and
vertex positions at the frame times), the container read back with pygltflib and skinned again in
numpy, and bad input refused.

The node checks need ``tests/js/node_modules`` (``npm ci --prefix tests/js``); without it they are
skipped, unless ``GRASPGEN_REQUIRE_TOOLS=1`` makes that a failure.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest
import torch
import trimesh

from graspgen.body.joints import JOINT_NAMES
from graspgen.body.procedural import ALL_JOINT_NAMES, ALL_JOINT_PARENTS, ProceduralBody
from graspgen.export.gltf import Z_UP_TO_Y_UP, motion_glb_bytes, motion_gltf, quaternions_xyzw, write_motion_glb
from graspgen.geometry.rotations import axis_angle_to_matrix
from graspgen.geometry.support import BoxSupport
from graspgen.pipeline.motion import GraspMotion
from tests.browser import missing_tool

JS = Path(__file__).resolve().parents[1] / "js"
K, T, FPS = 2, 6, 30.0


# ---- helpers -----------------------------------------------------------------------------------


def node_tools() -> Path:
    """``tests/js`` when node and its packages are there; else skip with how to install them (a
    failure when ``GRASPGEN_REQUIRE_TOOLS=1``)."""
    missing = [p for p in ("gltf-validator", "three") if not (JS / "node_modules" / p).is_dir()]
    if shutil.which("node") is None or missing:
        why = "node is not on PATH" if shutil.which("node") is None else f"tests/js lacks {missing}"
        missing_tool(f"{why}: run `npm ci --prefix tests/js`")
    return JS


def run_node(script: str, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["node", str(node_tools() / script), *map(str, args)], capture_output=True, text=True, timeout=120
    )


def validate(path: Path) -> dict:
    out = run_node("validate_gltf.mjs", path)
    assert out.returncode in (0, 1), out.stderr
    return json.loads(out.stdout)


def three_pose(path: Path, times, vertices=()) -> dict:
    args = [path, *times] + (["--vertices", ",".join(map(str, vertices))] if len(vertices) else [])
    out = run_node("three_pose.mjs", *args)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def y_up(p: np.ndarray) -> np.ndarray:
    return np.asarray(p, dtype=np.float64) @ Z_UP_TO_Y_UP.T


def _base(markers: torch.Tensor, joints: torch.Tensor, **extra) -> GraspMotion:
    g = torch.Generator().manual_seed(1)
    k = markers.shape[0]
    return GraspMotion(
        markers=markers, joints=joints, grasp_markers=markers[:, -1].clone(), grasp_joints=joints[:, -1].clone(),
        marker_contact=torch.rand(k, 143, generator=g), object_contact=torch.rand(k, 8, generator=g),
        object_points=torch.rand(8, 3, generator=g), start_joints=joints[:, 0].clone(), fps=FPS, **extra,
    )  # fmt: skip


def procedural_motion(k: int = K, t: int = T, seed: int = 0) -> GraspMotion:
    """A procedural-body motion from FK of random angles within the limits (root orientation
    anywhere), random shapes and translations, with an object box and a table."""
    body = ProceduralBody()
    g = torch.Generator().manual_seed(seed)
    lo, hi = body.angle_limits[..., 0], body.angle_limits[..., 1]
    angles = lo + (hi - lo) * torch.rand(k, t, 52, 3, generator=g)
    transl = 0.3 * torch.randn(k, t, 3, generator=g)
    betas = torch.randn(k, 4, generator=g)
    with torch.no_grad():
        out = body.forward_angles(angles.reshape(-1, 52, 3), transl.reshape(-1, 3), betas.repeat_interleave(t, 0))
    box = trimesh.creation.box(extents=(0.08, 0.08, 0.12))
    box.apply_translation([0.4, 0.5, 0.86])
    table = BoxSupport((0.4, 0.6), height=0.8, yaw=0.3)
    return _base(
        out.markers.reshape(k, t, 143, 3), out.joints.reshape(k, t, 22, 3),
        object_vertices=torch.tensor(box.vertices, dtype=torch.float32),
        object_faces=torch.tensor(box.faces, dtype=torch.long),
        support_vertices=table.vertices, support_faces=table.faces,
        body_model="procedural", body_params={"angles": angles, "transl": transl, "betas": betas},
    )  # fmt: skip


def surface_motion(k: int = K, t: int = T) -> GraspMotion:
    """An SMPL-X-like motion: no procedural params, a deforming 162-vertex surface of its own."""
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    v0 = torch.tensor(sphere.vertices, dtype=torch.float32)
    s = torch.linspace(0, 1, t)[None, :, None, None]
    shift = torch.tensor([0.5, -0.2, 1.0]) * s + torch.tensor([0.0, 0.0, 0.9])
    squash = 1 + 0.3 * s * torch.tensor([1.0, 1.0, -1.0])
    verts = (v0 * squash + shift) * torch.tensor([1.0, 1.1])[:k, None, None, None]
    g = torch.Generator().manual_seed(2)
    return _base(
        torch.randn(k, t, 143, 3, generator=g), torch.randn(k, t, 22, 3, generator=g),
        body_model="smplx", body_vertices=verts, body_faces=torch.tensor(sphere.faces, dtype=torch.long),
    )  # fmt: skip


def marker_only_motion() -> GraspMotion:
    g = torch.Generator().manual_seed(3)
    return _base(torch.randn(K, T, 143, 3, generator=g), torch.randn(K, T, 22, 3, generator=g))


def accessor(g: pygltflib.GLTF2, index: int) -> np.ndarray:
    """An accessor's data ``(count, n)`` as numpy, read from the GLB's binary chunk."""
    a = g.accessors[index]
    view = g.bufferViews[a.bufferView]
    dtype = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_BYTE: np.uint8,
             pygltflib.UNSIGNED_SHORT: np.uint16, pygltflib.UNSIGNED_INT: np.uint32}[a.componentType]  # fmt: skip
    n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a.type]
    start = (view.byteOffset or 0) + (a.byteOffset or 0)
    return np.frombuffer(g.binary_blob(), dtype=dtype, count=a.count * n, offset=start).reshape(a.count, n)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` ``(x, y, z, w)`` → ``(..., 3, 3)``, the textbook formula (a reference)."""
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def posed_capsules(motion: GraspMotion, k: int):
    """``start, end (T, C, 3)``, ``radius (T, C)`` of sample ``k``'s posed capsules (z-up) and
    the number of skin vertices per capsule (the skin is capsule-major)."""
    body = ProceduralBody()
    p = motion.body_params
    betas = p["betas"][k].expand(motion.num_frames, -1)
    with torch.no_grad():
        out = body.forward_angles(p["angles"][k], p["transl"][k], betas)
        s, e, r = body.capsules(out.all_joints, out.rotations, betas)
    per = len(body.faces.unique()) // len(body.capsule_bones)
    return s.double().numpy(), e.double().numpy(), r.double().numpy(), per


def capsule_surface_error(points: np.ndarray, vertex_ids: np.ndarray, motion: GraspMotion, k: int) -> np.ndarray:
    """``|distance to the own capsule's axis − radius|`` of posed skin vertices ``points (T, N, 3)``
    (z-up) with indices ``vertex_ids (N,)``: 0 when each lies on its capsule's surface."""
    s, e, r, per = posed_capsules(motion, k)
    cap = np.asarray(vertex_ids) // per
    s, e, r = s[:, cap], e[:, cap], r[:, cap]
    axis = e - s
    u = np.clip(((points - s) * axis).sum(-1) / (axis * axis).sum(-1), 0, 1)
    return np.abs(np.linalg.norm(points - (s + u[..., None] * axis), axis=-1) - r)


@pytest.fixture(scope="module")
def procedural():
    return procedural_motion()


@pytest.fixture(scope="module")
def surface():
    return surface_motion()


@pytest.fixture(scope="module")
def procedural_glb(procedural, tmp_path_factory) -> Path:
    return write_motion_glb(tmp_path_factory.mktemp("glb") / "procedural.glb", procedural, 1)


@pytest.fixture(scope="module")
def surface_glb(surface, tmp_path_factory) -> Path:
    return write_motion_glb(tmp_path_factory.mktemp("glb") / "surface.glb", surface, 1)


# ---- the Khronos validator ---------------------------------------------------------------------


@pytest.mark.parametrize("which", ["procedural", "surface", "one-frame procedural", "one-frame surface"])
def test_the_khronos_validator_finds_no_errors_and_no_warnings(which, request, tmp_path):
    node_tools()
    if which.startswith("one-frame"):
        motion = (procedural_motion if which.endswith("procedural") else surface_motion)(k=1, t=1)
        path = write_motion_glb(tmp_path / "one.glb", motion)
    else:
        path = request.getfixturevalue(f"{which}_glb")
    report = validate(path)
    issues = report["issues"]
    assert report["validatorVersion"] == "2.0.0-dev.3.10"
    # No infos either (an unused accessor, say); hints are advice.
    assert issues["numErrors"] == issues["numWarnings"] == issues["numInfos"] == 0, issues["messages"]
    info = report["info"]
    assert info["animationCount"] == (0 if which == "one-frame surface" else 1)
    if which.endswith("procedural"):
        assert info["hasSkins"] and info["drawCallCount"] == 3  # body, object, support
    else:
        assert info["hasMorphTargets"] == (which == "surface") and not info["hasSkins"]


def test_the_validator_script_fails_on_a_broken_file(tmp_path):
    node_tools()
    data = bytearray(motion_glb_bytes(procedural_motion(k=1, t=2)))
    # The JSON chunk starts at byte 20: make the first accessor's bufferView point nowhere.
    text = data[20 : 20 + int.from_bytes(data[12:16], "little")].decode()
    broken = text.replace('"bufferView":0', '"bufferView":9999', 1)
    assert broken != text
    data[20 : 20 + len(text)] = broken.encode()
    (tmp_path / "broken.glb").write_bytes(bytes(data))
    out = run_node("validate_gltf.mjs", tmp_path / "broken.glb")
    assert out.returncode == 1 and json.loads(out.stdout)["issues"]["numErrors"] >= 1


# ---- three.js plays it -------------------------------------------------------------------------


def test_three_js_bones_follow_the_motion_joints(procedural, procedural_glb):
    k = 1
    times = [i / FPS for i in range(T)] + [(i + 0.5) / FPS for i in range(T - 1)]
    out = three_pose(procedural_glb, times)
    assert [a["name"] for a in out["animations"]] == [f"sample_{k}"]
    assert out["animations"][0]["duration"] == pytest.approx((T - 1) / FPS, abs=1e-6)
    assert out["animations"][0]["tracks"] == 53  # 52 rotations and the pelvis translation
    assert out["mesh"]["type"] == "SkinnedMesh"
    assert set(out["bones"]) == set(ALL_JOINT_NAMES)
    bones = np.array([out["bones"][n] for n in JOINT_NAMES]).transpose(1, 0, 2)  # (times, 22, 3)
    joints = y_up(procedural.joints[k].numpy())
    error = np.linalg.norm(bones[:T] - joints, axis=-1)
    assert error.max() <= 1e-4  # well within the 1 mm asked; float32 keyframes give ~1e-6
    # Between keyframes the pelvis (the translated root) moves linearly.
    np.testing.assert_allclose(bones[T:, 0], (joints[:-1, 0] + joints[1:, 0]) / 2, atol=1e-5)
    # The finger joints too (FK of the same parameters).
    body = ProceduralBody()
    p = procedural.body_params
    with torch.no_grad():
        fk = body.forward_angles(p["angles"][k], p["transl"][k], p["betas"][k].expand(T, -1)).all_joints
    all_bones = np.array([out["bones"][n] for n in ALL_JOINT_NAMES]).transpose(1, 0, 2)[:T]
    assert np.linalg.norm(all_bones - y_up(fk.numpy()), axis=-1).max() <= 1e-4


def test_three_js_skinned_vertices_lie_on_the_posed_capsules(procedural, procedural_glb):
    k = 1
    times = [i / FPS for i in range(T)]
    n = len(procedural.sample(k)["body_vertices"][0])
    ids = np.arange(0, n, 5)
    out = three_pose(procedural_glb, times, ids)
    posed = np.array([out["vertices"][str(i)] for i in ids]).transpose(1, 0, 2) @ Z_UP_TO_Y_UP  # back to z-up
    assert capsule_surface_error(posed, ids, procedural, k).max() <= 1e-4
    # Not a still body: the skin moves between frames like the motion's own skin does.
    own = procedural.sample(k)["body_vertices"][:, ids]
    assert np.linalg.norm(posed[-1] - posed[0], axis=-1).mean() > 0.05
    np.testing.assert_allclose(posed.mean(1), own.mean(1), atol=0.03)


def test_three_js_morph_targets_step_through_the_surface_frames(surface, surface_glb):
    k = 1
    times = [i / FPS for i in range(T)] + [(i + 0.5) / FPS for i in range(T - 1)]
    ids = [0, 7, 50, 161]
    out = three_pose(surface_glb, times, ids)
    assert out["mesh"] == {"name": "body", "type": "Mesh", "morph_targets": T - 1}
    assert out["animations"][0]["duration"] == pytest.approx((T - 1) / FPS, abs=1e-6)
    got = np.array([out["vertices"][str(i)] for i in ids]).transpose(1, 0, 2)  # (times, N, 3)
    frames = y_up(surface.body_vertices[k][:, ids].numpy())
    halfway = (frames[:-1] + frames[1:]) / 2  # LINEAR weights blend neighbouring frames
    np.testing.assert_allclose(got[:T], frames, atol=1e-5)
    np.testing.assert_allclose(got[T:], halfway, atol=1e-5)


# ---- the container, read back ------------------------------------------------------------------


def test_container_round_trip_with_pygltflib(procedural, procedural_glb):
    g = pygltflib.GLTF2.load_from_bytes(procedural_glb.read_bytes())
    names = [n.name for n in g.nodes]
    assert names == ["body", *ALL_JOINT_NAMES, "object", "support"]
    assert g.scenes[g.scene].nodes == [0, 1, 53, 54]  # body mesh and pelvis are root nodes
    assert g.scenes[0].extras["fps"] == FPS and g.scenes[0].extras["frames"] == T
    for j, parent in enumerate(ALL_JOINT_PARENTS[1:], start=1):
        assert 1 + j in g.nodes[1 + parent].children
    skin = g.skins[g.nodes[0].skin]
    assert skin.joints == list(range(1, 53)) and skin.skeleton == 1
    # Every POSITION has its bounds, and they are the data's.
    sample = procedural.sample(1)
    for mesh in g.meshes:
        prim = mesh.primitives[0]
        pos = g.accessors[prim.attributes.POSITION]
        data = accessor(g, prim.attributes.POSITION)
        np.testing.assert_allclose(pos.min, data.min(0), rtol=0, atol=0)
        np.testing.assert_allclose(pos.max, data.max(0), rtol=0, atol=0)
        assert g.accessors[prim.indices].count == 3 * {"body": len(sample["body_faces"]), "object": 12,
                                                       "support": 12}[mesh.name]  # fmt: skip
    body = g.meshes[0].primitives[0].attributes
    assert g.accessors[body.POSITION].count == g.accessors[body.JOINTS_0].count == len(sample["body_vertices"][0])
    # Static meshes in y-up: (x, y, z) -> (x, z, -y).
    obj = accessor(g, g.meshes[1].primitives[0].attributes.POSITION)
    np.testing.assert_allclose(obj, y_up(procedural.object_vertices.numpy()), atol=1e-6)
    # Materials: body blue, object orange (linear colours of the renderer's sRGB ones).
    colours = {m.name: m.pbrMetallicRoughness.baseColorFactor for m in g.materials}
    assert colours["body"][2] > colours["body"][0] and colours["object"][0] > colours["object"][2]
    assert colours["object"][0] == pytest.approx(((0.97 + 0.055) / 1.055) ** 2.4)
    # The animation: every sampler's input is the frame times; one channel per joint + translation.
    (anim,) = g.animations
    times = {s.input for s in anim.samplers}
    assert len(times) == 1
    t = accessor(g, times.pop())[:, 0]
    np.testing.assert_allclose(t, np.arange(T) / FPS, atol=1e-7)
    assert g.accessors[anim.samplers[0].input].min == [0.0]
    assert g.accessors[anim.samplers[0].input].max == [pytest.approx((T - 1) / FPS)]
    paths = [(c.target.node, c.target.path) for c in anim.channels]
    assert paths == [(1 + j, "rotation") for j in range(52)] + [(1, "translation")]
    assert {s.interpolation for s in anim.samplers} == {"LINEAR"}


def test_numpy_skinning_of_the_file_reproduces_the_motion(procedural, procedural_glb):
    """The glTF skinning equation evaluated by hand on the file's own data: joints at every
    keyframe match the motion, skinned vertices lie on the posed capsules."""
    k = 1
    g = pygltflib.GLTF2.load_from_bytes(procedural_glb.read_bytes())
    (anim,) = g.animations
    local = np.tile(np.eye(4), (T, 52, 1, 1))
    for j, node in enumerate(g.nodes[1:53]):
        local[:, j, :3, 3] = node.translation
    for c in anim.channels:
        out = accessor(g, anim.samplers[c.sampler].output).astype(np.float64)
        j = c.target.node - 1
        if c.target.path == "rotation":
            local[:, j, :3, :3] = quat_to_matrix(out)
        else:
            local[:, j, :3, 3] = out
    world = local.copy()
    for j in range(1, 52):  # parents come first
        world[:, j] = world[:, ALL_JOINT_PARENTS[j]] @ local[:, j]
    joints = world[:, :22, :3, 3] @ Z_UP_TO_Y_UP  # back to z-up
    np.testing.assert_allclose(joints, procedural.joints[k].numpy(), atol=1e-5)

    skin = g.skins[0]
    ibm = accessor(g, skin.inverseBindMatrices).reshape(52, 4, 4).transpose(0, 2, 1)  # column-major
    prim = g.meshes[0].primitives[0].attributes
    v = accessor(g, prim.POSITION).astype(np.float64)
    bones = accessor(g, prim.JOINTS_0)
    weights = accessor(g, prim.WEIGHTS_0)
    assert (weights[:, 0] == 1).all() and (weights[:, 1:] == 0).all()
    m = world @ ibm  # (T, 52, 4, 4)
    posed = np.einsum("tvij,vj->tvi", m[:, bones[:, 0]], np.c_[v, np.ones(len(v))])[..., :3] @ Z_UP_TO_Y_UP
    assert capsule_surface_error(posed, np.arange(len(v)), procedural, k).max() <= 1e-5
    # Normals: unit, and on the outer side of every face they touch (faces wound outwards).
    n = accessor(g, prim.NORMAL).astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1, atol=1e-6)
    f = accessor(g, g.meshes[0].primitives[0].indices).reshape(-1, 3)
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert ((n[f] * face_n[:, None]).sum(-1) > 0).all()


def test_surface_motion_morph_targets_are_frame_displacements(surface):
    k = 0
    g = motion_gltf(surface, k)
    prim = g.meshes[0].primitives[0]
    frames = y_up(surface.body_vertices[k].numpy())
    np.testing.assert_allclose(accessor(g, prim.attributes.POSITION), frames[0], atol=1e-6)
    assert len(prim.targets) == T - 1
    for t, target in enumerate(prim.targets, start=1):
        np.testing.assert_allclose(accessor(g, target["POSITION"]), frames[t] - frames[0], atol=1e-6)
        assert g.accessors[target["POSITION"]].min is not None and g.accessors[target["POSITION"]].max is not None
    (anim,) = g.animations
    weights = accessor(g, anim.samplers[0].output).reshape(T, T - 1)
    np.testing.assert_array_equal(weights, np.eye(T, T - 1, k=-1))  # frame t: target t − 1 alone
    assert g.meshes[0].extras["targetNames"][0] == "frame_001" and anim.channels[0].target.path == "weights"


def test_quaternions_match_the_rotation_matrices():
    g = torch.Generator().manual_seed(0)
    aa = torch.randn(500, 3, generator=g, dtype=torch.float64)
    # Include rotations by (nearly) π, where the trace-based formula alone breaks down.
    aa[:100] = torch.nn.functional.normalize(aa[:100], dim=-1) * (torch.pi - torch.rand(100, 1, generator=g) * 1e-6)
    aa[100] = 0
    r = axis_angle_to_matrix(aa).numpy()
    q = quaternions_xyzw(r)
    assert q.shape == (500, 4) and (q[:, 3] >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(q), r, atol=1e-9)
    np.testing.assert_allclose(q[100], [0, 0, 0, 1])


def test_skipping_the_object_and_the_support(procedural):
    g = motion_gltf(procedural, 0, include_object=False, include_support=False)
    assert [m.name for m in g.meshes] == ["body"] and len(g.materials) == 1
    g = motion_gltf(procedural, 0, include_support=False)
    assert [m.name for m in g.meshes] == ["body", "object"]


def test_one_frame_motions():
    # The skinned body keeps a one-keyframe animation (and its nodes hold that pose anyway).
    motion = procedural_motion(k=1, t=1)
    g = motion_gltf(motion, 0)
    assert len(g.animations[0].channels) == 53 and g.accessors[g.animations[0].samplers[0].input].count == 1
    pelvis = g.nodes[1]
    np.testing.assert_allclose(pelvis.translation, y_up(motion.joints[0, 0, 0].numpy()), atol=1e-6)
    # A one-frame surface has no morph target and nothing to animate.
    g = motion_gltf(surface_motion(k=1, t=1), 0)
    assert g.animations == [] and not g.meshes[0].primitives[0].targets and not g.meshes[0].weights


# ---- bad input ---------------------------------------------------------------------------------


def test_bad_input_is_refused(procedural, tmp_path):
    with pytest.raises(ValueError, match=r"scene\.gltf.*\.glb"):
        write_motion_glb(tmp_path / "scene.gltf", procedural)
    with pytest.raises(ValueError, match=r"sample 2 out of range.*2 samples"):
        write_motion_glb(tmp_path / "m.glb", procedural, 2)
    with pytest.raises(ValueError, match=r"sample -1 out of range"):
        motion_gltf(procedural, -1)
    with pytest.raises(ValueError, match=r"body surface.*body_params.*body_vertices.*markers only"):
        write_motion_glb(tmp_path / "m.glb", marker_only_motion())
    bad = procedural_motion(k=1, t=2)
    bad.body_params["angles"] = bad.body_params["angles"][..., :22, :]
    with pytest.raises(ValueError, match=r"body_params\['angles'\].*\(1, 2, 22, 3\).*\(1, 2, 52, 3\)"):
        motion_gltf(bad)
    assert not list(tmp_path.iterdir())  # nothing written, no temporary file left behind


def test_written_atomically_and_equal_to_the_bytes(procedural, tmp_path):
    path = write_motion_glb(tmp_path / "out" / "m.GLB", procedural, 0)
    assert path == tmp_path / "out" / "m.GLB" and path.read_bytes() == motion_glb_bytes(procedural, 0)
    assert path.read_bytes()[:4] == b"glTF" and [p.name for p in path.parent.iterdir()] == ["m.GLB"]
