"""An animated glTF 2.0 binary (``.glb``) of one generated motion: the body moving over its frames,
the object and the support as static meshes (pygltflib container, numpy buffers).

The body is written in one of two ways:

* the procedural body (``motion.body_model == "procedural"`` with ``body_params`` ``angles
  (K, T, 52, 3)``, ``transl (K, T, 3)``, ``betas (K, 4)``): a **skinned mesh** — the capsule skin
  in its rest pose (T-pose) for the sample's ``betas``, every vertex bound with weight 1 to the
  bone that carries its capsule, 52 joint nodes named :data:`~graspgen.body.procedural.ALL_JOINT_NAMES`
  (rest offsets as translations) and an animation with one rotation channel per joint and the
  pelvis's translation;
* any other body with a surface (``motion.body_vertices (K, T, V, 3)``, e.g. SMPL-X): **morph
  targets** — frame 0 is the base mesh, frame t > 0 the target t − 1 (its displacement from
  frame 0), and a weights animation that blends from one frame's target to the next.

Conventions of the file: glTF is y-up, graspgen's world z-up, so every position and rotation is
converted, ``(x, y, z) ↦ (x, z, −y)`` (Blender's importer converts back); metres; keyframes at
``t / fps`` seconds, LINEAR interpolation (the animation lasts ``(T − 1) / fps``); colours are the
renderer's (:mod:`graspgen.viz.shapes`), stored linear as glTF wants.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pygltflib
import torch

from graspgen._files import atomic_write_bytes
from graspgen.geometry.rotations import matrix_to_quaternion

if TYPE_CHECKING:
    from graspgen.pipeline.motion import GraspMotion

__all__ = ["motion_gltf", "motion_glb_bytes", "write_motion_glb", "quaternions_xyzw", "Z_UP_TO_Y_UP"]

# graspgen's z-up world → glTF's y-up: (x, y, z) ↦ (x, z, −y) (a −90° rotation about x).
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# sRGB colours of graspgen.viz.shapes (BODY_COLOUR, OBJECT_COLOUR, SUPPORT_COLOUR), kept here so
# that an export does not import the renderer.
_BODY_SRGB = (0.42, 0.56, 0.86)
_OBJECT_SRGB = (0.97, 0.60, 0.16)
_SUPPORT_SRGB = (0.64, 0.57, 0.50)

_FLOAT, _UBYTE, _USHORT, _UINT = (
    pygltflib.FLOAT,
    pygltflib.UNSIGNED_BYTE,
    pygltflib.UNSIGNED_SHORT,
    pygltflib.UNSIGNED_INT,
)
_COMPONENT = {np.dtype(np.float32): _FLOAT, np.dtype(np.uint8): _UBYTE, np.dtype(np.uint16): _USHORT}
_COMPONENT[np.dtype(np.uint32)] = _UINT
_TYPE = {1: pygltflib.SCALAR, 3: pygltflib.VEC3, 4: pygltflib.VEC4, 16: pygltflib.MAT4}


def _srgb_to_linear(c) -> list[float]:
    """glTF's ``baseColorFactor`` is linear: the sRGB transfer function undone, ``(3,)`` → RGBA."""
    c = np.asarray(c, dtype=np.float64)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return [*map(float, lin), 1.0]


def _y_up(points: np.ndarray) -> np.ndarray:
    """``(..., 3)`` z-up points → y-up."""
    return points @ Z_UP_TO_Y_UP.T


def _y_up_rotations(rotations: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotations of the z-up world → the same rotations in y-up coordinates."""
    return Z_UP_TO_Y_UP @ rotations @ Z_UP_TO_Y_UP.T


def quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices → ``(..., 4)`` unit quaternions ``(x, y, z, w)`` (glTF's
    order), ``w ≥ 0`` (:func:`graspgen.geometry.rotations.matrix_to_quaternion`)."""
    wxyz = matrix_to_quaternion(torch.as_tensor(np.asarray(rotations, dtype=np.float64)))
    return wxyz[..., [1, 2, 3, 0]].numpy()


def _continuous(q: np.ndarray) -> np.ndarray:
    """``(T, ..., 4)`` quaternions with signs flipped so that each has a non-negative dot product
    with the previous frame's: glTF players slerp along the shortest arc anyway, but Blender's
    importer turns them into F-curves interpolated component-wise."""
    q = q.copy()
    for t in range(1, len(q)):
        flip = (q[t] * q[t - 1]).sum(-1, keepdims=True) < 0
        q[t] = np.where(flip, -q[t], q[t])
    return q


def _capsule_normals(vertices: np.ndarray, start: np.ndarray, end: np.ndarray, per: int) -> np.ndarray:
    """Exact outward normals ``(V, 3)`` of capsule-skin ``vertices`` (``per`` consecutive vertices
    per capsule ``start (C, 3)`` → ``end (C, 3)``): from the nearest point of the capsule's axis."""
    s, e = np.repeat(start, per, axis=0), np.repeat(end, per, axis=0)
    axis = e - s
    u = np.clip(((vertices - s) * axis).sum(-1) / np.maximum((axis * axis).sum(-1), 1e-18), 0.0, 1.0)
    n = vertices - (s + u[:, None] * axis)
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)


@dataclass
class _Bin:
    """The one binary buffer of the file, built up accessor by accessor (each 4-byte aligned)."""

    data: bytearray = field(default_factory=bytearray)
    views: list = field(default_factory=list)
    accessors: list = field(default_factory=list)

    def add(self, array: np.ndarray, *, target: int | None = None, bounds: bool = False) -> int:
        """Append ``array (count, n)`` (or ``(count,)``) as one accessor; returns its index.
        ``bounds``: store per-component min/max (required for POSITION and animation inputs)."""
        a = np.ascontiguousarray(array)
        if a.dtype not in _COMPONENT:
            raise TypeError(f"glTF buffer: unsupported dtype {a.dtype}")
        count = a.shape[0]
        flat = a.reshape(count, -1)
        offset = len(self.data)
        self.data += a.tobytes()
        self.data += b"\0" * (-len(self.data) % 4)
        self.views.append(pygltflib.BufferView(buffer=0, byteOffset=offset, byteLength=a.nbytes, target=target))
        accessor = pygltflib.Accessor(
            bufferView=len(self.views) - 1,
            componentType=_COMPONENT[a.dtype],
            count=count,
            type=_TYPE[flat.shape[1]],
        )
        if bounds:
            accessor.min = [float(x) if a.dtype.kind == "f" else int(x) for x in flat.min(0)]
            accessor.max = [float(x) if a.dtype.kind == "f" else int(x) for x in flat.max(0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def positions(self, v: np.ndarray) -> int:
        return self.add(v.astype(np.float32), target=pygltflib.ARRAY_BUFFER, bounds=True)

    def indices(self, faces: np.ndarray, num_vertices: int) -> int:
        dtype = np.uint16 if num_vertices < 65535 else np.uint32
        return self.add(faces.reshape(-1).astype(dtype), target=pygltflib.ELEMENT_ARRAY_BUFFER)


def _np(x, dtype=np.float64) -> np.ndarray:
    return np.asarray(x.detach().cpu().numpy() if hasattr(x, "detach") else x, dtype=dtype)


def _check_mesh(vertices, faces, what: str) -> tuple[np.ndarray, np.ndarray]:
    v, f = _np(vertices), _np(faces, np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"{what}: vertices must be (V, 3) with V > 0, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"{what}: faces must be (F, 3) indices into {len(v)} vertices, got {f.shape}")
    return v, f


def _has_procedural_params(motion: GraspMotion) -> bool:
    return motion.body_model == "procedural" and {"angles", "transl", "betas"} <= set(motion.body_params)


def _procedural_body(motion: GraspMotion, k: int) -> dict[str, np.ndarray]:
    """The skinned procedural body of sample ``k`` (z-up, float64): ``vertices (V, 3)`` and
    ``normals (V, 3)`` of the rest-pose skin, ``faces (F, 3)``, ``vertex_bones (V,)``,
    ``offsets (52, 3)`` parent → joint rest offsets, ``rest_joints (52, 3)``, ``local (T, 52, 3, 3)``
    local rotations, ``root (T, 3)`` pelvis positions."""
    from graspgen.body.procedural import NUM_ALL_JOINTS, NUM_SHAPE_PARAMS, ProceduralBody
    from graspgen.geometry.rotations import euler_to_matrix

    p = motion.body_params
    t = motion.num_frames
    expected = {
        "angles": (motion.num_samples, t, NUM_ALL_JOINTS, 3),
        "transl": (motion.num_samples, t, 3),
        "betas": (motion.num_samples, NUM_SHAPE_PARAMS),
    }
    for key, shape in expected.items():
        if tuple(p[key].shape) != shape:
            raise ValueError(f"motion body_params[{key!r}] has shape {tuple(p[key].shape)}, expected {shape}")
    body = ProceduralBody()
    betas = p["betas"][k : k + 1].detach().cpu().float()
    with torch.no_grad():
        rest = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3), torch.zeros(1, 3), betas, return_vertices=True)
        start, end, _ = body.capsules(rest.all_joints, rest.rotations, betas)
        offsets = body.scaled_offsets(betas.double(), 1)[0][0].numpy()
    vertices = rest.vertices[0].double().numpy()
    per = len(vertices) // len(body.capsule_bones)  # skin_vertices: capsule-major, `per` vertices each
    rest_joints = rest.all_joints[0].double().numpy()
    local = euler_to_matrix(p["angles"][k].detach().cpu().double()).numpy()
    # The rest pelvis stands at its rest height; transl moves it (as in forward_rotations).
    root = rest_joints[0] + p["transl"][k].detach().cpu().double().numpy()
    return {
        "vertices": vertices,
        "normals": _capsule_normals(vertices, start[0].double().numpy(), end[0].double().numpy(), per),
        "faces": body.faces.numpy(),
        "vertex_bones": np.repeat(body.capsule_bones.numpy(), per),
        "offsets": offsets,
        "rest_joints": rest_joints,
        "local": local,
        "root": root,
    }


def _material(name: str, srgb, roughness: float, double_sided: bool) -> pygltflib.Material:
    return pygltflib.Material(
        name=name,
        pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
            baseColorFactor=_srgb_to_linear(srgb), metallicFactor=0.0, roughnessFactor=roughness
        ),
        doubleSided=double_sided,
    )


def _add_skinned_body(g: pygltflib.GLTF2, b: _Bin, body: dict, times: int) -> None:
    """The skinned capsule body: mesh node, 52 joint nodes, skin and animation channels (y-up)."""
    from graspgen.body.procedural import ALL_JOINT_NAMES, ALL_JOINT_PARENTS

    v = _y_up(body["vertices"])
    n = len(v)
    joints = np.zeros((n, 4), dtype=np.uint8)
    joints[:, 0] = body["vertex_bones"]
    weights = np.zeros((n, 4), dtype=np.float32)
    weights[:, 0] = 1.0
    attributes = pygltflib.Attributes(
        POSITION=b.positions(v),
        NORMAL=b.add(_y_up(body["normals"]).astype(np.float32), target=pygltflib.ARRAY_BUFFER),
        JOINTS_0=b.add(joints, target=pygltflib.ARRAY_BUFFER),
        WEIGHTS_0=b.add(weights, target=pygltflib.ARRAY_BUFFER),
    )
    g.materials.append(_material("body", _BODY_SRGB, 0.6, False))
    prim = pygltflib.Primitive(
        attributes=attributes, indices=b.indices(body["faces"], n), material=len(g.materials) - 1
    )
    g.meshes.append(pygltflib.Mesh(name="body", primitives=[prim]))

    # The mesh node is a root node: glTF ignores a skinned mesh node's own transform and parents.
    mesh_node = len(g.nodes)
    first = mesh_node + 1
    g.nodes.append(pygltflib.Node(name="body", mesh=len(g.meshes) - 1, skin=len(g.skins)))
    offsets = _y_up(body["offsets"])
    root = _y_up(body["root"])
    quats = _continuous(quaternions_xyzw(_y_up_rotations(body["local"])))  # (T, 52, 4)
    # The nodes hold frame 0's pose (what a viewer shows without playing the animation); the bind
    # pose, the T-pose, is in the inverse bind matrices.
    for j, name in enumerate(ALL_JOINT_NAMES):
        translation = (root[0] if j == 0 else offsets[j]).tolist()
        g.nodes.append(pygltflib.Node(name=name, translation=translation, rotation=quats[0, j].tolist()))
    for j, parent in enumerate(ALL_JOINT_PARENTS):
        if j > 0:
            g.nodes[first + parent].children.append(first + j)
    # Bones are world-aligned in the rest pose, so each bind matrix is a pure translation.
    ibm = np.tile(np.eye(4), (len(ALL_JOINT_NAMES), 1, 1))
    ibm[:, :3, 3] = -_y_up(body["rest_joints"])
    g.skins.append(
        pygltflib.Skin(
            name="body",
            joints=list(range(first, first + len(ALL_JOINT_NAMES))),
            skeleton=first,
            # glTF matrices are column-major
            inverseBindMatrices=b.add(ibm.transpose(0, 2, 1).reshape(-1, 16).astype(np.float32)),
        )
    )
    g.scenes[0].nodes += [mesh_node, first]

    anim = g.animations[0]
    for j in range(len(ALL_JOINT_NAMES)):
        anim.samplers.append(
            pygltflib.AnimationSampler(
                input=times, output=b.add(quats[:, j].astype(np.float32)), interpolation="LINEAR"
            )
        )
        target = pygltflib.AnimationChannelTarget(node=first + j, path="rotation")
        anim.channels.append(pygltflib.AnimationChannel(sampler=len(anim.samplers) - 1, target=target))
    anim.samplers.append(
        pygltflib.AnimationSampler(input=times, output=b.add(root.astype(np.float32)), interpolation="LINEAR")
    )
    target = pygltflib.AnimationChannelTarget(node=first, path="translation")
    anim.channels.append(pygltflib.AnimationChannel(sampler=len(anim.samplers) - 1, target=target))


def _add_morph_body(g: pygltflib.GLTF2, b: _Bin, vertices: np.ndarray, faces: np.ndarray, times: int) -> None:
    """A body surface ``vertices (T, V, 3)`` (z-up) as morph targets: base frame 0, target t − 1 =
    frame t's displacement, weights animated one-hot so that LINEAR blending interpolates frames.

    No normals: the shading normals of a deforming surface would need a normal target per frame
    as well; without them viewers compute flat normals (the glTF rule)."""
    v = _y_up(vertices)
    frames, n = v.shape[:2]
    targets = [{"POSITION": b.positions(v[t] - v[0])} for t in range(1, frames)]
    g.materials.append(_material("body", _BODY_SRGB, 0.6, False))
    prim = pygltflib.Primitive(
        attributes=pygltflib.Attributes(POSITION=b.positions(v[0])),
        indices=b.indices(faces, n),
        material=len(g.materials) - 1,
        targets=targets or None,
    )
    names = [f"frame_{t:03d}" for t in range(1, frames)]
    # extras.targetNames: the de-facto convention for morph target names (Blender, three.js).
    mesh = pygltflib.Mesh(name="body", primitives=[prim])
    if names:
        mesh.weights, mesh.extras = [0.0] * len(names), {"targetNames": names}
    g.meshes.append(mesh)
    g.nodes.append(pygltflib.Node(name="body", mesh=len(g.meshes) - 1))
    g.scenes[0].nodes.append(len(g.nodes) - 1)
    if frames < 2:
        return
    weights = np.zeros((frames, frames - 1), dtype=np.float32)
    weights[np.arange(1, frames), np.arange(frames - 1)] = 1.0
    anim = g.animations[0]
    anim.samplers.append(
        pygltflib.AnimationSampler(input=times, output=b.add(weights.reshape(-1)), interpolation="LINEAR")
    )
    target = pygltflib.AnimationChannelTarget(node=len(g.nodes) - 1, path="weights")
    anim.channels.append(pygltflib.AnimationChannel(sampler=len(anim.samplers) - 1, target=target))


def _add_static_mesh(g: pygltflib.GLTF2, b: _Bin, name: str, vertices, faces, srgb, roughness: float) -> None:
    """A static mesh node (z-up vertices converted), flat-shaded (no normals: viewers compute flat
    ones, right for boxes and fine for dense scans), lit from both sides (winding unknown)."""
    v, f = _check_mesh(vertices, faces, f"motion {name} mesh")
    g.materials.append(_material(name, srgb, roughness, True))
    prim = pygltflib.Primitive(
        attributes=pygltflib.Attributes(POSITION=b.positions(_y_up(v))),
        indices=b.indices(f, len(v)),
        material=len(g.materials) - 1,
    )
    g.meshes.append(pygltflib.Mesh(name=name, primitives=[prim]))
    g.nodes.append(pygltflib.Node(name=name, mesh=len(g.meshes) - 1))
    g.scenes[0].nodes.append(len(g.nodes) - 1)


def motion_gltf(
    motion: GraspMotion, k: int = 0, *, include_object: bool = True, include_support: bool = True
) -> pygltflib.GLTF2:
    """The glTF document of sample ``k`` of ``motion``, its binary buffer attached
    (``gltf.binary_blob()``); see the module docstring for what it holds.

    Nodes: ``body`` (the mesh), with the procedural body also the joints (:data:`ALL_JOINT_NAMES`,
    ``pelvis`` the skeleton's root), ``object`` and ``support`` when the motion has them and they
    are included. One animation, ``sample_<k>``, ``T`` keyframes at ``t / fps``.

    Raises:
        ValueError: ``k`` out of range; a motion without a body surface (marker-only); body
            parameters or meshes of the wrong shape.
    """
    if not 0 <= k < motion.num_samples:
        raise ValueError(
            f"sample {k} out of range: the motion has {motion.num_samples} samples (0..{motion.num_samples - 1})"
        )
    fps = float(motion.fps)
    if not fps > 0:
        raise ValueError(f"motion fps must be positive, got {fps}")
    from graspgen import __version__

    frames = motion.num_frames
    g = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0", generator=f"graspgen {__version__}"),
        scene=0,
        scenes=[
            pygltflib.Scene(
                name="graspgen motion",
                nodes=[],
                extras={"sample": k, "frames": frames, "fps": fps, "up": "y (graspgen z-up: (x, y, z) -> (x, z, -y))"},
            )
        ],
        animations=[pygltflib.Animation(name=f"sample_{k}", samplers=[], channels=[])],
    )
    b = _Bin()
    procedural = _has_procedural_params(motion)
    # The keyframe times, shared by every sampler (a one-frame surface has no animation: none).
    times = b.add((np.arange(frames) / fps).astype(np.float32), bounds=True) if procedural or frames > 1 else -1
    if procedural:
        _add_skinned_body(g, b, _procedural_body(motion, k), times)
    elif motion.body_vertices is not None and motion.body_faces is not None:
        bv = _np(motion.body_vertices[k])
        if bv.ndim != 3 or bv.shape[0] != frames or bv.shape[2] != 3:
            raise ValueError(f"motion body_vertices[{k}] has shape {bv.shape}, expected ({frames}, V, 3)")
        _, faces = _check_mesh(bv[0], motion.body_faces, "motion body")
        _add_morph_body(g, b, bv, faces, times)
    else:
        raise ValueError(
            "a glTF export needs a body surface: procedural body_params (angles, transl, betas) with "
            "body_model='procedural', or body_vertices (K, T, V, 3) and body_faces (e.g. an SMPL-X fit); "
            f"this motion (body_model={motion.body_model!r}) has markers only"
        )
    if not g.animations[0].channels:
        g.animations = []  # a one-frame surface: nothing moves
    if include_object and motion.object_vertices is not None and motion.object_faces is not None:
        _add_static_mesh(g, b, "object", motion.object_vertices, motion.object_faces, _OBJECT_SRGB, 0.5)
    if include_support and motion.support_vertices is not None and motion.support_faces is not None:
        _add_static_mesh(g, b, "support", motion.support_vertices, motion.support_faces, _SUPPORT_SRGB, 0.9)
    g.bufferViews, g.accessors = b.views, b.accessors
    g.buffers = [pygltflib.Buffer(byteLength=len(b.data))]
    g.set_binary_blob(bytes(b.data))
    return g


def motion_glb_bytes(
    motion: GraspMotion, k: int = 0, *, include_object: bool = True, include_support: bool = True
) -> bytes:
    """:func:`motion_gltf` as the bytes of a ``.glb`` file."""
    g = motion_gltf(motion, k, include_object=include_object, include_support=include_support)
    return b"".join(g.save_to_bytes())


def write_motion_glb(
    path: str | os.PathLike,
    motion: GraspMotion,
    k: int = 0,
    *,
    include_object: bool = True,
    include_support: bool = True,
) -> Path:
    """Write sample ``k`` of ``motion`` as an animated ``.glb`` (atomically); returns the path.

    Open it in Blender (File → Import → glTF 2.0; the importer turns y-up back into z-up) or any
    glTF viewer (three.js's GLTFLoader + AnimationMixer, https://gltf-viewer.donmccurdy.com).

    Raises:
        ValueError: ``path`` does not end in ``.glb``; and as :func:`motion_gltf`.
    """
    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise ValueError(f"{path}: an animated glTF export is a binary .glb file (the path must end in .glb)")
    data = motion_glb_bytes(motion, k, include_object=include_object, include_support=include_support)
    return atomic_write_bytes(path, data)
