#!/usr/bin/env bash
# Real client: the Blender add-on (examples/blender/egk_importer, zipped by the build) in Debian's Blender
# 3.4, headless: installed from the zip and enabled as a user does, File > Import > Irregular volume (egk)
# run on Blunt Fin (or on a PLOT3D file of the demo grid where ../shared/data is absent) through the
# Python package of the build tree, then the objects, grids, material and a small render are checked
# (tests/blender_addon.py). Blender's user folders are kept under OUT, never in the home folder. Needs
# Blunt Fin in DATA (../shared/data): the add-on imports a file, and the demo is not one.
#   tests/blender_addon_check.sh EGK ADDON.zip PYTHON_PACKAGE_FOLDER DATA OUT
set -euo pipefail
egk=$1 addon=$2 package=$3 data=$4 out=$5
script_dir=$(cd "$(dirname "$0")" && pwd)
command -v blender > /dev/null || { echo "blender is not installed (run ./setup.sh)"; exit 1; }
[ -s "$addon" ] || { echo "no add-on zip at $addon"; exit 1; }
rm -rf "$out" && mkdir -p "$out/config" "$out/scripts"
export BLENDER_USER_CONFIG=$out/config BLENDER_USER_SCRIPTS=$out/scripts
[ -r "$data/bluntfinxyz.bin" ] || { echo "the add-on test needs Blunt Fin in $data"; exit 1; }
xyz=$data/bluntfinxyz.bin q=$data/bluntfinq.bin
# The kernel count the glb carries: one ellipsoid per distinct point (egk fit's unique_points).
unique=$("$egk" fit "$xyz" --q "$q" --json -o "$out/reference.csv" | sed -n 's/.*"unique_points": \([0-9]*\).*/\1/p')
[ -n "$unique" ] || { echo "no unique_points in egk fit --json"; exit 1; }
blender -b --factory-startup -noaudio --python-exit-code 1 --python "$script_dir/blender_addon.py" -- \
  "$addon" "$package" "$xyz" "$q" "$out/addon.png" "$unique" > "$out/blender.log" 2>&1 ||
  { grep -E "^blender:|Error|error|Traceback|Assertion|File \"" "$out/blender.log" | tail -20; echo "0 passed, 1 failed"; exit 1; }
grep -E "^blender:" "$out/blender.log"
[ -s "$out/addon.png" ] || { echo "no render"; echo "0 passed, 1 failed"; exit 1; }
echo "1 passed, 0 failed"
