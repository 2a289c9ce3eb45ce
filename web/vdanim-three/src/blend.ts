/**
 * Blending what the view-sphere weights select, as vdanim's Python does it.
 *
 * - **Layered mode, poses** ({@link KeyPoses}): Python's `vdanim.blending.KeyLayers.state`.
 *   Each joint's rotation is the *hemisphere* blend of `vdanim.rotations.quat_blend`: every
 *   quaternion flipped into the first one's hemisphere, the weighted sum normalised (not an
 *   iterated slerp and not the eigenvector average). The quaternions are the keys with a
 *   non-zero weight, in the order of `idx`, then the base pose's when `rest > 0`; the weights
 *   are renormalised to sum 1; the root is their weighted mean; the bone scales (squash
 *   and stretch) their weighted geometric mean `exp(Σ wₖ log sₖ)`, a pose without scales
 *   counting as ones. Exactly on a key (one non-zero weight, `rest = 0`) the key's own pose
 *   is returned, bit for bit.
 * - **Pose interpolation in time** ({@link interpolatePoses}): Python's
 *   `vdanim.pose.interpolate_poses`, per-joint slerp the short way round
 *   (`vdanim.rotations.quat_slerp`, Shoemake 1985), the root linearly, the bone scales
 *   linearly in log space.
 * - **Vertex mode** ({@link blendVertices}): paper Eq. 5 as `vdanim.blending.KeyMeshes.blend`,
 *   `Σ wᵢ keyᵢ + rest · base`. With glTF morph targets `keyᵢ − base` this is what the
 *   influences `wᵢ` give (`ViewSphere.influences`).
 *
 * Quaternions are **(w, x, y, z)**, vdanim's order (three.js's `Quaternion` is (x, y, z, w):
 * the three.js glue converts). A pose is a root position (3), J quaternions stored flat
 * (J × 4) and optionally J bone scales (> 0; none: every scale 1); arrays of numbers are
 * float64.
 */

import { InputError, isFiniteNumber } from "./errors.js";
import type { NumberArray } from "./viewsphere.js";

/** `vdanim.tolerances.tol.small_angle`: below this Ω (rad) slerp is a normalised lerp. */
export const SMALL_ANGLE = 1e-6;
/** `vdanim.tolerances.tol.zero`: a quaternion shorter than this is no rotation. */
export const ZERO_LENGTH = 1e-12;
/** How far `Σ w + rest` may be from 1 (Python's `_check_key_weights`). */
export const WEIGHT_SUM_TOL = 1e-9;

/** A pose: `root` (3) the root joint's position, `quats` (J × 4) (w, x, y, z), flat, and
 * `scales` (J) the bone scales (`Pose.scales`: joint j's offset from its parent times
 * `scales[j]`), absent or null for none. */
export interface Pose {
  root: ArrayLike<number>;
  quats: ArrayLike<number>;
  scales?: ArrayLike<number> | null;
}

/** A pose the blend functions write: `root` (3), `quats` (J × 4) (w, x, y, z) and `scales`
 * (J) (ones for poses without scales). */
export interface PoseBuffer {
  root: Float64Array;
  quats: Float64Array;
  scales: Float64Array;
}

/**
 * Throw {@link InputError} unless `idx` are integer key indices in [0, nKeys), `w` one
 * weight ≥ 0 per index, `rest ≥ 0`, all finite, and `Σ w + rest = 1` to 1e-9 — the convex
 * combination the view sphere gives (Python's `_check_key_weights`).
 */
export function checkKeyWeights(idx: ArrayLike<number>, w: ArrayLike<number>, rest: number,
                                nKeys: number): void {
  if (idx.length !== w.length) {
    throw new InputError(`one weight per key index, got ${idx.length} indices and ${w.length} weights`);
  }
  let sum = rest;
  for (let i = 0; i < idx.length; i++) {
    const k = idx[i];
    if (!Number.isInteger(k) || k < 0 || k >= nKeys) {
      throw new InputError(`key index ${k} out of range: there are ${nKeys} keys`);
    }
    if (!isFiniteNumber(w[i]) || w[i] < 0) throw new InputError(`weights must be finite and ≥ 0, got ${w[i]}`);
    sum += w[i];
  }
  if (!isFiniteNumber(rest) || rest < 0) throw new InputError(`rest must be finite and ≥ 0, got ${rest}`);
  if (Math.abs(sum - 1) > WEIGHT_SUM_TOL) throw new InputError(`weights and rest must sum to 1, got ${sum}`);
}

function checkQuats(name: string, q: ArrayLike<number>, nJoints: number): Float64Array {
  if (q.length !== 4 * nJoints) {
    throw new InputError(`${name}: ${q.length} numbers, expected 4 × ${nJoints} joints (w, x, y, z each)`);
  }
  const out = Float64Array.from(q as ArrayLike<number>);
  for (let j = 0; j < nJoints; j++) {
    const o = 4 * j;
    const n = Math.hypot(out[o], out[o + 1], out[o + 2], out[o + 3]);
    if (!Number.isFinite(n)) throw new InputError(`${name}: joint ${j}'s quaternion is not finite`);
    if (n < ZERO_LENGTH) throw new InputError(`${name}: joint ${j}'s quaternion has zero length`);
  }
  return out;
}

function checkRoot(name: string, r: ArrayLike<number>): Float64Array {
  if (r.length !== 3 || !Array.from(r).every(isFiniteNumber)) {
    throw new InputError(`${name}: a root is 3 finite numbers, got ${JSON.stringify(Array.from(r))}`);
  }
  return Float64Array.from(r);
}

/** The log bone scales (J) of a pose's `scales` (zeros for none), checked: J finite numbers > 0. */
function logScales(name: string, s: ArrayLike<number> | null | undefined, nJoints: number): Float64Array {
  const out = new Float64Array(nJoints);
  if (s === undefined || s === null) return out;
  if (s.length !== nJoints) throw new InputError(`${name}: ${s.length} bone scales, expected one per joint (${nJoints})`);
  for (let j = 0; j < nJoints; j++) {
    if (!isFiniteNumber(s[j]) || !(s[j] > 0)) throw new InputError(`${name}: joint ${j}'s bone scale must be a finite number > 0, got ${s[j]}`);
    out[j] = Math.log(s[j]);
  }
  return out;
}

function unitCopy(q: Float64Array): Float64Array {
  const out = new Float64Array(q.length);
  for (let o = 0; o < q.length; o += 4) {
    const n = Math.sqrt(q[o] * q[o] + q[o + 1] * q[o + 1] + q[o + 2] * q[o + 2] + q[o + 3] * q[o + 3]);
    for (let i = 0; i < 4; i++) out[o + i] = q[o + i] / n;
  }
  return out;
}

function poseBuffer(nJoints: number, out?: PoseBuffer): PoseBuffer {
  if (out === undefined) {
    return { root: new Float64Array(3), quats: new Float64Array(4 * nJoints), scales: new Float64Array(nJoints) };
  }
  if (out.root.length !== 3 || out.quats.length !== 4 * nJoints || out.scales?.length !== nJoints) {
    throw new InputError(`out must have a root of 3, quats of 4 × ${nJoints} and scales of ${nJoints} numbers`);
  }
  return out;
}

/**
 * The hemisphere blend of `vdanim.rotations.quat_blend` for one rotation: `quats[k]` (4)
 * (w, x, y, z), any non-zero length (normalised here), `weights[k]` ≥ 0, not all 0. Each
 * quaternion is flipped into the first one's hemisphere, `Σ wₖ ± qₖ` normalised. Returns
 * `out` (4).
 */
export function quatBlend(quats: ArrayLike<number>[], weights: ArrayLike<number>,
                          out: NumberArray = new Float64Array(4)): NumberArray {
  if (quats.length === 0 || quats.length !== weights.length) {
    throw new InputError(`quatBlend: ${quats.length} quaternions and ${weights.length} weights`);
  }
  const units = quats.map((q, k) => unitCopy(checkQuats(`quatBlend quaternion ${k}`, q, 1)));
  let total = 0;
  for (let k = 0; k < weights.length; k++) {
    if (!isFiniteNumber(weights[k]) || weights[k] < 0) throw new InputError("quatBlend weights must be ≥ 0");
    total += weights[k];
  }
  if (!(total > 0)) throw new InputError("quatBlend weights must not be all zero");
  const s = [0, 0, 0, 0];
  accumulate(units, 0, Array.from(weights), s);
  return normaliseInto(s, out, 0);
}

/** s += Σₖ wₖ signₖ qₖ for the quaternion at offset o of each (unit) array of `units`. */
function accumulate(units: Float64Array[], o: number, w: readonly number[], s: number[]): void {
  const r = units[0];
  for (let k = 0; k < units.length; k++) {
    const q = units[k];
    const dot = q[o] * r[o] + q[o + 1] * r[o + 1] + q[o + 2] * r[o + 2] + q[o + 3] * r[o + 3];
    const ws = dot < 0 ? -w[k] : w[k];
    s[0] += ws * q[o]; s[1] += ws * q[o + 1]; s[2] += ws * q[o + 2]; s[3] += ws * q[o + 3];
  }
}

function normaliseInto(s: number[], out: NumberArray, o: number): NumberArray {
  const n = Math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + s[3] * s[3]);
  for (let i = 0; i < 4; i++) out[o + i] = s[i] / n;
  return out;
}

/**
 * Slerp between rotations `q0`, `q1` (4) (w, x, y, z), the short way round, as
 * `vdanim.rotations.quat_slerp`: both normalised, `q1` flipped when q0 · q1 < 0,
 * Ω = 2·atan2(|q1 − q0|, |q1 + q0|), a normalised lerp below {@link SMALL_ANGLE}. t = 0
 * gives q0, t = 1 ±q1; t outside [0, 1] extrapolates along the arc. Returns `out` (4).
 */
export function quatSlerp(q0: ArrayLike<number>, q1: ArrayLike<number>, t: number,
                          out: NumberArray = new Float64Array(4)): NumberArray {
  if (!isFiniteNumber(t)) throw new InputError(`quatSlerp: t must be finite, got ${t}`);
  const a = unitCopy(checkQuats("quatSlerp q0", q0, 1));
  const b = unitCopy(checkQuats("quatSlerp q1", q1, 1));
  slerpAt(a, b, 0, t, out, 0);
  return out;
}

function slerpAt(a: ArrayLike<number>, b: ArrayLike<number>, o: number, t: number,
                 out: NumberArray, oo: number): void {
  const dot = a[o] * b[o] + a[o + 1] * b[o + 1] + a[o + 2] * b[o + 2] + a[o + 3] * b[o + 3];
  const sg = dot < 0 ? -1 : 1;
  let dm = 0, dp = 0;
  for (let i = 0; i < 4; i++) {
    const bi = sg * b[o + i];
    dm += (bi - a[o + i]) ** 2;
    dp += (bi + a[o + i]) ** 2;
  }
  const omega = 2 * Math.atan2(Math.sqrt(dm), Math.sqrt(dp));
  let w0: number, w1: number;
  if (omega < SMALL_ANGLE) {
    w0 = 1 - t; w1 = t;
  } else {
    const so = Math.sin(omega);
    w0 = Math.sin((1 - t) * omega) / so;
    w1 = Math.sin(t * omega) / so;
  }
  const s = [0, 0, 0, 0];
  for (let i = 0; i < 4; i++) s[i] = w0 * a[o + i] + w1 * sg * b[o + i];
  normaliseInto(s, out, oo);
}

/**
 * Pose interpolation in time, as `vdanim.pose.interpolate_poses`: each joint by
 * {@link quatSlerp}, the root linearly, `(1 − t) r0 + t r1`, the bone scales
 * `exp((1 − t) log s0 + t log s1)`. Returns `out` (allocated when not given).
 */
export function interpolatePoses(p0: Pose, p1: Pose, t: number, out?: PoseBuffer): PoseBuffer {
  if (!isFiniteNumber(t)) throw new InputError(`interpolatePoses: t must be finite, got ${t}`);
  const J = p0.quats.length / 4;
  if (!Number.isInteger(J) || p1.quats.length !== p0.quats.length) {
    throw new InputError(`interpolatePoses: the poses have ${p0.quats.length} and ` +
                         `${p1.quats.length} quaternion numbers; they must be 4 × J, the same J`);
  }
  const a = unitCopy(checkQuats("interpolatePoses p0", p0.quats, J));
  const b = unitCopy(checkQuats("interpolatePoses p1", p1.quats, J));
  const r0 = checkRoot("interpolatePoses p0", p0.root);
  const r1 = checkRoot("interpolatePoses p1", p1.root);
  const l0 = logScales("interpolatePoses p0", p0.scales, J);
  const l1 = logScales("interpolatePoses p1", p1.scales, J);
  const res = poseBuffer(J, out);
  for (let j = 0; j < J; j++) slerpAt(a, b, 4 * j, t, res.quats, 4 * j);
  for (let i = 0; i < 3; i++) res.root[i] = (1 - t) * r0[i] + t * r1[i];
  for (let j = 0; j < J; j++) res.scales[j] = Math.exp((1 - t) * l0[j] + t * l1[j]);
  return res;
}

/**
 * The layered mode's key poses (Python's `KeyLayers`): K key poses and the base pose (the
 * pose the virtual viewpoints carry), checked once (same J, finite, no zero quaternion);
 * {@link blend} then mixes them for a view's weights.
 */
export class KeyPoses {
  readonly nKeys: number;
  readonly nJoints: number;
  private readonly quats: Float64Array[]; // as given (the exact on-key path returns them)
  private readonly units: Float64Array[]; // normalised, for blending; the base last
  private readonly roots: Float64Array[]; // the base last
  private readonly scales: Float64Array[]; // as given, ones for none (the on-key path)
  private readonly logs: Float64Array[];   // log bone scales, the base last

  constructor(keys: readonly Pose[], base: Pose) {
    if (keys.length === 0) throw new InputError("KeyPoses needs at least one key pose");
    const J = base.quats.length / 4;
    if (!Number.isInteger(J) || J === 0) {
      throw new InputError(`the base pose has ${base.quats.length} quaternion numbers; 4 per joint`);
    }
    const all = [...keys, base];
    this.quats = all.map((p, k) => checkQuats(k < keys.length ? `key pose ${k}` : "base pose",
                                              p.quats, J));
    this.roots = all.map((p, k) => checkRoot(k < keys.length ? `key pose ${k}` : "base pose",
                                             p.root));
    this.logs = all.map((p, k) => logScales(k < keys.length ? `key pose ${k}` : "base pose",
                                            p.scales, J));
    this.scales = all.map((p, k) => (p.scales ? Float64Array.from(p.scales) : this.logs[k].map(() => 1)));
    this.units = this.quats.map(unitCopy);
    this.nKeys = keys.length;
    this.nJoints = J;
  }

  /**
   * The blended pose for key indices `idx` with weights `w` and the base's weight `rest`
   * (as {@link ViewSphere.weights} gives them: w ≥ 0, rest ≥ 0, Σ w + rest = 1). Written
   * into `out` (allocated when not given) and returned.
   */
  blend(idx: ArrayLike<number>, w: ArrayLike<number>, rest: number, out?: PoseBuffer): PoseBuffer {
    checkKeyWeights(idx, w, rest, this.nKeys);
    const res = poseBuffer(this.nJoints, out);
    const sel: number[] = [];
    const ws: number[] = [];
    for (let i = 0; i < idx.length; i++) {
      if (w[i] !== 0) { sel.push(idx[i]); ws.push(w[i]); }
    }
    if (rest === 0 && sel.length === 1) { // exactly on a key: its own pose, bit for bit
      res.quats.set(this.quats[sel[0]]);
      res.root.set(this.roots[sel[0]]);
      res.scales.set(this.scales[sel[0]]);
      return res;
    }
    if (rest > 0) { sel.push(this.nKeys); ws.push(rest); }
    let total = 0;
    for (const x of ws) total += x;
    const wa = ws.map((x) => x / total);
    const units = sel.map((k) => this.units[k]);
    const s = [0, 0, 0, 0];
    for (let j = 0; j < this.nJoints; j++) {
      s[0] = s[1] = s[2] = s[3] = 0;
      accumulate(units, 4 * j, wa, s);
      normaliseInto(s, res.quats, 4 * j);
    }
    for (let i = 0; i < 3; i++) {
      let r = 0;
      for (let k = 0; k < sel.length; k++) r += wa[k] * this.roots[sel[k]][i];
      res.root[i] = r;
    }
    for (let j = 0; j < this.nJoints; j++) {
      let l = 0;
      for (let k = 0; k < sel.length; k++) l += wa[k] * this.logs[sel[k]][j];
      res.scales[j] = Math.exp(l);
    }
    return res;
  }
}

/**
 * The vertex mode (paper Eq. 5, Python's `KeyMeshes.blend`): `out = Σ w[i] keys[idx[i]] +
 * rest · base`, element by element. `keys` (K arrays) and `base` hold N numbers each (e.g.
 * V × 3 positions, flat); `base` may be null when `rest` is 0. A single weight of 1 copies
 * that key exactly; zero weights are skipped. Returns `out` (N).
 */
export function blendVertices(keys: readonly ArrayLike<number>[], base: ArrayLike<number> | null,
                              idx: ArrayLike<number>, w: ArrayLike<number>, rest: number,
                              out: NumberArray): NumberArray {
  checkKeyWeights(idx, w, rest, keys.length);
  const N = out.length;
  const src: ArrayLike<number>[] = [];
  const ws: number[] = [];
  for (let i = 0; i < idx.length; i++) {
    if (w[i] !== 0) { src.push(keys[idx[i]]); ws.push(w[i]); }
  }
  if (rest > 0) {
    if (base === null) throw new InputError("this direction gives weight to the base mesh, which is unset");
    src.push(base);
    ws.push(rest);
  }
  for (const m of src) {
    if (m.length !== N) throw new InputError(`a mesh has ${m.length} numbers, out has ${N}`);
  }
  if (src.length === 1 && ws[0] === 1) {
    for (let e = 0; e < N; e++) out[e] = src[0][e];
    return out;
  }
  const m0 = src[0], w0 = ws[0];
  for (let e = 0; e < N; e++) {
    let acc = w0 * m0[e];
    for (let k = 1; k < src.length; k++) acc += ws[k] * src[k][e];
    out[e] = acc;
  }
  return out;
}
