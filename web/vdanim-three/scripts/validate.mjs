// The Khronos glTF validator (npm gltf-validator, from web/'s lock file) over glTF files:
//   node scripts/validate.mjs FILE.glb [FILE.gltf ...]
// prints one JSON object {file: {errors, warnings, infos, hints, messages: [...]}} and exits
// 0 when every file has no error and no warning, 1 otherwise (2 on a bad command line).
import { readFile } from "node:fs/promises";
import { dirname, resolve } from "node:path";
import validator from "gltf-validator";

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node scripts/validate.mjs FILE.glb|FILE.gltf ...");
  process.exit(2);
}
const out = {};
let bad = false;
for (const file of files) {
  const data = new Uint8Array(await readFile(file));
  const report = await validator.validateBytes(data, {
    uri: file,
    maxIssues: 200,
    externalResourceFunction: (uri) =>
      readFile(resolve(dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const i = report.issues;
  out[file] = {
    validator: report.validatorVersion,
    errors: i.numErrors, warnings: i.numWarnings, infos: i.numInfos, hints: i.numHints,
    messages: i.messages.map((m) => ({ code: m.code, severity: m.severity, message: m.message, pointer: m.pointer })),
  };
  if (i.numErrors > 0 || i.numWarnings > 0) bad = true;
}
console.log(JSON.stringify(out, null, 1));
process.exit(bad ? 1 : 0);
