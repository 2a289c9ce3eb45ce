// The viewer's one-file bundle (three.js, GLTFLoader, OrbitControls, the runtime):
// src/viewer/viewer.ts → dist/viewer.js, an IIFE that `vdanim export --viewer` inlines into
// viewer.html. Licence comments (three.js: MIT) are kept.
import { build } from "esbuild";
import { fileURLToPath } from "node:url";

const here = (p) => fileURLToPath(new URL(p, import.meta.url));
await build({
  entryPoints: [here("../src/viewer/viewer.ts")],
  outfile: here("../dist/viewer.js"),
  bundle: true,
  format: "iife",
  platform: "browser",
  target: "es2020",
  minify: true,
  legalComments: "inline",
  logLevel: "warning",
});
