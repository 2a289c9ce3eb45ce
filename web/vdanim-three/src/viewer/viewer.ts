/**
 * The example page `vdanim export --viewer` writes (viewer.html): three.js, GLTFLoader,
 * OrbitControls and the runtime, bundled into one script (esbuild, `npm run build`), and the
 * export embedded in the page, so the file opens from disk with no server.
 *
 * Orbit with the mouse: the character changes with the view (the runtime, every frame). "Play
 * the shot" runs the project's camera path instead (the baked weights animation, or the
 * rigged form driven by the path camera). `window.vdanim` is the page's API for tests:
 * `ready` (a promise), `setCamera({eye, target, up, fovDeg})`, `render({silhouette, time})`.
 */

import {
  AmbientLight, AnimationMixer, Color, DirectionalLight, LoadingManager, Mesh, MeshBasicMaterial,
  PerspectiveCamera, Scene, WebGLRenderer, type Material, type Object3D,
} from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { GLTFLoader, type GLTF } from "three/examples/jsm/loaders/GLTFLoader.js";

import { VdanimCharacter } from "../three/character.js";

interface Embedded { main: string; files: Record<string, string> }

function bytes(b64: string): Uint8Array {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out;
}

async function load(embedded: Embedded): Promise<GLTF> {
  const urls: Record<string, string> = {};
  for (const [name, b64] of Object.entries(embedded.files)) {
    urls[name] = URL.createObjectURL(new Blob([bytes(b64) as BlobPart]));
  }
  const manager = new LoadingManager();
  manager.setURLModifier((url) => urls[decodeURIComponent(url.split("/").pop() ?? url)] ?? url);
  return new GLTFLoader(manager).loadAsync(embedded.main);
}

async function main(): Promise<void> {
  const tag = document.getElementById("vdanim-export");
  if (tag === null) throw new Error("viewer.html: the export is missing (no #vdanim-export)");
  const embedded = JSON.parse(tag.textContent ?? "{}") as Embedded;
  const canvas = document.getElementById("view") as HTMLCanvasElement;
  const renderer = new WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  const scene = new Scene();
  scene.background = new Color(0xf4f1ea);
  scene.add(new AmbientLight(0xffffff, 0.6));
  const sun = new DirectionalLight(0xffffff, 1.6);
  sun.position.set(2, 4, 3);
  scene.add(sun);
  const gltf = await load(embedded);
  scene.add(gltf.scene);
  const character = await VdanimCharacter.fromGLTF(gltf);
  const o = character.data.origin;
  const camera = new PerspectiveCamera(40, 1, 0.01, 100);
  camera.position.set(o[0], o[1] + 0.4, o[2] + 4);
  const controls = new OrbitControls(camera, canvas);
  controls.target.set(o[0], o[1], o[2]);
  controls.update();
  const mixer = new AnimationMixer(gltf.scene);
  const pathNode = character.data.cameraPath !== undefined
    ? (await gltf.parser.getDependency("node", character.data.cameraPath.node)) as Object3D : null;
  const pathCamera = pathNode?.children.find((c) => (c as PerspectiveCamera).isPerspectiveCamera) as
    PerspectiveCamera | undefined ?? (pathNode as unknown as PerspectiveCamera | null);
  const shot = character.data.cameraPath !== undefined ? gltf.animations[character.data.cameraPath.animation] : undefined;
  let playing = false;
  let clock = 0;
  let last = performance.now();
  const button = document.getElementById("play") as HTMLButtonElement;
  const info = document.getElementById("info") as HTMLElement;
  button.onclick = () => {
    playing = !playing;
    button.textContent = playing ? "Orbit it yourself" : "Play the shot";
    mixer.stopAllAction();
    if (playing && shot) mixer.clipAction(shot).play();
    clock = 0;
  };
  const silhouette = new MeshBasicMaterial({ color: 0x000000 });
  const materials = new Map<Mesh, Material | Material[]>();
  gltf.scene.traverse((m) => { if ((m as Mesh).isMesh) materials.set(m as Mesh, (m as Mesh).material); });

  function resize(): void {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== w || canvas.height !== h) renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  }
  function frame(now: number): void {
    resize();
    const dt = (now - last) / 1000;
    last = now;
    let state;
    if (playing && shot && pathCamera) {
      clock = (clock + dt) % shot.duration;
      mixer.setTime(clock);
      pathCamera.aspect = camera.aspect;
      pathCamera.updateProjectionMatrix();
      state = character.data.form === "rigged" ? character.update(pathCamera, clock) : null;
      renderer.render(scene, pathCamera);
    } else {
      controls.update();
      state = character.update(camera);
      renderer.render(scene, camera);
    }
    if (state) {
      const names = character.data.keys.map((k) => k.name);
      const parts: string[] = [];
      character.data.keys.forEach((k, i) => {
        const m = k.morph;
        if (m !== null && state.morphs[m] > 0.005) parts.push(`${names[i]} ${state.morphs[m].toFixed(2)}`);
      });
      info.textContent = `${character.data.form} · ${parts.join(" · ")}`;
    }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);

  const api = {
    character,
    /** Place the orbit camera: eye, target, up (scene frame), vertical fov (degrees). */
    setCamera(c: { eye: number[]; target: number[]; up?: number[]; fovDeg: number; aspect?: number }): void {
      playing = false;
      mixer.stopAllAction();
      camera.position.set(c.eye[0], c.eye[1], c.eye[2]);
      const up = c.up ?? [0, 1, 0];
      camera.up.set(up[0], up[1], up[2]);
      camera.lookAt(c.target[0], c.target[1], c.target[2]);
      camera.fov = c.fovDeg;
      camera.aspect = c.aspect ?? 1;
      camera.updateProjectionMatrix();
      controls.target.set(c.target[0], c.target[1], c.target[2]);
    },
    /** Render one frame now (the runtime for the current camera, at `time` if given), black
     * on white with `silhouette`; returns the script time (ms) of the runtime's update. */
    render(opts: { silhouette?: boolean; time?: number; width: number; height: number }): number {
      renderer.setSize(opts.width, opts.height, false);
      camera.aspect = opts.width / opts.height;
      camera.updateProjectionMatrix();
      const t0 = performance.now();
      character.update(camera, opts.time);
      const ms = performance.now() - t0;
      for (const [m, mat] of materials) m.material = opts.silhouette ? silhouette : mat;
      const bg = scene.background;
      if (opts.silhouette) scene.background = new Color(0xffffff);
      renderer.render(scene, camera);
      scene.background = bg;
      for (const [m, mat] of materials) m.material = mat;
      return ms;
    },
    /** Script time (ms) of runtime updates from cameras orbiting the character: `batches`
     * batches of `n` updates each (timed together: the browser's clock is coarse), ms per
     * update per batch. */
    bench(n: number, batches = 20): number[] {
      const out: number[] = [];
      let k = 0;
      for (let b = 0; b < batches; b++) {
        const t0 = performance.now();
        for (let i = 0; i < n; i++, k++) {
          const a = 0.05 * k;
          camera.position.set(o[0] + 4 * Math.sin(a), o[1] + 1 + Math.sin(0.3 * a), o[2] + 4 * Math.cos(a));
          camera.lookAt(o[0], o[1], o[2]);
          character.update(camera);
        }
        out.push((performance.now() - t0) / n);
      }
      return out;
    },
  };
  (window as unknown as { vdanim: typeof api }).vdanim = api;
}

(window as unknown as { vdanimReady: Promise<void> }).vdanimReady = main().catch((e: unknown) => {
  const info = document.getElementById("info");
  if (info) info.textContent = `could not show the export: ${String(e)}`;
  throw e;
});
