import { readFileSync } from "node:fs";
import { describe, expect, it } from "vitest";
import { ViewSphere } from "vdanim-three";
import { blendFor, sphereState, vertexNormals } from "../src/sphere";

/** a unit cube, 12 triangles wound outward (its corners at 0/1) */
const CUBE_V = [0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 1, 1, 1, 1, 0, 1, 1];
const CUBE_F = [0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3];

/** a view sphere of six keys (the shared test vectors' hull) */
function hull(): ViewSphere {
  const url = new URL("../../vdanim-three/test/vectors/viewsphere_hull_axes.json", import.meta.url);
  return new ViewSphere(JSON.parse(readFileSync(url, "utf8")).cases[0].data);
}

function rotateZ(v: ArrayLike<number>, a: number): Float32Array {
  const out = new Float32Array(v.length);
  const [c, s] = [Math.cos(a), Math.sin(a)];
  for (let i = 0; i < v.length; i += 3) {
    out[i] = c * v[i] - s * v[i + 1]; out[i + 1] = s * v[i] + c * v[i + 1]; out[i + 2] = v[i + 2];
  }
  return out;
}

describe("the view sphere's blended normals", () => {
  it("vertexNormals points each cube corner out along its diagonal", () => {
    const n = vertexNormals(CUBE_V, CUBE_F);
    for (let i = 0; i < 8; i++) {
      const out = [0, 1, 2].map((k) => (CUBE_V[3 * i + k] - 0.5) * 2);   // ±1 per axis
      const dot = (n[3 * i] * out[0] + n[3 * i + 1] * out[1] + n[3 * i + 2] * out[2]) / Math.sqrt(3);
      expect(Math.hypot(n[3 * i], n[3 * i + 1], n[3 * i + 2])).toBeCloseTo(1, 6);
      expect(dot).toBeGreaterThan(0.8);      // area-weighted: near the diagonal, outward
    }
  });

  it("blends the keys' normals with the positions' weights: a key's own normals at its view, and near the normals of the blended mesh between keys", () => {
    const sphere = hull();
    // six keys: the cube turned about z by a different angle each
    const keys = Array.from({ length: sphere.nKeys }, (_, k) => rotateZ(CUBE_V, 0.05 * k));
    const s = sphereState(sphere, keys.map((_, k) => `k${k}`), keys, null, CUBE_F, 0);
    const pos = new Float32Array(CUBE_V.length), nrm = new Float32Array(CUBE_V.length);
    const eye = Array.from(sphere.points.subarray(6, 9));             // key 2's viewpoint
    const w = blendFor(s, eye, pos, nrm);
    expect(w.idx.length).toBeGreaterThan(0);
    const mine = vertexNormals(keys[2], CUBE_F);
    for (let i = 0; i < nrm.length; i++) expect(nrm[i]).toBeCloseTo(mine[i], 5);
    // between keys: within a degree of the normals recomputed from the blended positions
    blendFor(s, [0.3, 0.4, 0.87], pos, nrm);
    const ref = vertexNormals(pos, CUBE_F);
    for (let i = 0; i < 8; i++) {
      const a = [nrm[3 * i], nrm[3 * i + 1], nrm[3 * i + 2]], b = [ref[3 * i], ref[3 * i + 1], ref[3 * i + 2]];
      const cos = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / Math.hypot(...a) / Math.hypot(...b);
      expect(Math.acos(Math.min(1, cos)) * 180 / Math.PI).toBeLessThan(1);
    }
  });
});
