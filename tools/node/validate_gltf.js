// The Khronos glTF validator on one file: `node validate_gltf.js NODE_DIR FILE`
// prints the validator's JSON report (NODE_DIR holds node_modules/gltf-validator;
// tools/node_deps.sh installs it into build/node).
"use strict";
const fs = require("fs");
const path = require("path");

const [nodeDir, file] = process.argv.slice(2);
const validator = require(path.join(path.resolve(nodeDir), "node_modules", "gltf-validator"));
const bytes = new Uint8Array(fs.readFileSync(file));
validator
  .validateBytes(bytes, {
    uri: path.basename(file),
    format: file.toLowerCase().endsWith(".glb") ? "glb" : "gltf",
    maxIssues: 0, // all of them
    externalResourceFunction: (uri) => Promise.reject(new Error(`the file refers to another file: ${uri}`)),
  })
  .then((report) => process.stdout.write(JSON.stringify(report, null, 1) + "\n"))
  .catch((error) => {
    process.stderr.write(`${error}\n`);
    process.exit(1);
  });
