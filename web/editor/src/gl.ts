/**
 * three.js helpers shared by the views: a mesh whose positions are replaced on every
 * update, a renderer on a canvas, matrices from the server's row-major 4 × 4, and the
 * overlay pass that draws the model over a sketch translucent with a red outline.
 */
import * as THREE from "three";

/** A renderer on `canvas`; `preserve`: keep the drawing buffer between frames (a panel that
 * draws only on change and is read back), at the cost of a copy per frame. */
export function makeRenderer(canvas: HTMLCanvasElement, alpha = false, preserve = true): THREE.WebGLRenderer {
  const r = new THREE.WebGLRenderer({ canvas, antialias: false, alpha, preserveDrawingBuffer: preserve });
  r.setPixelRatio(1);
  return r;
}

/** A BufferGeometry over `positions` (V × 3, updated in place) and `faces`. */
export function meshGeometry(positions: Float32Array, faces: Uint32Array): THREE.BufferGeometry {
  const g = new THREE.BufferGeometry();
  const attr = new THREE.BufferAttribute(positions, 3);
  attr.setUsage(THREE.DynamicDrawUsage);
  g.setAttribute("position", attr);
  g.setIndex(new THREE.BufferAttribute(faces, 1));
  g.computeBoundingSphere();
  return g;
}

/** Copy `src` into the geometry's positions and mark them for upload (normals: optional). */
export function updatePositions(g: THREE.BufferGeometry, src: ArrayLike<number>, normals = false): void {
  const attr = g.getAttribute("position") as THREE.BufferAttribute;
  (attr.array as Float32Array).set(src as ArrayLike<number>);
  attr.needsUpdate = true;
  if (normals) g.computeVertexNormals();
  g.computeBoundingSphere();
}

/** Copy `positions` and `normals` (V × 3 each) into the geometry and mark them for upload;
 * the bounding sphere is left as it is (an orbit frame: set it once to cover every frame). */
export function setPositionsAndNormals(g: THREE.BufferGeometry, positions: ArrayLike<number>,
                                       normals: ArrayLike<number>): void {
  for (const [name, src] of [["position", positions], ["normal", normals]] as const) {
    const attr = g.getAttribute(name) as THREE.BufferAttribute;
    (attr.array as Float32Array).set(src as ArrayLike<number>);
    attr.needsUpdate = true;
  }
}

// The character's skin, lit per vertex (Gouraud): the light of three.js's Lambert material
// under the 3D view's lights (a hemisphere light and a sun; irradiance × albedo / π, then the
// sRGB transfer curve), computed in the vertex shader, so a fragment only reads its colour.
// A two-sided material (TWO_SIDED) lights each vertex for both faces and a fragment picks its
// side. SwiftShader shades every vertex and pixel on the CPU: on the mannequin at 1280 × 720
// three.js's per-pixel Lambert cost a third of an orbit frame, lighting both sides of every
// vertex a sixth (bench/bench_editor_orbit.py; docs/editor.md).
const SKIN_VERT = `
uniform vec3 albedo; uniform vec3 sky; uniform vec3 ground; uniform vec3 sun; uniform vec3 sunDir;
varying vec3 vFront;
#ifdef TWO_SIDED
varying vec3 vBack;
#endif
vec3 srgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, 12.92 * c, step(c, vec3(0.0031308)));
}
vec3 shade(vec3 n) {
  vec3 e = mix(ground, sky, 0.5 * n.y + 0.5) + sun * max(dot(n, sunDir), 0.0);
  return srgb(albedo * e * 0.3183098862);
}
void main() {
  vec3 n = normalize(mat3(modelMatrix) * normal);
  vFront = shade(n);
#ifdef TWO_SIDED
  vBack = shade(-n);
#endif
  gl_Position = projectionMatrix * modelViewMatrix * vec4(position, 1.0);
}`;
const SKIN_FRAG = `
varying vec3 vFront;
#ifdef TWO_SIDED
varying vec3 vBack;
void main() { gl_FragColor = vec4(gl_FrontFacing ? vFront : vBack, 1.0); }
#else
void main() { gl_FragColor = vec4(vFront, 1.0); }
#endif`;

/** The lights the skin is shaded by: a hemisphere light (sky, ground, intensity) and a
 * directional sun (colour, intensity, position; it shines toward the origin). */
export interface SkinLights {
  sky: number; ground: number; hemisphere: number; sun: number; sunIntensity: number;
  sunPosition: [number, number, number];
}

/** The skin material (colour `albedo`, sRGB hex) on `side` (FrontSide: closed parts, whose
 * back faces never show; DoubleSide: open ones), lit per vertex by `lights`. */
export function skinMaterial(albedo: number, lights: SkinLights, side: THREE.Side): THREE.ShaderMaterial {
  const c = (hex: number, k = 1) => new THREE.Color(hex).multiplyScalar(k);   // linear
  return new THREE.ShaderMaterial({
    uniforms: {
      albedo: { value: c(albedo) },
      sky: { value: c(lights.sky, lights.hemisphere) },
      ground: { value: c(lights.ground, lights.hemisphere) },
      sun: { value: c(lights.sun, lights.sunIntensity) },
      sunDir: { value: new THREE.Vector3(...lights.sunPosition).normalize() },
    },
    vertexShader: SKIN_VERT, fragmentShader: SKIN_FRAG, side,
    defines: side === THREE.FrontSide ? {} : { TWO_SIDED: "" },
  });
}

export function matrixFromRows(m: number[][]): THREE.Matrix4 {
  const out = new THREE.Matrix4();
  out.set(m[0][0], m[0][1], m[0][2], m[0][3], m[1][0], m[1][1], m[1][2], m[1][3],
          m[2][0], m[2][1], m[2][2], m[2][3], m[3][0], m[3][1], m[3][2], m[3][3]);
  return out;
}

/** A camera whose projection is a given clip matrix (world → clip; no view matrix). */
export class ClipCamera extends THREE.Camera {
  setClip(rows: number[][]): void {
    this.projectionMatrix.copy(matrixFromRows(rows));
    this.projectionMatrixInverse.copy(this.projectionMatrix).invert();
    this.matrixWorld.identity();
    this.matrixWorldInverse.identity();
  }

  /** The world ray through NDC (x, y): origin on the near plane, unit direction. */
  ray(x: number, y: number): THREE.Ray {
    const a = new THREE.Vector3(x, y, -1).applyMatrix4(this.projectionMatrixInverse);
    const b = new THREE.Vector3(x, y, 1).applyMatrix4(this.projectionMatrixInverse);
    return new THREE.Ray(a, b.sub(a).normalize());
  }
}

const OVERLAY_FRAG = `
uniform sampler2D mask;
uniform vec2 texel;
uniform vec4 fill;
uniform vec3 outline;
varying vec2 vUv;
void main() {
  float c = texture2D(mask, vUv).r;
  float lo = c, hi = c;
  for (int i = -1; i <= 1; i++) for (int j = -1; j <= 1; j++) {
    float s = texture2D(mask, vUv + vec2(float(i), float(j)) * texel * 1.5).r;
    lo = min(lo, s); hi = max(hi, s);
  }
  if (hi - lo > 0.5) { gl_FragColor = vec4(outline, 1.0); return; }
  gl_FragColor = c > 0.5 ? fill : vec4(0.0);
}`;
const OVERLAY_VERT = `varying vec2 vUv; void main() { vUv = uv; gl_Position = vec4(position.xy, 0.0, 1.0); }`;

/**
 * The model over a sketch (as the match sheet draws it): the mesh's coverage rendered into
 * a mask, then composited as a translucent fill with a red outline where the mask changes.
 */
export class OverlayPass {
  readonly target: THREE.WebGLRenderTarget;
  private quad: THREE.Mesh;
  private scene2 = new THREE.Scene();
  private cam2 = new THREE.OrthographicCamera(-1, 1, 1, -1, 0, 1);
  private material: THREE.ShaderMaterial;

  constructor(width: number, height: number) {
    this.target = new THREE.WebGLRenderTarget(width, height, { depthBuffer: true });
    this.material = new THREE.ShaderMaterial({
      uniforms: {
        mask: { value: this.target.texture }, texel: { value: new THREE.Vector2(1 / width, 1 / height) },
        fill: { value: new THREE.Vector4(0.55, 0.7, 0.95, 0.3) },
        outline: { value: new THREE.Vector3(0.86, 0.16, 0.10) },
      },
      vertexShader: OVERLAY_VERT, fragmentShader: OVERLAY_FRAG, transparent: true,
      depthTest: false, depthWrite: false,
    });
    this.quad = new THREE.Mesh(new THREE.PlaneGeometry(2, 2), this.material);
    this.scene2.add(this.quad);
  }

  setSize(width: number, height: number): void {
    this.target.setSize(width, height);
    (this.material.uniforms.texel.value as THREE.Vector2).set(1 / width, 1 / height);
  }

  render(r: THREE.WebGLRenderer, scene: THREE.Scene, camera: THREE.Camera): void {
    r.setRenderTarget(this.target);
    r.setClearColor(0x000000, 0);
    r.clear();
    r.render(scene, camera);
    r.setRenderTarget(null);
    r.setClearColor(0x000000, 0);
    r.clear();
    r.render(this.scene2, this.cam2);
  }
}

/** Human words for a viewpoint (unit vector from the character toward the camera). */
export function viewpointWords(v: number[]): string {
  const [x, y, z] = v;
  const az = (Math.atan2(x, z) * 180) / Math.PI;     // 0 front, +90 the character's left
  const el = (Math.asin(Math.max(-1, Math.min(1, y))) * 180) / Math.PI;
  const side = Math.abs(az) < 22.5 ? "front" : Math.abs(az) > 157.5 ? "back"
    : Math.abs(az) < 67.5 ? (az > 0 ? "front-left" : "front-right")
      : Math.abs(az) < 112.5 ? (az > 0 ? "left side" : "right side")
        : (az > 0 ? "back-left" : "back-right");
  const height = el > 60 ? "from above" : el > 20 ? "a little from above"
    : el < -60 ? "from below" : el < -20 ? "a little from below" : "at eye level";
  if (Math.abs(el) > 75) return `${height} (azimuth ${az.toFixed(0)}°)`;
  return `${side}, ${height} (azimuth ${az.toFixed(0)}°, elevation ${el.toFixed(0)}°)`;
}
