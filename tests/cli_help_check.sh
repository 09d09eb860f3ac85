#!/usr/bin/env bash
# docs/cli.md lists every command's flags as `egk help --markdown COMMAND` prints them from the flag table
# (examples/egk/flags.c), between "<!-- flags: COMMAND -->" and "<!-- end flags -->". Fails on any
# difference; with --write, rewrites those blocks of the doc instead.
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
echo "cli help: $checked commands checked against $doc"
if [ $failed -eq 0 ]; then echo "1 passed, 0 failed"; else echo "0 passed, 1 failed"; exit 1; fi
