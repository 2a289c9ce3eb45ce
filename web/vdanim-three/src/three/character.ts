/**
 * three.js glue: a vdanim export loaded by `GLTFLoader`, driven every frame by the camera.
 *
 * ```ts
 * const gltf = await new GLTFLoader().loadAsync("shot.glb");
 * scene.add(gltf.scene);
 * const character = await VdanimCharacter.fromGLTF(gltf);
 * renderer.setAnimationLoop(() => { character.update(camera); renderer.render(scene, camera); });
 * ```
 *
 * Per frame (docs/export.md, "The runtime"; Python's reference: `vdanim.export.runtime`):
 * the direction from the character's `origin` to the camera, in the glTF scene's frame; the
 * view-sphere weights of the segment holding the time (no time: sphere 0, the static
 * view-dependent model); a key's weight to its morph target, the base's to the base's; for a
 * rigged export the key poses blended as quaternions (hemisphere blend, {@link KeyPoses}) and
 * set on the joint nodes as `q_rest ⊗ q_pose`, the root at the pose's root; their bone scales
 * (squash and stretch) blended in log space, each joint's offset from its parent scaled by
 * its bone scale, and each joint's `:stretch` node set to the linear map
 * `A'_j = I + Σ (s_c − 1) K` of the file's `stretch.terms` (its local matrix; the `:skin`
 * node under it, the skin's joint, stays the identity).
 */

import type { Camera, Object3D } from "three";
import { Quaternion, Vector3 } from "three";
import type { GLTF } from "three/examples/jsm/loaders/GLTFLoader.js";

import { interpolatePoses, KeyPoses, type PoseBuffer } from "../blend.js";
import { InputError } from "../errors.js";
import { ViewSphere, type ViewSphereData } from "../viewsphere.js";

/** The glTF extension vdanim writes. */
export const EXTENSION = "VDANIM_view_dependent";
/** The version of its layout this module reads. */
export const EXTENSION_VERSION = 1;

/** `VDANIM_view_dependent` as written (docs/export.md, "The extension"). */
export interface ExtensionData {
  version: number;
  form: "baked" | "rigged";
  mode: "vertex" | "layered";
  mesh: number;
  origin: number[];
  keys: { name: string; viewpoint: number[]; morph: number | null; pose: number | null; camera: number | null }[];
  bases: { morph: number | null; pose: number | null }[];
  spheres: { viewSphere: ViewSphereData; keys: number[]; base: number }[];
  segments: Segment[];
  joints?: number[];
  restRotations?: number[];
  poses?: { root: number[]; quats: number[]; scales?: number[] }[];
  stretch?: { nodes: [number, number][]; terms: { joint: number; scale: number; matrix: number[] }[] };
  cameraPath?: { node: number; animation: number; fovRangeDeg: number[] | null };
}

export type Segment =
  | { kind: "view_dependent"; start: number; end: number; keyframes: { time: number; sphere: number }[] }
  | { kind: "ik"; start: number; end: number; frames?: { times: number[]; morphs: number[] };
      animation?: number; track?: { time: number; pose: number }[];
      fade?: { end: number; morphs: { morph: number; weight: number }[]; scales?: number[] } };

/** What {@link VdanimCharacter.update} set: the morph weights and (rigged) the pose. */
export interface FrameState {
  direction: [number, number, number];
  morphs: Float64Array;
  pose: PoseBuffer | null;
  segment: number;
}

interface MorphMesh extends Object3D {
  morphTargetInfluences?: number[];
}

function check(data: unknown): ExtensionData {
  if (typeof data !== "object" || data === null) throw new InputError(`${EXTENSION}: missing; this is not a vdanim export`);
  const d = data as ExtensionData;
  if (d.version !== EXTENSION_VERSION) throw new InputError(`${EXTENSION}: version ${String(d.version)} is not supported (this runtime reads ${EXTENSION_VERSION})`);
  if (d.form !== "baked" && d.form !== "rigged") throw new InputError(`${EXTENSION}: unknown form ${String(d.form)}`);
  if (!Array.isArray(d.spheres) || d.spheres.length === 0) throw new InputError(`${EXTENSION}: no view spheres`);
  if (d.form === "rigged" && (!Array.isArray(d.joints) || !Array.isArray(d.poses) || !Array.isArray(d.restRotations))) {
    throw new InputError(`${EXTENSION}: a rigged export needs joints, poses and restRotations`);
  }
  if (d.stretch !== undefined) {
    const J = (d.joints ?? []).length;
    const st = d.stretch;
    if (!Array.isArray(st.nodes) || st.nodes.length !== J || !Array.isArray(st.terms)) {
      throw new InputError(`${EXTENSION}: stretch needs one [stretch, skin] node pair per joint and its terms`);
    }
    for (const t of st.terms) {
      if (!(t.joint >= 0 && t.joint < J && t.scale >= 0 && t.scale < J) || t.matrix?.length !== 9) {
        throw new InputError(`${EXTENSION}: a stretch term needs a joint and a scale in [0, ${J}) and a 3 × 3 matrix`);
      }
    }
  }
  return d;
}

/** q = a ⊗ b for (w, x, y, z) quaternions at offsets ao, bo; written to out at oo. */
function mul(a: ArrayLike<number>, ao: number, b: ArrayLike<number>, bo: number, out: number[]): void {
  const aw = a[ao], ax = a[ao + 1], ay = a[ao + 2], az = a[ao + 3];
  const bw = b[bo], bx = b[bo + 1], by = b[bo + 2], bz = b[bo + 3];
  out[0] = aw * bw - ax * bx - ay * by - az * bz;
  out[1] = aw * bx + ax * bw + ay * bz - az * by;
  out[2] = aw * by - ax * bz + ay * bw + az * bx;
  out[3] = aw * bz + ax * by - ay * bx + az * bw;
}

/** A vdanim export in a three.js scene, driven by a camera ({@link update}). */
export class VdanimCharacter {
  readonly data: ExtensionData;
  readonly root: Object3D;
  readonly mesh: MorphMesh;
  readonly joints: Object3D[];
  /** The joints' `:stretch` nodes (squash and stretch), empty when the file has none. */
  readonly stretchNodes: Object3D[];
  readonly spheres: ViewSphere[];
  private readonly layers: KeyPoses[] = [];        // per sphere (rigged)
  private readonly poses: { root: Float64Array; quats: Float64Array; scales: Float64Array | null }[] = [];
  private readonly restT: Float64Array;            // the joints' rest translations (J × 3)
  private readonly stretchA: Float64Array;         // per joint A' (J × 9, row-major), scratch
  private readonly morphs: Float64Array;
  private readonly tmp = new Vector3();
  private readonly tmpQ = new Quaternion();
  private readonly q = [0, 0, 0, 0];
  private readonly bufA: PoseBuffer | null = null;
  private readonly bufB: PoseBuffer | null = null;
  private readonly bufC: PoseBuffer | null = null;

  /** The character of `gltf` (as `GLTFLoader` gives it); nodes are looked up in its parser. */
  static async fromGLTF(gltf: GLTF): Promise<VdanimCharacter> {
    const json = gltf.parser.json as { extensions?: Record<string, unknown> };
    const data = check(json.extensions?.[EXTENSION]);
    const node = (await gltf.parser.getDependency("node", data.mesh)) as Object3D;
    const get = (n: number) => gltf.parser.getDependency("node", n) as Promise<Object3D>;
    const joints = data.form === "rigged" ? await Promise.all((data.joints as number[]).map(get)) : [];
    const stretch = data.stretch ? await Promise.all(data.stretch.nodes.map(([n]) => get(n))) : [];
    return new VdanimCharacter(data, gltf.scene, node, joints, stretch);
  }

  /** `joints`: the joint nodes at rest (their positions are taken as the rest translations);
   * `stretchNodes`: the `:stretch` node of each joint when the file has `stretch`. */
  constructor(data: unknown, root: Object3D, meshNode: Object3D, joints: Object3D[], stretchNodes: Object3D[] = []) {
    this.data = check(data);
    this.root = root;
    this.stretchNodes = stretchNodes;
    let mesh: MorphMesh | null = null;
    meshNode.traverse((o) => { if (mesh === null && (o as MorphMesh).morphTargetInfluences !== undefined) mesh = o as MorphMesh; });
    this.mesh = mesh ?? meshNode;
    this.joints = joints;
    this.restT = new Float64Array(3 * joints.length);
    joints.forEach((o, j) => { this.restT[3 * j] = o.position.x; this.restT[3 * j + 1] = o.position.y; this.restT[3 * j + 2] = o.position.z; });
    this.stretchA = new Float64Array(9 * joints.length);
    if (this.data.stretch !== undefined && stretchNodes.length !== joints.length) {
      throw new InputError("one :stretch node per joint, please");
    }
    for (const o of stretchNodes) o.matrixAutoUpdate = false;
    this.spheres = this.data.spheres.map((s) => new ViewSphere(s.viewSphere));
    const nMorphs = this.mesh.morphTargetInfluences?.length ?? 0;
    this.morphs = new Float64Array(nMorphs);
    if (this.data.form === "rigged") {
      const d = this.data;
      if (joints.length !== (d.joints as number[]).length) throw new InputError("one joint node per joint, please");
      for (const p of d.poses as { root: number[]; quats: number[]; scales?: number[] }[]) {
        this.poses.push({ root: Float64Array.from(p.root), quats: Float64Array.from(p.quats),
                          scales: p.scales ? Float64Array.from(p.scales) : null });
      }
      for (const s of d.spheres) {
        const keys = s.keys.map((k) => this.poses[d.keys[k].pose as number]);
        this.layers.push(new KeyPoses(keys, this.poses[d.bases[s.base].pose as number]));
      }
      const J = joints.length;
      const buf = () => ({ root: new Float64Array(3), quats: new Float64Array(4 * J), scales: new Float64Array(J) });
      this.bufA = buf();
      this.bufB = buf();
      this.bufC = buf();
    }
  }

  /** The view direction (scene frame) of `camera`: from `origin` to its position
   * (perspective), or its backward axis (orthographic). */
  direction(camera: Camera): [number, number, number] {
    const v = this.tmp;
    if ((camera as { isOrthographicCamera?: boolean }).isOrthographicCamera) {
      camera.getWorldDirection(v).negate();
      const q = this.root.getWorldQuaternion(this.tmpQ).invert();
      v.applyQuaternion(q);
    } else {
      camera.getWorldPosition(v);
      this.root.worldToLocal(v);
      const o = this.data.origin;
      v.set(v.x - o[0], v.y - o[1], v.z - o[2]);
    }
    return [v.x, v.y, v.z];
  }

  /** The index of the segment holding time t (a boundary belongs to the later segment). */
  segmentAt(t: number): number {
    let k = 0;
    this.data.segments.forEach((s, i) => { if (t >= s.start) k = i; });
    return k;
  }

  private sphere(s: number, d: ArrayLike<number>, f: number, out: PoseBuffer | null): PoseBuffer | null {
    const entry = this.data.spheres[s];
    const { idx, w, rest } = this.spheres[s].weights(d);
    for (let i = 0; i < idx.length; i++) {
      const m = this.data.keys[entry.keys[idx[i]]].morph;
      if (m !== null) this.morphs[m] += f * w[i];
    }
    const bm = this.data.bases[entry.base].morph;
    if (rest > 0 && bm !== null) this.morphs[bm] += f * rest;
    if (out === null) return null;
    return this.layers[s].blend(idx, w, rest, out);
  }

  /** The morph weights and pose for a view direction (scene frame) at time t (undefined: the
   * static view-dependent model of sphere 0), without touching the scene. */
  evaluate(direction: ArrayLike<number>, time?: number): FrameState {
    this.morphs.fill(0);
    const rigged = this.data.form === "rigged";
    const dir: [number, number, number] = [direction[0], direction[1], direction[2]];
    if (time === undefined) {
      return { direction: dir, morphs: this.morphs, pose: this.sphere(0, direction, 1, this.bufA), segment: -1 };
    }
    const k = this.segmentAt(time);
    const seg = this.data.segments[k];
    if (seg.kind === "view_dependent") {
      const kf = seg.keyframes;
      let parts: [number, number][];
      if (kf.length === 1 || time <= kf[0].time) parts = [[kf[0].sphere, 1]];
      else if (time >= kf[kf.length - 1].time) parts = [[kf[kf.length - 1].sphere, 1]];
      else {
        let i = 0;
        while (i + 1 < kf.length && kf[i + 1].time <= time) i++;
        const s = (time - kf[i].time) / (kf[i + 1].time - kf[i].time);
        parts = [[kf[i].sphere, 1 - s], [kf[i + 1].sphere, s]];
      }
      parts = parts.filter(([, f]) => f !== 0);
      const a = this.sphere(parts[0][0], direction, parts[0][1], this.bufA);
      if (parts.length === 1 || !rigged) {
        if (parts.length > 1) this.sphere(parts[1][0], direction, parts[1][1], null);
        return { direction: dir, morphs: this.morphs, pose: a, segment: k };
      }
      const b = this.sphere(parts[1][0], direction, parts[1][1], this.bufB);
      const pose = interpolatePoses(a as PoseBuffer, b as PoseBuffer, parts[1][1], this.bufC as PoseBuffer);
      return { direction: dir, morphs: this.morphs, pose, segment: k };
    }
    if (!rigged) {                                    // baked IK: the frames around t
      const fr = seg.frames as { times: number[]; morphs: number[] };
      let i = 0;
      while (i + 1 < fr.times.length && fr.times[i + 1] <= time) i++;
      if (i + 1 < fr.times.length) {
        const s = Math.max(0, (time - fr.times[i]) / (fr.times[i + 1] - fr.times[i]));
        this.morphs[fr.morphs[i]] += 1 - s;
        this.morphs[fr.morphs[i + 1]] += s;
      } else if (fr.morphs.length) this.morphs[fr.morphs[i]] = 1;
      return { direction: dir, morphs: this.morphs, pose: null, segment: k };
    }
    const track = seg.track as { time: number; pose: number }[];
    let i = 0;
    while (i + 1 < track.length && track[i + 1].time <= time) i++;
    let pose: PoseBuffer;
    const p0 = this.poses[track[i].pose];
    if (i + 1 < track.length && time > track[i].time) {
      const s = (time - track[i].time) / (track[i + 1].time - track[i].time);
      pose = interpolatePoses(p0, this.poses[track[i + 1].pose], s, this.bufA as PoseBuffer);
    } else {
      pose = this.bufA as PoseBuffer;
      pose.root.set(p0.root);
      pose.quats.set(p0.quats);
      if (p0.scales) pose.scales.set(p0.scales); else pose.scales.fill(1);
    }
    const fade = seg.fade;
    if (fade && fade.end > seg.start) {
      const c = Math.min(1, Math.max(0, 1 - (time - seg.start) / (fade.end - seg.start)));
      for (const f of fade.morphs) this.morphs[f.morph] += c * f.weight;
      if (fade.scales) for (let j = 0; j < pose.scales.length; j++) pose.scales[j] *= Math.pow(fade.scales[j], c);
    }
    return { direction: dir, morphs: this.morphs, pose, segment: k };
  }

  /** Set the morph influences and (rigged) the joints for a pose state. */
  apply(state: FrameState): void {
    const inf = this.mesh.morphTargetInfluences;
    if (inf) for (let m = 0; m < inf.length; m++) inf[m] = state.morphs[m];
    const pose = state.pose;
    if (pose === null) return;
    const rest = this.data.restRotations as number[];
    const q = this.q;
    const sc = pose.scales;
    const t = this.restT;
    for (let j = 0; j < this.joints.length; j++) {
      mul(rest, 4 * j, pose.quats, 4 * j, q);
      const n = Math.hypot(q[0], q[1], q[2], q[3]);
      this.joints[j].quaternion.set(q[1] / n, q[2] / n, q[3] / n, q[0] / n);
      if (j > 0) this.joints[j].position.set(sc[j] * t[3 * j], sc[j] * t[3 * j + 1], sc[j] * t[3 * j + 2]);
    }
    this.joints[0].position.set(pose.root[0], pose.root[1], pose.root[2]);
    const st = this.data.stretch;
    if (st === undefined) return;
    const A = this.stretchA;
    for (let j = 0; j < this.joints.length; j++) {
      A.fill(0, 9 * j, 9 * j + 9);
      A[9 * j] = A[9 * j + 4] = A[9 * j + 8] = 1;
    }
    for (const term of st.terms) {                   // A'_j += (s_c − 1) K
      const f = sc[term.scale] - 1;
      if (f === 0) continue;
      const o = 9 * term.joint;
      for (let i = 0; i < 9; i++) A[o + i] += f * term.matrix[i];
    }
    this.stretchNodes.forEach((node, j) => {
      const o = 9 * j;
      node.matrix.set(A[o], A[o + 1], A[o + 2], 0, A[o + 3], A[o + 4], A[o + 5], 0,
                      A[o + 6], A[o + 7], A[o + 8], 0, 0, 0, 0, 1);
      node.matrixWorldNeedsUpdate = true;
    });
  }

  /** One frame: the weights and pose for `camera` at `time` (seconds; undefined: the static
   * view-dependent model), set on the scene. Returns what was set. */
  update(camera: Camera, time?: number): FrameState {
    camera.updateMatrixWorld();
    this.root.updateMatrixWorld();
    const state = this.evaluate(this.direction(camera), time);
    this.apply(state);
    return state;
  }
}
