// Validate a .glb/.gltf with the official Khronos glTF validator and print its report as JSON.
//
//   node tests/js/validate_gltf.mjs FILE.glb
//
// Exit status: 0 when the report has no errors, 1 when it has, 2 when the file could not be read
// or validated at all. The report's `issues` holds numErrors, numWarnings, numInfos, numHints and
// `messages` (code, message, severity 0 error .. 3 hint, pointer).
import { readFile } from 'node:fs/promises';
import { basename } from 'node:path';
import { validateBytes } from 'gltf-validator';

const file = process.argv[2];
if (!file) {
  console.error('usage: node validate_gltf.mjs FILE.glb');
  process.exit(2);
}
try {
  const bytes = new Uint8Array(await readFile(file));
  // maxIssues 0: no limit, so that every message is in the report
  const report = await validateBytes(bytes, { uri: basename(file), maxIssues: 0 });
  console.log(JSON.stringify(report, null, 1));
  process.exit(report.issues.numErrors > 0 ? 1 : 0);
} catch (e) {
  console.error(`validate_gltf: ${file}: ${e}`);
  process.exit(2);
}
