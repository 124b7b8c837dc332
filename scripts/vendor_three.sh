#!/usr/bin/env bash
# Refresh the three.js files the viewer ships (src/text2room/viewer/vendor) from the pinned npm package.
set -euo pipefail
VERSION=0.170.0
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
npm install --silent --no-save --prefix "$tmp" "three@$VERSION"
T="$tmp/node_modules/three"
V=src/text2room/viewer/vendor
cp "$T/build/three.module.min.js" "$T/examples/jsm/loaders/GLTFLoader.js" "$T/examples/jsm/controls/OrbitControls.js" \
   "$T/examples/jsm/utils/BufferGeometryUtils.js" "$V/"
cp "$T/LICENSE" "$V/LICENSE-three.txt"
rm -rf "$tmp"
echo "three $VERSION -> $V"
