/**
 * The page's pure geometry, kept apart from the DOM so that Vitest checks it: the sketch
 * panel's zoom and pan (sketch pixel ↔ panel pixel), picking a joint by a ray, and the joint
 * hierarchy (children, the chain between two joints, as shift-click forms it).
 */

/** The sketch panel's view: sketch pixel (x, y) is drawn at panel pixel (s·x + ox, s·y + oy). */
export interface ZoomPan { s: number; ox: number; oy: number }

export const MIN_ZOOM = 0.05;
export const MAX_ZOOM = 40;

export function toPanel(v: ZoomPan, x: number, y: number): [number, number] {
  return [v.s * x + v.ox, v.s * y + v.oy];
}

export function toSketch(v: ZoomPan, px: number, py: number): [number, number] {
  return [(px - v.ox) / v.s, (py - v.oy) / v.s];
}

/** The view that shows a w × h sketch whole and centred in a W × H panel (96 % of it). */
export function fitView(w: number, h: number, W: number, H: number): ZoomPan {
  const s = 0.96 * Math.min(W / w, H / h);
  return { s, ox: (W - s * w) / 2, oy: (H - s * h) / 2 };
}

/** Zoom by `factor` about panel pixel (px, py): the sketch pixel under it stays under it. */
export function zoomAbout(v: ZoomPan, px: number, py: number, factor: number): ZoomPan {
  const [x, y] = toSketch(v, px, py);
  const s = Math.min(Math.max(v.s * factor, MIN_ZOOM), MAX_ZOOM);
  return { s, ox: px - s * x, oy: py - s * y };
}

/**
 * The joint a ray picks: among the joints (J × 3, flat) within `radius` of the ray
 * (origin + t·dir, t ≥ 0, `dir` need not be unit), the one nearest the ray; of those about as
 * near (within a quarter of `radius` of the nearest: joints on one line of sight), the
 * nearest to the origin. -1 when none is within `radius`. `only` (optional) limits the
 * candidates to those indices. (Nearest-to-the-ray first, so a wrist is picked over the
 * finger joints around it when the cursor is on the wrist.)
 */
export function pickJointByRay(origin: ArrayLike<number>, dir: ArrayLike<number>,
                               joints: ArrayLike<number>, radius: number,
                               only?: Set<number>): number {
  const n = Math.hypot(dir[0], dir[1], dir[2]);
  if (!(n > 0)) throw new Error("pickJointByRay: the ray's direction is zero");
  const d = [dir[0] / n, dir[1] / n, dir[2] / n];
  const hits: { j: number; t: number; dist: number }[] = [];
  for (let j = 0; j < joints.length / 3; j++) {
    if (only && !only.has(j)) continue;
    const w = [joints[3 * j] - origin[0], joints[3 * j + 1] - origin[1], joints[3 * j + 2] - origin[2]];
    const t = w[0] * d[0] + w[1] * d[1] + w[2] * d[2];
    if (t < 0) continue;
    const dist = Math.hypot(w[0] - t * d[0], w[1] - t * d[1], w[2] - t * d[2]);
    if (dist <= radius) hits.push({ j, t, dist });
  }
  if (!hits.length) return -1;
  const nearest = Math.min(...hits.map((h) => h.dist));
  let best = -1, bestT = Infinity;
  for (const h of hits) if (h.dist <= nearest + 0.25 * radius && h.t < bestT) { bestT = h.t; best = h.j; }
  return best;
}

/** Each joint's children (indices, in order) from the parent table (-1: a root). */
export function childrenOf(parents: readonly number[]): number[][] {
  const out: number[][] = parents.map(() => []);
  parents.forEach((p, j) => {
    if (p >= parents.length) throw new Error(`joint ${j}'s parent ${p} is not a joint`);
    if (p >= 0) out[p].push(j);
  });
  return out;
}

/** The joints from the root down to `j` (root first). */
export function ancestry(parents: readonly number[], j: number): number[] {
  const out: number[] = [];
  for (let k = j, guard = 0; k >= 0; k = parents[k], guard++) {
    if (guard > parents.length) throw new Error("the parent table has a cycle");
    out.push(k);
  }
  return out.reverse();
}

/**
 * The chain from joint `a` to joint `b` (root first) when one is an ancestor of the other,
 * as Algorithm 1 takes a chain; null when neither is (they lie on different branches) or
 * a = b.
 */
export function chainBetween(parents: readonly number[], a: number, b: number): number[] | null {
  if (a === b) return null;
  const pb = ancestry(parents, b);
  if (pb.includes(a)) return pb.slice(pb.indexOf(a));
  const pa = ancestry(parents, a);
  if (pa.includes(b)) return pa.slice(pa.indexOf(b));
  return null;
}

/** The root-mean-square of residuals (pixels); NaN when there are none. */
export function rms(values: readonly number[]): number {
  if (!values.length) return NaN;
  return Math.sqrt(values.reduce((a, v) => a + v * v, 0) / values.length);
}

/**
 * A pick on the drawn mesh in the mesh's own numbering: row `row` of `drawFaces` (F × 3) is
 * face `drawIndex[row]` of `faces`, as given or turned (its second and third corners
 * swapped), so the barycentric coordinates `bary` (in the row's corner order) swap too.
 */
export function faceOfDrawRow(drawFaces: ArrayLike<number>, drawIndex: ArrayLike<number>,
                              faces: ArrayLike<number>, row: number,
                              bary: readonly number[]): { face: number; barycentric: number[] } {
  const face = drawIndex[row];
  const turned = drawFaces[3 * row + 1] !== faces[3 * face + 1];
  return { face, barycentric: turned ? [bary[0], bary[2], bary[1]] : [...bary] };
}
