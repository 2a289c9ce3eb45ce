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
  generation: number;
}

/**
 * Fetch the project's view sphere and its key meshes (throws the server's message); the
 * server builds them in the background, `progress` hears how far it is.
 */
export async function loadSphere(generation: number,
                                 progress: (b: BuildState) => void = () => {}): Promise<SphereState> {
  const j = await untilBuilt("/api/viewsphere", progress);
  if (!j.data) throw new Error(j.build?.error ?? "the view sphere could not be built");
  const { arrays, shapes } = await getBinary("/api/viewsphere/meshes");
  const [K, V] = shapes.keys;
  const all = arrays.keys as Float32Array;
  const keys = Array.from({ length: K }, (_, k) => all.subarray(3 * V * k, 3 * V * (k + 1)));
  return { sphere: new ViewSphere(j.data), sketches: j.sketches, keys,
           base: (arrays.base as Float32Array | undefined) ?? null, generation };
}

/** Blend the key meshes for `direction` (from the character toward the eye) into `out`. */
export function blendFor(s: SphereState, direction: ArrayLike<number>, out: Float32Array): Weights {
  const w = s.sphere.weights(direction);
  blendVertices(s.keys, s.base, w.idx, w.w, w.rest, out);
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
