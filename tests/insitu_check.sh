#!/usr/bin/env bash
# examples/insitu: 6 steps, a warm refit every 3: six numbered VDB files, warm refits below 50 % of the
# cold iterations, and Debian's Blender imports the files as one 6-frame volume sequence.
set -euo pipefail
example=$1 out=$2
script_dir=$(cd "$(dirname "$0")" && pwd)
rm -rf "$out" && mkdir -p "$out"
log=$("$example" "$out" 6 3 2>/dev/null)
echo "$log"
count=$(ls "$out"/insitu_*.vdb | wc -l)
[ "$count" -eq 6 ] || { echo "expected 6 files, got $count"; exit 1; }
percent=$(echo "$log" | sed -n 's/^warm refits: .*cold (\([0-9.]*\) %).*/\1/p')
[ -n "$percent" ] || { echo "no warm-refit summary"; exit 1; }
awk -v p="$percent" 'BEGIN { exit !(p <= 50) }' || { echo "warm refits used $percent % of the cold iterations"; exit 1; }
if command -v blender > /dev/null; then
  blender -b --factory-startup -noaudio --python-exit-code 1 --python "$script_dir/blender_sequence.py" -- "$out" 6 2>&1 |
    grep -E "^blender:|Error|assert" || { echo "blender check failed"; exit 1; }
else
  echo "blender is not installed (run ./setup.sh)"; exit 1
fi
echo "1 passed, 0 failed"
