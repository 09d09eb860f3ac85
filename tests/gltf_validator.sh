#!/usr/bin/env bash
# The Khronos glTF validator (npm gltf-validator, installed by setup.sh into build/node) on the default
# (merged), the --gltf-instancing and the --gltf-splats glb of Blunt Fin (or of the embedded demo where
# ../shared/data is absent): 0 errors and 0 warnings on each. The validator (2.0.0-dev.3.10, the newest)
# knows neither EXT_mesh_gpu_instancing nor KHR_gaussian_splatting (it says so as an info), and it reports
# each of KHR_gaussian_splatting's attribute semantics (named "KHR_gaussian_splatting:...", which it
# takes for invalid glTF 2.0 names) as MESH_PRIMITIVE_INVALID_ATTRIBUTE: for the splat file those errors,
# and only those, are set apart and must be exactly the extension's four semantics. tests/test_gltf.cpp
# checks both extensions' contents.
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
"$egk" $command "${input[@]}" --gltf-splats -o "$out/${name}_splats.glb" > /dev/null
passed=0 failed=0
splat_semantics='"unknown_semantics":["KHR_gaussian_splatting:OPACITY","KHR_gaussian_splatting:ROTATION","KHR_gaussian_splatting:SCALE","KHR_gaussian_splatting:SH_DEGREE_0_COEF_0"]'
for file in "$out/$name.glb" "$out/${name}_instancing.glb" "$out/${name}_splats.glb"; do
  prefix=()
  [ "$file" = "$out/${name}_splats.glb" ] && prefix=("KHR_gaussian_splatting:")
  report=$(NODE_PATH="$node_modules" node "$script_dir/gltf_validate.js" "$file" "${prefix[@]}")
  echo "$(basename "$file") ($(stat -c %s "$file") bytes): $report"
  if [[ $report == *'"errors":0,"warnings":0,'* ]] && { [ ${#prefix[@]} -eq 0 ] || [[ $report == *"$splat_semantics"* ]]; }; then
    passed=$((passed + 1))
  else
    failed=$((failed + 1))
  fi
done
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
