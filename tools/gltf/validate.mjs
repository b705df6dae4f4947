// The Khronos glTF validator over .glb files: prints each file's counts and
// exits 1 if any has an error or a warning (infos and hints are listed).
// Usage: node tools/gltf/validate.mjs FILE.glb...
import fs from 'node:fs';
import validator from 'gltf-validator';

let failed = 0;
for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)));
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  console.log(`${file}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos, ${numHints} hints`);
  for (const m of messages) {
    console.log(`  ${m.code} at ${m.pointer ?? '(file)'}: ${m.message}`);
  }
  if (numErrors > 0 || numWarnings > 0) failed += 1;
}
if (process.argv.length <= 2) {
  console.error('usage: node tools/gltf/validate.mjs FILE.glb...');
  process.exit(2);
}
process.exit(failed ? 1 : 0);
