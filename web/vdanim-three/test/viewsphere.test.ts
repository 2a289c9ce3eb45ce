import { readFileSync } from "node:fs";

import _Ajv2020 from "ajv/dist/2020.js";
import { describe, expect, it } from "vitest";

import { InputError, ViewSphere, parseViewSphereData } from "../src/index.js";
import {
  EXPORT_DOC, type SphereVectors, dense, maxDiff, readVectors, sphereFiles,
} from "./vectors.js";

const TOL = 1e-6; // the agreement the runtime promises (measured: ~1e-15)
const N_RANDOM = 200; // scripts/make_web_vectors.py: N_DIRECTIONS random, then the keys

describe.each(sphereFiles())("%s", (file) => {
  const vec = readVectors<SphereVectors>(file);
  const K = vec.viewpoints.length;

  it.each(vec.cases.map((c, i) => [`${c.data.sharpening} α=${c.data.sharpness}`, i]))(
    "weights equal Python's (%s)", (_label, i) => {
      const c = vec.cases[i as number];
      const sphere = new ViewSphere(c.data);
      expect(sphere.kind).toBe(vec.kind);
      expect(sphere.nKeys).toBe(K);
      let worst = 0, most = 0, least = Infinity, unity = 0, influence = 0;
      const infl = new Float64Array(K);
      vec.directions.forEach((d, n) => {
        const { idx, w, rest } = sphere.weights(d);
        const mine = dense(idx, w, K);
        most = Math.max(most, idx.length);
        least = Math.min(least, ...w, rest);
        unity = Math.max(unity, Math.abs(w.reduce((a, b) => a + b, 0) + rest - 1));
        worst = Math.max(worst, maxDiff(mine, dense(c.idx[n], c.w[n], K)),
                         Math.abs(rest - c.rest[n]));
        // influences(): the same weights, densely, and the rest
        const r = sphere.influences(d, infl);
        influence = Math.max(influence, maxDiff(infl, mine), Math.abs(r - rest));
      });
      expect(worst).toBeLessThanOrEqual(TOL);
      expect(most).toBeLessThanOrEqual(3);
      expect(least).toBeGreaterThanOrEqual(0);
      expect(unity).toBeLessThanOrEqual(1e-12);
      expect(influence).toBe(0);
      // at every key viewpoint exactly its one-hot, to the last bit
      for (let k = 0; k < K; k++) {
        const { idx, w, rest } = sphere.weights(vec.directions[N_RANDOM + k]);
        expect(dense(idx, w, K)).toEqual(dense([k], [1], K));
        expect(rest).toBe(0);
      }
    });
});

it("the key sets cover every kind", () => {
  const kinds = new Set(sphereFiles().map((f) => readVectors<SphereVectors>(f).kind));
  expect([...kinds].sort()).toEqual(["great_circle", "hull", "one_sided", "pair", "single"]);
});

function docSchema(): object {
  const text = readFileSync(EXPORT_DOC, "utf8");
  const section = text.split("## The view-sphere data")[1];
  const m = /### Schema[\s\S]*?```json\n([\s\S]*?)\n```/.exec(section ?? "");
  if (!m) throw new Error("docs/export.md: no ```json block under '### Schema'");
  return JSON.parse(m[1]) as object;
}

describe("the schema of docs/export.md", () => {
  // ajv is CommonJS: its module object is the class, also under .default
  const Ajv2020 = ((_Ajv2020 as unknown as { default?: unknown }).default ?? _Ajv2020) as
    typeof _Ajv2020.default;
  const validate = new Ajv2020({ strict: true, allErrors: true }).compile(docSchema());
  const all = sphereFiles().flatMap((f) => readVectors<SphereVectors>(f).cases.map((c) => c.data));

  it("accepts the data of every vector file", () => {
    for (const data of all) {
      expect(validate(data), JSON.stringify(validate.errors)).toBe(true);
    }
  });

  it.each([
    ["an unknown kind", { kind: "sphere" }],
    ["sharpness 0", { sharpness: 0 }],
    ["sharpness Infinity as a string", { sharpness: "Infinity" }],
    ["another version", { version: 2 }],
    ["an extra field", { weights: [] }],
    ["a 2-vector key", { keys: [[1, 0]] }],
    ["an unknown rule", { sharpening: "cubic" }],
    ["snap 0.5", { snap: 0.5 }],
    ["a virtual viewpoint on a hull", { virtual: [[0, 0, 1]] }],
    ["a hull without triangles", { triangles: [] }],
    ["a fractional index", { triangles: [[0, 1, 2.5], [0, 1, 3], [0, 2, 3], [1, 2, 3]] }],
  ])("rejects %s", (_what, change) => {
    const hull = all.find((d) => d.kind === "hull");
    expect(validate(hull)).toBe(true);
    expect(validate({ ...hull, ...change })).toBe(false);
  });

  it("rejects missing fields and the wrong key counts", () => {
    const hull = all.find((d) => d.kind === "hull") as Record<string, unknown>;
    const { snap: _snap, ...noSnap } = hull;
    expect(validate(noSnap)).toBe(false);
    const pair = all.find((d) => d.kind === "pair") as Record<string, unknown>;
    expect(validate({ ...pair, keys: [[1, 0, 0]] })).toBe(false);
    expect(validate({ ...pair, triangles: hull.triangles })).toBe(false);
    const gc = all.find((d) => d.kind === "great_circle") as Record<string, unknown>;
    expect(validate({ ...gc, virtual: [[0, 1, 0]] })).toBe(false);
  });
});

describe("bad data and directions are InputErrors", () => {
  const vec = readVectors<SphereVectors>("viewsphere_hull_axes.json");
  const hull = vec.cases[0].data;
  const { snap: _snap, ...noSnap } = hull;

  it.each([
    ["not an object", [hull], /JSON object/],
    ["a missing field", noSnap, /missing the fields \["snap"\]/],
    ["an unknown field", { ...hull, weights: [] }, /unknown fields \["weights"\]/],
    ["another version", { ...hull, version: 2 }, /version 2 is not supported/],
    ["an unknown kind", { ...hull, kind: "sphere" }, /unknown kind "sphere"/],
    ["a kind with the wrong key count", { ...hull, kind: "pair" }, /cannot have 6 keys/],
    ["a kind with the wrong virtual count", { ...hull, kind: "one_sided" }, /virtual viewpoints/],
    ["a key off the unit sphere", { ...hull, keys: [...(hull.keys as number[][]).slice(1), [2, 0, 0]] },
     /keys\[5\] is not a unit vector/],
    ["a non-numeric key", { ...hull, keys: "north" }, /keys must be an array/],
    ["a fractional index", { ...hull, triangles: [[0, 1, 2.5]] }, /three integer indices/],
    ["an index out of range", { ...hull, triangles: [[0, 1, 9]] }, /out of range/],
    ["a repeated corner", { ...hull, triangles: [[0, 0, 1]] }, /repeats a corner/],
    ["unused points", { ...hull, triangles: [[0, 1, 2]] }, /viewpoints \[3,4,5\] are in no triangle/],
    ["sharpness 0", { ...hull, sharpness: 0 }, /sharpness must be/],
    ["sharpness as a bool", { ...hull, sharpness: true }, /sharpness must be/],
    ["an unknown rule", { ...hull, sharpening: "cubic" }, /unknown sharpening "cubic"/],
    ["snap 0.5", { ...hull, snap: 0.5 }, /snap must be a number in \[0, 0.5\)/],
  ])("%s", (_what, data, message) => {
    expect(() => parseViewSphereData(data)).toThrow(InputError);
    expect(() => new ViewSphere(data)).toThrow(message);
  });

  it("a flat triangle (through the centre)", () => {
    const keys = hull.keys as number[][];
    const tri = (hull.triangles as number[][]).map((t) => t.slice());
    const a = tri[0][0];
    const dots = keys.map((k) => k[0] * keys[a][0] + k[1] * keys[a][1] + k[2] * keys[a][2]);
    const anti = dots.indexOf(Math.min(...dots));
    tri[0] = [a, anti, tri[0][1] === anti ? tri[0][2] : tri[0][1]];
    expect(() => new ViewSphere({ ...hull, triangles: tri })).toThrow(/flat or passes through the centre/);
  });

  it("zero, non-finite and 2-vector directions", () => {
    const sphere = new ViewSphere(hull);
    expect(() => sphere.weights([0, 0, 0])).toThrow(/zero vector/);
    expect(() => sphere.weights([1, NaN, 0])).toThrow(/must be finite/);
    expect(() => sphere.weights([1, 0])).toThrow(/3 components/);
    expect(() => sphere.influences([1, 0, 0], new Float64Array(2))).toThrow(/out has 2 entries/);
  });
});
