#!/usr/bin/env bash
# egk against VTK 9.1's point interpolators and SciPy on one task (docs/benchmarks.md):
#   examples/bench/peers.sh [DATA_DIR] [OUT_DIR] [REPEATS]
# Needs VTK for Debian's python3 (python3-paraview, which ./setup.sh installs, brings it; python3-vtk9
# would do too but conflicts with it) and python3-scipy (apt-get install python3-scipy).
# EGK_PEERS_SKIP_SCIPY=1 leaves out SciPy's row (minutes per run).
set -euo pipefail
data=${1:-../shared/data} out=${2:-build/peers} repeats=${3:-3}
root=$(cd "$(dirname "$0")/../.." && pwd)
mkdir -p "$out"
"$root/build/bin/egk_bench" --mode peers --data "$data" --out "$out" --repeats "$repeats" > "$out/egk.json"
/usr/bin/python3 "$root/examples/bench/peers.py" "$out" "$repeats"
