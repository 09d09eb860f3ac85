#!/usr/bin/env bash
# Scattered points: uniform and clustered, N = 10k, 100k, 1M; median fit time, time per point and
# peak RSS (/usr/bin/time -v of one process per row). Prints a Markdown table for docs/benchmarks.md.
#   examples/bench/scattered.sh [REPEATS]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
repeats=${1:-3}
echo "| points | kind | tetrahedra | median s | µs per point | triangulate s | guides s | fit s | LM trials per point | peak RSS MiB |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for n in 10000 100000 1000000; do
  for kind in uniform clustered; do
    r=$repeats; [ "$n" -ge 1000000 ] && r=1  # one run of a million points
    line=$(/usr/bin/time -v "$root/build/bin/egk_bench" --mode scattered --kind $kind --n $n --repeats $r 2> /tmp/egk_scattered_time.txt)
    rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' /tmp/egk_scattered_time.txt)
    /usr/bin/python3 - "$line" "$rss" <<'PY'
import json, sys
d = json.loads(sys.argv[1]); rss = int(sys.argv[2]) / 1024
print(f"| {d['points']:,} | {d['kind']} | {d['tetrahedra']:,} | {d['seconds']:.3f} | {d['microseconds_per_point']:.1f} | "
      f"{d['triangulate']:.3f} | {d['guides']:.3f} | {d['fit']:.3f} | {d['iterations_per_point']:.2f} | {rss:.0f} |")
PY
  done
done
