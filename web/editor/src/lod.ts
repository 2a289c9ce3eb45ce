/**
 * The orbit's level of detail. While the view sphere is orbited the blended character is drawn
 * from a simplified index buffer over the same vertices — 15 % of the triangles, chosen by
 * meshoptimizer's simplifier (Garland & Heckbert's quadric error metric, collapsing edges onto
 * existing vertices; the mannequin's 48 k → 7.3 k) — and once the orbit rests for
 * {@link SETTLE_MS} it is drawn whole again. 15 %, not a quarter: through SwiftShader's compositor
 * a quarter gave 28–33 fps, 15 % 30–35, and up close the two look alike.
 * The coarse mesh keeps only the vertices its triangles use ({@link compact}): the keys are
 * gathered there once, so an orbit frame blends, uploads and draws that much of the mesh; the
 * blend is per vertex, so the coarse and the full drawing show the same blended shape, only
 * the triangles between the vertices differ. SwiftShader's draw of the mannequin's 48 k
 * triangles is what bounds an orbit frame on a machine without a GPU (docs/editor.md).
 */
// meshoptimizer ≥ 1.0: 0.18's wrapper passed the float count for the vertex count, so every call
// after the first read stale memory past the positions and gave the mesh back unsimplified
import { MeshoptSimplifier } from "meshoptimizer/simplifier";

/** the share of the triangles drawn while orbiting */
export const ORBIT_DETAIL = 0.15;
/** the simplifier's largest error, relative to the mesh's extent */
export const ORBIT_ERROR = 0.01;
/** how long after the last orbit frame the full mesh is drawn again, ms */
export const SETTLE_MS = 150;

/** An index buffer and its draw groups (closed parts, then open ones, as the full mesh's). */
export interface DrawIndex {
  index: Uint32Array;
  groups: { start: number; count: number; materialIndex: number }[];
}

/**
 * The orbit's index over `positions` (V × 3): each of the draw order's two parts — the first
 * `closed` triangles of `faces` (closed, drawn one-sided) and the rest (two-sided) —
 * simplified on its own to `detail` of its triangles (within `error` of the mesh's extent), so
 * that neither the parts' sides nor their vertices change. Null where WebAssembly is missing.
 */
export async function orbitIndex(faces: Uint32Array, closed: number, positions: Float32Array,
                                 detail = ORBIT_DETAIL, error = ORBIT_ERROR): Promise<DrawIndex | null> {
  if (!MeshoptSimplifier.supported) return null;
  await MeshoptSimplifier.ready;
  const parts = [faces.slice(0, 3 * closed), faces.slice(3 * closed)];
  const out: Uint32Array[] = [];
  const groups: DrawIndex["groups"] = [];
  let start = 0;
  parts.forEach((part, materialIndex) => {
    const target = Math.max(3, 3 * Math.floor((detail * part.length) / 3));
    const [s] = part.length > 0 ? MeshoptSimplifier.simplify(part, positions, 3, target, error)
                                : [new Uint32Array(0)];
    out.push(s);
    groups.push({ start, count: s.length, materialIndex });
    start += s.length;
  });
  const index = new Uint32Array(start);
  let at = 0;
  for (const s of out) { index.set(s, at); at += s.length; }
  return { index, groups };
}

/** The coarse mesh on its own vertices: `vertices` (U,) the full mesh's vertices it uses, in
 * order, and the draw index renumbered onto them. */
export interface CompactIndex extends DrawIndex {
  vertices: Uint32Array;
}

/** `draw` renumbered onto the vertices it uses (the full mesh's numbering kept in order). */
export function compact(draw: DrawIndex, nVertices: number): CompactIndex {
  const newOf = new Int32Array(nVertices).fill(-1);
  for (const i of draw.index) newOf[i] = 0;
  let u = 0;
  for (let i = 0; i < nVertices; i++) if (newOf[i] === 0) newOf[i] = u++;
  const vertices = new Uint32Array(u);
  for (let i = 0; i < nVertices; i++) if (newOf[i] >= 0) vertices[newOf[i]] = i;
  const index = new Uint32Array(draw.index.length);
  for (let k = 0; k < index.length; k++) index[k] = newOf[draw.index[k]];
  return { index, groups: draw.groups, vertices };
}

/** The rows `vertices` of a V × 3 array (a key's positions or normals). */
export function gather(a: Float32Array, vertices: Uint32Array): Float32Array {
  const out = new Float32Array(3 * vertices.length);
  for (let k = 0; k < vertices.length; k++) {
    const i = 3 * vertices[k];
    out[3 * k] = a[i]; out[3 * k + 1] = a[i + 1]; out[3 * k + 2] = a[i + 2];
  }
  return out;
}
