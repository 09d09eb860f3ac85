#!/usr/bin/env bash
# The exported-symbol lock: libegk.so's dynamic symbols (nm -D --defined-only) must be exactly the
# checked-in list tests/abi/egk.symbols; every EGK_API function declared in the public headers must be
# among them; and the library's SONAME must be libegk.so.<major>.
set -euo pipefail
library=$1 list=$2 headers=$3 major=$4
actual=$(nm -D --defined-only "$library" | awk '{print $3}' | sort)
expected=$(grep -v '^#' "$list" | sort)
failed=0
if [ "$actual" != "$expected" ]; then
  echo "exported symbols differ from $list (< listed only, > exported only):"
  diff <(echo "$expected") <(echo "$actual") || true
  failed=1
fi
declared=$(grep -hv '^#' "$headers"/*.h | tr '\n' ' ' | grep -o 'EGK_API [^(;]*(' | sed 's/($//; s/.*[ *]//' | sort -u)
missing=$(comm -23 <(echo "$declared") <(echo "$actual"))
if [ -n "$missing" ]; then echo "declared in the headers but not exported: $missing"; failed=1; fi
soname=$(readelf -d "$library" | sed -n 's/.*(SONAME).*\[\(.*\)\]/\1/p')
if [ "$soname" != "libegk.so.$major" ]; then echo "SONAME is '$soname', expected libegk.so.$major"; failed=1; fi
echo "$(echo "$actual" | wc -l) exported symbols, $(echo "$declared" | wc -l) declared, SONAME $soname"
[ "$failed" -eq 0 ] && echo "1 passed, 0 failed" || { echo "0 passed, 1 failed"; exit 1; }
