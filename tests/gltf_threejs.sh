#!/usr/bin/env bash
# three.js's GLTFLoader (npm three, installed by setup.sh into build/node; no network) parses the
# --gltf-splats glb of Blunt Fin (or of the embedded demo where ../shared/data is absent), checked against
# the PLY splats the same run writes: tests/gltf_threejs.mjs.
set -euo pipefail
egk=$1 node_modules=$2 data=$3 out=$4
script_dir=$(cd "$(dirname "$0")" && pwd)
[ -d "$node_modules/three" ] || { echo "three is not installed in $node_modules (run ./setup.sh)"; exit 1; }
if [ -r "$data/bluntfinxyz.bin" ]; then
  input=("$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin") name=bf command=fit
else
  echo "NOTE: $data is absent: checking the demo's splats instead"
  input=() name=demo command=demo
fi
"$egk" $command "${input[@]}" --gltf-splats -o "$out/${name}_splats_three.glb" -o "$out/${name}_splats_three.ply" > /dev/null
node "$script_dir/gltf_threejs.mjs" "$node_modules" "$out/${name}_splats_three.glb" "$out/${name}_splats_three.ply"
