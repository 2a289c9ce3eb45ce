import { describe, expect, it } from "vitest";
import { faceOfDrawRow } from "../src/geometry";

describe("a pick on the drawn mesh, in the mesh's own numbering", () => {
  // four vertices, two faces; the draw order puts face 1 first, turned (b and c swapped)
  const V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]];
  const faces = [0, 1, 2, 0, 3, 1];
  const drawFaces = [0, 1, 3, 0, 1, 2];          // row 0: face 1 turned; row 1: face 0 as given
  const drawIndex = [1, 0];
  const at = (f: number[], b: number[]) => [0, 1, 2].map((k) => b.reduce((s, w, i) => s + w * V[f[i]][k], 0));

  it("finds the face and keeps the point: turned rows swap their last two coordinates", () => {
    for (const [row, bary] of [[0, [0.2, 0.5, 0.3]], [1, [0.6, 0.1, 0.3]]] as [number, number[]][]) {
      const drawn = at(drawFaces.slice(3 * row, 3 * row + 3), bary);
      const p = faceOfDrawRow(drawFaces, drawIndex, faces, row, bary);
      expect(p.face).toBe(drawIndex[row]);
      const mine = at(faces.slice(3 * p.face, 3 * p.face + 3), p.barycentric);
      mine.forEach((x, k) => expect(x).toBeCloseTo(drawn[k], 12));
    }
    expect(faceOfDrawRow(drawFaces, drawIndex, faces, 0, [0.2, 0.5, 0.3]).barycentric).toEqual([0.2, 0.3, 0.5]);
  });
});
