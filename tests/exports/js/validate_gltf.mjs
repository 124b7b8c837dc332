// Validate a glTF/GLB file with Khronos' glTF-Validator; prints one JSON line: counts and the first messages.
// usage: node validate_gltf.mjs FILE   (NODE_PATH must reach the gltf-validator package)
import fs from 'fs';
import { createRequire } from 'module';
const require = createRequire(process.env.NODE_PATH ? process.env.NODE_PATH + '/' : import.meta.url);
const validator = require('gltf-validator');
const bytes = new Uint8Array(fs.readFileSync(process.argv[2]));
const report = await validator.validateBytes(bytes, { maxIssues: 200 });
const issues = report.issues;
console.log(JSON.stringify({ errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos,
                             hints: issues.numHints, messages: issues.messages.slice(0, 10) }));
