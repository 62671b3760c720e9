// Validates one .glb/.gltf with the Khronos glTF validator and prints its report as JSON.
// Exit status: 0 when the report has no errors, 1 when it has, 2 on usage or I/O problems.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

async function main() {
  const file = process.argv[2];
  if (!file) {
    console.error('usage: node validate.js FILE.glb');
    return 2;
  }
  const data = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(data, {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: () => Promise.reject(new Error('external resources are not expected')),
  });
  console.log(JSON.stringify({
    errors: report.issues.numErrors,
    warnings: report.issues.numWarnings,
    infos: report.issues.numInfos,
    messages: report.issues.messages,
  }, null, 2));
  return report.issues.numErrors === 0 ? 0 : 1;
}

main().then((code) => process.exit(code), (err) => {
  console.error(String(err));
  process.exit(2);
});
