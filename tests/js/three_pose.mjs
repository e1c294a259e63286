// Play a .glb's first animation with three.js (GLTFLoader + AnimationMixer, in Node, no DOM) and
// print, at each requested time, the world positions of its bones and of some mesh vertices.
//
//   node tests/js/three_pose.mjs FILE.glb T1 T2 ... [--mesh NAME] [--vertices I,J,K]
//
// Vertices are those of the mesh named NAME (default "body"), posed by three.js itself
// (Mesh.getVertexPosition: morph targets, then skinning for a SkinnedMesh), in world space.
// Output (JSON, positions in the file's y-up frame):
//   { "animations": [{ "name", "duration", "tracks" }], "times": [...],
//     "bones": { NAME: [[x, y, z] per time] }, "mesh": { "name", "type", "morph_targets" },
//     "vertices": { I: [[x, y, z] per time] } }
import { readFile } from 'node:fs/promises';
import { AnimationMixer, LoopOnce, Vector3 } from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

function parseArgs(argv) {
  const out = { file: null, times: [], mesh: 'body', vertices: [] };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (a === '--mesh') out.mesh = argv[++i];
    else if (a === '--vertices') out.vertices = argv[++i].split(',').filter((s) => s !== '').map(Number);
    else if (out.file === null) out.file = a;
    else out.times.push(Number(a));
  }
  if (out.file === null || out.times.some(Number.isNaN) || out.vertices.some((v) => !Number.isInteger(v))) {
    console.error('usage: node three_pose.mjs FILE.glb T1 T2 ... [--mesh NAME] [--vertices I,J,K]');
    process.exit(2);
  }
  return out;
}

function load(bytes) {
  const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  return new Promise((resolve, reject) => new GLTFLoader().parse(buffer, '', resolve, reject));
}

const args = parseArgs(process.argv.slice(2));
let gltf;
try {
  gltf = await load(await readFile(args.file));
} catch (e) {
  console.error(`three_pose: ${args.file}: ${e && e.message ? e.message : e}`);
  process.exit(1);
}
const scene = gltf.scene;
const bones = [];
let mesh = null;
scene.traverse((o) => {
  if (o.isBone) bones.push(o);
  if (o.isMesh && mesh === null && o.name === args.mesh) mesh = o;
});
if (args.vertices.length && mesh === null) {
  console.error(`three_pose: ${args.file}: no mesh named ${JSON.stringify(args.mesh)}`);
  process.exit(1);
}
const count = mesh ? mesh.geometry.attributes.position.count : 0;
const bad = args.vertices.filter((v) => v < 0 || v >= count);
if (bad.length) {
  console.error(`three_pose: vertices ${bad} out of range: mesh ${args.mesh} has ${count}`);
  process.exit(2);
}

const mixer = new AnimationMixer(scene);
const clip = gltf.animations[0];
// Played once and held at its end, so that t = duration shows the last frame (a looping action
// would wrap round to the first).
if (clip) {
  const action = mixer.clipAction(clip);
  action.setLoop(LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
}
const result = {
  animations: gltf.animations.map((c) => ({ name: c.name, duration: c.duration, tracks: c.tracks.length })),
  times: args.times,
  bones: Object.fromEntries(bones.map((b) => [b.name, []])),
  mesh: mesh && {
    name: mesh.name,
    type: mesh.type,
    morph_targets: (mesh.geometry.morphAttributes.position || []).length,
  },
  vertices: Object.fromEntries(args.vertices.map((v) => [v, []])),
};
const p = new Vector3();
for (const t of args.times) {
  mixer.setTime(t);
  scene.updateMatrixWorld(true);
  for (const b of bones) result.bones[b.name].push(b.getWorldPosition(p).toArray());
  for (const v of args.vertices) result.vertices[v].push(mesh.getVertexPosition(v, p).applyMatrix4(mesh.matrixWorld).toArray());
}
console.log(JSON.stringify(result));
