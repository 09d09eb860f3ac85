#!/usr/bin/env bash
# egk's whole test suite (the README's test command runs ./setup.sh && ./check.sh; so does .ci/run):
#   1. the suite on the release build (build/, made by setup.sh)
#   2. the suite again on an AddressSanitizer + UndefinedBehaviorSanitizer build (build-asan/, GCC)
#   3. valgrind memcheck on every CMocka test of the release build (0 errors, no definite leaks)
#   4. the two-threads test on a ThreadSanitizer build (build-tsan/)
#   5. the libFuzzer targets (build-fuzz/, clang): the regression inputs, then a short run of each
# Each step stops the script on a failure. CHECK_STEPS="1 3" runs only some steps; CHECK_FUZZ_SECONDS
# (default 30) sets the fuzz time per target. Sanitizer options and suppressions: tests/sanitizers/.
set -euo pipefail
cd "$(dirname "$0")"
root=$(pwd)
steps=${CHECK_STEPS:-1 2 3 4 5}
jobs=$(nproc)
step() { echo; echo "=== check: $* ($(date +%T))"; }
configure_and_build() {  # DIR, then cmake arguments; builds every target unless TARGETS is set
  local dir=$1
  shift
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo "$@" > "$dir.log" 2>&1 || { cat "$dir.log"; exit 1; }
  cmake --build "$dir" -j"$jobs" ${TARGETS:+--target $TARGETS} >> "$dir.log" 2>&1 || { tail -60 "$dir.log"; exit 1; }
}
supp=$root/tests/sanitizers

if [[ " $steps " == *" 1 "* ]]; then
  step "1/5 the suite (release build)"
  ctest --test-dir build --output-on-failure -j"$jobs" -LE valgrind
fi

if [[ " $steps " == *" 2 "* ]]; then
  step "2/5 the suite under ASan + UBSan"
  mkdir -p build-asan
  [ -d build/node ] && ln -sfn "$root/build/node" build-asan/node  # the glTF validator (setup.sh)
  configure_and_build build-asan -DEGK_SANITIZE=address,undefined
  # verify_asan_link_order=0: consumers built outside the tree (test_install) load the sanitized
  # libegk without linking the runtime first; leaks are checked, with suppressions for MPI's own.
  # intercept_tls_get_addr=0: GCC 12's LeakSanitizer misreads the dynamic TLS of a dlopened plugin's
  # libraries on Debian 12's glibc (its tracer then crashes at exit: "Tracer caught signal 11", seen
  # after a refined fit of a small .vts); leaks are still checked everywhere else.
  ASAN_OPTIONS="detect_leaks=1:verify_asan_link_order=0:abort_on_error=0:detect_stack_use_after_return=1:intercept_tls_get_addr=0" \
    LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0" \
    UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp" \
    ctest --test-dir build-asan --output-on-failure -j"$jobs" --timeout 1800
fi

if [[ " $steps " == *" 3 "* ]]; then
  step "3/5 valgrind memcheck on the CMocka tests"
  # memcheck_NAME runs NAME under valgrind (tests/CMakeLists.txt): exit 99 on any error or definite leak.
  ctest --test-dir build --output-on-failure -j"$jobs" -L valgrind
fi

if [[ " $steps " == *" 4 "* ]]; then
  step "4/5 two contexts in two threads under TSan"
  mkdir -p build-tsan
  TARGETS="test_threads" configure_and_build build-tsan -DEGK_SANITIZE=thread
  TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp" build-tsan/bin/test_threads
fi

if [[ " $steps " == *" 5 "* ]]; then
  step "5/5 fuzz targets (clang, libFuzzer): regressions, then ${CHECK_FUZZ_SECONDS:-30} s each"
  mkdir -p build-fuzz
  CC=clang CXX=clang++ TARGETS="fuzz_plot3d fuzz_csv fuzz_vtk fuzz_vtu fuzz_cgns fuzz_exodus fuzz_fit fuzz_merge fuzz_kernels" \
    configure_and_build build-fuzz -DEGK_FUZZ=ON -DEGK_BUILD_TESTS=OFF -DEGK_BUILD_EXAMPLES=OFF
  for target in plot3d csv vtk vtu cgns exodus fit merge kernels; do
    tests/fuzz/run.sh build-fuzz "$target" "${CHECK_FUZZ_SECONDS:-30}"
  done
fi
echo "check: all steps passed ($steps)"
