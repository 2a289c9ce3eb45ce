import { describe, expect, it } from "vitest";

import {
  InputError, KeyPoses, type Pose, blendVertices, interpolatePoses, quatBlend, quatSlerp,
} from "../src/index.js";
import { type PoseJson, type PoseVectors, type VertexVectors, maxDiff, readVectors } from "./vectors.js";

const TOL = 1e-6;

function pose(p: PoseJson): Pose {
  return { root: p.root, quats: p.quats.flat(), scales: p.scales ?? null };
}

/** The largest relative difference of bone scales from Python's (absent: every scale 1). */
function scaleDiff(got: ArrayLike<number>, want: number[] | undefined): number {
  let worst = 0;
  for (let j = 0; j < got.length; j++) {
    const w = want === undefined ? 1 : want[j];
    worst = Math.max(worst, Math.abs(got[j] - w) / w);
  }
  return worst;
}

/** The largest per-joint distance between two flat quaternion arrays, up to sign. */
function quatDiff(a: ArrayLike<number>, b: ArrayLike<number>): number {
  expect(a.length).toBe(b.length);
  let worst = 0;
  for (let o = 0; o < a.length; o += 4) {
    let dm = 0, dp = 0;
    for (let i = 0; i < 4; i++) {
      dm = Math.max(dm, Math.abs(a[o + i] - b[o + i]));
      dp = Math.max(dp, Math.abs(a[o + i] + b[o + i]));
    }
    worst = Math.max(worst, Math.min(dm, dp));
  }
  return worst;
}

describe("layered pose blend (KeyLayers.state)", () => {
  const vec = readVectors<PoseVectors>("pose_blend.json");
  const layers = new KeyPoses(vec.keys.map(pose), pose(vec.base));

  it("has the vectors' shape", () => {
    expect([layers.nKeys, layers.nJoints]).toEqual([vec.keys.length, vec.n_joints]);
  });

  it.each(vec.blends.map((b, i) => [JSON.stringify([b.idx, b.w.map((x) => +x.toFixed(3)), +b.rest.toFixed(3)]), i]))(
    "equals Python's for %s", (_label, i) => {
      const b = vec.blends[i as number];
      const out = layers.blend(b.idx, b.w, b.rest);
      expect(quatDiff(out.quats, b.quats.flat())).toBeLessThanOrEqual(TOL);
      expect(maxDiff(out.root, b.root)).toBeLessThanOrEqual(TOL);
      for (let o = 0; o < out.quats.length; o += 4) {
        expect(Math.hypot(...out.quats.subarray(o, o + 4))).toBeCloseTo(1, 14);
      }
    });

  it("on a key gives the key's own pose, bit for bit", () => {
    vec.keys.forEach((k, i) => {
      const out = layers.blend([i, (i + 1) % vec.keys.length], [1, 0], 0);
      expect(Array.from(out.quats)).toEqual(k.quats.flat());
      expect(Array.from(out.root)).toEqual(k.root);
    });
  });

  it("the hemisphere alignment matters: the vectors have quaternions in opposite hemispheres", () => {
    const q = vec.keys.map((k) => k.quats.flat());
    let opposite = 0;
    for (let o = 0; o < q[0].length; o += 4) {
      for (let k = 1; k < q.length; k++) {
        for (let l = 0; l < k; l++) {
          let dot = 0;
          for (let i = 0; i < 4; i++) dot += q[l][o + i] * q[k][o + i];
          if (dot < 0) opposite++;
        }
      }
    }
    expect(opposite).toBeGreaterThanOrEqual(3);
  });

  it("writes into a given buffer", () => {
    const b = vec.blends[vec.blends.length - 1];
    const out = { root: new Float64Array(3), quats: new Float64Array(4 * vec.n_joints),
                  scales: new Float64Array(vec.n_joints) };
    expect(layers.blend(b.idx, b.w, b.rest, out)).toBe(out);
    expect(quatDiff(out.quats, b.quats.flat())).toBeLessThanOrEqual(TOL);
  });

  it.each([
    ["weights that do not sum to 1", [0], [0.5], 0, /sum to 1/],
    ["a negative weight", [0, 1], [1.5, -0.5], 0, /≥ 0/],
    ["an index out of range", [7], [1], 0, /out of range/],
    ["a fractional index", [0.5], [1], 0, /out of range/],
    ["one index, two weights", [0], [0.5, 0.5], 0, /one weight per key index/],
    ["a negative rest", [0], [1.5], -0.5, /rest must be/],
  ])("rejects %s", (_what, idx, w, rest, message) => {
    expect(() => layers.blend(idx, w, rest)).toThrow(message);
  });

  it("rejects key poses that do not match", () => {
    const k = pose(vec.keys[0]);
    expect(() => new KeyPoses([], k)).toThrow(InputError);
    expect(() => new KeyPoses([{ root: k.root, quats: [1, 0, 0, 0] }], k)).toThrow(/expected 4 × 6 joints/);
    const zero = Array.from(k.quats);
    zero.splice(4, 4, 0, 0, 0, 0);
    expect(() => new KeyPoses([{ root: k.root, quats: zero }], k)).toThrow(/joint 1's quaternion has zero length/);
    expect(() => new KeyPoses([{ root: [0, 0], quats: k.quats }], k)).toThrow(/a root is 3 finite numbers/);
  });
});

describe("layered pose blend with bone scales (squash and stretch)", () => {
  const vec = readVectors<PoseVectors>("pose_blend.json").stretched;
  const layers = new KeyPoses(vec.keys.map(pose), pose(vec.base));

  it("the vectors stretch: three keys and the base have scales, one key has none", () => {
    expect(vec.keys.filter((k) => k.scales !== undefined).length).toBe(3);
    expect(vec.base.scales).toBeDefined();
  });

  it.each(vec.blends.map((b, i) => [JSON.stringify([b.idx, b.w.map((x) => +x.toFixed(3)), +b.rest.toFixed(3)]), i]))(
    "equals Python's, scales in log space, for %s", (_label, i) => {
      const b = vec.blends[i as number];
      const out = layers.blend(b.idx, b.w, b.rest);
      expect(scaleDiff(out.scales, b.scales)).toBeLessThanOrEqual(TOL);
      expect(quatDiff(out.quats, b.quats.flat())).toBeLessThanOrEqual(TOL);
      expect(maxDiff(out.root, b.root)).toBeLessThanOrEqual(TOL);
    });

  it("on a key gives the key's own scales, bit for bit (ones for a key without)", () => {
    vec.keys.forEach((k, i) => {
      const out = layers.blend([i], [1], 0);
      expect(Array.from(out.scales)).toEqual(k.scales ?? new Array<number>(vec.keys[0].quats.length).fill(1));
    });
  });

  it("rejects bone scales that are not one positive number per joint", () => {
    const k = pose(vec.keys[0]);
    expect(() => new KeyPoses([{ ...k, scales: [1, 2] }], k)).toThrow(/2 bone scales, expected one per joint/);
    const bad = Array.from(k.scales as ArrayLike<number>);
    bad[3] = 0;
    expect(() => new KeyPoses([{ ...k, scales: bad }], k)).toThrow(/joint 3's bone scale must be a finite number > 0/);
    bad[3] = NaN;
    expect(() => interpolatePoses(k, { ...k, scales: bad }, 0.5)).toThrow(/joint 3's bone scale/);
  });
});

describe("pose interpolation (interpolate_poses)", () => {
  const vec = readVectors<PoseVectors>("pose_blend.json").interpolate;
  const poses = vec.poses.map(pose);

  it.each(vec.cases.map((c, i) => [`${c.a} → ${c.b} at t = ${c.t}`, i]))("equals Python's, %s", (_l, i) => {
    const c = vec.cases[i as number];
    const out = interpolatePoses(poses[c.a], poses[c.b], c.t);
    expect(quatDiff(out.quats, c.quats.flat())).toBeLessThanOrEqual(TOL);
    expect(maxDiff(out.root, c.root)).toBeLessThanOrEqual(TOL);
    expect(scaleDiff(out.scales, c.scales)).toBeLessThanOrEqual(TOL);
  });

  it("quatSlerp is the per-joint step, and t = 0, 1 give the ends", () => {
    const [p, q] = [poses[0].quats, poses[1].quats];
    const a = Array.from(p).slice(0, 4), b = Array.from(q).slice(0, 4);
    expect(quatDiff(quatSlerp(a, b, 0), a)).toBeLessThanOrEqual(1e-15);
    expect(quatDiff(quatSlerp(a, b, 1), b)).toBeLessThanOrEqual(1e-15);
    const half = interpolatePoses(poses[0], poses[1], 0.5);
    expect(quatDiff(quatSlerp(a, b, 0.5), half.quats.subarray(0, 4))).toBe(0);
    expect(() => quatSlerp(a, b, NaN)).toThrow(/t must be finite/);
    expect(() => interpolatePoses(poses[0], { root: [0, 0, 0], quats: [1, 0, 0, 0] }, 0.5))
      .toThrow(/the same J/);
  });
});

describe("quatBlend (the hemisphere method)", () => {
  it("is a weighted normalised sum after flipping into the first one's hemisphere", () => {
    const c = Math.cos(0.4), s = Math.sin(0.4);
    const q0 = [c, s, 0, 0];
    const q1 = [-c, s, 0, 0]; // rotation by π − 0.8 about −x, written in the other hemisphere
    const out = quatBlend([q0, q1], [0.5, 0.5]);
    // −q1 = (c, −s, 0, 0): the mean of ±0.4 rad about x is the identity
    expect(quatDiff(out, [1, 0, 0, 0])).toBeLessThanOrEqual(1e-15);
    expect(quatDiff(quatBlend([q0], [2]), q0)).toBeLessThanOrEqual(1e-15);
    expect(quatDiff(quatBlend([[2 * c, 2 * s, 0, 0], q0], [1, 3]), q0)).toBeLessThanOrEqual(1e-15);
    expect(() => quatBlend([q0, q1], [0, 0])).toThrow(/not be all zero/);
    expect(() => quatBlend([q0, [0, 0, 0, 0]], [1, 1])).toThrow(/zero length/);
    expect(() => quatBlend([q0], [1, 1])).toThrow(InputError);
  });
});

describe("vertex blend (KeyMeshes.blend, paper Eq. 5)", () => {
  const vec = readVectors<VertexVectors>("vertex_blend.json");
  const keys = vec.keys.map((m) => m.flat());
  const base = vec.base.flat();
  const N = base.length;

  it.each(vec.blends.map((b, i) => [JSON.stringify([b.idx, b.w.map((x) => +x.toFixed(3)), +b.rest.toFixed(3)]), i]))(
    "equals Python's for %s", (_l, i) => {
      const b = vec.blends[i as number];
      const want = b.vertices.flat();
      const out = blendVertices(keys, base, b.idx, b.w, b.rest, new Float64Array(N));
      expect(maxDiff(out, want)).toBeLessThanOrEqual(TOL);
      // into float32 (what a three.js position buffer holds): within float32 rounding
      const out32 = blendVertices(keys, base, b.idx, b.w, b.rest, new Float32Array(N));
      expect(maxDiff(out32, want)).toBeLessThanOrEqual(1e-6 * Math.max(...want.map(Math.abs)));
    });

  it("a weight of 1 copies the key exactly; zero weights are skipped", () => {
    const out = blendVertices(keys, null, [2, 0], [1, 0], 0, new Array<number>(N).fill(NaN));
    expect(out).toEqual(keys[2]);
  });

  it("rejects a base weight without a base, and meshes of another size", () => {
    expect(() => blendVertices(keys, null, [0], [0.5], 0.5, new Float64Array(N))).toThrow(/base mesh, which is unset/);
    expect(() => blendVertices(keys, base, [0, 1], [0.5, 0.5], 0, new Float64Array(N - 3))).toThrow(/out has/);
    expect(() => blendVertices(keys, base, [0], [0.9], 0, new Float64Array(N))).toThrow(/sum to 1/);
  });
});
