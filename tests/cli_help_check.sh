#!/usr/bin/env bash
# docs/cli.md lists every command's flags as `egk help --markdown COMMAND` prints them from the flag table
# (examples/egk/flags.c), between "<!-- flags: COMMAND -->" and "<!-- end flags -->". Fails on any
# difference; with --write, rewrites those blocks of the doc instead. Also fails where the README, the
# docs or the scripts name a flag that egk does not take.
#   tests/cli_help_check.sh EGK_BINARY docs/cli.md [--write]
set -euo pipefail
egk=$1 doc=$2 mode=${3:-check}
failed=0 checked=0
for command in fit eval render demo merge; do
  grep -q "^<!-- flags: $command -->\$" "$doc" || { echo "FAIL: $doc has no flag block for $command"; failed=1; continue; }
  expected=$("$egk" help --markdown "$command")
  actual=$(sed -n "/^<!-- flags: $command -->\$/,/^<!-- end flags -->\$/p" "$doc" | sed '1d;$d')
  if [ "$mode" = --write ]; then
    python3 - "$doc" "$command" "$expected" << 'PY'
import sys
path, command, table = sys.argv[1], sys.argv[2], sys.argv[3]
text = open(path).read()
start = text.index(f"<!-- flags: {command} -->\n") + len(f"<!-- flags: {command} -->\n")
end = text.index("<!-- end flags -->", start)
open(path, "w").write(text[:start] + table + "\n" + text[end:])
PY
  elif [ "$expected" != "$actual" ]; then
    echo "FAIL: the flags of 'egk $command' differ from $doc (< help, > doc):"
    diff <(echo "$expected") <(echo "$actual") || true
    failed=1
  fi
  checked=$((checked + 1))
done
# every command's --help prints the same flags as the markdown table
for command in fit eval render demo merge; do
  help_flags=$("$egk" "$command" --help | sed -n 's/^  \(-[-a-z]*\).*/\1/p' | sort)
  table_flags=$("$egk" help --markdown "$command" | sed -n 's/^| `\(-[-a-z]*\).*/\1/p' | sort)
  [ "$help_flags" = "$table_flags" ] || { echo "FAIL: egk $command --help and its table differ"; failed=1; }
done
# Every flag (--NAME) that README.md, docs/*.md and the scripts under tests/ and examples/ name is a flag of some
# egk command, one of egk's retired flags (refused with a note), or a flag of another program below
# (cmake, pkg-config, blender, pvbatch, mpirun, git, and the benchmark programs' own: egk_bench, the scripts).
root=$(cd "$(dirname "$doc")/.." && pwd)
known=$(for command in fit eval render demo merge; do "$egk" help --markdown "$command"; done |
  sed -n 's/^| `\(-[-a-z]*\).*/\1/p' | sort -u)
retired="--ghosts --refine --inside-only"
others="--help --version --markdown --write --png-* --cflags --libs --define-variable --prefix --install
  --build --target --test-dir --python --python-exit-code --factory-startup --no-mpi --dr --oversubscribe
  --allow-run-as-root --defined-only --porcelain --untracked-files --no-optional-locks --short
  --repeats --pipeline --kind --data --methods --table --quick --study --sizes --timing --out --egk --n
  --program --python-expr"
mentioned=$(cd "$root" && grep -ohE -- '(^|[^a-z0-9-])--[a-z][a-z0-9-]*\*?' README.md docs/*.md tests/*.sh \
  tests/*.py examples/*/*.sh examples/*/*.py 2>/dev/null | sed 's/^[^-]*//' | sort -u)
for flag in $mentioned; do
  grep -qx -- "$flag" <<< "$known" && continue
  [[ " $retired $(echo $others) " == *" $flag "* ]] && continue
  echo "FAIL: $flag is mentioned (README.md, docs/, tests/ or examples/ scripts) but is no egk flag"
  grep -ln -- "$flag" "$root"/README.md "$root"/docs/*.md 2>/dev/null | head -3
  failed=1
done
for flag in $retired; do  # a retired flag is refused, with what to use instead
  out=$("$egk" fit x.csv "$flag" -o x.csv 2>&1) && { echo "FAIL: $flag is accepted"; failed=1; }
  [[ $out == *"no flag any more"* ]] || { echo "FAIL: $flag is refused without a note: $out"; failed=1; }
done
echo "cli help: $checked commands checked against $doc"
if [ $failed -eq 0 ]; then echo "1 passed, 0 failed"; else echo "0 passed, 1 failed"; exit 1; fi
