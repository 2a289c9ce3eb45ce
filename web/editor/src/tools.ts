/**
 * Feature 5, skeleton and lattice tools, and the view sphere's sharpness: rename, re-parent,
 * remove, move (to the rest position typed; children stay or follow) the selected joint, or
 * add a child under it — where a click in the 3D view's "add joints" mode puts it (inside the
 * mesh, or on the plane through the parent facing the view), or at the position typed; rebuild the lattice at another resolution; move the lattice vertex
 * picked in the 3D view's lattice mode (to the position typed); give the lattice cell picked
 * there to the selected joint's bone. Each is one saved, undoable edit; the character's
 * arrays are fetched again after it.
 */
import { postJSON } from "./api";
import { store } from "./state";

export class ToolsPanel {
  readonly root: HTMLElement;
  private cell: number | null = null;
  private vertex: number | null = null;

  constructor(root: HTMLElement) {
    this.root = root;
    root.innerHTML = `<div class="panel-head"><h2>Skeleton, lattice, view sphere</h2></div>
      <div class="row"><span class="sel">no joint selected</span></div>
      <div class="row"><input class="new-name" placeholder="new name" size="12">
        <button class="rename">rename</button></div>
      <div class="row"><input class="new-parent" placeholder="new parent" size="12">
        <button class="reparent">re-parent</button><button class="remove">remove</button></div>
      <div class="row xyz joint-xyz"><span>rest position (m)</span>
        <input class="jx" type="number" step="0.005" size="6"><input class="jy" type="number" step="0.005" size="6">
        <input class="jz" type="number" step="0.005" size="6"></div>
      <div class="row"><button class="move-joint">move here</button>
        <label>children <select class="children"><option value="keep">stay</option>
          <option value="follow">follow</option></select></label></div>
      <div class="row"><input class="add-name" placeholder="new joint's name" size="12">
        <button class="add-joint" title="a child of the selected joint, at the position above">add child here</button>
        <button class="place-joint" title="the 3D view's add mode: click where the new joint goes">add by clicking…</button></div>
      <div class="row"><label>lattice resolution <input class="resolution" type="number" min="2" max="64" size="4"></label>
        <button class="rebuild">rebuild</button></div>
      <div class="row"><span class="cell">no cell picked (3D view, lattice mode)</span>
        <button class="cell-bone" disabled>to the selected bone</button></div>
      <div class="row"><span class="lvertex">no lattice vertex picked (3D view, lattice mode)</span></div>
      <div class="row xyz lattice-xyz"><input class="lx" type="number" step="0.005" size="6">
        <input class="ly" type="number" step="0.005" size="6"><input class="lz" type="number" step="0.005" size="6">
        <button class="move-vertex" disabled>move vertex</button></div>
      <div class="row"><label class="slider">view-sphere sharpness
        <input type="range" class="sharpness" min="0.25" max="16" step="0.25"><output></output></label></div>`;
    const q = <T extends HTMLElement>(s: string) => root.querySelector(s) as T;
    q<HTMLButtonElement>(".rename").onclick = () => void this.skeleton({ op: "rename", joint: store.selected, new_name: q<HTMLInputElement>(".new-name").value.trim() });
    q<HTMLButtonElement>(".reparent").onclick = () => void this.skeleton({ op: "reparent", joint: store.selected, new_parent: q<HTMLInputElement>(".new-parent").value.trim() });
    q<HTMLButtonElement>(".remove").onclick = () => void this.skeleton({ op: "remove", joint: store.selected });
    q<HTMLButtonElement>(".rebuild").onclick = () =>
      void this.post("/api/lattice/rebuild", { resolution: Number(q<HTMLInputElement>(".resolution").value) }, "lattice rebuilt", true);
    q<HTMLButtonElement>(".cell-bone").onclick = () =>
      void this.post("/api/lattice/cell-bone", { cells: [this.cell], bone: store.selected }, `cell ${this.cell} → ${store.selected}`, true);
    const xyz = (a: string, b: string, c: string) => [a, b, c].map((k) => Number(q<HTMLInputElement>(k).value));
    q<HTMLButtonElement>(".move-joint").onclick = () => void this.skeleton({
      op: "move", joint: store.selected, position: xyz(".jx", ".jy", ".jz"),
      children: q<HTMLSelectElement>(".children").value });
    q<HTMLButtonElement>(".add-joint").onclick = () => {
      const name = q<HTMLInputElement>(".add-name").value.trim();
      if (!name) { store.say("type the new joint's name first", true); return; }
      void this.skeleton({ op: "add", name, parent: store.selected, position: xyz(".jx", ".jy", ".jz") });
    };
    q<HTMLButtonElement>(".place-joint").onclick = () => {
      const add = document.querySelector<HTMLInputElement>("input[name=mode3d][value=add]");
      if (add && !add.checked) { add.checked = true; add.dispatchEvent(new Event("change")); }
      store.say("click the model in the 3D view where the new joint goes (beside it: on the parent's plane)");
    };
    store.on("joint-place", (ray) => {   // a click in the 3D view's add mode
      const name = q<HTMLInputElement>(".add-name").value.trim();
      if (!name) { store.say("type the new joint's name first (Tools panel)", true); return; }
      void this.skeleton({ op: "add", name, parent: store.selected, ray });
    });
    q<HTMLButtonElement>(".move-vertex").onclick = () => {
      const v = this.vertex;
      if (v === null) return;
      void this.post("/api/lattice/move", { indices: [v], positions: [xyz(".lx", ".ly", ".lz")] },
                     `lattice vertex ${v} moved`, true);
    };
    store.on("joint-drop", (d) => {   // a joint dragged in the 3D view's skeleton mode
      const { joint, position } = d as { joint: string; position: number[] };
      ["jx", "jy", "jz"].forEach((k, i) => { q<HTMLInputElement>(`.${k}`).value = position[i].toFixed(4); });
      void this.skeleton({ op: "move", joint, position, children: q<HTMLSelectElement>(".children").value });
    });
    store.on("lattice-vertex-drop", (d) => {   // a vertex dragged in the 3D view
      const { index, position } = d as { index: number; position: number[] };
      this.vertex = index;
      ["lx", "ly", "lz"].forEach((k, i) => { q<HTMLInputElement>(`.${k}`).value = position[i].toFixed(4); });
      void this.post("/api/lattice/move", { indices: [index], positions: [position] },
                     `lattice vertex ${index} moved`, true);
    });
    store.on("lattice-vertex", (i) => {
      this.vertex = i as number;
      q<HTMLElement>(".lvertex").textContent = `lattice vertex ${this.vertex}`;
      this.fillVertex();
      q<HTMLButtonElement>(".move-vertex").disabled = false;
    });
    store.on("character", () => { this.fillJoint(); this.fillVertex(); });
    const sharp = q<HTMLInputElement>(".sharpness");
    sharp.oninput = () => { (sharp.nextElementSibling as HTMLOutputElement).textContent = sharp.value; };
    sharp.onchange = () => void this.post("/api/viewsphere", { sharpness: Number(sharp.value) }, `sharpness ${sharp.value}`, false);
    store.on("select", () => {
      this.fillJoint();
      q<HTMLElement>(".sel").textContent = store.selected ? `joint ${store.selected}` : "no joint selected";
      q<HTMLButtonElement>(".cell-bone").disabled = this.cell === null || !store.selected;
    });
    store.on("lattice-cell", (d) => {
      const c = d as { cell: number; bone: string };
      this.cell = c.cell;
      q<HTMLElement>(".cell").textContent = `cell ${c.cell} (bone ${c.bone})`;
      q<HTMLButtonElement>(".cell-bone").disabled = !store.selected;
    });
    store.on("project", () => {
      const p = store.project;
      const res = p.lattice?.options?.resolution;
      if (res !== undefined) q<HTMLInputElement>(".resolution").value = String(res);
      const s = p.view_sphere?.sharpness;
      if (typeof s === "number") { sharp.value = String(s); (sharp.nextElementSibling as HTMLOutputElement).textContent = String(s); }
    });
  }

  /** the selected joint's rest position into the x, y, z fields */
  private fillJoint(): void {
    const j = store.selected && store.character ? store.character.names.indexOf(store.selected) : -1;
    const r = store.character?.restJoints;
    ["jx", "jy", "jz"].forEach((k, d) => {
      (this.root.querySelector(`.${k}`) as HTMLInputElement).value = j >= 0 && r ? r[3 * j + d].toFixed(4) : "";
    });
  }

  private fillVertex(): void {
    const L = store.character?.lattice;
    const v = this.vertex;
    if (v === null || !L || 3 * v + 2 >= L.length) return;
    ["lx", "ly", "lz"].forEach((k, d) => {
      (this.root.querySelector(`.${k}`) as HTMLInputElement).value = L[3 * v + d].toFixed(4);
    });
  }

  private async skeleton(body: Record<string, unknown>): Promise<void> {
    if (!store.selected) { store.say("select a joint first (joint tree or 3D view)", true); return; }
    const r = await this.post("/api/skeleton", body, "", true);
    if (r) store.say(r.done);
  }

  /** POST, take the project it returns; `character`: the character changed (fetch it again) */
  private async post(path: string, body: unknown, said: string, character: boolean): Promise<any> {
    try {
      const r = await postJSON(path, body);
      store.project = r.project;
      store.history = r.project.history;
      if (character) {
        if (store.selected && !store.project.character.joints.includes(store.selected)) store.selected = null;
        await store.loadCharacter();
      }
      store.emit("project");
      store.emit("history");
      await store.refreshSketch();
      if (said) store.say(said);
      return r;
    } catch (err) {
      store.say((err as Error).message, true);
      return null;
    }
  }
}
