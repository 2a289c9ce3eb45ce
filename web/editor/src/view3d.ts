/**
 * The 3D view: the model at the open sketch's pose (and deformation) with its skeleton,
 * orbited by dragging the background (wheel: dolly). Its modes:
 *
 * - pose: drag a joint to pose it by IK (`/pose/joint`, vdanim.posing.tweak_joint); the
 *   target moves in the plane through the joint facing the view; saved on release as the
 *   sketch's hand-set pose;
 * - skeleton: the rest pose; drag a joint to move its rest position (saved on release);
 * - add: the rest pose; a click (a press and release that does not orbit) adds a joint under
 *   the selected one where the click's ray puts it — inside the mesh where the ray first
 *   crosses it, or on the plane through the parent facing the view when it misses (the
 *   server's `/api/skeleton` add with the ray; the tools panel names the joint);
 * - pick: click the model to pick a surface point, which becomes a point mark at its place
 *   on the sketch (drag it there onto the drawing);
 * - lattice: the lattice's vertices are shown; click one to select it for the lattice tool
 *   (drag it to move it, in the plane through it facing the view: saved on release), click
 *   the model to find the cell there and its bone.
 */
import * as THREE from "three";
import { ApiError, buildWords, postBinary, postJSON, sketchPath } from "./api";
import { faceOfDrawRow, pickJointByRay } from "./geometry";
import { makeRenderer, meshGeometry, setPositionsAndNormals, skinMaterial, updatePositions, type SkinLights } from "./gl";
import { compact, gather, orbitIndex, SETTLE_MS, type CompactIndex } from "./lod";
import { barycentricHit } from "./sketch";
import { blendFor, loadSphere, sphereWidget, weightWords, type SphereState } from "./sphere";
import { store } from "./state";

export type Mode3D = "pose" | "skeleton" | "add" | "pick" | "lattice" | "sphere";

/** the character's colour and the 3D view's lights: a sky/ground hemisphere and a sun */
const SKIN = 0xd9b98c;
const LIGHTS: SkinLights = { sky: 0xffffff, ground: 0x667788, hemisphere: 1.6, sun: 0xffffff,
                             sunIntensity: 1.4, sunPosition: [2, 4, 3] };

export class View3D {
  readonly root: HTMLElement;
  private canvas: HTMLCanvasElement;
  private renderer: THREE.WebGLRenderer;
  private scene = new THREE.Scene();
  private camera = new THREE.PerspectiveCamera(35, 1, 0.05, 50);
  private mesh: THREE.Mesh | null = null;
  private geometry: THREE.BufferGeometry | null = null;
  private joints = new THREE.Group();
  private bones: THREE.LineSegments | null = null;
  private latticePoints: THREE.Points | null = null;
  private target = new THREE.Vector3(0, 1, 0);
  private az = 0.4; private el = 0.2; private dist = 4;
  private mode: Mode3D = "pose";
  private orbit: { x: number; y: number } | null = null;
  private drag: { joint: string; plane: THREE.Plane; pending: THREE.Vector3 | null; inFlight: boolean;
                  last: THREE.Vector3 | null } | null = null;
  private jdrag: { joint: number; plane: THREE.Plane; last: THREE.Vector3 | null } | null = null;
  private vdrag: { index: number; plane: THREE.Plane; last: THREE.Vector3 | null } | null = null;
  /** a press in the add mode: a click there (no orbit) places a new joint along its ray */
  private press: { x: number; y: number; ray: { origin: number[]; direction: number[]; facing: number[] } } | null = null;
  private sphere: SphereState | null = null;
  private sphereGroup: THREE.Group | null = null;
  private blended: Float32Array | null = null;
  private blendedNormals: Float32Array | null = null;
  /** the view sphere's weights at the current orbit (view-sphere mode), for the page and tests */
  sphereWeights: { idx: number[]; w: number[]; rest: number } | null = null;
  private hintText = ""; private hintAt = -Infinity; private hintTimer = 0;
  /** the orbit's coarse mesh (lod.ts): its index on its own vertices, and, once the sphere is
   * loaded, its geometry, mesh, the keys gathered on its vertices and its blend buffers; the
   * timer that draws the full mesh once the orbit rests */
  private coarseIndex: CompactIndex | null = null;
  private coarse: { mesh: THREE.Mesh; geometry: THREE.BufferGeometry; sphere: SphereState;
                    blended: Float32Array; normals: Float32Array } | null = null;
  private settleTimer = 0;
  /** whether the view-sphere orbit draws the coarse mesh while moving (off: every frame whole) */
  orbitDetail = true;
  selectedLatticeVertex = -1;
  selectedCell = -1;

  constructor(root: HTMLElement) {
    this.root = root;
    root.innerHTML = `
      <div class="panel-head"><h2>3D view</h2><span class="toolbar">
        <label><input type="radio" name="mode3d" value="pose" checked> drag joints (IK)</label>
        <label><input type="radio" name="mode3d" value="skeleton"> move joints (rest)</label>
        <label><input type="radio" name="mode3d" value="add"> add joints</label>
        <label><input type="radio" name="mode3d" value="pick"> pick a mesh point</label>
        <label><input type="radio" name="mode3d" value="lattice"> lattice</label>
        <label><input type="radio" name="mode3d" value="sphere"> view sphere</label>
      </span></div>
      <div class="stage"><canvas class="view3d"></canvas></div><div class="hint"></div>`;
    this.canvas = root.querySelector("canvas") as HTMLCanvasElement;
    this.renderer = makeRenderer(this.canvas, false, false);   // redrawn every orbit frame
    this.renderer.setClearColor(0xf4f3ef);
    this.scene.add(this.joints);
    const grid = new THREE.GridHelper(4, 8, 0xbbbbbb, 0xdddddd);
    this.scene.add(grid);
    root.querySelectorAll<HTMLInputElement>("input[name=mode3d]").forEach((r) =>
      r.addEventListener("change", () => this.setMode(r.value as Mode3D)));
    new ResizeObserver(() => this.resize()).observe(root.querySelector(".stage")!);
    this.events();
    store.on("character", () => this.onCharacter());
    store.on("mesh", () => this.onMesh());
    store.on("select", () => this.colourJoints());
    this.setMode("pose");
  }

  private setMode(m: Mode3D): void {
    const was = this.mode;
    this.mode = m;
    if (was === "sphere" && m !== "sphere") this.leaveSphere();
    if (m === "sphere") void this.enterSphere();
    if (this.latticePoints) this.latticePoints.visible = m === "lattice";
    const rest = (x: Mode3D) => x === "skeleton" || x === "add";
    if (rest(was) || rest(m)) this.onMesh();   // rest pose in, sketch's pose out
    this.setHint({
      pose: "Drag a joint (a dot) to pose it by IK; drag the background to orbit, wheel to dolly.",
      skeleton: "The rest pose: drag a joint to move its rest position (Tools panel: children stay or follow); saved on release.",
      add: "Click the model: a new joint (named in the Tools panel) under the selected one, inside the mesh there; beside the model: on the plane through the parent facing you. Drag to orbit.",
      pick: "Click the model: the point becomes a point mark on the sketch, to drag onto the drawing.",
      lattice: "Click a lattice vertex to select it, or the model to find its cell and bone (Tools panel).",
      sphere: "Orbit (drag the background): the character is blended from the key views for the direction you look from.",
    }[m], true);
    this.render();
  }

  private onCharacter(): void {
    const ch = store.character;
    if (this.mesh) this.scene.remove(this.mesh);
    // drawn in the culling order: closed parts one-sided (their back faces never show), the
    // rest two-sided — a third off SwiftShader's draw; picks map back to ch.faces (toFace)
    this.geometry = meshGeometry(new Float32Array(ch.vertices), ch.drawFaces);
    this.geometry.addGroup(0, 3 * ch.drawClosed, 0);
    this.geometry.addGroup(3 * ch.drawClosed, ch.drawFaces.length - 3 * ch.drawClosed, 1);
    this.dropCoarse();
    this.coarseIndex = null;
    this.geometry.computeVertexNormals();
    this.mesh = new THREE.Mesh(this.geometry, [skinMaterial(SKIN, LIGHTS, THREE.FrontSide),
                                               skinMaterial(SKIN, LIGHTS, THREE.DoubleSide)]);
    this.scene.add(this.mesh);
    // frame the character
    this.geometry.computeBoundingBox();
    const bb = this.geometry.boundingBox!;
    bb.getCenter(this.target);
    this.dist = 2.2 * bb.getSize(new THREE.Vector3()).length();
    this.joints.clear();
    const sphere = new THREE.SphereGeometry(0.018, 10, 8);
    ch.names.forEach((n) => {
      const m = new THREE.Mesh(sphere, new THREE.MeshBasicMaterial({ color: 0x3050c0, depthTest: false }));
      m.renderOrder = 2;
      m.userData.joint = n;
      this.joints.add(m);
    });
    if (this.bones) this.scene.remove(this.bones);
    const bg = new THREE.BufferGeometry();
    bg.setAttribute("position", new THREE.BufferAttribute(new Float32Array(6 * ch.names.length), 3));
    this.bones = new THREE.LineSegments(bg, new THREE.LineBasicMaterial({ color: 0x3050c0, depthTest: false }));
    this.bones.renderOrder = 1;
    this.scene.add(this.bones);
    if (this.latticePoints) this.scene.remove(this.latticePoints);
    const lg = new THREE.BufferGeometry();
    lg.setAttribute("position", new THREE.BufferAttribute(new Float32Array(ch.lattice), 3));
    this.latticePoints = new THREE.Points(lg, new THREE.PointsMaterial({ color: 0x207050, size: 4, sizeAttenuation: false }));
    this.latticePoints.visible = this.mode === "lattice";
    this.scene.add(this.latticePoints);
    this.resize();
  }

  private onMesh(): void {
    if (!this.geometry || !store.mesh || !store.joints) return;
    if (this.mode === "sphere") { this.render(); return; }   // the blend, not the sketch's mesh
    const rest = this.mode === "skeleton" || this.mode === "add";   // the skeleton tools edit the rest pose
    updatePositions(this.geometry, rest ? store.character.vertices : store.mesh, true);
    this.placeJoints(rest ? store.character.restJoints : store.joints);
    this.colourJoints();
  }

  /** the joint dots and bones at positions `J` (J × 3) */
  private placeJoints(J: ArrayLike<number>): void {
    this.joints.children.forEach((m, j) => m.position.set(J[3 * j], J[3 * j + 1], J[3 * j + 2]));
    if (this.bones) {
      const a = (this.bones.geometry.getAttribute("position") as THREE.BufferAttribute);
      const arr = a.array as Float32Array;
      store.character.parents.forEach((p, j) => {
        const q = p < 0 ? j : p;
        arr.set([J[3 * q], J[3 * q + 1], J[3 * q + 2], J[3 * j], J[3 * j + 1], J[3 * j + 2]], 6 * j);
      });
      a.needsUpdate = true;
    }
  }

  private colourJoints(): void {
    const sk = store.sketch;
    this.joints.children.forEach((m) => {
      const n = m.userData.joint as string;
      const mat = (m as THREE.Mesh).material as THREE.MeshBasicMaterial;
      mat.color.set(n === store.selected ? 0xe04010 : sk?.spec.rigid_marks[n] ? 0x208040
        : sk?.spec.joint_marks[n] ? 0x3050c0 : 0x9090a0);
    });
    this.render();
  }

  private resize(): void {
    const r = this.canvas.parentElement!.getBoundingClientRect();
    const w = Math.max(1, Math.floor(r.width)), h = Math.max(1, Math.floor(r.height));
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  private place(): void {
    const c = Math.cos(this.el);
    this.camera.position.set(this.target.x + this.dist * c * Math.sin(this.az),
                             this.target.y + this.dist * Math.sin(this.el),
                             this.target.z + this.dist * c * Math.cos(this.az));
    this.camera.lookAt(this.target);
    this.camera.updateMatrixWorld();
  }

  /** The line under the view: `text` now when `now` or when the last change is 200 ms old,
   * else at that time (the newest text wins). An orbit changes the blend's words every frame,
   * and each change re-lays out and repaints the page, which the software compositor pays. */
  private setHint(text: string, now = false): void {
    this.hintText = text;
    const t = performance.now();
    if (now || t - this.hintAt >= 200) {
      window.clearTimeout(this.hintTimer);
      this.hintTimer = 0;
      this.hintAt = t;
      (this.root.querySelector(".hint") as HTMLElement).textContent = text;
    } else if (!this.hintTimer) {
      this.hintTimer = window.setTimeout(() => this.setHint(this.hintText, true), 200 - (t - this.hintAt));
    }
  }

  render(): void {
    this.place();
    if (this.mode === "sphere" && this.sphere && this.geometry && this.blended) {
      // an orbit frame: the coarse mesh blended and drawn now, the full one once it rests
      const c = this.orbitDetail ? this.coarse : null;
      this.blendSphere(c);
      if (c) {
        window.clearTimeout(this.settleTimer);
        this.settleTimer = window.setTimeout(() => this.settle(), SETTLE_MS);
      }
    }
    this.renderer.render(this.scene, this.camera);
  }

  /** Blend the view sphere for the current eye into the coarse mesh (`c`) or the full one,
   * and show that one. */
  private blendSphere(c: View3D["coarse"]): void {
    const d = this.camera.position.clone().sub(this.target).toArray();
    try {
      const w = c ? blendFor(c.sphere, d, c.blended, c.normals)
                  : blendFor(this.sphere!, d, this.blended!, this.blendedNormals!);
      if (c) setPositionsAndNormals(c.geometry, c.blended, c.normals);
      else setPositionsAndNormals(this.geometry!, this.blended!, this.blendedNormals!);
      this.sphereWeights = w;
      this.setHint(`blend: ${weightWords(this.sphere!, w)}`);
    } catch (err) { this.setHint((err as Error).message, true); }
    if (this.mesh) this.mesh.visible = !c;
    if (this.coarse) this.coarse.mesh.visible = !!c;
  }

  /** the orbit rested: the full mesh blended for where it stopped and drawn */
  private settle(): void {
    this.settleTimer = 0;
    if (this.mode !== "sphere" || !this.sphere || !this.blended) return;
    this.place();
    this.blendSphere(null);
    this.renderer.render(this.scene, this.camera);
  }

  /** the coarse mesh removed (a new character or sphere, or the view sphere left) */
  private dropCoarse(): void {
    window.clearTimeout(this.settleTimer);
    this.settleTimer = 0;
    if (this.coarse) {
      this.scene.remove(this.coarse.mesh);
      this.coarse.geometry.dispose();
      this.coarse = null;
    }
    if (this.mesh) this.mesh.visible = true;
  }

  /** whether the mesh is drawn whole now (not the orbit's coarse mesh; for tests) */
  get drawnWhole(): boolean {
    return !this.coarse || !this.coarse.mesh.visible;
  }

  private async enterSphere(): Promise<void> {
    const gen = store.project?.generation ?? 0;
    try {
      if (!this.sphere || this.sphere.generation !== gen) {
        store.say("building the view sphere (every sketch's model) …");
        this.sphere = await loadSphere(gen, store.character.drawFaces, (b) => store.say(buildWords(b)));
        store.say(`view sphere: ${this.sphere.sketches.length} key views`);
      }
    } catch (err) {
      store.say(`view sphere: ${(err as Error).message}`, true);
      return;
    }
    if (this.mode !== "sphere") return;
    const ch = store.character;
    if (!this.coarseIndex) {
      // the orbit's coarse index, once per character, on its rest mesh (the blend moves the
      // vertices, not which of them the triangles join)
      const draw = await orbitIndex(ch.drawFaces, ch.drawClosed, new Float32Array(ch.vertices));
      if (this.mode !== "sphere") return;
      if (draw) this.coarseIndex = compact(draw, ch.vertices.length / 3);
    }
    this.dropCoarse();
    if (this.coarseIndex && this.mesh) {
      // the keys (and their normals, the full surface's) gathered on the coarse vertices once
      const ci = this.coarseIndex, s = this.sphere!;
      const sub: SphereState = { ...s, keys: s.keys.map((k) => gather(k, ci.vertices)),
        keyNormals: s.keyNormals.map((k) => gather(k, ci.vertices)),
        base: s.base && gather(s.base, ci.vertices),
        baseNormals: s.baseNormals && gather(s.baseNormals, ci.vertices) };
      const geometry = meshGeometry(gather(new Float32Array(ch.vertices), ci.vertices), ci.index);
      geometry.setAttribute("normal", new THREE.BufferAttribute(new Float32Array(3 * ci.vertices.length), 3));
      (geometry.getAttribute("normal") as THREE.BufferAttribute).setUsage(THREE.DynamicDrawUsage);
      for (const g of ci.groups) geometry.addGroup(g.start, g.count, g.materialIndex);
      const mesh = new THREE.Mesh(geometry, this.mesh.material);
      mesh.visible = false;
      this.scene.add(mesh);
      this.coarse = { mesh, geometry, sphere: sub, blended: new Float32Array(3 * ci.vertices.length),
                      normals: new Float32Array(3 * ci.vertices.length) };
    }
    this.blended = new Float32Array(3 * (store.character.vertices.length / 3));
    this.blendedNormals = new Float32Array(this.blended.length);
    // one bounding sphere for every blend (a blend stays in the keys' hull): not one per frame
    const box = new THREE.Box3();
    for (const k of [...this.sphere.keys, ...(this.sphere.base ? [this.sphere.base] : [])])
      box.union(new THREE.Box3().setFromArray(k));
    this.geometry!.boundingSphere = box.getBoundingSphere(new THREE.Sphere());
    if (this.coarse) this.coarse.geometry.boundingSphere = this.geometry!.boundingSphere.clone();
    if (this.sphereGroup) this.scene.remove(this.sphereGroup);
    const size = this.geometry!.boundingBox!.getSize(new THREE.Vector3()).length();
    this.sphereGroup = sphereWidget(this.sphere, this.target, 0.6 * size);
    this.scene.add(this.sphereGroup);
    this.joints.visible = false;
    if (this.bones) this.bones.visible = false;
    this.render();
  }

  private leaveSphere(): void {
    this.dropCoarse();
    if (this.sphereGroup) this.scene.remove(this.sphereGroup);
    this.sphereGroup = null;
    this.sphereWeights = null;
    this.joints.visible = true;
    if (this.bones) this.bones.visible = true;
    this.onMesh();   // the sketch's own mesh again
  }

  /** orbit to look at the character from unit direction `d` (for tests and the sphere's dots) */
  lookFrom(d: number[]): void {
    const n = Math.hypot(d[0], d[1], d[2]);
    this.el = Math.asin(Math.max(-1, Math.min(1, d[1] / n)));
    this.az = Math.atan2(d[0], d[2]);
    this.render();
  }

  /** the orbit camera's eye and target (for a camera-path key) */
  view(): { eye: number[]; target: number[]; fov: number } {
    this.place();
    return { eye: this.camera.position.toArray(), target: this.target.toArray(), fov: this.camera.fov };
  }

  /** the page pixel where lattice vertex `i` is drawn now (for the end-to-end test) */
  screenOfLatticeVertex(i: number): [number, number] {
    this.place();
    const p = new THREE.Vector3().fromBufferAttribute(
      this.latticePoints!.geometry.getAttribute("position") as THREE.BufferAttribute, i).project(this.camera);
    const r = this.canvas.getBoundingClientRect();
    return [r.left + ((p.x + 1) / 2) * r.width, r.top + ((1 - p.y) / 2) * r.height];
  }

  /** the page pixel where joint `name` is drawn now (its dot: posed, or at rest in the
   * skeleton mode; for the end-to-end test) */
  screenOf(name: string): [number, number] {
    this.place();
    const j = store.character.names.indexOf(name);
    const p = this.joints.children[j].position.clone().project(this.camera);
    const r = this.canvas.getBoundingClientRect();
    return [r.left + ((p.x + 1) / 2) * r.width, r.top + ((1 - p.y) / 2) * r.height];
  }

  private ndc(e: MouseEvent): THREE.Vector2 {
    const r = this.canvas.getBoundingClientRect();
    return new THREE.Vector2(((e.clientX - r.left) / r.width) * 2 - 1, 1 - ((e.clientY - r.top) / r.height) * 2);
  }

  private events(): void {
    const c = this.canvas;
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.dist *= Math.exp(e.deltaY * 0.001);
      this.render();
    }, { passive: false });
    c.addEventListener("mousedown", (e) => {
      const rc = new THREE.Raycaster();
      rc.setFromCamera(this.ndc(e), this.camera);
      if (e.button === 0 && this.mode === "pose") {
        const j = store.joints ? pickJointByRay(rc.ray.origin.toArray(), rc.ray.direction.toArray(), store.joints,
                                                 0.012 * this.dist) : -1;
        if (j >= 0) {
          const joint = store.character.names[j];
          store.selected = joint; store.emit("select");
          const n = this.camera.getWorldDirection(new THREE.Vector3());
          const at = this.joints.children[j].position.clone();
          this.drag = { joint, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(n, at),
                        pending: null, inFlight: false, last: null };
          return;
        }
      }
      if (e.button === 0 && this.mode === "skeleton") {
        const R = store.character.restJoints;
        const j = pickJointByRay(rc.ray.origin.toArray(), rc.ray.direction.toArray(), R, 0.012 * this.dist);
        if (j >= 0) {
          store.selected = store.character.names[j]; store.emit("select");
          const at = new THREE.Vector3(R[3 * j], R[3 * j + 1], R[3 * j + 2]);
          const n = this.camera.getWorldDirection(new THREE.Vector3());
          this.jdrag = { joint: j, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(n, at), last: null };
          return;
        }
      }
      if (e.button === 0 && this.mode === "add") {   // a click places; a drag still orbits
        this.press = { x: e.clientX, y: e.clientY, ray: { origin: rc.ray.origin.toArray(),
          direction: rc.ray.direction.toArray(), facing: this.camera.getWorldDirection(new THREE.Vector3()).toArray() } };
      }
      if (e.button === 0 && this.mode === "pick" && this.mesh) {
        const hit = rc.intersectObject(this.mesh, false)[0];
        if (hit) { void this.addPointMark(this.toFace(hit)); return; }
      }
      if (e.button === 0 && this.mode === "lattice") {
        rc.params.Points = { threshold: 0.02 };
        const lp = this.latticePoints ? rc.intersectObject(this.latticePoints, false)[0] : undefined;
        const mh = this.mesh ? rc.intersectObject(this.mesh, false)[0] : undefined;
        if (lp && (!mh || lp.distance <= mh.distance + 0.02) && lp.index !== undefined) {
          this.selectedLatticeVertex = lp.index;
          store.emit("lattice-vertex", lp.index);
          // a drag moves it in the plane through it facing the view (saved on release)
          const at = new THREE.Vector3().fromBufferAttribute(
            this.latticePoints!.geometry.getAttribute("position") as THREE.BufferAttribute, lp.index);
          const n = this.camera.getWorldDirection(new THREE.Vector3());
          this.vdrag = { index: lp.index, plane: new THREE.Plane().setFromNormalAndCoplanarPoint(n, at), last: null };
          return;
        }
        if (mh) { void this.locateCell(mh); return; }
      }
      this.orbit = { x: e.clientX, y: e.clientY };
    });
    window.addEventListener("mousemove", (e) => {
      if (this.orbit) {
        this.az -= (e.clientX - this.orbit.x) * 0.01;
        this.el = Math.max(-1.5, Math.min(1.5, this.el + (e.clientY - this.orbit.y) * 0.01));
        this.orbit = { x: e.clientX, y: e.clientY };
        this.render();
      } else if (this.drag) {
        const rc = new THREE.Raycaster();
        rc.setFromCamera(this.ndc(e), this.camera);
        const p = rc.ray.intersectPlane(this.drag.plane, new THREE.Vector3());
        if (p) { this.drag.pending = p; void this.pumpJoint(); }
      } else if (this.jdrag) {
        const rc = new THREE.Raycaster();
        rc.setFromCamera(this.ndc(e), this.camera);
        const p = rc.ray.intersectPlane(this.jdrag.plane, new THREE.Vector3());
        if (p) {   // a preview of the dot and its bones; the mesh follows once saved
          const J = Float32Array.from(store.character.restJoints);
          J.set(p.toArray(), 3 * this.jdrag.joint);
          this.placeJoints(J);
          this.jdrag.last = p;
          this.render();
        }
      } else if (this.vdrag && this.latticePoints) {
        const rc = new THREE.Raycaster();
        rc.setFromCamera(this.ndc(e), this.camera);
        const p = rc.ray.intersectPlane(this.vdrag.plane, new THREE.Vector3());
        if (p) {
          const attr = this.latticePoints.geometry.getAttribute("position") as THREE.BufferAttribute;
          attr.setXYZ(this.vdrag.index, p.x, p.y, p.z);
          attr.needsUpdate = true;
          this.vdrag.last = p;
          this.render();
        }
      }
    });
    window.addEventListener("mouseup", (e) => {
      this.orbit = null;
      if (this.press) {   // the tools panel adds the joint (/api/skeleton, op add with the ray)
        const p = this.press;
        this.press = null;
        if (Math.hypot(e.clientX - p.x, e.clientY - p.y) < 4) store.emit("joint-place", p.ray);
      }
      if (this.jdrag) {   // the tools panel saves the move (/api/skeleton, op move)
        const d = this.jdrag;
        this.jdrag = null;
        if (d.last) store.emit("joint-drop", { joint: store.character.names[d.joint], position: d.last.toArray() });
      }
      if (this.vdrag) {   // the tools panel saves the move (/api/lattice/move)
        const v = this.vdrag;
        this.vdrag = null;
        if (v.last) store.emit("lattice-vertex-drop", { index: v.index, position: v.last.toArray() });
      }
      if (this.drag) void this.endJoint();
    });
  }

  private async pumpJoint(): Promise<void> {
    const d = this.drag;
    if (!d || d.inFlight || !d.pending) return;
    const p = d.pending;
    d.pending = null; d.inFlight = true; d.last = p;
    try {
      const r = await postBinary(sketchPath(store.sketchName, "/pose/joint"), { joint: d.joint, target: p.toArray() });
      store.setMesh(r.arrays);
    } catch (err) { store.say((err as Error).message, true); } finally { d.inFlight = false; }
    if (this.drag === d && d.pending) void this.pumpJoint();
  }

  /** drag joint `joint` to world point `target` by IK and keep it (also the tests' way in) */
  async dragJoint(joint: string, target: number[]): Promise<void> {
    await store.takeState(await postJSON(sketchPath(store.sketchName, "/pose/joint"), { joint, target, commit: true }));
  }

  private async endJoint(): Promise<void> {
    const d = this.drag!;
    this.drag = null;
    while (d.inFlight) await new Promise((r) => setTimeout(r, 5));
    if (!d.last) return;
    try {
      await this.dragJoint(d.joint, d.last.toArray());
      store.say(`posed ${d.joint} by IK (a hand-set pose: undo, or "pose from the marks", to drop it)`);
    } catch (err) {
      store.say((err as ApiError).message, true);
      await store.refreshSketch();
    }
  }

  /** a hit on the drawn mesh as a face of `character.faces` and its barycentric coordinates */
  private toFace(hit: THREE.Intersection): { face: number; barycentric: number[] } {
    const ch = store.character;
    const b = barycentricHit(this.geometry!, hit);
    return faceOfDrawRow(ch.drawFaces, ch.drawIndex, ch.faces, b.face, b.barycentric);
  }

  private async addPointMark(p: { face: number; barycentric: number[] }): Promise<void> {
    const sk = store.sketch;
    // where the model puts the point now, through the sketch's camera: the mark starts there
    const ch = store.character;
    const m = store.mesh!;
    const X = [0, 1, 2].map((k) => p.barycentric.reduce((acc, b, i) => acc + b * m[3 * ch.faces[3 * p.face + i] + k], 0));
    const P = sk.camera.P as number[][];
    const s = P[2][0] * X[0] + P[2][1] * X[1] + P[2][2] * X[2] + P[2][3];
    const xy = [0, 1].map((r) => (P[r][0] * X[0] + P[r][1] * X[1] + P[r][2] * X[2] + P[r][3]) / s);
    const size = sk.size as number[];
    xy[0] = Math.min(Math.max(xy[0], 0), size[0]); xy[1] = Math.min(Math.max(xy[1], 0), size[1]);
    try {
      await store.takeState(await postJSON(sketchPath(store.sketchName, "/marks"),
        { put: [{ kind: "point", point: p, xy }], label: "add a mesh point mark" }));
      store.say(`added a point mark on face ${p.face}: drag it onto the drawing`);
    } catch (err) { store.say((err as Error).message, true); }
  }

  private async locateCell(hit: THREE.Intersection): Promise<void> {
    // the cell of the *rest* lattice holding the rest position of the picked mesh point
    const b = this.toFace(hit);
    const ch = store.character;
    const X = [0, 1, 2].map((k) => b.barycentric.reduce((acc, w, i) => acc + w * ch.vertices[3 * ch.faces[3 * b.face + i] + k], 0));
    try {
      const r = await postJSON("/api/lattice/locate", { point: X });
      this.selectedCell = r.cell;
      store.emit("lattice-cell", r);
    } catch (err) { store.say((err as Error).message, true); }
  }
}
