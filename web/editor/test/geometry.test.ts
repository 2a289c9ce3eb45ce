import { describe, expect, it } from "vitest";
import {
  MAX_ZOOM, ancestry, chainBetween, childrenOf, fitView, pickJointByRay, rms, toPanel, toSketch, zoomAbout,
} from "../src/geometry";

// a small skeleton: 0 pelvis → 1 spine → 2 neck → 3 head; 1 → 4 L_shoulder → 5 L_elbow; 0 → 6 L_hip
const PARENTS = [-1, 0, 1, 2, 1, 4, 0];

describe("sketch ↔ panel coordinates", () => {
  it("round-trip through any zoom and pan", () => {
    for (const v of [{ s: 1, ox: 0, oy: 0 }, { s: 0.37, ox: -120.5, oy: 33 }, { s: 12.5, ox: 400, oy: -9000 }]) {
      for (const [x, y] of [[0, 0], [512, 384], [-3.25, 1e4]]) {
        const [px, py] = toPanel(v, x, y);
        const [bx, by] = toSketch(v, px, py);
        expect(bx).toBeCloseTo(x, 9);
        expect(by).toBeCloseTo(y, 9);
      }
    }
  });

  it("fit shows the whole sketch centred in the panel", () => {
    const v = fitView(1000, 500, 800, 600);
    const [x0, y0] = toPanel(v, 0, 0), [x1, y1] = toPanel(v, 1000, 500);
    expect(x0).toBeGreaterThanOrEqual(0);
    expect(x1).toBeLessThanOrEqual(800);
    expect((x0 + x1) / 2).toBeCloseTo(400, 9);
    expect((y0 + y1) / 2).toBeCloseTo(300, 9);
    expect(x1 - x0).toBeCloseTo(0.96 * 800, 9);   // width-limited
    expect(y1 - y0).toBeLessThan(600);
  });

  it("zoom keeps the sketch pixel under the cursor, clamped", () => {
    const v = { s: 2, ox: 10, oy: 20 };
    const under = toSketch(v, 300, 150);
    const z = zoomAbout(v, 300, 150, 3.7);
    expect(z.s).toBeCloseTo(7.4, 12);
    const after = toSketch(z, 300, 150);
    expect(after[0]).toBeCloseTo(under[0], 9);
    expect(after[1]).toBeCloseTo(under[1], 9);
    const big = zoomAbout(v, 0, 0, 1e6);
    expect(big.s).toBe(MAX_ZOOM);
    expect(toSketch(big, 0, 0)[0]).toBeCloseTo(toSketch(v, 0, 0)[0], 9);
  });
});

describe("picking a joint by a ray", () => {
  const joints = new Float32Array([
    0, 1, 0,      // 0
    0, 1.5, 0,    // 1
    0.3, 1.5, 0,  // 2
    0, 1, -2,     // 3: behind 0 along -z
  ]);

  it("picks the joint the ray passes through, the nearest first", () => {
    // from the front (z = 5) straight at joint 0: joint 3 is on the same ray, further away
    expect(pickJointByRay([0, 1, 5], [0, 0, -1], joints, 0.05)).toBe(0);
    // from behind, joint 3 is the nearer
    expect(pickJointByRay([0, 1, -5], [0, 0, 2], joints, 0.05)).toBe(3);
  });

  it("a ray through the camera's eye toward a projected joint picks it", () => {
    const eye = [2, 3, 4];
    const target = [0.3, 1.5, 0];
    const dir = target.map((t, k) => t - eye[k]);
    expect(pickJointByRay(eye, dir, joints, 0.02)).toBe(2);
  });

  it("prefers the joint nearest the ray to a nearer one at the rim (a wrist among fingers)", () => {
    // joint 0 on the ray 5 m away; a "finger" 0.04 m off the ray, 1 m nearer the eye
    const js = new Float32Array([0, 1, 0, 0.04, 1, 1]);
    expect(pickJointByRay([0, 1, 5], [0, 0, -1], js, 0.05)).toBe(0);
    // only the finger within reach: it is picked
    expect(pickJointByRay([0.03, 1, 5], [0, 0, -1], js, 0.02)).toBe(1);
  });

  it("misses beyond the radius, behind the origin, and outside `only`", () => {
    expect(pickJointByRay([0.2, 1.25, 5], [0, 0, -1], joints, 0.05)).toBe(-1);
    expect(pickJointByRay([0, 1, 5], [0, 0, 1], joints, 0.05)).toBe(-1);   // looking away
    expect(pickJointByRay([0, 1, 5], [0, 0, -1], joints, 0.05, new Set([3]))).toBe(3);
    expect(() => pickJointByRay([0, 0, 0], [0, 0, 0], joints, 1)).toThrow(/direction is zero/);
  });
});

describe("the joint hierarchy", () => {
  it("children and ancestry agree with the parent table", () => {
    const kids = childrenOf(PARENTS);
    expect(kids[0]).toEqual([1, 6]);
    expect(kids[1]).toEqual([2, 4]);
    kids.forEach((c, j) => c.forEach((k) => expect(PARENTS[k]).toBe(j)));
    expect(ancestry(PARENTS, 5)).toEqual([0, 1, 4, 5]);
    expect(() => ancestry([1, 0], 0)).toThrow(/cycle/);
  });

  it("shift-click chains run root first in either click order", () => {
    expect(chainBetween(PARENTS, 1, 5)).toEqual([1, 4, 5]);
    expect(chainBetween(PARENTS, 5, 1)).toEqual([1, 4, 5]);
    expect(chainBetween(PARENTS, 0, 3)).toEqual([0, 1, 2, 3]);
    expect(chainBetween(PARENTS, 3, 5)).toBeNull();   // different branches
    expect(chainBetween(PARENTS, 2, 2)).toBeNull();
  });

  it("rms", () => {
    expect(rms([3, 4])).toBeCloseTo(Math.sqrt(12.5), 12);
    expect(Number.isNaN(rms([]))).toBe(true);
  });
});
