/**
 * Feature 4, pose and deform: Algorithm 1 for all the sketch's chains ("pose from the marks",
 * which drops a hand-set pose) or for the chain formed in the joint tree; the pose's and the
 * deformation's residuals; the refine-camera and robust options; the stretch fit (auto, on,
 * off) and the bone scales it found; the deformation brush's
 * radius and radial decay (a drag on the model in the sketch panel's deform mode, or on a
 * point mark, runs Algorithm 2); undo and redo (also Ctrl+Z / Ctrl+Shift+Z).
 */
import { postJSON, sketchPath } from "./api";
import { store } from "./state";

export class PosePanel {
  readonly root: HTMLElement;

  constructor(root: HTMLElement) {
    this.root = root;
    root.innerHTML = `<div class="panel-head"><h2>Pose and deform</h2></div>
      <div class="row"><button class="solve-all" title="P">pose from the marks</button>
        <button class="solve-chain" disabled>pose the chain</button>
        <button class="reset-pose">rest pose</button></div>
      <div class="row"><label><input type="checkbox" class="refine"> refine the camera with the pose</label>
        <label><input type="checkbox" class="robust"> robust fit</label></div>
      <div class="row"><label>stretch fit <select class="stretch">
          <option value="auto">auto (on for an auto camera with joint marks)</option>
          <option value="on">on</option><option value="off">off</option></select></label>
        <span class="stretch-state"></span></div>
      <div class="bone-scales"></div>
      <div class="pose-report"></div>
      <div class="row"><label class="slider">brush radius (m)
          <input type="range" class="radius" min="0" max="0.3" step="0.005" value="0.05"><output>0.05</output></label>
        <label><input type="checkbox" class="decay" checked> radial decay</label></div>
      <div class="deform-report"></div>`;
    const q = <T extends HTMLElement>(s: string) => root.querySelector(s) as T;
    q<HTMLButtonElement>(".solve-all").onclick = () => void this.solve(null);
    q<HTMLButtonElement>(".solve-chain").onclick = () => void this.solve(store.chain);
    q<HTMLButtonElement>(".reset-pose").onclick = () => void this.post("/pose/reset", {}, "rest pose");
    q<HTMLInputElement>(".refine").onchange = (e) =>
      void this.post("/options", { refine_camera: (e.target as HTMLInputElement).checked }, "refine camera");
    q<HTMLInputElement>(".robust").onchange = (e) =>
      void this.post("/options", { robust: (e.target as HTMLInputElement).checked }, "robust fit");
    q<HTMLInputElement>(".decay").onchange = (e) =>
      void this.post("/options", { decay: (e.target as HTMLInputElement).checked }, "radial decay");
    q<HTMLSelectElement>(".stretch").onchange = (e) => {
      const v = (e.target as HTMLSelectElement).value;
      void this.post("/options", { stretch: v === "auto" ? null : v === "on" }, `stretch fit ${v}`);
    };
    const radius = q<HTMLInputElement>(".radius");
    radius.oninput = () => { store.brushRadius = Number(radius.value); (radius.nextElementSibling as HTMLOutputElement).textContent = radius.value; };
    store.on("brush", () => { radius.value = String(store.brushRadius); (radius.nextElementSibling as HTMLOutputElement).textContent = radius.value; });
    store.on("chain", () => {
      const b = q<HTMLButtonElement>(".solve-chain");
      b.disabled = !store.chain;
      b.textContent = store.chain ? `pose ${store.chain[0]} → ${store.chain[store.chain.length - 1]}` : "pose the chain";
    });
    store.on("sketch", () => this.onSketch());
  }

  private onSketch(): void {
    const sk = store.sketch;
    if (!sk) return;
    const q = <T extends HTMLElement>(s: string) => this.root.querySelector(s) as T;
    q<HTMLInputElement>(".refine").checked = !!sk.spec.refine_camera;
    q<HTMLInputElement>(".robust").checked = !!sk.spec.robust;
    if (sk.spec.decay !== undefined && sk.spec.decay !== null) q<HTMLInputElement>(".decay").checked = sk.spec.decay !== false;
    const st = sk.stretch;
    q<HTMLSelectElement>(".stretch").value = st.setting === null || st.setting === undefined ? "auto" : st.setting ? "on" : "off";
    q<HTMLElement>(".stretch-state").textContent = st.on ? "(fitting the bones' lengths)" : "(lengths kept)";
    const scales = Object.entries(st.bone_scales as Record<string, number>)
      .sort((a, b) => Math.abs(Math.log(b[1])) - Math.abs(Math.log(a[1])));
    const box = q<HTMLElement>(".bone-scales");
    box.replaceChildren(...scales.map(([j, v]) => {
      const d = document.createElement("span");
      d.className = "scale"; d.dataset.joint = j;
      d.textContent = `${j} ×${v.toFixed(2)}`;
      d.title = `the bone to ${j} is ${Math.abs(100 * (v - 1)).toFixed(0)} % ${v > 1 ? "longer" : "shorter"} in this drawing`;
      return d;
    }));
    if (st.on && !scales.length && sk.pose.report) box.textContent = "bone scales: every bone within 1 % of the model's";
    const p = sk.pose, d = sk.deformation;
    q<HTMLElement>(".pose-report").textContent = p.error ? p.error
      : p.report ? `pose: RMS ${p.report.rms_px.toFixed(2)} px over ${Object.keys(p.report.residuals_px ?? {}).length} marks${p.hand_set ? " (hand-set)" : ""}`
        : p.hand_set ? "pose: set by hand" : "pose: none yet";
    q<HTMLElement>(".deform-report").textContent = d.error ? d.error
      : d.report ? `deformation: RMS ${d.report.rms_px.toFixed(2)} px over ${Object.keys(d.report.residuals_px ?? {}).length} points`
        : d.present ? "deformation: present" : "deformation: none (add point marks, or drag the mesh)";
  }

  async solve(chain: string[] | null): Promise<void> {
    await this.post("/pose/solve", chain ? { chain } : {}, chain ? `posed ${chain.join(" → ")}` : "posed from the marks");
  }

  private async post(rest: string, body: unknown, said: string): Promise<void> {
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, rest), body));
      store.say(said);
    } catch (err) { store.say((err as Error).message, true); }
  }
}
