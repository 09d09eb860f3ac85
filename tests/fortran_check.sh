#!/usr/bin/env bash
# examples/fortran (module egk from gfortran) against the C API: tests/fortran_compare.c.
set -euo pipefail
example=$1 compare=$2 out=$3
mkdir -p "$out"
"$example" "$out/fortran_kernels.txt" "$out/fortran_kernels.csv"
[ "$(wc -l < "$out/fortran_kernels.csv")" -eq 1081 ] || { echo "the csv export from Fortran is incomplete"; exit 1; }
"$compare" "$out/fortran_kernels.txt"
