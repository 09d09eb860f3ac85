#!/usr/bin/env bash
# The Exodus II reader against files written by the Exodus library (tests/exodus_write_sample.c):
#   readers_exodus.sh EGK WRITER COMPARE TMP
# Hexahedra with 2 time steps, 2 nodal variables and an element variable read as written
# (tests/reader_compare.py) at the step and variable asked for; a step beyond the file's, a 2-D file, cell
# centres of a nodal variable and a truncated file are refused with a message, never a crash.
set -euo pipefail
egk=$1 writer=$2 compare=$3 tmp=$4
source "$(dirname "$0")/reader_checks.sh"

f=$work/hex.exo
"$writer" hex "$f"
check default_step0 fit_compare "$f" "$f.temp0.csv" "$f.counts"
check step1 fit_compare "$f" "$f.temp1.csv" "$f.counts" --step 1
check last_step fit_compare "$f" "$f.temp1.csv" "$f.counts" --step last
check speed_by_name fit_compare "$f" "$f.speed1.csv" "$f.counts" --variable speed --step 1
check speed_by_index fit_compare "$f" "$f.speed1.csv" "$f.counts" --variable 1 --step 1
check stress_average fit_compare "$f" "$f.stress1.csv" "$f.counts" --variable stress --step 1
check stress_centers fit_compare "$f" "$f.centers1.csv" - --cell-data centers --step 1

check step_beyond refused "step 2 does not exist: the file has 2 time steps (0 to 1)" "$f" --step 2
check nodal_centers refused "variable temp is nodal: cell_data centers does not apply" "$f" --variable temp \
  --cell-data centers
"$writer" flat "$work/flat.exo"
check flat_refused refused "the file is 2-D: egk reads 3-D Exodus II files only" "$work/flat.exo"
size=$(stat -c %s "$f")
head -c $((size / 2)) "$f" > "$work/truncated.exo"
check truncated refused "truncated.exo: " "$work/truncated.exo"
printf 'not netcdf\n' > "$work/text.exo"
check no_signature refused "not an Exodus II file" "$work/text.exo"
echo "readers_exodus: $fails failed"
[ "$fails" -eq 0 ]
