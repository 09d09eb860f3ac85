#!/usr/bin/env bash
# cmake --install into a temporary prefix, then, from outside the source tree: a C consumer configured
# with find_package(egk CONFIG), a C program built with exactly `cc app.c $(pkg-config --cflags --libs egk)`
# and a Fortran consumer built with pkg-config (egk-fortran.pc) build and run against the installed files
# only, without LD_LIBRARY_PATH; the installed egk program finds the installed plugins; the egk(1) man page
# renders without a warning and lists every command and flag of the installed program; the manual the
# program's usage names is installed, with the images the documents show; the Python package imports and
# fits with PYTHONPATH at its installed folder (docs/python.md). A second install, staged with
# DESTDIR under prefix /usr, checks that egk.pc carries no rpath there.
set -euo pipefail
build=$1 source=$2 work=$3
rm -rf "$work" && mkdir -p "$work"
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" > "$work/install.log"
libdir=$(ls -d "$prefix"/lib*/ | head -1); libdir=${libdir%/}
for f in include/egk/egk.h include/egk/egk_plugin.h include/egk/fortran/egk.mod bin/egk share/man/man1/egk.1; do
  [ -e "$prefix/$f" ] || { echo "not installed: $f"; exit 1; }
done
ls "$libdir"/libegk.so.0 "$libdir"/libegk_fortran.so.0 "$libdir"/egk/plugins/egk_plugin_csv_kernels.so \
   "$libdir"/cmake/egk/egkConfig.cmake "$libdir"/pkgconfig/egk.pc "$libdir"/pkgconfig/egk-fortran.pc > /dev/null
egk="$prefix/bin/egk"
"$egk" plugins | grep -q "$prefix/.*/egk/plugins/egk_plugin_csv_kernels.so" ||
  { echo "the installed egk does not load the installed plugins"; exit 1; }
# the vdb exporter's OpenVDB half is installed beside its plugin (if OpenVDB was built)
if "$prefix/bin/egk" plugins | grep -q "^exporter  vdb "; then
  (cd / && "$prefix/bin/egk" demo -o "$work/installed.vdb" > /dev/null) ||
    { echo "the installed egk cannot write a vdb"; exit 1; }
  [ -s "$work/installed.vdb" ] || { echo "the installed egk wrote no vdb"; exit 1; }
fi

# The docs: the manual the usage names ("installed: share/doc/egk/cli.md"), and every image a document shows
manual=$("$egk" help | sed -n 's/.*(installed: \([^)]*\)).*/\1/p')
[ -n "$manual" ] || { echo "egk help names no installed manual"; exit 1; }
[ -f "$prefix/$manual" ] || { echo "egk help names $manual, not installed"; exit 1; }
docdir=$(dirname "$prefix/$manual")
images=0
for md in "$docdir"/*.md; do
  for image in $(grep -o '!\[[^]]*\]([^)]*)' "$md" | sed 's/.*(\(.*\))/\1/'); do
    [ -f "$docdir/$image" ] || { echo "$(basename "$md") shows $image, not installed"; exit 1; }
    images=$((images + 1))
  done
done
[ $images -gt 0 ] || { echo "no image links found in the installed docs"; exit 1; }

# The man page: groff (what man runs) reports no warning, and man renders it
man_page="$prefix/share/man/man1/egk.1"
command -v groff > /dev/null || { echo "groff not found (Debian: groff-base)"; exit 1; }
groff -man -Tutf8 -ww -z "$man_page" 2> "$work/groff.log"
[ ! -s "$work/groff.log" ] || { echo "groff warns on egk.1:"; cat "$work/groff.log"; exit 1; }
if command -v man > /dev/null; then
  man -l "$man_page" > "$work/man-l.txt" 2> "$work/man-l.log" || { echo "man -l egk.1 failed"; cat "$work/man-l.log"; exit 1; }
  grep -q "^COMMANDS" "$work/man-l.txt" || { echo "man -l egk.1 renders no COMMANDS section"; exit 1; }
fi
groff -man -Tascii -P-cbou "$man_page" > "$work/man.txt"
# every command of the usage has its section, every flag of `egk help COMMAND` its entry
commands=$("$egk" help | sed -n 's/^  egk \([a-z][a-z0-9-]*\) .*/\1/p' | grep -vx help)
[ "$(echo "$commands" | wc -l)" -ge 6 ] || { echo "egk help lists fewer than 6 commands: $commands"; exit 1; }
flags=0
for command in $commands; do
  grep -qx "   egk $command" "$work/man.txt" || { echo "egk.1 has no section for egk $command"; exit 1; }
  for flag in $("$egk" help "$command" | sed -n 's/^  \(-[-a-z]*\).*/\1/p'); do
    grep -Eq -- "^       $flag( |\$)" "$work/man.txt" || { echo "egk.1 has no entry for $flag (egk $command)"; exit 1; }
    flags=$((flags + 1))
  done
done
# egk fit's section, joined into one line (lines broken after a word's hyphen joined back: the page is not
# hyphenated), has each flag's value, meaning and default as the program prints them
fit=$(sed -n '/^   egk fit$/,/^   egk [a-z]/p' "$work/man.txt" | sed -e ':a' -e '/[A-Za-z0-9]-$/{N;s/-\n */-/;ba' -e '}' |
      tr -s ' \n' '  ')
rows=0
while IFS= read -r row; do
  row=${row#'| `'} spec=${row%%\`*} rest=${row#*'` | '}; rest=${rest% |}
  expected="${spec//\\|/|} ${rest% | *} Default: ${rest##* | }"
  [[ $fit == *" $expected "* ]] || { echo "egk.1's egk fit does not say: $expected"; exit 1; }
  rows=$((rows + 1))
done < <("$egk" help --markdown fit | grep '^| `')
[ $rows -ge 20 ] || { echo "egk help --markdown fit has only $rows rows"; exit 1; }
echo "egk.1: $(echo "$commands" | wc -l) commands, $flags flag entries, egk fit's $rows flags word for word"

# C program, pkg-config, exactly as documented: it finds the installed libegk.so.0 by itself
export PKG_CONFIG_PATH="$libdir/pkgconfig"
unset LD_LIBRARY_PATH
echo "pkg-config --cflags --libs egk: $(pkg-config --cflags --libs egk)"
mkdir "$work/pc" && cat > "$work/pc/app.c" << 'EOF'
#include <egk/egk.h>
#include <stdio.h>
int main(void) { printf("%s\n", egk_version_string()); return 0; }
EOF
(cd "$work/pc" && cc app.c $(pkg-config --cflags --libs egk))
"$work/pc/a.out" > "$work/pc/version.txt" || { echo "the pkg-config program does not run"; exit 1; }
[ "$(cat "$work/pc/version.txt")" = "$("$egk" --version | sed 's/^egk //')" ] ||
  { echo "the pkg-config program prints '$(cat "$work/pc/version.txt")'"; exit 1; }
loaded=$(ldd "$work/pc/a.out" | sed -n 's/.*libegk\.so\.0 => \(.*\) (0x.*/\1/p')
[ "$(realpath "$loaded")" = "$(realpath "$libdir/libegk.so.0")" ] ||
  { echo "the pkg-config program loads libegk.so.0 from '$loaded', not from $libdir"; exit 1; }
! pkg-config --define-variable=rpath= --libs egk | grep -q rpath ||
  { echo "pkg-config --define-variable=rpath= does not drop the rpath"; exit 1; }

# C consumer, CMake config package
cmake -S "$source/tests/consumer" -B "$work/c" -DCMAKE_PREFIX_PATH="$prefix" > "$work/c.log"
cmake --build "$work/c" > "$work/c-build.log"
"$work/c/consumer" "$work/consumer.csv"
[ "$(wc -l < "$work/consumer.csv")" -eq 65 ] || { echo "the consumer's csv is incomplete"; exit 1; }
# Fortran consumer, pkg-config (egk-fortran.pc has egk.pc's rpath through Requires: egk)
flags=$(pkg-config --cflags --libs egk-fortran)
echo "pkg-config --cflags --libs egk-fortran: $flags"
gfortran "$source/tests/consumer/consumer.f90" $flags -o "$work/fconsumer"
"$work/fconsumer"

# The Python package: installed beside the library, it loads the installed libegk.so.0 and its plugins
# (no LD_LIBRARY_PATH) and runs the three-line example of docs/python.md on the Blunt Fin from outside
# the tree; the folder it is installed in is one Debian's python3 reads for the prefixes /usr/local and /usr.
python_init=$(find "$prefix" -path '*/dist-packages/egk/__init__.py')
[ -n "$python_init" ] || { echo "the Python package egk is not installed"; exit 1; }
python_dir=$(dirname "$(dirname "$python_init")")
data="$source/../shared/data"
(cd "$work" && PYTHONPATH="$python_dir" /usr/bin/python3 -c "import egk; e = egk.fit(egk.read('$data/bluntfinxyz.bin', q='$data/bluntfinq.bin'))
print(len(e)); e.export('installed_bf.csv')
import os; assert os.path.samefile(egk.library_path, '$libdir/libegk.so.0'), egk.library_path" > "$work/python.txt") ||
  { echo "the installed Python package does not fit"; exit 1; }
[ "$(cat "$work/python.txt")" = 40960 ] || { echo "the installed Python package printed $(cat "$work/python.txt")"; exit 1; }
[ "$(wc -l < "$work/installed_bf.csv")" -eq 40961 ] || { echo "the installed Python package's csv is incomplete"; exit 1; }
python_rel=${python_dir#"$prefix"/}
on_path() { /usr/bin/python3 -c "import sys; sys.exit('$1' not in sys.path)"; }
on_path "/usr/$python_rel" || { echo "/usr/$python_rel is not on Debian's python3 path"; exit 1; }
[ "$python_rel" = lib/python3/dist-packages ] || on_path "/usr/local/$python_rel" ||
  { echo "/usr/local/$python_rel is not on Debian's python3 path"; exit 1; }
echo "python: installed in $python_rel, fits from there; /usr/$python_rel is on python3's path"

# Staged under prefix /usr (a distribution's package): the loader searches libdir itself, so no rpath
DESTDIR="$work/stage" cmake --install "$build" --prefix /usr > "$work/stage.log"
staged=$(find "$work/stage/usr" -path '*/pkgconfig/egk.pc')
[ -n "$staged" ] || { echo "the staged install has no egk.pc"; exit 1; }
[ -z "$(PKG_CONFIG_PATH=$(dirname "$staged") pkg-config --variable=rpath egk)" ] ||
  { echo "egk.pc under prefix /usr has an rpath: $(grep '^rpath=' "$staged")"; exit 1; }
[ -n "$(pkg-config --variable=rpath egk)" ] || { echo "egk.pc under $prefix has no rpath"; exit 1; }
echo "1 passed, 0 failed"
