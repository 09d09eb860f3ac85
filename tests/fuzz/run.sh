#!/usr/bin/env bash
# Runs one libFuzzer target: tests/fuzz/run.sh BUILD_DIR TARGET SECONDS [MAX_RUNS]
#   TARGET is plot3d, csv, vtk, vtu (the vtk_xml reader), cgns, exodus, fit, merge or kernels (the binary BUILD_DIR/bin/fuzz_TARGET,
#   cmake -DEGK_FUZZ=ON). Inputs are at most 4096 bytes, but merge's (two VDB files of ~30 KB and up: OpenVDB
#   writes each grid's top node masks raw, 8 KiB), kernels' (lines past the reader's 8 KiB buffer) and
#   cgns's and exodus's (HDF5 and netCDF files of the seed corpus, up to ~40 KB; each input is read by the
#   library in a child process, so runs are slower).
# The committed seeds (tests/fuzz/corpus/TARGET) are copied to BUILD_DIR/fuzz/TARGET/corpus, which grows;
# crashes go to BUILD_DIR/fuzz/TARGET/ (crash-*, leak-*, oom-*, timeout-*). The regression inputs in
# tests/fuzz/regressions/TARGET are replayed first. Exit status non-zero on any finding.
set -euo pipefail
build=$1 target=$2 seconds=$3 runs=${4:--1}
here=$(cd "$(dirname "$0")" && pwd)
work=$build/fuzz/$target
mkdir -p "$work/corpus"
cp -n "$here/corpus/$target/"* "$work/corpus/" 2> /dev/null || true
binary=$build/bin/fuzz_$target
case $target in
  merge) max_len=131072 ;;
  kernels) max_len=20000 ;;
  cgns | exodus) max_len=65536 ;;
  *) max_len=4096 ;;
esac
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
limits=""
if [ "$target" = cgns ] || [ "$target" = exodus ]; then
  # The library runs in a forked child, which inherits libFuzzer's malloc-limit hook: an allocation the
  # library makes from a hostile header would be written as an oom-* finding by the child although the
  # parent only sees a refusal. Here ASan refuses such an allocation (NULL, as the release build's
  # address-space limit does) before the hook's larger limit sees it.
  ASAN_OPTIONS=$ASAN_OPTIONS:allocator_may_return_null=1:max_allocation_size_mb=1024
  limits="-malloc_limit_mb=4096"
fi
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
if [ -d "$here/regressions/$target" ] && [ -n "$(ls -A "$here/regressions/$target")" ]; then
  "$binary" -rss_limit_mb=2048 "$here/regressions/$target/"* 2>&1 | tail -2
fi
"$binary" -max_total_time="$seconds" -runs="$runs" -rss_limit_mb=2048 $limits -timeout=20 -max_len=$max_len \
  -print_final_stats=1 -artifact_prefix="$work/" "$work/corpus" 2>&1 | tee "$work/log.txt" |
  grep -E "^(#[0-9]+ *(DONE|pulse))|^stat::|ERROR|SUMMARY|Test unit written" || true
! ls "$work"/crash-* "$work"/leak-* "$work"/oom-* "$work"/timeout-* > /dev/null 2>&1
