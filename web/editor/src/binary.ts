/**
 * The editor server's binary replies (Python `vdanim.editor.binary.pack`): named arrays and
 * JSON meta in one body, little-endian:
 *
 *     "VDA1"  uint32 n  header (n bytes of JSON)  arrays at 8-aligned offsets
 *
 * The header is `{"meta": {...}, "arrays": [{"name", "dtype": "f4" | "u4" | "i4", "shape",
 * "offset"}]}`; each array is viewed in place (no copy).
 */

export type Arrays = Record<string, Float32Array | Uint32Array | Int32Array>;

export interface Unpacked {
  meta: Record<string, unknown>;
  arrays: Arrays;
  shapes: Record<string, number[]>;
}

interface Entry {
  name: string;
  dtype: "f4" | "u4" | "i4";
  shape: number[];
  offset: number;
}

/** Read a body made by `pack`; throws an Error naming what is wrong. */
export function unpack(buffer: ArrayBuffer): Unpacked {
  if (buffer.byteLength < 8) throw new Error("binary reply: shorter than its header");
  const magic = new Uint8Array(buffer, 0, 4);
  if (String.fromCharCode(...magic) !== "VDA1") throw new Error("binary reply: not a vdanim array body");
  const n = new DataView(buffer).getUint32(4, true);
  if (8 + n > buffer.byteLength) throw new Error("binary reply: truncated header");
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 8, n))) as {
    meta: Record<string, unknown>; arrays: Entry[];
  };
  const arrays: Arrays = {};
  const shapes: Record<string, number[]> = {};
  for (const e of header.arrays) {
    const count = e.shape.reduce((a, b) => a * b, 1);
    if (e.offset % 4 !== 0 || e.offset + 4 * count > buffer.byteLength) {
      throw new Error(`binary reply: array ${e.name} lies outside the body`);
    }
    const T = e.dtype === "f4" ? Float32Array : e.dtype === "u4" ? Uint32Array : Int32Array;
    arrays[e.name] = new T(buffer, e.offset, count);
    shapes[e.name] = e.shape;
  }
  return { meta: header.meta ?? {}, arrays, shapes };
}
