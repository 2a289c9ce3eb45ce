// The editor's page: built into the Python package (src/vdanim/editor/static), which the
// editor's server serves at / and /assets/ (vdanim.editor.app). Not committed: the set-up
// (`make web-build`, run by `make test` and `make demo`) builds it from the committed lock.
import { defineConfig } from "vitest/config";

export default defineConfig({
  base: "/",
  build: {
    outDir: "../../src/vdanim/editor/static",
    emptyOutDir: true,
    assetsDir: "assets",
    target: "es2020",
    sourcemap: false,
    chunkSizeWarningLimit: 1500,
    modulePreload: { polyfill: false },
  },
  test: {
    include: ["test/**/*.test.ts"],
  },
});
