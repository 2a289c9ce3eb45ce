/**
 * View-sphere weights (Rademacher 1999; Chaudhuri et al. §5) from the data vdanim exports
 * (`vdanim.export.view_sphere_data`, schema in docs/export.md "The view-sphere data").
 *
 * The same rule as Python's `vdanim.viewsphere.ViewSphere.weights` / `rest_weight`, step for
 * step, so the weights agree to rounding (the shared test vectors check 1e-6; they agree to
 * ~1e-15):
 *
 * 1. the direction is normalised (divided by its largest |component|, then by its length);
 * 2. `single`: key 0, weight 1. `pair`: θa, θb the angles to the keys, weights
 *    (θb, θa) / (θa + θb), snapped, sharpened with (θa, θb), snapped;
 * 3. otherwise each triangle's unnormalised barycentrics `[a b c]⁻¹ d`; the direction's
 *    triangle is the first whose smallest coordinate is the largest; its coordinates clipped
 *    at 0 and normalised; when α ≠ 1 snapped and sharpened with the angles
 *    2·atan2(|d − c|, |d + c|) to the corners; snapped; virtual corners' weight summed into
 *    `rest` (the base model).
 *
 * Directions are vectors from the character toward the camera in the character's frame
 * (vdanim's `Camera.viewpoint(root)`), of any non-zero length. Arrays of numbers are plain
 * JavaScript doubles (float64), as numpy's.
 */

import { InputError, isFiniteNumber } from "./errors.js";

/** The version of the data layout this module reads. */
export const VIEW_SPHERE_DATA_VERSION = 1;
/** The view-sphere rules (Python's `ViewSphere.kind`). */
export const KINDS = ["single", "pair", "hull", "great_circle", "one_sided"] as const;
export type Kind = (typeof KINDS)[number];
/** The sharpening rules (Python's `vdanim.viewsphere.SHARPENING`). */
export const SHARPENING = ["angular", "power"] as const;
export type Sharpening = (typeof SHARPENING)[number];
/** The data's fields, all required, no others. */
export const FIELDS = [
  "version", "kind", "keys", "virtual", "triangles", "sharpness", "sharpening", "snap",
] as const;

/** The serialised view sphere, as `view_sphere_data` writes it (JSON). */
export interface ViewSphereData {
  version: 1;
  kind: Kind;
  /** (K, 3) key viewpoints, unit vectors; key i is model / morph target i. */
  keys: number[][];
  /** (V, 3) virtual viewpoints (they carry the base model). */
  virtual: number[][];
  /** (F, 3) triangle corners, indices into `keys` followed by `virtual`. */
  triangles: number[][];
  /** α > 0 (1 is the paper's blend), or "inf" for the one-hot limit. */
  sharpness: number | "inf";
  sharpening: Sharpening;
  /** Weights closer than this to 0 or to a one-hot are snapped (1e-12). */
  snap: number;
}

/**
 * The weights of one direction: `idx` the key indices of the direction's triangle (virtual
 * corners left out; zero weights kept), `w` their weights (≥ 0), `rest` the base model's
 * weight; `Σ w + rest = 1`. At most three entries.
 */
export interface Weights {
  idx: number[];
  w: number[];
  rest: number;
}

/** Any writable array of numbers: `number[]`, `Float32Array`, `Float64Array`. */
export interface NumberArray {
  readonly length: number;
  [index: number]: number;
}

const UNIT_TOL = 1e-9;
const N_VIRTUAL: Record<Kind, readonly number[]> = {
  single: [0], pair: [0], hull: [0], great_circle: [2, 3], one_sided: [1],
};
const TINY = 2.2250738585072014e-308; // numpy's finfo(float64).tiny

function fail(message: string): never {
  throw new InputError(`view-sphere data: ${message}`);
}

function isInteger(x: unknown): x is number {
  return typeof x === "number" && Number.isInteger(x);
}

function unitPoints(name: string, value: unknown): number[][] {
  if (!Array.isArray(value)) fail(`${name} must be an array of [x, y, z] unit vectors`);
  value.forEach((row: unknown, i) => {
    if (!Array.isArray(row) || row.length !== 3 || !row.every(isFiniteNumber)) {
      fail(`${name}[${i}] must be three finite numbers, got ${JSON.stringify(row)}`);
    }
    const n = Math.hypot(row[0], row[1], row[2]);
    if (Math.abs(n - 1) > UNIT_TOL) fail(`${name}[${i}] is not a unit vector (length ${n})`);
  });
  return value as number[][];
}

/**
 * Check that `value` (e.g. parsed from JSON, or the glTF extension's object) is view-sphere
 * data of version 1 and return it typed. Throws {@link InputError} naming the field for
 * anything `ViewSphereData.from_dict` rejects in Python: a missing or unknown field, another
 * version, non-unit viewpoints (to 1e-9), a key or virtual count the kind cannot have,
 * triangle indices that are not integers, out of range, repeated in a triangle, points in
 * no triangle, sharpness ≤ 0, an unknown sharpening, snap outside [0, 0.5). (Flat triangles
 * are found by {@link ViewSphere}'s constructor, which inverts them.)
 */
export function parseViewSphereData(value: unknown): ViewSphereData {
  if (typeof value !== "object" || value === null || Array.isArray(value)) {
    throw new InputError("view-sphere data must be a JSON object");
  }
  const data = value as Record<string, unknown>;
  const missing = FIELDS.filter((f) => !(f in data));
  if (missing.length) fail(`missing the fields ${JSON.stringify(missing)}`);
  const unknown = Object.keys(data).filter((f) => !(FIELDS as readonly string[]).includes(f));
  if (unknown.length) {
    fail(`unknown fields ${JSON.stringify(unknown.sort())}; version 1 has ${FIELDS.join(", ")}`);
  }
  if (data.version !== VIEW_SPHERE_DATA_VERSION) {
    fail(`version ${JSON.stringify(data.version)} is not supported; this reads version 1`);
  }
  const kind = data.kind as Kind;
  if (!(KINDS as readonly unknown[]).includes(kind)) {
    fail(`unknown kind ${JSON.stringify(kind)}; one of ${KINDS.join(", ")}`);
  }
  const keys = unitPoints("keys", data.keys);
  const virtual = unitPoints("virtual", data.virtual);
  const K = keys.length;
  const V = virtual.length;
  const wantK = kind === "single" ? K === 1 : kind === "pair" ? K === 2 : K >= 3;
  if (!wantK) fail(`kind ${kind} cannot have ${K} keys (single: 1, pair: 2, the others: ≥ 3)`);
  if (!N_VIRTUAL[kind].includes(V)) {
    fail(`kind ${kind} has ${N_VIRTUAL[kind].join(" or ")} virtual viewpoints, got ${V}`);
  }
  const tri = data.triangles;
  if (!Array.isArray(tri)) fail("triangles must be a list of index triples");
  const needed = kind !== "single" && kind !== "pair";
  if (needed && tri.length === 0) fail("this kind needs triangles, got none");
  if (!needed && tri.length !== 0) fail("single and pair spheres have no triangles");
  const used = new Array<boolean>(K + V).fill(false);
  tri.forEach((t: unknown, f) => {
    if (!Array.isArray(t) || t.length !== 3 || !t.every(isInteger)) {
      fail(`triangles[${f}] must be three integer indices, got ${JSON.stringify(t)}`);
    }
    for (const i of t) {
      if (i < 0 || i >= K + V) fail(`triangles[${f}] index ${i} is out of range [0, ${K + V})`);
      used[i] = true;
    }
    if (t[0] === t[1] || t[1] === t[2] || t[0] === t[2]) fail(`triangles[${f}] repeats a corner`);
  });
  const unused = needed ? used.flatMap((u, i) => (u ? [] : [i])) : [];
  if (unused.length) fail(`viewpoints ${JSON.stringify(unused)} are in no triangle`);
  const alpha = data.sharpness;
  if (alpha !== "inf" && !(isFiniteNumber(alpha) && alpha > 0)) {
    fail(`sharpness must be a number > 0 or "inf", got ${JSON.stringify(alpha)}`);
  }
  if (!(SHARPENING as readonly unknown[]).includes(data.sharpening)) {
    fail(`unknown sharpening ${JSON.stringify(data.sharpening)}; one of ${SHARPENING.join(", ")}`);
  }
  const snap = data.snap;
  if (!(isFiniteNumber(snap) && snap >= 0 && snap < 0.5)) {
    fail(`snap must be a number in [0, 0.5), got ${JSON.stringify(snap)}`);
  }
  return data as unknown as ViewSphereData;
}

/** Rademacher's sharpening `wᵢ^α / Σⱼ wⱼ^α`, computed as (wᵢ / max w)^α (Python `sharpen`). */
export function sharpenPower(w: readonly number[], alpha: number): number[] {
  if (alpha === 1) return w.slice();
  const k = argmax(w);
  if (alpha === Infinity) return oneHot(w.length, k);
  const wmax = w[k];
  const r = w.map((x) => Math.pow(x / wmax, alpha));
  return normalised(r);
}

/**
 * Angular sharpening `wᵢ θᵢ^(1−α) / Σⱼ wⱼ θⱼ^(1−α)` (Python `sharpen_angular`): θ the angles
 * (radians) from the view to the corners; computed in log space relative to the nearest
 * positive-weight corner (the one-hot of that corner for α = ∞).
 */
export function sharpenAngular(w: readonly number[], theta: readonly number[],
                               alpha: number): number[] {
  if (alpha === 1) return w.slice();
  let near = -1;
  for (let i = 0; i < w.length; i++) {
    if (w[i] > 0 && (near < 0 || theta[i] < theta[near])) near = i;
  }
  if (alpha === Infinity) return oneHot(w.length, near);
  const logNear = Math.log(Math.max(theta[near], TINY));
  const z = w.map((wi, i) => {
    const gap = wi > 0 ? Math.log(Math.max(theta[i], TINY)) - logNear : 0;
    return Math.log(wi) - (alpha - 1) * gap; // log 0 = −∞: a zero weight stays 0
  });
  const zmax = Math.max(...z);
  return normalised(z.map((zi) => Math.exp(zi - zmax)));
}

/** Weights < snap become 0, the rest renormalised; a largest weight > 1 − snap its one-hot. */
export function snapWeights(w: readonly number[], snap: number): number[] {
  const v = normalised(w.map((x) => (x < snap ? 0 : x)));
  const k = argmax(v);
  return v[k] > 1 - snap ? oneHot(v.length, k) : v;
}

function argmax(w: readonly number[]): number {
  let k = 0;
  for (let i = 1; i < w.length; i++) if (w[i] > w[k]) k = i;
  return k;
}

function oneHot(n: number, k: number): number[] {
  const out = new Array<number>(n).fill(0);
  out[k] = 1;
  return out;
}

function normalised(w: number[]): number[] {
  let s = 0;
  for (const x of w) s += x;
  return w.map((x) => x / s);
}

/** The unit vector of `d` (3) as [x, y, z]; InputError for a zero or non-finite vector. */
export function unitDirection(d: ArrayLike<number>): [number, number, number] {
  if (d.length !== 3) throw new InputError(`a direction has 3 components, got ${d.length}`);
  const x = d[0], y = d[1], z = d[2];
  if (!(Number.isFinite(x) && Number.isFinite(y) && Number.isFinite(z))) {
    throw new InputError(`direction ${JSON.stringify([x, y, z])} must be finite`);
  }
  const big = Math.max(Math.abs(x), Math.abs(y), Math.abs(z));
  if (big === 0) throw new InputError("direction is the zero vector; a view direction needs a length");
  const a = x / big, b = y / big, c = z / big;
  const n = Math.sqrt(a * a + b * b + c * c);
  return [a / n, b / n, c / n];
}

/**
 * A view sphere read from exported data: construct once (the data is checked and each
 * triangle's inverse computed), then ask for weights every frame.
 */
export class ViewSphere {
  readonly kind: Kind;
  readonly nKeys: number;
  /** α; `Infinity` for "inf". */
  readonly sharpness: number;
  readonly sharpening: Sharpening;
  readonly snap: number;
  /** (K + V) × 3 points, keys first, flat. */
  readonly points: Float64Array;
  /** F × 3 corner indices, flat. */
  readonly triangles: Int32Array;
  /** F × 9: each triangle's inverse corner matrix, row-major (rows (b×c, c×a, a×b) / det). */
  private readonly inverse: Float64Array;

  constructor(data: unknown) {
    const d = parseViewSphereData(data);
    this.kind = d.kind;
    this.nKeys = d.keys.length;
    this.sharpness = d.sharpness === "inf" ? Infinity : d.sharpness;
    this.sharpening = d.sharpening;
    this.snap = d.snap;
    this.points = Float64Array.from([...d.keys, ...d.virtual].flat());
    this.triangles = Int32Array.from(d.triangles.flat());
    const F = d.triangles.length;
    this.inverse = new Float64Array(9 * F);
    const p = this.points;
    for (let f = 0; f < F; f++) {
      const [ia, ib, ic] = d.triangles[f];
      const a = [p[3 * ia], p[3 * ia + 1], p[3 * ia + 2]];
      const b = [p[3 * ib], p[3 * ib + 1], p[3 * ib + 2]];
      const c = [p[3 * ic], p[3 * ic + 1], p[3 * ic + 2]];
      const rows = [cross(b, c), cross(c, a), cross(a, b)];
      const det = a[0] * rows[0][0] + a[1] * rows[0][1] + a[2] * rows[0][2];
      if (!(Math.abs(det) > 1e-12)) {
        fail(`triangle ${f} ${JSON.stringify(d.triangles[f])} is flat or passes through the ` +
             "centre; it cannot hold a direction");
      }
      for (let r = 0; r < 3; r++) {
        for (let k = 0; k < 3; k++) this.inverse[9 * f + 3 * r + k] = rows[r][k] / det;
      }
    }
  }

  /** The weights of a direction (3), as Python's `weights()` and `rest_weight()`. */
  weights(direction: ArrayLike<number>): Weights {
    const d = unitDirection(direction);
    if (this.kind === "single") return { idx: [0], w: [1], rest: 0 };
    const p = this.points;
    if (this.kind === "pair") {
      const ta = angle(d, p, 0);
      const tb = angle(d, p, 1);
      const w = this.snapped(this.sharpen(this.snapped([tb / (ta + tb), ta / (ta + tb)]),
                                          [ta, tb]));
      return { idx: [0, 1], w, rest: 0 };
    }
    const inv = this.inverse;
    const F = this.triangles.length / 3;
    let best = -Infinity;
    let bf = 0;
    let b0 = 0, b1 = 0, b2 = 0;
    for (let f = 0; f < F; f++) {
      const o = 9 * f;
      const x = inv[o] * d[0] + inv[o + 1] * d[1] + inv[o + 2] * d[2];
      const y = inv[o + 3] * d[0] + inv[o + 4] * d[1] + inv[o + 5] * d[2];
      const z = inv[o + 6] * d[0] + inv[o + 7] * d[1] + inv[o + 8] * d[2];
      const m = Math.min(x, y, z);
      if (m > best) { // strict: the first of equals wins, as numpy's argmax
        best = m; bf = f; b0 = x; b1 = y; b2 = z;
      }
    }
    let bary = [Math.max(b0, 0), Math.max(b1, 0), Math.max(b2, 0)];
    const total = bary[0] + bary[1] + bary[2];
    if (!(total > 0)) {
      throw new InputError(`no view-sphere triangle holds the direction ${JSON.stringify(d)}: ` +
                           "the triangles do not cover the sphere");
    }
    bary = bary.map((x) => x / total);
    const corners = [this.triangles[3 * bf], this.triangles[3 * bf + 1], this.triangles[3 * bf + 2]];
    if (this.sharpness !== 1) {
      bary = this.sharpen(this.snapped(bary), corners.map((c) => unitAngle(d, p, c)));
    }
    bary = this.snapped(bary);
    const out: Weights = { idx: [], w: [], rest: 0 };
    for (let i = 0; i < 3; i++) {
      if (corners[i] < this.nKeys) {
        out.idx.push(corners[i]);
        out.w.push(bary[i]);
      } else {
        out.rest += bary[i];
      }
    }
    return out;
  }

  /**
   * The dense key weights of a direction written into `out[0 .. K)` (zeros for keys not in
   * its triangle) — the morph-target influences when the targets are `keyᵢ − base` — and
   * the base model's weight returned. `out` needs at least K entries.
   */
  influences(direction: ArrayLike<number>, out: NumberArray): number {
    if (out.length < this.nKeys) {
      throw new InputError(`influences: out has ${out.length} entries, the sphere ${this.nKeys} keys`);
    }
    const { idx, w, rest } = this.weights(direction);
    for (let k = 0; k < this.nKeys; k++) out[k] = 0;
    for (let i = 0; i < idx.length; i++) out[idx[i]] += w[i];
    return rest;
  }

  private sharpen(w: number[], theta: number[]): number[] {
    return this.sharpening === "power" ? sharpenPower(w, this.sharpness)
      : sharpenAngular(w, theta, this.sharpness);
  }

  private snapped(w: number[]): number[] {
    return snapWeights(w, this.snap);
  }
}

function cross(a: number[], b: number[]): number[] {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

/** atan2(|d × k|, d · k): the angle to point i of the flat (P × 3) `p`. */
function angle(d: readonly number[], p: Float64Array, i: number): number {
  const k = [p[3 * i], p[3 * i + 1], p[3 * i + 2]];
  const c = cross(d as number[], k);
  return Math.atan2(Math.hypot(c[0], c[1], c[2]), d[0] * k[0] + d[1] * k[1] + d[2] * k[2]);
}

/** 2·atan2(|d − c|, |d + c|): the angle to point i of the flat (P × 3) `p`. */
function unitAngle(d: readonly number[], p: Float64Array, i: number): number {
  const x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
  return 2 * Math.atan2(Math.hypot(d[0] - x, d[1] - y, d[2] - z),
                        Math.hypot(d[0] + x, d[1] + y, d[2] + z));
}
