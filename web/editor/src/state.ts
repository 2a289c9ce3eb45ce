/**
 * The page's shared state: the project (as `/api/project` sends it), the character's arrays
 * (sent once), the open sketch's state and its current mesh, and the selection. Panels
 * listen to the events they draw from.
 */
import { getBinary, getJSON, sketchPath } from "./api";
import { applyBinding, type Binding } from "./mesh";

export type Json = any;

export interface Character {
  vertices: Float32Array; faces: Uint32Array; binding: Binding;
  /** the 3D view's draw order (`vdanim.render.culling.cull_order`): `drawFaces` the faces of
   * closed parts first, turned to face outward, drawn one-sided (`drawClosed` of them), then
   * the rest two-sided; `drawIndex[r]` the face of `faces` row r is */
  drawFaces: Uint32Array; drawIndex: Uint32Array; drawClosed: number;
  lattice: Float32Array; tets: Uint32Array; cellBones: Uint32Array; nodes: Uint32Array;
  restJoints: Float32Array;
  names: string[]; parents: number[]; artificial: boolean[]; surfacePoints: string[];
}

type Listener = (detail?: unknown) => void;

export class Store {
  project: Json = null;
  character!: Character;
  sketchName = "";
  sketch: Json = null;            // /api/sketch/NAME's "sketch"
  history: Json = { undo: 0, redo: 0 };
  mesh: Float32Array | null = null;        // current posed/deformed mesh (V × 3)
  joints: Float32Array | null = null;      // current joint positions (J × 3)
  selected: string | null = null;          // selected joint
  chain: string[] | null = null;           // a chain formed by shift-click (root first)
  mode: "marks" | "deform" = "marks";      // what a drag on the sketch does
  newMarkKind: "rigid" | "joint" = "rigid";
  brushRadius = 0.05;
  status = "";
  private listeners = new Map<string, Listener[]>();

  on(event: string, fn: Listener): void {
    const l = this.listeners.get(event) ?? [];
    l.push(fn);
    this.listeners.set(event, l);
  }

  emit(event: string, detail?: unknown): void {
    for (const fn of this.listeners.get(event) ?? []) fn(detail);
  }

  say(text: string, error = false): void {
    this.status = text;
    this.emit("status", { text, error });
  }

  jointIndex(name: string): number {
    return this.character.names.indexOf(name);
  }

  async loadProject(): Promise<void> {
    this.project = await getJSON("/api/project");
    this.history = this.project.history;
    this.emit("project");
    this.emit("history");
  }

  async loadCharacter(): Promise<void> {
    const { arrays } = await getBinary("/api/character");
    const p = this.project.character;
    this.character = {
      vertices: arrays.vertices as Float32Array, faces: arrays.faces as Uint32Array,
      drawFaces: arrays.draw_faces as Uint32Array, drawIndex: arrays.draw_index as Uint32Array,
      drawClosed: (arrays.draw_closed as Uint32Array)[0],
      binding: { corners: arrays.corners as Uint32Array, bary: arrays.bary as Float32Array },
      lattice: arrays.lattice as Float32Array, tets: arrays.tets as Uint32Array,
      cellBones: arrays.cell_bones as Uint32Array, nodes: arrays.nodes as Uint32Array,
      restJoints: arrays.joints as Float32Array,
      names: p.joints, parents: p.parents, artificial: p.artificial, surfacePoints: p.surface_points,
    };
    this.emit("character");
  }

  /** Take a sketch state reply (`{sketch, history}`) and fetch its mesh. */
  async takeState(reply: Json): Promise<void> {
    this.sketch = reply.sketch;
    if (reply.history) { this.history = reply.history; this.emit("history"); }
    this.emit("sketch");
    await this.loadMesh();
  }

  async openSketch(name: string): Promise<void> {
    this.sketchName = name;
    localStorage.setItem("vdanim-editor-sketch", name);
    const reply = await getJSON(sketchPath(name));
    await this.takeState(reply);
  }

  async refreshSketch(): Promise<void> {
    if (this.sketchName) await this.openSketch(this.sketchName);
  }

  async loadMesh(): Promise<void> {
    const { arrays } = await getBinary(sketchPath(this.sketchName, "/mesh"));
    this.setMesh(arrays);
  }

  /** A mesh reply (lattice, offsets?, weights?, joints) → the mesh, drawn by every view. */
  setMesh(arrays: Record<string, ArrayLike<number>>): void {
    const V = this.character.vertices.length / 3;
    if (!this.mesh || this.mesh.length !== 3 * V) this.mesh = new Float32Array(3 * V);
    applyBinding(this.character.binding, arrays.lattice, this.mesh,
                 arrays.offsets ?? null, arrays.weights ?? null);
    this.joints = Float32Array.from(arrays.joints);
    this.emit("mesh");
  }
}

export const store = new Store();
