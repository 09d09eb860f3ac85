#!/usr/bin/env bash
# Real client: the ParaView plugin (egk_paraview_plugin.xml, made by the build from examples/paraview) in Debian's ParaView 5.11,
# pvbatch under xvfb-run, on Blunt Fin through the Python package of the build tree; checked against the
# CLI's kernel CSV of the same input (tests/paraview_plugin.py).
#   tests/paraview_plugin_check.sh EGK PLUGIN.xml PYTHON_PACKAGE_FOLDER DATA OUT
set -euo pipefail
egk=$1 plugin=$2 package=$3 data=$4 out=$5
script_dir=$(cd "$(dirname "$0")" && pwd)
for tool in pvbatch xvfb-run xauth; do
  command -v "$tool" > /dev/null || { echo "$tool is not installed (run ./setup.sh)"; exit 1; }
done
[ -r "$data/bluntfinxyz.bin" ] || { echo "the plugin test needs Blunt Fin in $data"; exit 1; }
rm -rf "$out" && mkdir -p "$out/tmp"
"$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" -o "$out/reference.csv" > /dev/null
status=0
TMPDIR="$out/tmp" xvfb-run -a -s "-noreset -screen 0 1280x1024x24" \
  pvbatch --dr --no-mpi "$script_dir/paraview_plugin.py" "$plugin" "$package" "$data/bluntfinxyz.bin" \
  "$data/bluntfinq.bin" "$out/reference.csv" "$out" > "$out/pvbatch.log" 2>&1 || status=$?
grep -E "^(ok|FAIL)|passed|Traceback" "$out/pvbatch.log" || true
if [ "$status" -ne 0 ] || ! grep -q "^paraview_plugin: 1 passed, 0 failed$" "$out/pvbatch.log"; then
  tail -20 "$out/pvbatch.log"
  echo "pvbatch exited with $status (log: $out/pvbatch.log)"
  exit 1
fi
