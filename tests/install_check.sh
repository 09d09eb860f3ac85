#!/usr/bin/env bash
# cmake --install into a temporary prefix, then, from outside the source tree: a C consumer configured
# with find_package(egk CONFIG) and a Fortran consumer built with pkg-config (egk-fortran.pc) build and
# run against the installed files only; the installed egk program finds the installed plugins.
set -euo pipefail
build=$1 source=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" > "$work/install.log"
libdir=$(ls -d "$prefix"/lib*/ | head -1); libdir=${libdir%/}
for f in include/egk/egk.h include/egk/egk_plugin.h include/egk/fortran/egk.mod bin/egk; do
  [ -e "$prefix/$f" ] || { echo "not installed: $f"; exit 1; }
done
ls "$libdir"/libegk.so.0 "$libdir"/libegk_fortran.so.0 "$libdir"/egk/plugins/egk_plugin_csv_kernels.so \
   "$libdir"/cmake/egk/egkConfig.cmake "$libdir"/pkgconfig/egk.pc "$libdir"/pkgconfig/egk-fortran.pc > /dev/null
"$prefix/bin/egk" plugins | grep -q "$prefix/.*/egk/plugins/egk_plugin_csv_kernels.so" ||
  { echo "the installed egk does not load the installed plugins"; exit 1; }
# C consumer, CMake config package
cmake -S "$source/tests/consumer" -B "$work/c" -DCMAKE_PREFIX_PATH="$prefix" > "$work/c.log"
cmake --build "$work/c" > "$work/c-build.log"
"$work/c/consumer" "$work/consumer.csv"
[ "$(wc -l < "$work/consumer.csv")" -eq 65 ] || { echo "the consumer's csv is incomplete"; exit 1; }
# Fortran consumer, pkg-config
export PKG_CONFIG_PATH="$libdir/pkgconfig"
flags=$(pkg-config --cflags --libs egk-fortran)
echo "pkg-config --cflags --libs egk-fortran: $flags"
gfortran "$source/tests/consumer/consumer.f90" $flags -Wl,-rpath,"$libdir" -o "$work/fconsumer"
"$work/fconsumer"
echo "1 passed, 0 failed"
