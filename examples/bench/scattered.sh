#!/usr/bin/env bash
# Scattered points: uniform and clustered, median fit time, time per point and peak RSS (/usr/bin/time -v
# of one process per row), the rows of docs/benchmarks.md: the default pipeline at 10k and 100k points, the
# shapes alone (no refinement, plain terms) at 10k, 100k and 1M, the default pipeline at 1M too. Prints a
# Markdown table.
#   examples/bench/scattered.sh [REPEATS]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
repeats=${1:-3}
times=$(mktemp)
trap 'rm -f "$times"' EXIT
echo "| points | kind | pipeline | tetrahedra | median s | µs per point | triangulate s | guides s | fit s | refinement + terms s | peak RSS MiB |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
for spec in 10000:default 10000:shapes 100000:default 100000:shapes 1000000:default 1000000:shapes; do
  n=${spec%%:*} pipeline=${spec#*:}
  for kind in uniform clustered; do
    r=$repeats; [ "$n" -ge 1000000 ] && r=1  # one run of a million points
    line=$(/usr/bin/time -v -o "$times" "$root/build/bin/egk_bench" --mode scattered --kind $kind --n $n \
      --repeats $r --pipeline $pipeline)
    rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$times")
    /usr/bin/python3 - "$line" "$rss" <<'PY'
import json, sys
d = json.loads(sys.argv[1]); rss = int(sys.argv[2]) / 1024
print(f"| {d['points']:,} | {d['kind']} | {d['pipeline']} | {d['tetrahedra']:,} | {d['seconds']:.3f} | "
      f"{d['microseconds_per_point']:.1f} | {d['triangulate']:.3f} | {d['guides']:.3f} | {d['fit']:.3f} | "
      f"{d['terms']:.3f} | {rss:.0f} |")
PY
  done
done
