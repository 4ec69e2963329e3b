#!/usr/bin/env bash
# Installs the Node tools the tests use (tools/node/package.json and its lock
# file: the Khronos glTF validator) into build/node with `npm ci`, and Node.js
# itself when it is missing (tools/system_deps.sh --node). Without node and
# npm, or when the npm registry cannot be reached, it says so and succeeds:
# the validator test then skips and says why.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=build/node
if [ -d "$dest/node_modules/gltf-validator" ] && cmp -s tools/node/package-lock.json "$dest/package-lock.json"; then
  exit 0
fi
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  bash tools/system_deps.sh --node
fi
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  echo "gplvm_ik: node and npm are not installed: the glTF validator test will be skipped" >&2
  exit 0
fi
mkdir -p "$dest"
cp tools/node/package.json tools/node/package-lock.json "$dest/"
if ! (cd "$dest" && npm ci --no-audit --no-fund --loglevel=error >/dev/null); then
  echo "gplvm_ik: npm could not install the glTF validator: its test will be skipped" >&2
fi
