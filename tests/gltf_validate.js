// node gltf_validate.js FILE [SEMANTIC_PREFIX]: the Khronos validator's counts for FILE as one JSON line.
// With SEMANTIC_PREFIX (e.g. "KHR_gaussian_splatting:"), the MESH_PRIMITIVE_INVALID_ATTRIBUTE errors of
// attributes named with that prefix (an extension's semantics this validator does not know) are counted
// apart as unknown_semantics and listed by name; "errors" counts every other error.
const fs = require('fs');
const validator = require("gltf-validator"); // resolved through NODE_PATH (build/node/node_modules)
const [file, prefix] = process.argv.slice(2);
const data = new Uint8Array(fs.readFileSync(file));
validator.validateBytes(data, {maxIssues: 1000}).then((report) => {
  const unknown = prefix === undefined ? [] : report.issues.messages.filter((m) =>
      m.severity === 0 && m.code === 'MESH_PRIMITIVE_INVALID_ATTRIBUTE' && m.pointer.includes(`/attributes/${prefix}`));
  const result = {errors: report.issues.numErrors - unknown.length, warnings: report.issues.numWarnings,
                  infos: report.issues.numInfos};
  if (prefix !== undefined) result.unknown_semantics = unknown.map((m) => m.pointer.split('/attributes/')[1]).sort();
  result.messages = report.issues.messages.filter((m) => !unknown.includes(m)).slice(0, 10);
  console.log(JSON.stringify(result));
}).catch((e) => { console.error(e); process.exit(2); });
