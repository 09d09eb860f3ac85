# Shared by tests/readers_cgns.sh and tests/readers_exodus.sh (sourced after they set egk, compare and
# tmp): a work folder removed at exit, check NAME COMMAND..., fit_compare FILE EXPECTED COUNTS|- FLAGS...
# (egk fit, then tests/reader_compare.py) and refused FRAGMENT ARGS... (egk fails, not by a signal, says
# FRAGMENT and writes nothing).
mkdir -p "$tmp"
work=$(mktemp -d "$tmp/run.XXXXXX")
trap 'rm -rf "$work"' EXIT
fails=0
check() {  # NAME, then the command
  local name=$1
  shift
  if "$@" > "$work/$name.log" 2>&1; then
    echo "ok: $name: $(tail -1 "$work/$name.log")"
  else
    echo "FAIL: $name"
    cat "$work/$name.log"
    fails=$((fails + 1))
  fi
}
fit_compare() {  # FILE EXPECTED COUNTS|- egk-flags...
  local file=$1 expected=$2 counts=$3
  shift 3
  "$egk" fit "$file" -o "$work/k.csv" --json "$@" > "$work/summary.json"
  if [ "$counts" = - ]; then
    /usr/bin/python3 "$compare" "$work/k.csv" "$work/summary.json" "$expected"
  else
    /usr/bin/python3 "$compare" "$work/k.csv" "$work/summary.json" "$expected" "$counts"
  fi
}
refused() {  # FRAGMENT egk-fit-arguments...: egk fails (not by a signal) and says FRAGMENT
  local fragment=$1
  shift
  local status=0
  "$egk" fit "$@" -o "$work/refused.csv" > "$work/refused.out" 2>&1 || status=$?
  cat "$work/refused.out"
  [ "$status" -ne 0 ] && [ "$status" -lt 128 ] && grep -qF -- "$fragment" "$work/refused.out" &&
    [ ! -e "$work/refused.csv" ]
}

