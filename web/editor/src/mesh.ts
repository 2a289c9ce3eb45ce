/**
 * The mesh from the posed lattice, as vdanim's rig evaluates it
 * (`vdanim.rig.Rig.deformed_vertices`):
 *
 *     mesh = B · lattice + w ∘ (B · offsets)
 *
 * with B the binding (each vertex's 4 lattice corners and barycentric weights), `offsets` a
 * key deformation's world lattice offsets and `w` its radial-decay weights (1 when absent).
 */

export interface Binding {
  corners: Uint32Array; // V × 4
  bary: Float32Array;   // V × 4
}

/**
 * Write the mesh (V × 3) of `lattice` (L × 3) into `out` (allocated when absent) and return
 * it; `offsets` (L × 3) and `weights` (V) optional.
 */
export function applyBinding(b: Binding, lattice: ArrayLike<number>, out?: Float32Array,
                             offsets?: ArrayLike<number> | null,
                             weights?: ArrayLike<number> | null): Float32Array {
  const V = b.bary.length / 4;
  const res = out ?? new Float32Array(3 * V);
  if (res.length !== 3 * V) throw new Error(`applyBinding: out has ${res.length} numbers, not 3 × ${V}`);
  const c = b.corners, w = b.bary;
  for (let v = 0; v < V; v++) {
    let x = 0, y = 0, z = 0, dx = 0, dy = 0, dz = 0;
    for (let k = 0; k < 4; k++) {
      const i = 3 * c[4 * v + k];
      const bk = w[4 * v + k];
      x += bk * lattice[i]; y += bk * lattice[i + 1]; z += bk * lattice[i + 2];
      if (offsets) { dx += bk * offsets[i]; dy += bk * offsets[i + 1]; dz += bk * offsets[i + 2]; }
    }
    const s = weights ? weights[v] : 1;
    res[3 * v] = x + s * dx; res[3 * v + 1] = y + s * dy; res[3 * v + 2] = z + s * dz;
  }
  return res;
}

/** Row-major 4 × 4 (as the server sends it) times (x, y, z, 1): the clip coordinates. */
export function clipOf(m: number[][], x: number, y: number, z: number): [number, number, number, number] {
  return [0, 1, 2, 3].map((r) => m[r][0] * x + m[r][1] * y + m[r][2] * z + m[r][3]) as
    [number, number, number, number];
}

/**
 * The page's clip matrix (row-major) for a sketch camera's `clip` (vdanim's GL convention:
 * y_ndc = 2v/h − 1, not flipped) seen through a zoom/pan of the sketch: sketch pixel (u, v)
 * lands on panel pixel (s·u + ox, s·v + oy) of a W × H panel, y flipped for WebGL.
 */
export function viewClip(clip: number[][], size: [number, number], s: number, ox: number, oy: number,
                         W: number, H: number): number[][] {
  const [w, h] = size;
  // x_ndc' = a x_ndc + b, y_ndc' = c y_ndc + d applied in clip space (times w_clip)
  const a = (s * w) / W, b = (s * w + 2 * ox) / W - 1;
  const c = -(s * h) / H, d = 1 - (s * h + 2 * oy) / H;
  const out = clip.map((row) => row.slice());
  for (let k = 0; k < 4; k++) {
    out[0][k] = a * clip[0][k] + b * clip[3][k];
    out[1][k] = c * clip[1][k] + d * clip[3][k];
  }
  return out;
}

/** The pixel (x right, y down) of world point X through a camera P (3 × 4). */
export function projectP(P: number[][], X: ArrayLike<number>): [number, number] {
  const u = P[0][0] * X[0] + P[0][1] * X[1] + P[0][2] * X[2] + P[0][3];
  const v = P[1][0] * X[0] + P[1][1] * X[1] + P[1][2] * X[2] + P[1][3];
  const s = P[2][0] * X[0] + P[2][1] * X[1] + P[2][2] * X[2] + P[2][3];
  return [u / s, v / s];
}

/** A residual (pixels) as a mark colour: green ≤ 2 px, yellow ≤ 6 px, red beyond. */
export function residualColour(px: number | undefined): string {
  if (px === undefined || !Number.isFinite(px)) return "#888";
  if (px <= 2) return "#1a9850";
  if (px <= 6) return "#d9a400";
  return "#d73027";
}
