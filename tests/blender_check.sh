#!/usr/bin/env bash
# Real client: Debian's Blender 3.4 imports egk's glb and vdb of Blunt Fin (or of the demo where
# ../shared/data is absent) headless, checks objects, bounding box and grids, and renders with Cycles.
set -euo pipefail
egk=$1 data=$2 out=$3
script_dir=$(cd "$(dirname "$0")" && pwd)
command -v blender > /dev/null || { echo "blender is not installed (run ./setup.sh)"; exit 1; }
if [ -r "$data/bluntfinxyz.bin" ]; then
  "$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" -o "$out/bl.csv" -o "$out/bl.glb" -o "$out/bl.vdb" > /dev/null
else
  echo "NOTE: $data is absent: using the demo"
  "$egk" demo -o "$out/bl.csv" -o "$out/bl.glb" -o "$out/bl.vdb" > /dev/null
fi
# centres' bounding box and the largest semi-axis, from the kernel CSV
read -r lx ly lz hx hy hz reach < <(awk -F, 'NR > 1 { for (a = 0; a < 3; ++a) { v = $(2 + a); if (NR == 2 || v < lo[a]) lo[a] = v; if (NR == 2 || v > hi[a]) hi[a] = v }
  if ($6 > r) r = $6 } END { printf "%.9g %.9g %.9g %.9g %.9g %.9g %.9g\n", lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], r }' "$out/bl.csv")
rm -f "$out/blender.png"
blender -b --factory-startup -noaudio --python-exit-code 1 --python "$script_dir/blender_import.py" -- \
  "$out/bl.glb" "$out/bl.vdb" "$out/blender.png" "$lx" "$ly" "$lz" "$hx" "$hy" "$hz" "$reach" 2>&1 | grep -E "^blender:|Error|error|Traceback|Assertion" || true
[ -s "$out/blender.png" ] || { echo "0 passed, 1 failed"; exit 1; }
echo "1 passed, 0 failed"
