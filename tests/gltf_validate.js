const fs = require('fs');
const validator = require("gltf-validator"); // resolved through NODE_PATH (build/node/node_modules)
const data = new Uint8Array(fs.readFileSync(process.argv[2]));
validator.validateBytes(data, {maxIssues: 20}).then((report) => {
  console.log(JSON.stringify({errors: report.issues.numErrors, warnings: report.issues.numWarnings, infos: report.issues.numInfos, messages: report.issues.messages.slice(0, 10)}));
}).catch((e) => { console.error(e); process.exit(2); });
