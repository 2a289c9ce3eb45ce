/**
 * Feature 2, the joint tree: the skeleton as a collapsible hierarchy. Click a joint to select
 * it (the sketch panel then places its mark where you click the drawing; the 3D view shows
 * it); shift-click a second joint above or below it to form a chain (root first), which
 * "pose the chain" solves alone; the ▣ box toggles a marked joint between the camera's rigid
 * marks and the posing marks. Each row shows its mark's residual.
 */
import { postJSON, sketchPath } from "./api";
import { chainBetween, childrenOf } from "./geometry";
import { residualColour } from "./mesh";
import { store, type Json } from "./state";

export class JointTree {
  readonly root: HTMLElement;
  private list: HTMLElement;
  private collapsed = new Set<number>();
  private anchor: number | null = null;

  constructor(root: HTMLElement) {
    this.root = root;
    root.innerHTML = `<div class="panel-head"><h2>Joints</h2>
        <span class="toolbar"><button class="expand">expand all</button>
        <button class="collapse">collapse all</button></span></div>
      <div class="chain-line"></div><ul class="tree"></ul>
      <div class="hint">Click: select. Shift-click: a chain from the selected joint. ▣: rigid for the camera.</div>`;
    this.list = root.querySelector(".tree") as HTMLElement;
    (root.querySelector(".expand") as HTMLButtonElement).onclick = () => { this.collapsed.clear(); this.render(); };
    (root.querySelector(".collapse") as HTMLButtonElement).onclick = () => {
      const ch = childrenOf(store.character.parents);
      ch.forEach((c, j) => { if (c.length && store.character.parents[j] >= 0) this.collapsed.add(j); });
      this.render();
    };
    store.on("character", () => this.render());
    store.on("sketch", () => this.render());
    store.on("select", () => this.render());
    store.on("chain", () => this.render());
  }

  /** select joint j; with shift, the chain between the previously selected joint and j */
  click(j: number, shift: boolean): void {
    const ch = store.character;
    if (shift && this.anchor !== null) {
      const c = chainBetween(ch.parents, this.anchor, j);
      if (!c) {
        store.say(`${ch.names[this.anchor]} and ${ch.names[j]} are not on one chain (one must be above the other)`, true);
        return;
      }
      store.chain = c.map((k) => ch.names[k]);
      store.emit("chain");
      store.say(`chain ${store.chain.join(" → ")}`);
    } else {
      this.anchor = j;
      store.chain = null;
      store.emit("chain");
    }
    store.selected = ch.names[j];
    store.emit("select");
  }

  private async toggleRigid(name: string, rigid: boolean): Promise<void> {
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, "/rigid"), { joint: name, rigid }));
      store.say(`${name}: ${rigid ? "rigid (camera)" : "posing"} mark`);
    } catch (err) { store.say((err as Error).message, true); }
  }

  render(): void {
    const ch = store.character;
    if (!ch) return;
    const sk = store.sketch;
    const kids = childrenOf(ch.parents);
    const ticks = new Map<string, Json>();
    for (const t of sk?.ticks ?? []) if (t.kind !== "point") ticks.set(t.name, t);
    const chain = new Set(store.chain ?? []);
    const line = this.root.querySelector(".chain-line") as HTMLElement;
    line.textContent = store.chain ? `chain: ${store.chain.join(" → ")}` : "";
    const row = (j: number): HTMLLIElement => {
      const li = document.createElement("li");
      const name = ch.names[j];
      const head = document.createElement("div");
      head.className = "row" + (store.selected === name ? " selected" : "") + (chain.has(name) ? " in-chain" : "");
      head.dataset.joint = name;
      const tw = document.createElement("span");
      tw.className = "twisty";
      tw.textContent = kids[j].length ? (this.collapsed.has(j) ? "▸" : "▾") : " ";
      tw.onclick = (e) => {
        e.stopPropagation();
        if (this.collapsed.has(j)) this.collapsed.delete(j); else this.collapsed.add(j);
        this.render();
      };
      const label = document.createElement("span");
      label.className = "name" + (ch.artificial[j] ? " artificial" : "");
      label.textContent = name;
      head.append(tw, label);
      const rigid = sk?.spec.rigid_marks[name], posed = sk?.spec.joint_marks[name];
      if (rigid || posed) {
        const box = document.createElement("input");
        box.type = "checkbox";
        box.className = "rigid";
        box.title = "rigid: a mark for the camera (else a mark for the pose)";
        box.checked = !!rigid;
        box.onclick = (e) => { e.stopPropagation(); void this.toggleRigid(name, box.checked); };
        const t = ticks.get(name);
        const res = document.createElement("span");
        res.className = "res";
        res.style.color = residualColour(t?.residual_px);
        res.textContent = t ? `${t.residual_px.toFixed(1)} px` : "marked";
        head.append(box, res);
      }
      head.onclick = (e) => this.click(j, e.shiftKey);
      li.append(head);
      if (kids[j].length && !this.collapsed.has(j)) {
        const ul = document.createElement("ul");
        for (const k of kids[j]) ul.append(row(k));
        li.append(ul);
      }
      return li;
    };
    this.list.replaceChildren(...ch.parents.map((p, j) => (p < 0 ? row(j) : null)).filter((x): x is HTMLLIElement => !!x));
  }
}
