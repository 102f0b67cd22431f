// Validate a .glb/.gltf with the Khronos glTF validator (npm package gltf-validator).
// Usage: NODE_PATH=<dir with node_modules> node gltf_validate.mjs FILE
// Prints one JSON line: {"errors": n, "warnings": n, "messages": [...]}.
import fs from 'fs';
import { createRequire } from 'module';
const require = createRequire(process.env.NODE_PATH ? process.env.NODE_PATH + '/' : import.meta.url);
const validator = require('gltf-validator');
const path = process.argv[2];
const bytes = new Uint8Array(fs.readFileSync(path));
const report = await validator.validateBytes(bytes, { uri: path });
console.log(JSON.stringify({
  errors: report.issues.numErrors,
  warnings: report.issues.numWarnings,
  messages: report.issues.messages.slice(0, 20),
}));
