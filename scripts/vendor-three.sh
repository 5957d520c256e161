#!/usr/bin/env bash
# Rebuilds biped/assets/three.min.js, the part of three.js gait.html uses (see
# biped/assets/three-entry.js), from the npm registry's `three` package: npm installs three and
# esbuild into target/npm, esbuild bundles, tree-shakes and minifies into one IIFE defining the
# global THREE, keeping three's licence header. The result is committed, so gait.html opens
# offline and nothing of this runs at build or test time.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
THREE_VERSION=0.187.0
ESBUILD_VERSION=0.25.12
npm_dir="$root/target/npm"
mkdir -p "$npm_dir"
npm install --silent --no-save --no-package-lock --prefix "$npm_dir" \
  "three@$THREE_VERSION" "esbuild@$ESBUILD_VERSION"
NODE_PATH="$npm_dir/node_modules" "$npm_dir/node_modules/.bin/esbuild" "$root/biped/assets/three-entry.js" \
  --bundle --minify --format=iife --global-name=THREE --legal-comments=inline \
  --target=es2020 --log-level=warning \
  --banner:js="/* three.js r${THREE_VERSION#0.} (npm three@$THREE_VERSION), the parts gait.html uses, bundled by scripts/vendor-three.sh. */" \
  --outfile="$root/biped/assets/three.min.js"
cp "$npm_dir/node_modules/three/LICENSE" "$root/biped/assets/three.LICENSE"
grep -q "@license" "$root/biped/assets/three.min.js" || { echo "three's licence header is missing" >&2; exit 1; }
ls -l "$root/biped/assets/three.min.js"
