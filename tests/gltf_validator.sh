#!/usr/bin/env bash
# The Khronos glTF validator (npm gltf-validator, installed by setup.sh into build/node) on the default
# (merged) and the --gltf-instancing glb of Blunt Fin (or of the embedded demo where ../shared/data is
# absent): 0 errors and 0 warnings on each. The validator (2.0.0-dev.3.10) does not know
# EXT_mesh_gpu_instancing (it says so as an info); tests/test_gltf.cpp checks that extension's contents.
set -euo pipefail
egk=$1 node_modules=$2 data=$3 out=$4
script_dir=$(cd "$(dirname "$0")" && pwd)
[ -d "$node_modules/gltf-validator" ] || { echo "gltf-validator is not installed in $node_modules (run ./setup.sh)"; exit 1; }
if [ -r "$data/bluntfinxyz.bin" ]; then
  input=("$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin") name=bf command=fit
else
  echo "NOTE: $data is absent: validating the demo's glb instead"
  input=() name=demo command=demo
fi
"$egk" $command "${input[@]}" -o "$out/$name.glb" > /dev/null
"$egk" $command "${input[@]}" --gltf-instancing -o "$out/${name}_instancing.glb" > /dev/null
passed=0 failed=0
for file in "$out/$name.glb" "$out/${name}_instancing.glb"; do
  report=$(NODE_PATH="$node_modules" node "$script_dir/gltf_validate.js" "$file")
  echo "$(basename "$file") ($(stat -c %s "$file") bytes): $report"
  case "$report" in
    *'"errors":0,"warnings":0'*) passed=$((passed + 1)) ;;
    *) failed=$((failed + 1)) ;;
  esac
done
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
