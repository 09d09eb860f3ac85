#!/usr/bin/env bash
# mpirun -np 1 (the serial reference), -np 2 and -np 3 (oversubscribed on 2 cores) of examples/mpi;
# egk merge of the ranks' VDB files; tests/mpi_compare.cpp checks kernels (1e-9) and volumes (1e-6).
set -euo pipefail
egk=$1 example=$2 compare=$3 out=$4
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1  # CI runs as root
export OMPI_MCA_rmaps_base_oversubscribe=1
rm -rf "$out" && mkdir -p "$out/serial" "$out/np2" "$out/np3"
mpirun -np 1 "$example" "$out/serial"
passed=0 failed=0
for ranks in 2 3; do
  mpirun -np $ranks --oversubscribe "$example" "$out/np$ranks"
  "$egk" merge "$out/np$ranks"/rank*.vdb -o "$out/np$ranks/merged.vdb"
  if "$compare" "$out/serial" "$out/np$ranks" $ranks; then passed=$((passed + 1)); else failed=$((failed + 1)); fi
done
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
