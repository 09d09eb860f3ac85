#!/usr/bin/env bash
# Export times (docs/benchmarks.md): `seconds.export` of `egk fit BF -o FILE --json`, one fit per
# run and output, median of REPEATS runs, with the file size.
#   examples/bench/export.sh [DATA_DIR] [OUT_DIR] [REPEATS]
set -euo pipefail
data=${1:-../shared/data} out=${2:-build/export-bench} repeats=${3:-3}
egk=$(cd "$(dirname "$0")/../.." && pwd)/build/bin/egk
mkdir -p "$out"
echo "| output | median s | size MB |"
echo "|---|---|---|"
for spec in "bf.vdb" "bf_whole.vdb --no-inside-only" "bf.glb" "bf.glb --gltf-instancing" "bf.ply" "bf.vtu" "bf.vtk"; do
  set -- $spec; file=$1; shift
  times=()
  for ((r = 0; r < repeats; ++r)); do
    times+=("$("$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" "$@" -o "$out/$file" --json |
      /usr/bin/python3 -c "import json, sys; print(json.load(sys.stdin)['seconds']['export'])")")
  done
  median=$(printf '%s\n' "${times[@]}" | sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}')
  echo "| \`$spec\` | $median | $(( $(stat -c %s "$out/$file") / 1000000 )) |"
done
