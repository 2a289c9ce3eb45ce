/**
 * vdanim-three's core: view-sphere weights and pose / vertex blending for a view-dependent
 * character exported by vdanim, in plain TypeScript (no three.js, DOM or Node dependency).
 * Numbers agree with vdanim's Python on the shared test vectors (test/vectors, 1e-6).
 */
export { InputError } from "./errors.js";
export {
  FIELDS,
  KINDS,
  SHARPENING,
  VIEW_SPHERE_DATA_VERSION,
  ViewSphere,
  parseViewSphereData,
  sharpenAngular,
  sharpenPower,
  snapWeights,
  unitDirection,
} from "./viewsphere.js";
export type { Kind, NumberArray, Sharpening, ViewSphereData, Weights } from "./viewsphere.js";
export {
  KeyPoses,
  SMALL_ANGLE,
  WEIGHT_SUM_TOL,
  ZERO_LENGTH,
  blendVertices,
  checkKeyWeights,
  interpolatePoses,
  quatBlend,
  quatSlerp,
} from "./blend.js";
export type { Pose, PoseBuffer } from "./blend.js";
