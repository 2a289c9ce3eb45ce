/**
 * Feature 3, the camera: the camera model (auto by default) and the view hint buttons
 * (front/back/left/right/top/bottom); "recover" runs the camera stage on the rigid marks;
 * the RMS, the warnings and the viewpoint in words; the mirror views the marks leave, side by
 * side, one picked as the view hint; and a hand correction of the view —
 * orbit (yaw, pitch), dolly and zoom — previewed live over the sketch and kept with "keep"
 * (a hand-set camera, saved in the project) or dropped with "reset".
 */
import { postJSON, sketchPath } from "./api";
import { viewpointWords } from "./gl";
import { store, type Json } from "./state";

const SLIDERS: [string, string, number, number, number, number][] = [
  // name, label, min, max, step, neutral
  ["yaw", "orbit ↔ (°)", -180, 180, 1, 0],
  ["pitch", "orbit ↕ (°)", -89, 89, 1, 0],
  ["dolly", "dolly (×)", 0.25, 4, 0.01, 1],
  ["zoom", "zoom / field of view (×)", 0.25, 4, 0.01, 1],
];

export class CameraPanel {
  readonly root: HTMLElement;
  private pending = false;
  private inFlight = false;

  constructor(root: HTMLElement) {
    this.root = root;
    root.innerHTML = `<div class="panel-head"><h2>Camera</h2></div>
      <div class="row"><label>model <select class="model"></select></label>
        <button class="recover" title="R">recover</button></div>
      <div class="row views"></div>
      <div class="report"></div>
      <div class="alternatives"></div>
      <details class="adjust"><summary>correct the view by hand</summary>
        ${SLIDERS.map(([n, l, lo, hi, st, v]) => `<label class="slider">${l}
          <input type="range" name="${n}" min="${lo}" max="${hi}" step="${st}" value="${v}">
          <output>${v}</output></label>`).join("")}
        <div class="row"><button class="keep">keep</button><button class="cancel">cancel</button>
          <button class="reset" title="drop a hand-set camera: recover from the marks again">reset</button></div>
      </details>`;
    (root.querySelector(".recover") as HTMLButtonElement).onclick = () => void this.recover();
    (root.querySelector(".model") as HTMLSelectElement).onchange = (e) =>
      void this.post("/options", { camera_model: (e.target as HTMLSelectElement).value }, "camera model");
    (root.querySelector(".keep") as HTMLButtonElement).onclick = () => void this.adjust(true);
    (root.querySelector(".cancel") as HTMLButtonElement).onclick = () => { this.resetSliders(); void store.refreshSketch(); };
    (root.querySelector(".reset") as HTMLButtonElement).onclick = () => { this.resetSliders(); void this.post("/camera/reset", {}, "camera reset"); };
    root.querySelectorAll<HTMLInputElement>("input[type=range]").forEach((r) => r.addEventListener("input", () => {
      (r.nextElementSibling as HTMLOutputElement).textContent = r.value;
      this.pending = true;
      void this.pump();
    }));
    store.on("project", () => this.onProject());
    store.on("sketch", () => this.onSketch());
  }

  private onProject(): void {
    const p = store.project;
    const sel = this.root.querySelector(".model") as HTMLSelectElement;
    sel.replaceChildren(...(p.camera_models as string[]).map((m) => new Option(m, m)));
    const views = this.root.querySelector(".views") as HTMLElement;
    views.replaceChildren(...(p.views as string[]).map((v) => {
      const b = document.createElement("button");
      b.textContent = v; b.dataset.view = v; b.className = "view";
      b.onclick = () => void this.post("/view", { view: v }, `view hint ${v}`);
      return b;
    }));
    this.onSketch();   // the new options lose the selection
  }

  private onSketch(): void {
    const sk = store.sketch;
    if (!sk) return;
    (this.root.querySelector(".model") as HTMLSelectElement).value = sk.spec.camera_model ?? "auto";
    this.root.querySelectorAll<HTMLButtonElement>("button.view").forEach((b) =>
      b.classList.toggle("on", b.dataset.view === sk.view));
    const c = sk.camera;
    const rep = c.report;
    const el = this.root.querySelector(".report") as HTMLElement;
    el.replaceChildren();
    const line = (text: string, cls = "") => {
      const d = document.createElement("div"); d.textContent = text; d.className = cls; el.append(d);
    };
    if (c.error) line(c.error, "error");
    if (rep) {
      line(`RMS ${rep.rms_px.toFixed(2)} px (max ${rep.max_px.toFixed(2)} px) over ${rep.marks} marks, ${rep.model}`, "rms");
      if (rep.viewpoint) line(`seen from the ${viewpointWords(rep.viewpoint)}`, "viewpoint");
      for (const w of rep.warnings ?? []) line(`⚠ ${w}`, "warning");
    } else if (!c.error) {
      const from = Array.isArray(sk.view) ? "picked viewpoint's" : `${sk.view}`;
      line(c.guess ? `no camera yet: the marks start from the ${from} view; drag at least 4 rigid marks, then recover` : "");
    }
    if (c.hand_set) line("the camera is set by hand (reset to recover it from the marks)", "note");
    this.drawAlternatives();
  }

  /**
   * The mirror views the marks leave (the camera stage's alternatives), side by side with the
   * chosen one: each a thumbnail of the sketch with the skeleton through that camera, its
   * viewpoint in words and RMS, and a button that makes it the sketch's view hint.
   */
  private drawAlternatives(): void {
    const sk = store.sketch;
    const box = this.root.querySelector(".alternatives") as HTMLElement;
    box.replaceChildren();
    const alts = (sk.camera.alternatives ?? []) as Json[];
    if (!alts.length || !sk.camera.report) return;
    const head = document.createElement("div");
    head.className = "note";
    head.textContent = `the marks fit ${alts.length + 1} mirror views about as well: pick the one drawn`;
    box.append(head);
    const row = document.createElement("div");
    row.className = "alt-row";
    const rep = sk.camera.report;
    const views = [{ index: -1, joints_px: sk.rest_joints_px, viewpoint: rep.viewpoint, rms_px: rep.rms_px }, ...alts];
    for (const a of views) {
      const card = document.createElement("div");
      card.className = a.index < 0 ? "alt chosen" : "alt";
      const cv = document.createElement("canvas");
      cv.width = 120; cv.height = 120;
      this.thumbnail(cv, a.joints_px as number[][]);
      const words = document.createElement("div");
      words.className = "alt-words";
      words.textContent = `${viewpointWords(a.viewpoint)} — ${Number(a.rms_px).toFixed(2)} px`;
      card.append(cv, words);
      if (a.index >= 0) {
        const b = document.createElement("button");
        b.className = "pick-alt"; b.dataset.index = String(a.index);
        b.textContent = "use this view";
        b.onclick = () => void this.pickAlternative(a.index);
        card.append(b);
      } else {
        const d = document.createElement("div"); d.className = "alt-words"; d.textContent = "(in use)"; card.append(d);
      }
      row.append(card);
    }
    box.append(row);
  }

  private thumbnail(cv: HTMLCanvasElement, px: number[][]): void {
    const g = cv.getContext("2d")!;
    const [w, h] = store.sketch.size as [number, number];
    const s = Math.min(cv.width / w, cv.height / h);
    const ox = (cv.width - s * w) / 2, oy = (cv.height - s * h) / 2;
    g.fillStyle = "#fff"; g.fillRect(0, 0, cv.width, cv.height);
    const img = this.image();
    if (img?.complete && img.naturalWidth) { g.globalAlpha = 0.5; g.drawImage(img, ox, oy, s * w, s * h); g.globalAlpha = 1; }
    else if (img) img.onload = () => this.onSketch();
    g.strokeStyle = "#2050c0"; g.lineWidth = 1.5;
    const parents = store.character?.parents ?? [];
    g.beginPath();
    parents.forEach((p, j) => {
      if (p < 0 || !px[j] || !px[p]) return;
      g.moveTo(ox + s * px[p][0], oy + s * px[p][1]);
      g.lineTo(ox + s * px[j][0], oy + s * px[j][1]);
    });
    g.stroke();
    g.strokeStyle = "#999"; g.strokeRect(0.5, 0.5, cv.width - 1, cv.height - 1);
  }

  private imageCache: { key: string; img: HTMLImageElement } | null = null;

  private image(): HTMLImageElement | null {
    const sk = store.sketch;
    if (!sk.image) return null;
    const key = `${sk.name}:${sk.spec.image}`;
    if (this.imageCache?.key !== key) {
      const img = new Image();
      img.src = sketchPath(sk.name, `/image?g=${encodeURIComponent(sk.spec.image)}`);
      this.imageCache = { key, img };
    }
    return this.imageCache.img;
  }

  async pickAlternative(index: number): Promise<void> {
    await this.post("/camera/alternative", { index }, "mirror view chosen");
  }

  private resetSliders(): void {
    this.root.querySelectorAll<HTMLInputElement>("input[type=range]").forEach((r) => {
      r.value = String(SLIDERS.find((s) => s[0] === r.name)![5]);
      (r.nextElementSibling as HTMLOutputElement).textContent = r.value;
    });
  }

  private values(): Record<string, number> {
    const out: Record<string, number> = {};
    this.root.querySelectorAll<HTMLInputElement>("input[type=range]").forEach((r) => { out[r.name] = Number(r.value); });
    return out;
  }

  /** one live preview in flight at a time; the newest slider values win */
  private async pump(): Promise<void> {
    if (this.inFlight || !this.pending) return;
    this.pending = false; this.inFlight = true;
    try {
      const r = await postJSON(sketchPath(store.sketchName, "/camera/adjust"), this.values());
      store.emit("camera-preview", { clip: r.camera.clip, joints_px: r.joints_px });
      const el = this.root.querySelector(".report .viewpoint");
      if (el) el.textContent = `seen from the ${viewpointWords(r.viewpoint)} (preview)`;
    } catch (err) { store.say((err as Error).message, true); } finally { this.inFlight = false; }
    if (this.pending) void this.pump();
  }

  async adjust(commit: boolean): Promise<void> {
    await this.post("/camera/adjust", { ...this.values(), commit }, "camera corrected by hand");
    this.resetSliders();
  }

  async recover(): Promise<void> {
    await this.post("/camera/recover", {}, "camera recovered");
  }

  private async post(rest: string, body: unknown, said: string): Promise<void> {
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, rest), body));
      const rep = store.sketch.camera.report;
      store.say(rep ? `${said}: RMS ${rep.rms_px.toFixed(2)} px` : said);
    } catch (err) { store.say((err as Error).message, true); }
  }
}
