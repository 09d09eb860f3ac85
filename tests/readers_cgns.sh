#!/usr/bin/env bash
# The CGNS reader against files written by the CGNS library (tests/cgns_write_sample.c):
#   readers_cgns.sh EGK WRITER COMPARE DATA_DIR TMP
# Blunt Fin as one structured zone fits to the same kernels, byte for byte, as the PLOT3D original (skipped,
# exit 77, without the data); two zones sharing a face and an unstructured zone of mixed cells read as
# written (tests/reader_compare.py); steps, cell_data on a vertex field and a truncated file are refused
# with a message, never a crash.
set -euo pipefail
egk=$1 writer=$2 compare=$3 data=$4 tmp=$5
source "$(dirname "$0")/reader_checks.sh"

"$writer" zones "$work/zones.cgns"
check two_zones fit_compare "$work/zones.cgns" "$work/zones.cgns.expected.csv" "$work/zones.cgns.counts" --variable Pressure
check two_zones_index fit_compare "$work/zones.cgns" "$work/zones.cgns.expected.csv" "$work/zones.cgns.counts" --variable 1
"$writer" mixed "$work/mixed.cgns"
check mixed_average fit_compare "$work/mixed.cgns" "$work/mixed.cgns.expected.csv" "$work/mixed.cgns.counts" --variable Heat
check mixed_centers fit_compare "$work/mixed.cgns" "$work/mixed.cgns.centers.csv" - --cell-data centers

check step_refused refused "step 2 does not exist" "$work/zones.cgns" --step 2
check centers_refused refused "is at the vertices: cell_data centers does not apply" "$work/mixed.cgns" \
  --variable Temperature --cell-data centers
check unknown_variable refused "no FlowSolution field 'Velocity' (the file has Density, Pressure" "$work/zones.cgns" \
  --variable Velocity
size=$(stat -c %s "$work/zones.cgns")
head -c $((size / 2)) "$work/zones.cgns" > "$work/truncated.cgns"
check truncated refused "truncated.cgns: " "$work/truncated.cgns"
printf 'CGNS? no\n' > "$work/text.cgns"
check no_signature refused "not a CGNS file" "$work/text.cgns"

if [ -f "$data/bluntfinxyz.bin" ] && [ -f "$data/bluntfinq.bin" ]; then
  "$writer" bluntfin "$work/bf.cgns" "$data/bluntfinxyz.bin" "$data/bluntfinq.bin"
  bluntfin() {
    "$egk" fit "$work/bf.cgns" -o "$work/a.csv" > /dev/null
    "$egk" fit "$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin" -o "$work/b.csv" > /dev/null
    cmp "$work/a.csv" "$work/b.csv" && echo "$(($(wc -l < "$work/a.csv") - 1)) kernels, identical bytes"
  }
  check bluntfin_identical bluntfin
else
  echo "skip: Blunt Fin (no $data/bluntfinxyz.bin)"
  [ "$fails" -eq 0 ] && exit 77
fi
echo "readers_cgns: $fails failed"
[ "$fails" -eq 0 ]
