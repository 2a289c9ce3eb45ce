/**
 * Feature 6, the view sphere in the 3D view: the key viewpoints as dots on a sphere around
 * the character with the hull's triangles, and the character blended live for the direction
 * the view is orbited to — the same weights and vertex blend the glTF runtime uses
 * (`vdanim-three`'s `ViewSphere.weights` and `blendVertices`, checked against Python on
 * shared vectors), on the key meshes the server sends once (`/api/viewsphere/meshes`).
 */
import * as THREE from "three";
import { ViewSphere, blendVertices, type Weights } from "vdanim-three";
import { getBinary, untilBuilt, type BuildState } from "./api";

export interface SphereState {
  sphere: ViewSphere;
  sketches: string[];
  keys: Float32Array[];
  base: Float32Array | null;
  /** each key's vertex normals (and the base's), computed once: an orbit frame blends them
   * with the positions' weights instead of recomputing normals from the blended mesh (that
   * took 8 ms of a frame on the mannequin, 48k triangles) */
  keyNormals: Float32Array[];
  baseNormals: Float32Array | null;
  generation: number;
}

/**
 * Area-weighted vertex normals (V × 3, unit; 0 for a vertex of no face) of `positions`
 * (V × 3) and triangle `faces` (F × 3): each face adds its cross product (twice its area
 * along its normal) to its three corners — what three.js's `computeVertexNormals` gives.
 */
export function vertexNormals(positions: ArrayLike<number>, faces: ArrayLike<number>): Float32Array {
  const n = new Float32Array(positions.length);
  const p = positions;
  for (let f = 0; f < faces.length; f += 3) {
    const a = 3 * faces[f], b = 3 * faces[f + 1], c = 3 * faces[f + 2];
    const ux = p[b] - p[a], uy = p[b + 1] - p[a + 1], uz = p[b + 2] - p[a + 2];
    const vx = p[c] - p[a], vy = p[c + 1] - p[a + 1], vz = p[c + 2] - p[a + 2];
    const x = uy * vz - uz * vy, y = uz * vx - ux * vz, z = ux * vy - uy * vx;
    for (const i of [a, b, c]) { n[i] += x; n[i + 1] += y; n[i + 2] += z; }
  }
  for (let i = 0; i < n.length; i += 3) {
    const l = Math.hypot(n[i], n[i + 1], n[i + 2]);
    if (l > 0) { n[i] /= l; n[i + 1] /= l; n[i + 2] /= l; }
  }
  return n;
}

/**
 * Fetch the project's view sphere and its key meshes (throws the server's message); the
 * server builds them in the background, `progress` hears how far it is.
 */
export async function loadSphere(generation: number, faces: ArrayLike<number>,
                                 progress: (b: BuildState) => void = () => {}): Promise<SphereState> {
  const j = await untilBuilt("/api/viewsphere", progress);
  if (!j.data) throw new Error(j.build?.error ?? "the view sphere could not be built");
  const { arrays, shapes } = await getBinary("/api/viewsphere/meshes");
  const [K, V] = shapes.keys;
  const all = arrays.keys as Float32Array;
  const keys = Array.from({ length: K }, (_, k) => all.subarray(3 * V * k, 3 * V * (k + 1)));
  const base = (arrays.base as Float32Array | undefined) ?? null;
  return sphereState(new ViewSphere(j.data), j.sketches, keys, base, faces, generation);
}

/** A sphere's state from its key meshes (each V × 3) and the mesh's `faces`. */
export function sphereState(sphere: ViewSphere, sketches: string[], keys: Float32Array[],
                            base: Float32Array | null, faces: ArrayLike<number>,
                            generation: number): SphereState {
  return { sphere, sketches, keys, base, generation,
           keyNormals: keys.map((k) => vertexNormals(k, faces)),
           baseNormals: base && vertexNormals(base, faces) };
}

/** Blend the key meshes for `direction` (from the character toward the eye) into `out`,
 * and (`normals`, optional) their normals with the same weights into `normals` — unit
 * length only up to the blend (the shader normalises them per fragment). */
export function blendFor(s: SphereState, direction: ArrayLike<number>, out: Float32Array,
                         normals?: Float32Array): Weights {
  const w = s.sphere.weights(direction);
  blendVertices(s.keys, s.base, w.idx, w.w, w.rest, out);
  if (normals) blendVertices(s.keyNormals, s.baseNormals, w.idx, w.w, w.rest, normals);
  return w;
}

/** Words for weights: "front 0.62, left 0.38" (largest first). */
export function weightWords(s: SphereState, w: Weights): string {
  const parts = w.idx.map((k, i) => [s.sketches[k] ?? `key ${k}`, w.w[i]] as [string, number]);
  if (w.rest > 0) parts.push(["rest", w.rest]);
  return parts.filter((p) => p[1] > 0).sort((a, b) => b[1] - a[1])
    .map(([n, x]) => `${n} ${x.toFixed(2)}`).join(", ");
}

/** The sphere drawn around `centre` (radius r): key dots, virtual points, hull edges. */
export function sphereWidget(s: SphereState, centre: THREE.Vector3, r: number): THREE.Group {
  const g = new THREE.Group();
  const p = s.sphere.points;
  const n = p.length / 3;
  const pos = new Float32Array(3 * n);
  for (let i = 0; i < n; i++) for (let k = 0; k < 3; k++) pos[3 * i + k] = centre.getComponent(k) + r * p[3 * i + k];
  const keyGeom = new THREE.BufferGeometry();
  keyGeom.setAttribute("position", new THREE.BufferAttribute(pos.slice(0, 3 * s.sphere.nKeys), 3));
  g.add(new THREE.Points(keyGeom, new THREE.PointsMaterial({ color: 0xd03010, size: 9, sizeAttenuation: false, depthTest: false })));
  const t = s.sphere.triangles;
  const seg = new Float32Array(18 * (t.length / 3));
  for (let f = 0; f < t.length / 3; f++) {
    const c = [t[3 * f], t[3 * f + 1], t[3 * f + 2]];
    for (let e = 0; e < 3; e++) {
      const a = c[e], b = c[(e + 1) % 3];
      seg.set(pos.subarray(3 * a, 3 * a + 3), 18 * f + 6 * e);
      seg.set(pos.subarray(3 * b, 3 * b + 3), 18 * f + 6 * e + 3);
    }
  }
  const lg = new THREE.BufferGeometry();
  lg.setAttribute("position", new THREE.BufferAttribute(seg, 3));
  g.add(new THREE.LineSegments(lg, new THREE.LineBasicMaterial({ color: 0xd03010, transparent: true, opacity: 0.35, depthTest: false })));
  g.renderOrder = 3;
  return g;
}
