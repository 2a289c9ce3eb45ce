// Headless Chromium (Debian's /usr/bin/chromium through playwright-core; no browser download)
// renders a viewer.html that `vdanim export --viewer` wrote:
//   node scripts/browser.mjs SPEC.json
// SPEC.json: {"page": "viewer.html", "size": [w, h], "out": "DIR", "bench": n,
//             "views": [{"eye": [..], "target": [..], "up": [..], "fovDeg": f, "time": t|null}]}
// Each view is rendered as a silhouette (black on white) to DIR/view_NNN.png; stdout is JSON
// {"images": [...], "ms": [runtime script ms per view], "bench": [ms per update] }.
import { mkdtemp, readFile, rm, writeFile } from "node:fs/promises";
import { tmpdir } from "node:os";
import { join, resolve } from "node:path";
import { pathToFileURL } from "node:url";
import { chromium } from "playwright-core";

export const CHROMIUM = process.env.VDANIM_CHROMIUM ?? "/usr/bin/chromium";
export const FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
  "--disable-component-update", "--no-first-run", "--disable-sync", "--enable-unsafe-swiftshader",
  "--use-angle=swiftshader"];

const spec = JSON.parse(await readFile(process.argv[2], "utf8"));
const profile = await mkdtemp(join(tmpdir(), "vdanim-chromium-"));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: CHROMIUM, headless: true, args: FLAGS,
  viewport: { width: spec.size[0], height: spec.size[1] },
});
try {
  const page = context.pages()[0] ?? await context.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  await page.goto(pathToFileURL(resolve(spec.page)).href);
  await page.waitForFunction(() => window.vdanimReady !== undefined);
  await page.evaluate(() => window.vdanimReady);
  if (errors.length) throw new Error(`the page failed: ${errors.join("; ")}`);
  const images = [], ms = [];
  for (const [i, v] of spec.views.entries()) {
    const res = await page.evaluate(([v, size]) => {
      window.vdanim.setCamera({ eye: v.eye, target: v.target, up: v.up, fovDeg: v.fovDeg, aspect: size[0] / size[1] });
      const ms = window.vdanim.render({ silhouette: true, time: v.time ?? undefined, width: size[0], height: size[1] });
      return { ms, png: document.getElementById("view").toDataURL("image/png") };
    }, [v, spec.size]);
    const file = join(spec.out, `view_${String(i).padStart(3, "0")}.png`);
    await writeFile(file, Buffer.from(res.png.split(",")[1], "base64"));
    images.push(file);
    ms.push(res.ms);
  }
  const bench = spec.bench ? await page.evaluate((n) => window.vdanim.bench(n), spec.bench) : [];
  console.log(JSON.stringify({ images, ms, bench }));
} finally {
  await context.close();
  await rm(profile, { recursive: true, force: true });
}
