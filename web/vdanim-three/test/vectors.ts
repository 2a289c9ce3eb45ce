// Reading the shared test vectors that scripts/make_web_vectors.py writes from vdanim's Python.
import { readFileSync, readdirSync } from "node:fs";
import { fileURLToPath } from "node:url";

export const VECTORS = fileURLToPath(new URL("./vectors/", import.meta.url));
/** docs/export.md of the repository (its view-sphere schema). */
export const EXPORT_DOC = fileURLToPath(new URL("../../../docs/export.md", import.meta.url));

export interface SphereCase {
  data: Record<string, unknown>;
  idx: number[][];
  w: number[][];
  rest: number[];
}

export interface SphereVectors {
  name: string;
  kind: string;
  viewpoints: number[][];
  directions: number[][];
  cases: SphereCase[];
}

export interface PoseJson {
  root: number[];
  quats: number[][];
  scales?: number[];
}

export interface BlendCase {
  idx: number[];
  w: number[];
  rest: number;
}

export interface PoseVectors {
  n_joints: number;
  keys: PoseJson[];
  base: PoseJson;
  blends: (BlendCase & PoseJson)[];
  stretched: { keys: PoseJson[]; base: PoseJson; blends: (BlendCase & PoseJson)[] };
  interpolate: {
    poses: PoseJson[];
    cases: ({ a: number; b: number; t: number } & PoseJson)[];
  };
}

export interface VertexVectors {
  keys: number[][][];
  base: number[][];
  blends: (BlendCase & { vertices: number[][] })[];
}

export function readVectors<T>(name: string): T {
  return JSON.parse(readFileSync(VECTORS + name, "utf8")) as T;
}

export function sphereFiles(): string[] {
  return readdirSync(VECTORS).filter((f) => f.startsWith("viewsphere_")).sort();
}

/** (K) dense weights of corner indices (−1: none) and weights. */
export function dense(idx: readonly number[], w: readonly number[], n: number): number[] {
  const out = new Array<number>(n).fill(0);
  idx.forEach((k, i) => { if (k >= 0) out[k] += w[i]; });
  return out;
}

/** The largest |a[i] − b[i]|. */
export function maxDiff(a: ArrayLike<number>, b: ArrayLike<number>): number {
  if (a.length !== b.length) throw new Error(`lengths ${a.length} and ${b.length} differ`);
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
}
