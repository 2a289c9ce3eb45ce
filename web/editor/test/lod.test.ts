import { describe, expect, it } from "vitest";
import * as THREE from "three";
import { ORBIT_DETAIL, compact, gather, orbitIndex } from "../src/lod";

/** a closed sphere (its triangles first) and an open bowl (a hemisphere) beside it, one
 * vertex array */
function scene(): { positions: Float32Array; faces: Uint32Array; closed: number; nSphere: number } {
  const g = new THREE.SphereGeometry(1, 64, 48);
  const d = new THREE.SphereGeometry(0.8, 64, 24, 0, 2 * Math.PI, 0, Math.PI / 2);
  d.translate(3, 0, 0);
  const pa = g.getAttribute("position").array as Float32Array;
  const pb = d.getAttribute("position").array as Float32Array;
  const positions = new Float32Array(pa.length + pb.length);
  positions.set(pa); positions.set(pb, pa.length);
  const ia = Array.from(g.getIndex()!.array);
  const ib = Array.from(d.getIndex()!.array).map((i) => i + pa.length / 3);
  return { positions, faces: new Uint32Array([...ia, ...ib]), closed: ia.length / 3, nSphere: pa.length / 3 };
}

describe("the orbit's level of detail (meshoptimizer's simplifier)", () => {
  it("keeps ORBIT_DETAIL of each part's triangles, on the part's own vertices", async () => {
    const { positions, faces, closed, nSphere } = scene();
    const lod = await orbitIndex(faces, closed, positions);
    expect(lod).not.toBeNull();
    const { index, groups } = lod!;
    expect(groups.map((g) => g.materialIndex)).toEqual([0, 1]);
    expect(groups[0].start).toBe(0);
    expect(groups[1].start).toBe(groups[0].count);
    expect(groups[0].count + groups[1].count).toBe(index.length);
    const parts = [3 * closed, faces.length - 3 * closed];
    groups.forEach((g, k) => {
      expect(g.count % 3).toBe(0);
      expect(g.count).toBeGreaterThan(0.6 * ORBIT_DETAIL * parts[k]);
      expect(g.count).toBeLessThanOrEqual((ORBIT_DETAIL + 0.01) * parts[k]);
    });
    // the sphere's triangles stay on the sphere's vertices, the bowl's on the bowl's
    for (let i = 0; i < groups[0].count; i++) expect(index[i]).toBeLessThan(nSphere);
    for (let i = groups[0].count; i < index.length; i++) expect(index[i]).toBeGreaterThanOrEqual(nSphere);
    // no degenerate triangle
    for (let t = 0; t < index.length; t += 3) {
      expect(new Set([index[t], index[t + 1], index[t + 2]]).size).toBe(3);
    }
  });

  it("keeps the shape: the coarse sphere's vertices on the sphere, its extent and area close", async () => {
    const { positions, faces, closed } = scene();
    const { index, groups } = (await orbitIndex(faces, closed, positions))!;
    const used = new Set(Array.from(index.subarray(0, groups[0].count)));
    const box = new THREE.Box3();
    let area = 0;
    const a = new THREE.Vector3(), b = new THREE.Vector3(), c = new THREE.Vector3();
    for (const i of used) {
      a.fromArray(positions, 3 * i);
      expect(a.length()).toBeCloseTo(1, 6);          // existing vertices, not new ones
      box.expandByPoint(a);
    }
    for (let t = 0; t < groups[0].count; t += 3) {
      a.fromArray(positions, 3 * index[t]); b.fromArray(positions, 3 * index[t + 1]);
      c.fromArray(positions, 3 * index[t + 2]);
      area += b.clone().sub(a).cross(c.clone().sub(a)).length() / 2;
    }
    expect(box.min.x).toBeLessThan(-0.97);
    expect(box.max.y).toBeGreaterThan(0.97);
    expect(area).toBeGreaterThan(0.95 * 4 * Math.PI);   // the sphere's area, less the facets'
    expect(area).toBeLessThan(4 * Math.PI);
  });
});

describe("the coarse mesh on its own vertices", () => {
  it("renumbers the index onto the vertices it uses, in order, and gathers their rows", () => {
    const draw = { index: new Uint32Array([4, 9, 2, 2, 9, 7]), groups: [{ start: 0, count: 6, materialIndex: 0 }] };
    const c = compact(draw, 12);
    expect(Array.from(c.vertices)).toEqual([2, 4, 7, 9]);
    expect(Array.from(c.index)).toEqual([1, 3, 0, 0, 3, 2]);
    for (let k = 0; k < c.index.length; k++) expect(c.vertices[c.index[k]]).toBe(draw.index[k]);
    const rows = new Float32Array(36).map((_, i) => i);
    const g = gather(rows, c.vertices);
    expect(Array.from(g.subarray(3, 6))).toEqual([12, 13, 14]);   // vertex 4's row
  });
});
