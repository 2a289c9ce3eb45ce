/**
 * Feature 1, the sketch panel: the sketch with zoom (wheel) and pan (right or middle drag,
 * or space + drag); the model drawn over it through the sketch's camera (translucent, red
 * outline); every mark with its name, coloured by its residual, with a tick to where the
 * result puts it; the joints not marked yet where the model puts them (hollow), so marking
 * is dragging each onto the drawing. Drag a mark: Algorithm 1 (joint marks) or the camera
 * (rigid marks) follows live, saved on release. Right-click or Delete removes a mark. In
 * deform mode a drag that starts on the model pulls the mesh there (a brush of mesh points,
 * Algorithm 2).
 */
import * as THREE from "three";
import { ApiError, postBinary, postJSON, sketchPath } from "./api";
import { ClipCamera, OverlayPass, makeRenderer, meshGeometry, updatePositions } from "./gl";
import { fitView, toPanel, toSketch, zoomAbout } from "./geometry";
import { residualColour, viewClip } from "./mesh";
import { store, type Json } from "./state";

interface Mark {
  kind: "rigid" | "joint" | "point" | "ghost";
  name: string;            // joint or surface point name; point: its label
  point?: unknown;         // point mark: its point spec
  xy: [number, number];
  model?: [number, number];
  residual?: number;
}

const HIT_PX = 9;

export class SketchPanel {
  readonly root: HTMLElement;
  private stage: HTMLDivElement;
  private imgCanvas: HTMLCanvasElement;
  private glCanvas: HTMLCanvasElement;
  private markCanvas: HTMLCanvasElement;
  private image: HTMLImageElement | null = null;
  private renderer: THREE.WebGLRenderer;
  private overlay: OverlayPass;
  private scene = new THREE.Scene();
  private camera = new ClipCamera();
  private mesh: THREE.Mesh | null = null;
  private geometry: THREE.BufferGeometry | null = null;
  private clip: number[][] | null = null;
  private jointsPx: number[][] = [];
  s = 1; ox = 0; oy = 0;   // the zoom and pan (a ZoomPan)
  private W = 1; private H = 1;
  private dragging: { mark: Mark; moved: boolean; pending: [number, number] | null;
                      inFlight: boolean; grab: [number, number] } | null = null;
  private panning: { x: number; y: number } | null = null;
  private brush: { anchor: { face: number; barycentric: number[] }; pending: [number, number] | null;
                   inFlight: boolean; last: [number, number] } | null = null;
  private hover: Mark | null = null;
  private selectedMark: Mark | null = null;
  private space = false;
  private fitted = "";
  private major = new Set<number>();
  /** the last drag's timings (for the bench): request sent → mesh drawn, ms */
  readonly dragTimes: number[] = [];

  constructor(root: HTMLElement) {
    this.root = root;
    root.innerHTML = `
      <div class="panel-head"><h2>Sketch</h2>
        <span class="toolbar">
          <label>new marks: <select class="newkind"><option value="rigid">rigid (camera)</option>
            <option value="joint">joint (pose)</option></select></label>
          <label><input type="radio" name="sketch-mode" value="marks" checked> drag marks</label>
          <label><input type="radio" name="sketch-mode" value="deform"> deform the mesh</label>
          <label><input type="checkbox" class="show-model" checked> model</label>
          <button class="fit">fit</button>
        </span></div>
      <div class="stage"><canvas class="img"></canvas><canvas class="gl"></canvas>
        <canvas class="marks" tabindex="0"></canvas></div>
      <div class="hint"></div>`;
    this.stage = root.querySelector(".stage") as HTMLDivElement;
    this.imgCanvas = root.querySelector("canvas.img") as HTMLCanvasElement;
    this.glCanvas = root.querySelector("canvas.gl") as HTMLCanvasElement;
    this.markCanvas = root.querySelector("canvas.marks") as HTMLCanvasElement;
    this.renderer = makeRenderer(this.glCanvas, true);
    this.overlay = new OverlayPass(4, 4);
    const kind = root.querySelector(".newkind") as HTMLSelectElement;
    kind.addEventListener("change", () => { store.newMarkKind = kind.value as "rigid" | "joint"; });
    store.on("newkind", () => { kind.value = store.newMarkKind; });
    root.querySelectorAll<HTMLInputElement>("input[name=sketch-mode]").forEach((r) =>
      r.addEventListener("change", () => { store.mode = r.value as "marks" | "deform"; this.hintText(); }));
    store.on("mode", () => {
      root.querySelectorAll<HTMLInputElement>("input[name=sketch-mode]").forEach((r) => { r.checked = r.value === store.mode; });
      this.hintText();
    });
    (root.querySelector(".show-model") as HTMLInputElement).addEventListener("change", (e) => {
      if (this.mesh) this.mesh.visible = (e.target as HTMLInputElement).checked;
      this.drawGL();
    });
    (root.querySelector(".fit") as HTMLButtonElement).addEventListener("click", () => { this.fit(); this.draw(); });
    new ResizeObserver(() => this.resize()).observe(this.stage);
    this.events();
    store.on("character", () => this.onCharacter());
    store.on("sketch", () => this.onSketch());
    store.on("mesh", () => { this.updateMesh(); this.draw(); });
    store.on("select", () => this.drawMarks());
    store.on("camera-preview", (d) => {
      const p = d as { clip: number[][]; joints_px: number[][] };
      this.clip = p.clip; this.jointsPx = p.joints_px;
      this.draw();
    });
    this.hintText();
  }

  private hintText(): void {
    (this.root.querySelector(".hint") as HTMLElement).textContent = store.mode === "marks"
      ? "Drag a hollow joint onto the drawing to mark it (or select a joint in the tree and click the drawing); drag a mark to move it (the pose follows); right-click or Delete removes it; wheel zooms, right-drag or space-drag pans, F fits."
      : "Drag from the model to pull the mesh there (Algorithm 2); the brush radius and decay are in Pose and deform.";
  }

  private onCharacter(): void {
    const ch = store.character;
    const V = ch.vertices.length / 3;
    if (this.mesh) { this.scene.remove(this.mesh); this.geometry?.dispose(); }
    this.geometry = meshGeometry(new Float32Array(ch.vertices), ch.faces);
    const mat = new THREE.MeshBasicMaterial({ color: 0xffffff, side: THREE.DoubleSide });
    this.mesh = new THREE.Mesh(this.geometry, mat);
    this.mesh.frustumCulled = false;
    this.scene.add(this.mesh);
    // the joints worth a mark: bones longer than 3 % of the skeleton (fingers left out)
    const R = ch.restJoints;
    let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (let j = 0; j < R.length / 3; j++) for (let k = 0; k < 3; k++) {
      lo[k] = Math.min(lo[k], R[3 * j + k]); hi[k] = Math.max(hi[k], R[3 * j + k]);
    }
    const size = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
    this.major.clear();
    for (let j = 0; j < ch.parents.length; j++) {
      const p = ch.parents[j];
      if (p < 0) { this.major.add(j); continue; }
      const d = Math.hypot(R[3 * j] - R[3 * p], R[3 * j + 1] - R[3 * p + 1], R[3 * j + 2] - R[3 * p + 2]);
      if (this.major.has(p) && d >= 0.03 * size) this.major.add(j);
    }
    void V;
  }

  private onSketch(): void {
    const sk = store.sketch;
    if (!sk) return;
    this.clip = sk.camera.clip;
    this.jointsPx = sk.joints_px;
    const key = `${sk.name}`;
    if (sk.image) {
      const img = new Image();
      img.onload = () => { this.image = img; if (this.fitted !== key) { this.fitted = key; this.fit(); } this.draw(); };
      img.src = sketchPath(sk.name, `/image?g=${encodeURIComponent(sk.spec.image)}`);
    } else {
      this.image = null;
      if (this.fitted !== key) { this.fitted = key; this.fit(); }
    }
    this.draw();
  }

  private resize(): void {
    const r = this.stage.getBoundingClientRect();
    this.W = Math.max(1, Math.floor(r.width));
    this.H = Math.max(1, Math.floor(r.height));
    for (const c of [this.imgCanvas, this.markCanvas]) { c.width = this.W; c.height = this.H; }
    this.renderer.setSize(this.W, this.H, false);
    this.overlay.setSize(this.W, this.H);
    if (store.sketch && this.fitted) this.fit();
    this.draw();
  }

  fit(): void {
    const sk = store.sketch;
    if (!sk) return;
    const v = fitView(sk.size[0], sk.size[1], this.W, this.H);
    this.s = v.s; this.ox = v.ox; this.oy = v.oy;
  }

  /** zoom by `factor` about panel pixel (px, py) */
  zoom(px: number, py: number, factor: number): void {
    const v = zoomAbout(this, px, py, factor);
    this.s = v.s; this.ox = v.ox; this.oy = v.oy;
    this.draw();
  }

  /** sketch pixel → panel pixel, and back */
  toPanel(x: number, y: number): [number, number] { return toPanel(this, x, y); }
  toSketch(px: number, py: number): [number, number] { return toSketch(this, px, py); }

  private updateMesh(): void {
    if (this.geometry && store.mesh) updatePositions(this.geometry, store.mesh);
  }

  draw(): void {
    this.drawImage();
    this.drawGL();
    this.drawMarks();
  }

  private drawImage(): void {
    const g = this.imgCanvas.getContext("2d")!;
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.fillStyle = "#eceae4";
    g.fillRect(0, 0, this.W, this.H);
    const sk = store.sketch;
    if (!sk) return;
    g.setTransform(this.s, 0, 0, this.s, this.ox, this.oy);
    g.fillStyle = "#fff";
    g.fillRect(0, 0, sk.size[0], sk.size[1]);
    if (this.image) {
      g.imageSmoothingEnabled = this.s < 2;
      g.drawImage(this.image, 0, 0, sk.size[0], sk.size[1]);
    }
  }

  drawGL(): void {
    if (!this.clip || !store.sketch || !this.mesh) return;
    const m = viewClip(this.clip, store.sketch.size, this.s, this.ox, this.oy, this.W, this.H);
    this.camera.setClip(m);
    this.overlay.render(this.renderer, this.scene, this.camera);
  }

  /** the marks shown: the sketch's, then the joints not marked yet (hollow) */
  marks(): Mark[] {
    const sk = store.sketch;
    if (!sk) return [];
    const out: Mark[] = [];
    const ticks = new Map<string, Json>();
    for (const t of sk.ticks) ticks.set(`${t.kind}:${t.kind === "point" ? t.index : t.name}`, t);
    for (const [n, xy] of Object.entries(sk.spec.rigid_marks as Record<string, [number, number]>)) {
      const t = ticks.get(`rigid:${n}`);
      out.push({ kind: "rigid", name: n, xy, model: t?.model, residual: t?.residual_px });
    }
    for (const [n, xy] of Object.entries(sk.spec.joint_marks as Record<string, [number, number]>)) {
      const t = ticks.get(`joint:${n}`);
      const live = this.jointsPx[store.jointIndex(n)] as [number, number] | undefined;
      out.push({ kind: "joint", name: n, xy, model: live ?? t?.model,
                 residual: live ? Math.hypot(live[0] - xy[0], live[1] - xy[1]) : t?.residual_px });
    }
    (sk.spec.point_marks as Json[]).forEach((pm, k) => {
      const t = ticks.get(`point:${k}`);
      const p = pm.point;
      const label = typeof p === "number" ? `v${p}` : typeof p === "string" ? p : `face ${p.face}`;
      out.push({ kind: "point", name: label, point: p, xy: pm.xy, model: t?.model, residual: t?.residual_px });
    });
    const marked = new Set([...Object.keys(sk.spec.rigid_marks), ...Object.keys(sk.spec.joint_marks)]);
    const names = store.character?.names ?? [];
    this.jointsPx.forEach((xy, j) => {
      if (this.major.has(j) && !marked.has(names[j])) {
        out.push({ kind: "ghost", name: names[j], xy: xy as [number, number] });
      }
    });
    return out;
  }

  drawMarks(): void {
    const g = this.markCanvas.getContext("2d")!;
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.clearRect(0, 0, this.W, this.H);
    const sk = store.sketch;
    if (!sk) return;
    // the skeleton as posed, through the camera
    const ch = store.character;
    if (ch && this.jointsPx.length) {
      g.strokeStyle = "rgba(40,60,140,0.55)";
      g.lineWidth = 1.5;
      g.beginPath();
      ch.parents.forEach((p, j) => {
        if (p < 0 || !this.major.has(j)) return;
        const a = this.toPanel(this.jointsPx[p][0], this.jointsPx[p][1]);
        const b = this.toPanel(this.jointsPx[j][0], this.jointsPx[j][1]);
        g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]);
      });
      g.stroke();
    }
    g.font = "11px system-ui, sans-serif";
    for (const m of this.marks()) {
      const [x, y] = this.toPanel(m.xy[0], m.xy[1]);
      const sel = store.selected === m.name || this.selectedMark === m || this.hover === m;
      if (m.kind === "ghost") {
        g.strokeStyle = sel ? "#224" : "rgba(60,60,90,0.6)";
        g.lineWidth = sel ? 2 : 1;
        g.beginPath(); g.arc(x, y, 4, 0, 2 * Math.PI); g.stroke();
        if (sel || this.s > 1.5) { g.fillStyle = "rgba(40,40,70,0.75)"; g.fillText(m.name, x + 6, y - 4); }
        continue;
      }
      const colour = residualColour(m.residual);
      if (m.model) {
        const [mx, my] = this.toPanel(m.model[0], m.model[1]);
        g.strokeStyle = colour; g.lineWidth = 1.5;
        g.beginPath(); g.moveTo(x, y); g.lineTo(mx, my); g.stroke();
      }
      g.fillStyle = colour;
      g.strokeStyle = sel ? "#000" : "#fff";
      g.lineWidth = sel ? 2 : 1;
      g.beginPath();
      if (m.kind === "rigid") g.rect(x - 4.5, y - 4.5, 9, 9);
      else if (m.kind === "joint") g.arc(x, y, 5, 0, 2 * Math.PI);
      else { g.moveTo(x, y - 6); g.lineTo(x + 6, y); g.lineTo(x, y + 6); g.lineTo(x - 6, y); g.closePath(); }
      g.fill(); g.stroke();
      g.fillStyle = "#111";
      g.fillText(m.name, x + 7, y - 5);
    }
  }

  private hit(px: number, py: number): Mark | null {
    let best: Mark | null = null, bd = HIT_PX;
    for (const m of this.marks()) {
      const [x, y] = this.toPanel(m.xy[0], m.xy[1]);
      const d = Math.hypot(x - px, y - py) - (m.kind === "ghost" ? 2 : 0);
      if (d < bd) { bd = d; best = m; }
    }
    return best;
  }

  private events(): void {
    const c = this.markCanvas;
    const pos = (e: MouseEvent): [number, number] => {
      const r = c.getBoundingClientRect();
      return [e.clientX - r.left, e.clientY - r.top];
    };
    window.addEventListener("keydown", (e) => { if (e.code === "Space" && e.target === c) { this.space = true; e.preventDefault(); } });
    window.addEventListener("keyup", (e) => { if (e.code === "Space") this.space = false; });
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      const [px, py] = pos(e);
      this.zoom(px, py, Math.exp(-e.deltaY * 0.0015));
    }, { passive: false });
    c.addEventListener("mousedown", (e) => {
      c.focus();
      const [px, py] = pos(e);
      if (e.button === 1 || (e.button === 2 && !this.hit(px, py)) || (e.button === 0 && this.space)) {
        this.panning = { x: px, y: py };
        return;
      }
      if (e.button === 2) {
        const m = this.hit(px, py);
        if (m && m.kind !== "ghost") void this.deleteMark(m);
        return;
      }
      if (e.button !== 0) return;
      if (store.mode === "deform") { void this.startBrush(px, py); return; }
      const m = this.hit(px, py);
      this.selectedMark = m;
      if (m) {
        if (m.kind !== "point") { store.selected = m.name; store.emit("select"); }
        // the mark keeps its offset from the cursor: grabbing it off-centre does not move it
        const at = this.toSketch(px, py);
        this.dragging = { mark: { ...m }, moved: false, pending: null, inFlight: false,
                          grab: [m.xy[0] - at[0], m.xy[1] - at[1]] };
      } else if (store.selected && !e.altKey) {
        // a click on the drawing with a joint selected (joint tree, 3D view): its mark goes here
        void this.placeMark(store.selected, this.toSketch(px, py));
      }
      this.drawMarks();
    });
    window.addEventListener("mousemove", (e) => {
      const [px, py] = pos(e);
      if (this.panning) {
        this.ox += px - this.panning.x; this.oy += py - this.panning.y;
        this.panning = { x: px, y: py };
        this.draw();
        return;
      }
      if (this.brush) { this.brush.pending = this.toSketch(px, py); void this.pumpBrush(); return; }
      if (this.dragging) {
        const d = this.dragging;
        d.moved = true;
        const at = this.toSketch(px, py);
        d.mark.xy = [at[0] + d.grab[0], at[1] + d.grab[1]];
        d.pending = d.mark.xy;
        this.previewMark(d.mark);
        void this.pumpDrag();
        return;
      }
      if (e.target === c) {
        const h = this.hit(px, py);
        if (h !== this.hover) { this.hover = h; this.drawMarks(); }
      }
    });
    window.addEventListener("mouseup", () => {
      this.panning = null;
      if (this.brush) { void this.endBrush(); return; }
      if (this.dragging) void this.endDrag();
    });
    c.addEventListener("keydown", (e) => {
      if (e.key === "f" && !e.ctrlKey && !e.metaKey) { this.fit(); this.draw(); return; }
      if (e.key === "+" || e.key === "=") { this.zoom(this.W / 2, this.H / 2, 1.25); return; }
      if (e.key === "-") { this.zoom(this.W / 2, this.H / 2, 0.8); return; }
      if (e.key === "Escape") { this.selectedMark = null; store.selected = null; store.emit("select"); return; }
      if ((e.key === "Delete" || e.key === "Backspace") && this.selectedMark && this.selectedMark.kind !== "ghost") {
        void this.deleteMark(this.selectedMark);
      }
    });
  }

  /** draw a mark being dragged where it is now (before the server answers) */
  private previewMark(m: Mark): void {
    const sk = store.sketch;
    if (m.kind === "rigid") sk.spec.rigid_marks[m.name] = m.xy;
    else if (m.kind === "joint") sk.spec.joint_marks[m.name] = m.xy;
    else if (m.kind === "point") {
      const pm = (sk.spec.point_marks as Json[]).find((q) => JSON.stringify(q.point) === JSON.stringify(m.point));
      if (pm) pm.xy = m.xy;
    }
    this.drawMarks();
  }

  private dragKind(m: Mark): "rigid" | "joint" | "point" {
    return m.kind === "ghost" ? store.newMarkKind : m.kind;
  }

  private dragBody(m: Mark, xy: [number, number]): Json {
    const kind = this.dragKind(m);
    return kind === "point" ? { kind, point: m.point, xy } : { kind, name: m.name, xy };
  }

  /** one drag request in flight at a time; the newest position wins */
  private async pumpDrag(): Promise<void> {
    const d = this.dragging;
    if (!d || d.inFlight || !d.pending) return;
    const xy = d.pending;
    d.pending = null;
    d.inFlight = true;
    try {
      await this.dragOnce(d.mark, xy);
    } catch (err) {
      store.say((err as Error).message, true);
    } finally {
      d.inFlight = false;
    }
    if (this.dragging === d && d.pending) void this.pumpDrag();
  }

  /** One preview: request → Algorithm 1 (or the camera) → the mesh drawn. Returns ms. */
  async dragOnce(m: Mark, xy: [number, number]): Promise<number> {
    const t0 = performance.now();
    const r = await postBinary(sketchPath(store.sketchName, "/drag"), this.dragBody(m, xy));
    this.jointsPx = r.meta.joints_px as number[][];
    const cam = r.meta.camera as Json;
    if (cam) this.clip = cam.clip;
    store.setMesh(r.arrays);
    await new Promise<void>((res) => requestAnimationFrame(() => res()));
    const dt = performance.now() - t0;
    this.dragTimes.push(dt);
    return dt;
  }

  private async endDrag(): Promise<void> {
    const d = this.dragging!;
    this.dragging = null;
    if (!d.moved) return;
    while (d.inFlight) await new Promise((r) => setTimeout(r, 5));
    const kind = this.dragKind(d.mark);
    const put = kind === "point" ? { kind, point: d.mark.point, xy: d.mark.xy } : { kind, name: d.mark.name, xy: d.mark.xy };
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, "/marks"), { put: [put] }));
      store.say(`saved ${d.mark.name}`);
    } catch (err) {
      store.say((err as ApiError).message, true);
      await store.refreshSketch();
    }
  }

  /** Put joint `name`'s mark at sketch pixel `xy`: its existing kind, else the new-mark kind. */
  async placeMark(name: string, xy: [number, number]): Promise<void> {
    const sk = store.sketch;
    const kind = sk.spec.rigid_marks[name] ? "rigid" : sk.spec.joint_marks[name] ? "joint" : store.newMarkKind;
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, "/marks"),
        { put: [{ kind, name, xy }], label: `mark ${name}` }));
      store.say(`marked ${name} (${kind === "rigid" ? "for the camera" : "for the pose"})`);
    } catch (err) {
      store.say((err as ApiError).message, true);
    }
  }

  async deleteMark(m: Mark): Promise<void> {
    const del = m.kind === "point" ? { kind: "point", point: m.point } : { kind: m.kind, name: m.name };
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, "/marks"), { delete: [del], label: `delete ${m.name}` }));
      this.selectedMark = null;
      store.say(`deleted ${m.name}`);
    } catch (err) {
      store.say((err as ApiError).message, true);
    }
  }

  /** the mesh point under panel pixel (px, py): face and barycentric, or null */
  pick(px: number, py: number): { face: number; barycentric: number[] } | null {
    if (!this.mesh || !this.clip) return null;
    const ray = this.camera.ray((2 * px) / this.W - 1, 1 - (2 * py) / this.H);
    const rc = new THREE.Raycaster(ray.origin, ray.direction);
    const hit = rc.intersectObject(this.mesh, false)[0];
    if (!hit || !hit.face) return null;
    return barycentricHit(this.geometry!, hit);
  }

  private async startBrush(px: number, py: number): Promise<void> {
    const anchor = this.pick(px, py);
    if (!anchor) { store.say("start the deformation on the model"); return; }
    this.brush = { anchor, pending: null, inFlight: false, last: this.toSketch(px, py) };
  }

  private async pumpBrush(): Promise<void> {
    const b = this.brush;
    if (!b || b.inFlight || !b.pending) return;
    const xy = b.pending;
    b.pending = null; b.inFlight = true; b.last = xy;
    try {
      const r = await postBinary(sketchPath(store.sketchName, "/deform"),
        { anchor: b.anchor, radius: store.brushRadius, xy });
      store.setMesh(r.arrays);
    } catch (err) {
      store.say((err as Error).message, true);
    } finally { b.inFlight = false; }
    if (this.brush === b && b.pending) void this.pumpBrush();
  }

  private async endBrush(): Promise<void> {
    const b = this.brush!;
    this.brush = null;
    while (b.inFlight) await new Promise((r) => setTimeout(r, 5));
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, "/deform"),
        { anchor: b.anchor, radius: store.brushRadius, xy: b.last, commit: true }));
      store.say("deformation saved");
    } catch (err) {
      store.say((err as Error).message, true);
      await store.refreshSketch();
    }
  }

  /** for tests: the panel pixel of a sketch pixel, in page coordinates */
  pagePoint(x: number, y: number): [number, number] {
    const r = this.markCanvas.getBoundingClientRect();
    const [px, py] = this.toPanel(x, y);
    return [r.left + px, r.top + py];
  }
}

/** The face and barycentric coordinates of a raycast hit on an indexed geometry. */
export function barycentricHit(g: THREE.BufferGeometry, hit: THREE.Intersection): { face: number; barycentric: number[] } {
  const f = hit.faceIndex ?? 0;
  const pos = g.getAttribute("position");
  const idx = g.getIndex()!;
  const a = new THREE.Vector3().fromBufferAttribute(pos, idx.getX(3 * f));
  const b = new THREE.Vector3().fromBufferAttribute(pos, idx.getX(3 * f + 1));
  const c = new THREE.Vector3().fromBufferAttribute(pos, idx.getX(3 * f + 2));
  const bary = new THREE.Vector3();
  THREE.Triangle.getBarycoord(hit.point, a, b, c, bary);
  const clamp = [bary.x, bary.y, bary.z].map((v) => Math.max(0, v));
  const s = clamp[0] + clamp[1] + clamp[2] || 1;
  return { face: f, barycentric: clamp.map((v) => v / s) };
}
