#!/usr/bin/env bash
# The Khronos glTF validator (npm gltf-validator, installed by setup.sh into build/node) on the glb of
# Blunt Fin (or of the embedded demo where ../shared/data is absent): 0 errors and 0 warnings.
set -euo pipefail
egk=$1 node_modules=$2 data=$3 out=$4
script_dir=$(cd "$(dirname "$0")" && pwd)
[ -d "$node_modules/gltf-validator" ] || { echo "gltf-validator is not installed in $node_modules (run ./setup.sh)"; exit 1; }
if [ -r "$data/bluntfinxyz.bin" ]; then
  "$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" --ghosts -o "$out/bf.glb" > /dev/null
  file="$out/bf.glb"
else
  echo "NOTE: $data is absent: validating the demo's glb instead"
  "$egk" demo -o "$out/demo.glb" > /dev/null
  file="$out/demo.glb"
fi
report=$(NODE_PATH="$node_modules" node "$script_dir/gltf_validate.js" "$file")
echo "$report"
case "$report" in
  *'"errors":0,"warnings":0'*) echo "1 passed, 0 failed" ;;
  *) echo "0 passed, 1 failed"; exit 1 ;;
esac
