#!/usr/bin/env bash
# Real client: Debian's Blender 3.4 imports egk's glb and vdb of Blunt Fin (or of the demo where
# ../shared/data is absent) headless, checks objects, bounding box and grids, and renders with Cycles; then
# renders the default VDB alone from above and checks that it stays within the mesh's outline
# (blender_vdb_outline.py), and that a VDB of the kernels' whole support does not (the control).
set -euo pipefail
egk=$1 data=$2 out=$3
script_dir=$(cd "$(dirname "$0")" && pwd)
command -v blender > /dev/null || { echo "blender is not installed (run ./setup.sh)"; exit 1; }
if [ -r "$data/bluntfinxyz.bin" ]; then
  "$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" -o "$out/bl.csv" -o "$out/bl.glb" -o "$out/bl.vdb" > /dev/null
  "$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" --no-inside-only -o "$out/bl_whole.vdb" > /dev/null
else
  echo "NOTE: $data is absent: using the demo"
  "$egk" demo -o "$out/bl.csv" -o "$out/bl.glb" -o "$out/bl.vdb" > /dev/null
  "$egk" demo --no-inside-only -o "$out/bl_whole.vdb" > /dev/null
fi
dims="40 32 32"  # Blunt Fin's grid, and the demo's
# centres' bounding box and the largest semi-axis, from the kernel CSV
read -r lx ly lz hx hy hz reach < <(awk -F, 'NR > 1 { for (a = 0; a < 3; ++a) { v = $(2 + a); if (NR == 2 || v < lo[a]) lo[a] = v; if (NR == 2 || v > hi[a]) hi[a] = v }
  if ($6 > r) r = $6 } END { printf "%.9g %.9g %.9g %.9g %.9g %.9g %.9g\n", lo[0], lo[1], lo[2], hi[0], hi[1], hi[2], r }' "$out/bl.csv")
rm -f "$out/blender.png"
blender -b --factory-startup -noaudio --python-exit-code 1 --python "$script_dir/blender_import.py" -- \
  "$out/bl.glb" "$out/bl.vdb" "$out/blender.png" "$lx" "$ly" "$lz" "$hx" "$hy" "$hz" "$reach" 2>&1 | grep -E "^blender:|Error|error|Traceback|Assertion" || true
[ -s "$out/blender.png" ] || { echo "0 passed, 1 failed"; exit 1; }
# The default VDB renders within the mesh's outline; the whole-support one (the control) does not.
for run in "bl.vdb inside" "bl_whole.vdb outside"; do
  set -- $run
  rm -f "$out/outline.png"
  blender -b --factory-startup -noaudio --python-exit-code 1 --python "$script_dir/blender_vdb_outline.py" -- \
    "$out/$1" "$out/bl.csv" "$out/outline.png" "$2" $dims > "$out/outline.log" 2>&1 ||
    { grep -E "^blender:|Error|Traceback|Assertion" "$out/outline.log"; echo "1 passed, 1 failed"; exit 1; }
  grep -E "^blender:" "$out/outline.log"
done
echo "2 passed, 0 failed"
