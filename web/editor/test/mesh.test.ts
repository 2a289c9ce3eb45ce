import { describe, expect, it } from "vitest";
import { unpack } from "../src/binary";
import { applyBinding, projectP, viewClip } from "../src/mesh";

describe("the mesh from the lattice", () => {
  it("reproduces a vertex that is a barycentric mix of its corners, plus weighted offsets", () => {
    const lattice = new Float32Array([0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1]);
    const binding = { corners: new Uint32Array([0, 1, 2, 3, 1, 2, 3, 0]),
                      bary: new Float32Array([0.25, 0.25, 0.25, 0.25, 1, 0, 0, 0]) };
    const rest = applyBinding(binding, lattice);
    expect(Array.from(rest)).toEqual([0.25, 0.25, 0.25, 1, 0, 0]);
    const offsets = new Float32Array(12).fill(0);
    offsets[3] = 2;   // corner 1 moves +2 in x
    const w = new Float32Array([1, 0.5]);
    const out = applyBinding(binding, lattice, undefined, offsets, w);
    expect(out[0]).toBeCloseTo(0.25 + 0.25 * 2, 6);
    expect(out[3]).toBeCloseTo(1 + 0.5 * 2, 6);
    expect(() => applyBinding(binding, lattice, new Float32Array(5))).toThrow(/out has 5/);
  });
});

describe("the sketch camera drawn in the panel", () => {
  it("viewClip maps a sketch pixel to its panel pixel under zoom and pan", () => {
    // an affine camera and vdanim's GL clip for a 200 × 100 sketch: ndc = 2u/w − 1, 2v/h − 1
    const P = [[50, 0, 0, 100], [0, -50, 0, 80], [0, 0, 0, 1]];
    const [w, h] = [200, 100];
    const clip = [[2 * 50 / w, 0, 0, 2 * 100 / w - 1], [0, -2 * 50 / h, 0, 2 * 80 / h - 1], [0, 0, 0.1, 0], [0, 0, 0, 1]];
    const [s, ox, oy, W, H] = [1.7, 30, -12, 640, 480];
    const m = viewClip(clip, [w, h], s, ox, oy, W, H);
    for (const X of [[0, 0, 0], [1, 0.5, 0.3], [-0.7, 1.2, 2]]) {
      const [u, v] = projectP(P, X);
      const cx = m[0][0] * X[0] + m[0][1] * X[1] + m[0][2] * X[2] + m[0][3];
      const cy = m[1][0] * X[0] + m[1][1] * X[1] + m[1][2] * X[2] + m[1][3];
      const cw = m[3][0] * X[0] + m[3][1] * X[1] + m[3][2] * X[2] + m[3][3];
      const px = ((cx / cw + 1) / 2) * W, py = ((1 - cy / cw) / 2) * H;   // WebGL: y up
      expect(px).toBeCloseTo(s * u + ox, 6);
      expect(py).toBeCloseTo(s * v + oy, 6);
    }
  });
});

describe("binary replies", () => {
  it("reads arrays in place and refuses a foreign body", () => {
    // laid out as vdanim.editor.binary.pack does: magic, header length, header, arrays at 8-aligned offsets
    const start = 128;
    const header = JSON.stringify({ meta: { a: 1 }, arrays: [{ name: "x", dtype: "f4", shape: [2], offset: start }] });
    const n = start - 8;
    expect(header.length).toBeLessThan(n);
    const buf = new ArrayBuffer(start + 8);
    const u8 = new Uint8Array(buf);
    u8.set([86, 68, 65, 49]);   // "VDA1"
    new DataView(buf).setUint32(4, n, true);
    u8.set(new TextEncoder().encode(header.padEnd(n, " ")), 8);
    new Float32Array(buf, start, 2).set([1.5, -2]);
    const r = unpack(buf);
    expect(r.meta).toEqual({ a: 1 });
    expect(Array.from(r.arrays.x)).toEqual([1.5, -2]);
    expect(() => unpack(new ArrayBuffer(16))).toThrow(/not a vdanim array body/);
  });
});
