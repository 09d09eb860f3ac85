#!/usr/bin/env bash
# Real client: Debian's ParaView 5.11 (pvbatch under xvfb-run) loads egk's .vtu and .vtk of Blunt Fin (or
# of the demo where ../shared/data is absent), runs the Tensor Glyph and Point Gaussian recipes of
# docs/plugins.md as written, checks the glyphs' bounds against the kernel CSV and renders PNGs into OUT.
# Usage: paraview_check.sh EGK DATA_DIR OUT_DIR PLUGINS_MD
set -euo pipefail
egk=$1 data=$2 out=$3 docs=$4
script_dir=$(cd "$(dirname "$0")" && pwd)
for tool in pvbatch xvfb-run xauth; do
  command -v "$tool" > /dev/null || { echo "$tool is not installed (run ./setup.sh)"; exit 1; }
done
mkdir -p "$out"
rm -f "$out"/pv.* "$out"/paraview_*.png
if [ -r "$data/bluntfinxyz.bin" ]; then
  "$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" -o "$out/pv.csv" -o "$out/pv.vtu" \
    -o "$out/pv.vtk" > /dev/null
else
  echo "NOTE: $data is absent: using the demo"
  "$egk" demo -o "$out/pv.csv" -o "$out/pv.vtu" -o "$out/pv.vtk" > /dev/null
fi
# -noreset: by default the X server resets when its last client disconnects, and pvbatch, which connects
# more than once, then fails now and then with "bad X server connection". TMPDIR keeps xvfb-run's
# authority file in OUT.
mkdir -p "$out/tmp"
status=0
TMPDIR="$out/tmp" xvfb-run -a -s "-noreset -screen 0 1280x1024x24" \
  pvbatch --dr --no-mpi "$script_dir/paraview_check.py" "$docs" "$out/pv.csv" "$out" "$out/pv.vtu" \
  "$out/pv.vtk" > "$out/pvbatch.log" 2>&1 || status=$?
cat "$out/pvbatch.log"
if grep -q "No module named 'paraview'" "$out/pvbatch.log"; then
  echo "ParaView's Python modules (Debian: python3-paraview) are not installed (run ./setup.sh)"
  exit 1
fi
if [ "$status" -ne 0 ] || ! grep -q "^paraview_check: [1-9][0-9]* passed, 0 failed$" "$out/pvbatch.log"; then
  echo "pvbatch exited with $status (log: $out/pvbatch.log)"
  exit 1
fi
