/**
 * Feature 7, the timeline: the shot's camera-path keyframes (▼), its segments —
 * view-dependent (with their keyframes ◆) and IK (with their pose keys ●) — on one bar;
 * play and scrub (each frame is the server's `/api/timeline/frame`, drawn through its own
 * camera); keys added at the playhead or deleted, or the whole shot edited as JSON; and the
 * animation rendered to video from the page with a progress bar (`/api/render`).
 *
 * The timeline needs every sketch's model built, so it loads when its panel is opened, and
 * after an edit elsewhere only when it is next used. The server builds the shot in the
 * background (the rest of the page keeps working); the panel shows the build's progress.
 */
import * as THREE from "three";
import { buildWords, getBinary, getJSON, postJSON, untilBuilt } from "./api";
import { ClipCamera, makeRenderer, meshGeometry, updatePositions } from "./gl";
import { cameraCentre, keysOf, type Key } from "./shotkeys";
import { store, type Json } from "./state";

export class TimelinePanel {
  readonly root: HTMLElement;
  data: Json = null;
  /** the time of the frame on show (s), for the page and the tests */
  frameTime: number | null = null;
  frameMeta: Json = null;
  private stale = true;
  private selectedKey: Key | null = null;
  private canvas: HTMLCanvasElement;
  private renderer: THREE.WebGLRenderer | null = null;
  private scene = new THREE.Scene();
  private camera = new ClipCamera();
  private geometry: THREE.BufferGeometry | null = null;
  private playing = false;
  private want: number | null = null;
  private inFlight = false;
  private poll: number | null = null;

  constructor(root: HTMLElement) {
    this.root = root;
    root.innerHTML = `<details class="timeline-box"><summary><h2>Timeline</h2>
        <span class="tl-summary">camera path, segments, play, render</span></summary>
      <div class="tl-body">
        <canvas class="tl-frame" width="240" height="160"></canvas>
        <div class="tl-main">
          <div class="tl-bar"><div class="tl-cursor"></div></div>
          <div class="row"><button class="play">play</button>
            <input type="range" class="scrub" min="0" max="1" step="0.01" value="0">
            <output class="tl-time">–</output> <span class="tl-frame-info"></span></div>
          <div class="row"><button class="add-camera-key" title="a camera-path key where the playhead's camera is">camera key here</button>
            <button class="add-ik-key" title="a key of the IK segment under the playhead: the open sketch's pose">IK key here (open sketch)</button>
            <button class="delete-key" disabled>delete the selected key</button>
            <span class="tl-key-info"></span></div>
          <details class="tl-json"><summary>edit the camera path and timeline as JSON</summary>
            <textarea class="tl-text" rows="8" spellcheck="false"></textarea>
            <div class="row"><button class="tl-save">save</button></div></details>
          <div class="row"><button class="render">render video</button>
            <label><input type="checkbox" class="gif"> also a GIF</label>
            <progress class="render-progress" max="1" value="0"></progress>
            <span class="render-state"></span></div>
        </div>
      </div></details>`;
    this.canvas = root.querySelector(".tl-frame") as HTMLCanvasElement;
    const q = <T extends HTMLElement>(s: string) => root.querySelector(s) as T;
    q<HTMLDetailsElement>(".timeline-box").addEventListener("toggle", () => {
      if (q<HTMLDetailsElement>(".timeline-box").open && this.stale) void this.load();
    });
    const scrub = q<HTMLInputElement>(".scrub");
    scrub.addEventListener("input", () => { this.stop(); void this.show(Number(scrub.value)); });
    q<HTMLButtonElement>(".play").onclick = () => (this.playing ? this.stop() : this.play());
    q<HTMLElement>(".tl-bar").addEventListener("pointerdown", (e) => {
      if ((e.target as HTMLElement).classList.contains("tl-key")) return;
      const r = q<HTMLElement>(".tl-bar").getBoundingClientRect();
      this.stop();
      void this.show(this.timeAt((e.clientX - r.left) / r.width));
    });
    q<HTMLButtonElement>(".add-camera-key").onclick = () => void this.addCameraKey();
    q<HTMLButtonElement>(".add-ik-key").onclick = () => void this.addIkKey();
    q<HTMLButtonElement>(".delete-key").onclick = () => void this.deleteKey();
    q<HTMLButtonElement>(".tl-save").onclick = () => void this.saveJson();
    q<HTMLButtonElement>(".render").onclick = () => void this.render();
    store.on("project", () => {   // rebuilt when next used, not behind every drag
      if (!this.data || this.data.generation === store.project.generation) return;
      this.stale = true;
      q<HTMLElement>(".tl-summary").textContent = "the project changed: scrub or play to rebuild the shot";
    });
    store.on("character", () => { this.geometry = null; });
  }

  private timeAt(f: number): number {
    const d = this.data;
    return d.start + Math.max(0, Math.min(1, f)) * (d.end - d.start);
  }

  /** Open the panel and load the timeline (the shot is built on the server if needed). */
  async open(): Promise<void> {
    (this.root.querySelector(".timeline-box") as HTMLDetailsElement).open = true;
    await this.load();
  }

  async load(): Promise<void> {
    this.stale = false;
    const sum = this.root.querySelector(".tl-summary") as HTMLElement;
    try {
      // the server builds the shot in the background and answers at once: poll its progress
      const d = await untilBuilt("/api/timeline", (b) => {
        const text = buildWords(b);
        sum.textContent = text; store.say(text);
      });
      this.data = { ...d, generation: store.project?.generation };
    } catch (err) { store.say((err as Error).message, true); return; }
    const d = this.data;
    (this.root.querySelector(".tl-text") as HTMLTextAreaElement).value =
      JSON.stringify({ camera_path: d.camera_path, timeline: d.timeline }, null, 2);
    if (d.error) { sum.textContent = d.error; store.say(d.error, true); return; }
    sum.textContent = `${d.start.toFixed(2)}–${d.end.toFixed(2)} s, ${d.segments.length} segment(s)`;
    const scrub = this.root.querySelector(".scrub") as HTMLInputElement;
    scrub.min = String(d.start); scrub.max = String(d.end);
    scrub.step = String(1 / (d.render?.fps ?? 24));
    this.drawBar();
    store.say(`timeline ${d.start.toFixed(2)}–${d.end.toFixed(2)} s`);
    await this.show(this.frameTime ?? d.start);
  }

  private drawBar(): void {
    const d = this.data;
    const bar = this.root.querySelector(".tl-bar") as HTMLElement;
    bar.querySelectorAll(".tl-seg, .tl-key").forEach((e) => e.remove());
    const at = (t: number) => `${(100 * (t - d.start)) / Math.max(1e-9, d.end - d.start)}%`;
    const specs = (d.timeline?.segments ?? []) as Json[];
    (d.segments as Json[]).forEach((s, i) => {
      const el = document.createElement("div");
      const ik = s.kind.toLowerCase().startsWith("ik") || specs[i]?.kind === "ik";
      el.className = `tl-seg ${ik ? "ik" : "vd"}`;
      el.style.left = at(s.start);
      el.style.width = `calc(${at(s.end)} - ${at(s.start)})`;
      el.textContent = ik ? "IK" : "view-dependent";
      el.title = `${ik ? "IK" : "view-dependent"} segment ${s.start.toFixed(2)}–${s.end.toFixed(2)} s`;
      bar.append(el);
    });
    for (const k of keysOf(d)) {
      const el = document.createElement("div");
      el.className = `tl-key ${k.kind}`;
      el.style.left = at(k.time);
      el.textContent = k.kind === "camera" ? "▼" : k.kind === "ik" ? "●" : "◆";
      el.title = k.label;
      el.dataset.time = String(k.time);
      el.onpointerdown = (e) => { e.stopPropagation(); this.selectKey(k); };
      if (this.selectedKey && this.selectedKey.kind === k.kind && this.selectedKey.path.join() === k.path.join()) el.classList.add("selected");
      bar.append(el);
    }
  }

  private selectKey(k: Key): void {
    this.selectedKey = k;
    (this.root.querySelector(".delete-key") as HTMLButtonElement).disabled = false;
    (this.root.querySelector(".tl-key-info") as HTMLElement).textContent = k.label;
    this.drawBar();
    this.stop();
    void this.show(k.time);
  }

  /** Show the frame at `t` (s): one request at a time, the newest time wins. */
  async show(t: number): Promise<void> {
    if (!this.data || this.data.error) return;
    if (this.stale) await this.load();
    this.want = Math.max(this.data.start, Math.min(this.data.end, t));
    if (this.inFlight) return;
    this.inFlight = true;
    try {
      while (this.want !== null) {
        const tt = this.want;
        this.want = null;
        const { meta, arrays } = await getBinary(`/api/timeline/frame?t=${tt}`);
        this.draw(meta, arrays.vertices as Float32Array);
      }
    } catch (err) { store.say((err as Error).message, true); this.stop(); } finally { this.inFlight = false; }
  }

  private draw(meta: Json, vertices: Float32Array): void {
    this.frameTime = meta.time; this.frameMeta = meta;
    const [w, h] = meta.image_size as [number, number];
    const H = 160, W = Math.max(60, Math.round((H * w) / h));
    if (this.canvas.width !== W) this.canvas.width = W;
    if (!this.renderer) {
      this.renderer = makeRenderer(this.canvas);
      this.renderer.setClearColor(0xf4f3ef);
      this.scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
      const sun = new THREE.DirectionalLight(0xffffff, 1.4);
      sun.position.set(2, 4, 3);
      this.scene.add(sun);
    }
    this.renderer.setSize(W, H, false);
    if (!this.geometry) {
      this.scene.children.filter((c) => c instanceof THREE.Mesh).forEach((c) => this.scene.remove(c));
      this.geometry = meshGeometry(new Float32Array(vertices), store.character.faces);
      this.scene.add(new THREE.Mesh(this.geometry, new THREE.MeshLambertMaterial({ color: 0xd8c8b0, side: THREE.DoubleSide })));
    }
    updatePositions(this.geometry, vertices, true);
    // the server's clip matrix maps pixel y down to NDC y up-is-down: flip it for GL
    const clip = (meta.clip as number[][]).map((r) => r.slice());
    clip[1] = clip[1].map((v) => -v);
    this.camera.setClip(clip);
    this.renderer.render(this.scene, this.camera);
    const d = this.data;
    (this.root.querySelector(".scrub") as HTMLInputElement).value = String(meta.time);
    (this.root.querySelector(".tl-time") as HTMLOutputElement).textContent = `${meta.time.toFixed(2)} s`;
    (this.root.querySelector(".tl-frame-info") as HTMLElement).textContent =
      `${meta.kind} segment ${meta.segment}, camera ${meta.model}`;
    (this.root.querySelector(".tl-cursor") as HTMLElement).style.left =
      `${(100 * (meta.time - d.start)) / Math.max(1e-9, d.end - d.start)}%`;
  }

  play(): void {
    if (!this.data || this.data.error) return;
    this.playing = true;
    (this.root.querySelector(".play") as HTMLButtonElement).textContent = "pause";
    let t = this.frameTime ?? this.data.start;
    if (t >= this.data.end) t = this.data.start;
    let last = performance.now();
    const tick = async () => {
      if (!this.playing) return;
      const now = performance.now();
      t += (now - last) / 1000; last = now;
      if (t > this.data.end) t = this.data.start;   // loop
      await this.show(t);
      requestAnimationFrame(() => void tick());
    };
    void tick();
  }

  stop(): void {
    this.playing = false;
    (this.root.querySelector(".play") as HTMLButtonElement).textContent = "play";
  }

  private async saveShot(body: Json, said: string): Promise<void> {
    try {
      await postJSON("/api/timeline", body);
      const p = await getJSON("/api/project");
      store.project = p; store.history = p.history;
      store.emit("project"); store.emit("history");
      await this.load();
      store.say(said);
    } catch (err) { store.say((err as Error).message, true); }
  }

  async addCameraKey(): Promise<void> {
    const d = this.data, t = this.frameTime;
    const keys = d?.camera_path?.keys as Json[] | undefined;
    if (!keys || t === null) { store.say("the camera path is a preset: edit it as JSON to give it keys", true); return; }
    const P = (await getBinary(`/api/timeline/frame?t=${t}`)).arrays.P as Float32Array;
    const eye = cameraCentre(Array.from(P));
    if (!eye) { store.say("the camera here is affine (no eye point): add its key as JSON", true); return; }
    const near = keys.reduce((a, k) => (Math.abs(k.time - t) < Math.abs(a.time - t) ? k : a), keys[0]);
    const key: Json = { ...near, time: Math.round(t * 1000) / 1000, eye: eye.map((v) => Math.round(v * 1e6) / 1e6) };
    const out = [...keys.filter((k) => Math.abs(k.time - key.time) > 1e-6), key].sort((a, b) => a.time - b.time);
    await this.saveShot({ camera_path: { ...d.camera_path, keys: out } }, `camera key at ${key.time.toFixed(2)} s`);
  }

  async addIkKey(): Promise<void> {
    const d = this.data, t = this.frameTime;
    const segs = d?.timeline?.segments as Json[] | undefined;
    const i = segs?.findIndex((s) => s.kind === "ik" && s.start <= (t ?? NaN) && (t ?? NaN) <= s.end) ?? -1;
    if (!segs || i < 0 || t === null) { store.say("the playhead is not in an IK segment (add one as JSON)", true); return; }
    const time = Math.round(t * 1000) / 1000;
    const seg = { ...segs[i], keys: [...(segs[i].keys as Json[]).filter((k) => Math.abs(k.time - time) > 1e-6),
      { time, sketch: store.sketchName }].sort((a, b) => a.time - b.time) };
    const next = segs.map((s, k) => (k === i ? seg : s));
    await this.saveShot({ timeline: { ...d.timeline, segments: next } }, `IK key at ${time.toFixed(2)} s (${store.sketchName})`);
  }

  async deleteKey(): Promise<void> {
    const k = this.selectedKey, d = this.data;
    if (!k) return;
    this.selectedKey = null;
    (this.root.querySelector(".delete-key") as HTMLButtonElement).disabled = true;
    const copy = JSON.parse(JSON.stringify({ camera_path: d.camera_path, timeline: d.timeline }));
    let list: Json[] = copy;
    for (const p of k.path.slice(0, -1)) list = (list as Json)[p];
    (list as Json[]).splice(k.path[k.path.length - 1] as number, 1);
    const part = k.kind === "camera" ? { camera_path: copy.camera_path } : { timeline: copy.timeline };
    await this.saveShot(part, `deleted ${k.label}`);
  }

  private async saveJson(): Promise<void> {
    let body: Json;
    try { body = JSON.parse((this.root.querySelector(".tl-text") as HTMLTextAreaElement).value); } catch (err) {
      store.say(`the JSON does not parse: ${(err as Error).message}`, true); return;
    }
    await this.saveShot(body, "camera path and timeline saved");
  }

  /** Render the animation to render/ on the server, with a progress bar until it is done. */
  async render(): Promise<void> {
    const formats = ["mp4", ...((this.root.querySelector(".gif") as HTMLInputElement).checked ? ["gif"] : [])];
    try { await postJSON("/api/render", { formats }); } catch (err) { store.say((err as Error).message, true); return; }
    if (this.poll !== null) clearInterval(this.poll);
    this.poll = window.setInterval(() => void this.pollRender(), 300);
  }

  private async pollRender(): Promise<void> {
    const st = await getJSON("/api/render").catch(() => null);
    if (!st) return;
    const bar = this.root.querySelector(".render-progress") as HTMLProgressElement;
    const label = this.root.querySelector(".render-state") as HTMLElement;
    bar.max = st.frames ?? 1; bar.value = st.done ?? 0;
    label.dataset.state = st.state;
    if (st.state === "done") {
      if (this.poll !== null) clearInterval(this.poll);
      this.poll = null;
      label.replaceChildren(`rendered ${st.frames} frames in ${Number(st.seconds).toFixed(1)} s: `,
        ...(st.files as string[]).map((f) => {
          const a = document.createElement("a");
          a.href = `/api/render/file/animation.${f}`; a.textContent = `animation.${f}`; a.target = "_blank";
          return a;
        }));
      store.say(`rendered ${st.frames} frames`);
    } else if (st.state === "failed") {
      if (this.poll !== null) clearInterval(this.poll);
      this.poll = null;
      label.textContent = st.error;
      store.say(`render failed: ${st.error}`, true);
    } else {
      label.textContent = st.frames ? `${st.done} / ${st.frames} frames` : "starting …";
    }
  }
}
