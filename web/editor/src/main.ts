/**
 * The editor's page: loads the project and the character once, opens the sketch last open
 * in this browser (or the first), and wires the panels — joint tree, sketch, 3D view,
 * camera, pose and deform — to the shared store. Undo and redo (buttons, Ctrl+Z,
 * Ctrl+Shift+Z / Ctrl+Y) are the server's, so every edit of every panel is one step.
 */
import "./style.css";
import { postJSON, sketchPath } from "./api";
import { CameraPanel } from "./camera";
import { JointTree } from "./joints";
import { PosePanel } from "./pose";
import { SketchPanel } from "./sketch";
import { store } from "./state";
import { TimelinePanel } from "./timeline";
import { ToolsPanel } from "./tools";
import { View3D } from "./view3d";

const $ = <T extends HTMLElement>(s: string) => document.querySelector(s) as T;

async function step(which: "undo" | "redo"): Promise<void> {
  try {
    const r = await postJSON(`/api/${which}`);
    const shape = (p: any) => JSON.stringify([p.character, p.lattice]);
    const characterChanged = shape(r.project) !== shape(store.project);
    store.project = r.project;
    if (characterChanged) await store.loadCharacter();   // a skeleton or lattice edit undone
    store.history = r.project.history;
    store.emit("project");
    store.emit("history");
    await store.refreshSketch();
    store.say(`${which === "undo" ? "undid" : "redid"} ${r[which === "undo" ? "undone" : "redone"]}`);
  } catch (err) { store.say((err as Error).message, true); }
}

function wireHeader(): void {
  store.on("status", (d) => {
    const s = $(".status");
    const { text, error } = d as { text: string; error: boolean };
    s.textContent = text; s.title = text;
    s.classList.toggle("error", error);
    if (error) console.warn(`vdanim editor: ${text}`);
  });
  store.on("history", () => {
    const h = store.history;
    const u = $<HTMLButtonElement>("button.undo"), r = $<HTMLButtonElement>("button.redo");
    u.disabled = !h.undo; r.disabled = !h.redo;
    u.title = h.next_undo ? `undo ${h.next_undo} (Ctrl+Z)` : "nothing to undo";
    r.title = h.next_redo ? `redo ${h.next_redo} (Ctrl+Shift+Z)` : "nothing to redo";
  });
  store.on("project", () => {
    $(".project-name").textContent = store.project.name;
    const sel = $<HTMLSelectElement>(".sketch-select");
    const names = (store.project.sketches as { name: string }[]).map((s) => s.name);
    if (sel.options.length !== names.length) sel.replaceChildren(...names.map((n) => new Option(n, n)));
    if (store.sketchName) sel.value = store.sketchName;
  });
  $<HTMLSelectElement>(".sketch-select").onchange = (e) =>
    void store.openSketch((e.target as HTMLSelectElement).value).catch((err) => store.say(err.message, true));
  // the 3D view's lattice mode (the tools panel moves the vertex, reassigns the cell)
  store.on("lattice-vertex", (i) => store.say(`lattice vertex ${i as number}`));
  store.on("lattice-cell", (d) => {
    const c = d as { cell: number; bone: string; corners: number[] };
    store.say(`lattice cell ${c.cell} (bone ${c.bone}; corners ${c.corners.join(", ")})`);
  });
  $<HTMLButtonElement>("button.undo").onclick = () => void step("undo");
  $<HTMLButtonElement>("button.redo").onclick = () => void step("redo");
  $<HTMLInputElement>(".import-file").onchange = async (e) => {
    const input = e.target as HTMLInputElement;
    const f = input.files?.[0];
    if (!f) return;
    try {
      const r = await postJSON(sketchPath(store.sketchName, "/import"), { filename: f.name, content: await f.text() });
      await store.takeState(r);
      store.say(`read ${r.read} marks from ${f.name}`);
    } catch (err) { store.say((err as Error).message, true); }
    input.value = "";
  };
}

function wireKeys(camera: CameraPanel, pose: PosePanel): void {
  window.addEventListener("keydown", (e) => {
    const t = e.target as HTMLElement;
    if (t instanceof HTMLInputElement && t.type !== "checkbox" && t.type !== "radio" && t.type !== "range") return;
    if (t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement) return;
    const mod = e.ctrlKey || e.metaKey;
    if (mod && e.key.toLowerCase() === "z") { e.preventDefault(); void step(e.shiftKey ? "redo" : "undo"); return; }
    if (mod && e.key.toLowerCase() === "y") { e.preventDefault(); void step("redo"); return; }
    if (mod || e.altKey) return;
    if (e.key === "r") void camera.recover();
    else if (e.key === "p") void pose.solve(null);
    else if (e.key === "[" || e.key === "]") {
      store.brushRadius = Math.max(0, Math.min(0.3, store.brushRadius + (e.key === "]" ? 0.01 : -0.01)));
      store.brushRadius = Math.round(store.brushRadius * 1000) / 1000;
      store.emit("brush");
    } else if (e.key === "d") {
      store.mode = store.mode === "marks" ? "deform" : "marks";
      store.emit("mode");
    }
  });
}

async function start(): Promise<void> {
  const tree = new JointTree($("#joints"));
  const sketch = new SketchPanel($("#sketch"));
  const view = new View3D($("#view3d"));
  const camera = new CameraPanel($("#camera"));
  const pose = new PosePanel($("#pose"));
  const tools = new ToolsPanel($("#tools"));
  const timeline = new TimelinePanel($("#timeline"));
  wireHeader();
  wireKeys(camera, pose);
  // for the end-to-end test and the bench: the panels, reachable from the page
  (window as unknown as { vdanimEditor: unknown }).vdanimEditor = { store, tree, sketch, view, camera, pose, tools, timeline };
  try {
    await store.loadProject();
    await store.loadCharacter();
    const names = (store.project.sketches as { name: string }[]).map((s) => s.name);
    if (!names.length) { store.say("the project has no sketches: add one with `vdanim add-sketch`", true); return; }
    const last = localStorage.getItem("vdanim-editor-sketch");
    await store.openSketch(last && names.includes(last) ? last : names[0]);
    store.emit("project");
    store.say(`opened ${store.project.name}, sketch ${store.sketchName}`);
    document.body.dataset.ready = "1";
  } catch (err) {
    store.say(`could not open the project: ${(err as Error).message}`, true);
  }
}

void start();
