import { describe, expect, it } from "vitest";
import { cameraCentre, keysOf } from "../src/shotkeys";

/** P = K [R | -R C] for a camera at C looking down -z (R = identity), f = 500 */
function pinhole(C: number[]): number[] {
  const K = [[500, 0, 320], [0, 500, 240], [0, 0, 1]];
  const t = C.map((c) => -c);
  const P: number[] = [];
  for (let r = 0; r < 3; r++) {
    const row = [K[r][0], K[r][1], K[r][2]];
    P.push(...row, row[0] * t[0] + row[1] * t[1] + row[2] * t[2]);
  }
  return P;
}

describe("cameraCentre", () => {
  it("finds the eye of a pinhole camera, whatever the matrix's scale", () => {
    const C = [0.3, 1.6, 2.9];
    for (const s of [1, -2.5, 1e-3]) {
      const got = cameraCentre(pinhole(C).map((v) => v * s))!;
      got.forEach((v, i) => expect(v).toBeCloseTo(C[i], 9));
    }
  });
  it("is null for an affine camera (its centre at infinity)", () => {
    expect(cameraCentre([300, 0, 0, 256, 0, -300, 0, 256, 0, 0, 0, 1])).toBeNull();
  });
});

describe("keysOf", () => {
  it("lists camera keys, IK keys and view-dependent keyframes in time order with their JSON paths", () => {
    const d = {
      camera_path: { keys: [{ time: 0 }, { time: 2 }] },
      timeline: { segments: [
        { kind: "view_dependent", start: 0, end: 1, keyframes: [{ time: 0.5, sketches: ["front"] }] },
        { kind: "ik", start: 1, end: 2, keys: [{ time: 1.5, sketch: "back" }, { time: 1.8, rest: true }] },
      ] },
    };
    const keys = keysOf(d);
    expect(keys.map((k) => [k.kind, k.time])).toEqual([["camera", 0], ["vd", 0.5], ["ik", 1.5], ["ik", 1.8], ["camera", 2]]);
    expect(keys[2].path).toEqual(["timeline", "segments", 1, "keys", 0]);
    expect(keys[3].label).toContain("rest pose");
    let node: any = d;
    for (const p of keys[1].path) node = node[p];
    expect(node).toEqual({ time: 0.5, sketches: ["front"] });
  });
  it("is empty for a preset camera path and no timeline", () => {
    expect(keysOf({ camera_path: { preset: "orbit" }, timeline: null })).toEqual([]);
  });
});
