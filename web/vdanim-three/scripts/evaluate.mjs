// Evaluate a vdanim export in Node with three.js (GLTFLoader) and the runtime
// (dist/three/character.js, `npm run build` first), on the CPU:
//   node scripts/evaluate.mjs CASES.json OUT.bin
// CASES.json: {"file": "shot.glb", "cases": [{"direction": [x, y, z], "time": t | null}, ...]}.
// For each case the runtime sets the morph influences and the joints (VdanimCharacter.evaluate
// + apply), and three.js's Mesh/SkinnedMesh.getVertexPosition gives every vertex (morphs in
// bind space, then the skin): OUT.bin is cases × V × 3 float64, little-endian; stdout is JSON
// {vertices, cases, morphs: [[...] per case], ms: per-case runtime script time}.
import { readFile, writeFile } from "node:fs/promises";
import { basename, dirname, resolve } from "node:path";
import { LoadingManager, Vector3 } from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { VdanimCharacter } from "../dist/three/character.js";

// three's FileLoader reports progress with the browser's ProgressEvent (data: URIs of .gltf
// buffers go through it); Node has Event but not ProgressEvent
globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) { super(type); Object.assign(this, init); }
};
const [casesFile, outFile] = process.argv.slice(2);
if (!casesFile || !outFile) {
  console.error("usage: node scripts/evaluate.mjs CASES.json OUT.bin");
  process.exit(2);
}
const spec = JSON.parse(await readFile(casesFile, "utf8"));
const file = resolve(dirname(casesFile), spec.file);
const data = await readFile(file);
const loader = new GLTFLoader(new LoadingManager());
let input = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
if (file.endsWith(".gltf")) {            // inline the .bin buffers as data URIs
  const json = JSON.parse(data.toString("utf8"));
  for (const b of json.buffers ?? []) {
    if (b.uri && !b.uri.startsWith("data:")) {
      const bin = await readFile(resolve(dirname(file), decodeURIComponent(b.uri)));
      b.uri = "data:application/octet-stream;base64," + bin.toString("base64");
    }
  }
  input = JSON.stringify(json);
}
const gltf = await new Promise((ok, fail) => loader.parse(input, dirname(file) + "/", ok, fail));
const character = await VdanimCharacter.fromGLTF(gltf);
const mesh = character.mesh;
const V = mesh.geometry.attributes.position.count;
const out = new Float64Array(spec.cases.length * V * 3);
const v = new Vector3();
const morphs = [];
const ms = [];
spec.cases.forEach((c, i) => {
  const t0 = performance.now();
  const state = character.evaluate(c.direction, c.time ?? undefined);
  character.apply(state);
  ms.push(performance.now() - t0);
  morphs.push(Array.from(state.morphs));
  gltf.scene.updateMatrixWorld(true);
  if (mesh.skeleton) mesh.skeleton.update();
  for (let k = 0; k < V; k++) {
    mesh.getVertexPosition(k, v);
    out[3 * (i * V + k)] = v.x; out[3 * (i * V + k) + 1] = v.y; out[3 * (i * V + k) + 2] = v.z;
  }
});
await writeFile(outFile, Buffer.from(out.buffer));
console.log(JSON.stringify({ file: basename(file), vertices: V, cases: spec.cases.length, morphs, ms }));
