/**
 * The timeline panel's pure parts: every key of the shot (camera-path keys, IK segments' pose
 * keys, view-dependent segments' keyframes) with its place in the JSON, and a camera's eye
 * point from its matrix P.
 */
import type { Json } from "./state";

export interface Key {
  kind: "camera" | "ik" | "vd";
  time: number;
  label: string;
  /** where the key is in `{camera_path, timeline}`, e.g. ["timeline", "segments", 1, "keys", 0] */
  path: (string | number)[];
}

/** Every key of a `/api/timeline` reply, in time order. */
export function keysOf(d: Json): Key[] {
  const out: Key[] = [];
  ((d?.camera_path?.keys ?? []) as Json[]).forEach((k, i) =>
    out.push({ kind: "camera", time: Number(k.time), label: `camera key ${i} at ${Number(k.time).toFixed(2)} s`,
               path: ["camera_path", "keys", i] }));
  ((d?.timeline?.segments ?? []) as Json[]).forEach((s, i) => {
    if (s.kind === "ik") {
      ((s.keys ?? []) as Json[]).forEach((k, j) => {
        const what = k.sketch !== undefined ? `sketch ${k.sketch}` : k.rest ? "rest pose" : "a pose";
        out.push({ kind: "ik", time: Number(k.time), label: `IK key at ${Number(k.time).toFixed(2)} s (${what})`,
                   path: ["timeline", "segments", i, "keys", j] });
      });
    } else {
      ((s.keyframes ?? []) as Json[]).forEach((k, j) =>
        out.push({ kind: "vd", time: Number(k.time),
                   label: `view-dependent keyframe at ${Number(k.time).toFixed(2)} s (${(k.sketches as string[]).join(", ")})`,
                   path: ["timeline", "segments", i, "keyframes", j] }));
    }
  });
  return out.sort((a, b) => a.time - b.time);
}

function det3(m: number[]): number {
  return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
}

/**
 * The eye point of a camera P (3 × 4, row-major, 12 numbers): its centre C with P·C = 0,
 * from the 3 × 3 minors (Hartley & Zisserman §6.2.4); null for an affine camera (the centre
 * at infinity).
 */
export function cameraCentre(P: ArrayLike<number>): [number, number, number] | null {
  const minor = (skip: number) => {
    const m: number[] = [];
    for (let r = 0; r < 3; r++) for (let c = 0; c < 4; c++) if (c !== skip) m.push(P[4 * r + c]);
    return det3(m);
  };
  const C = [minor(0), -minor(1), minor(2), -minor(3)];
  const scale = Math.max(Math.abs(C[0]), Math.abs(C[1]), Math.abs(C[2]));
  if (!(Math.abs(C[3]) > 1e-9 * scale)) return null;
  return [C[0] / C[3], C[1] / C[3], C[2] / C[3]];
}
