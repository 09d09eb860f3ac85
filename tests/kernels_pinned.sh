#!/usr/bin/env bash
# The kernels of Blunt Fin and Combustion (cells and Delaunay, default flags) are pinned: their kernel CSVs
# (%.17g, every bit) must hash to tests/pinned/kernels.sha256. A change that moves a kernel on purpose
# updates the pin with `tests/kernels_pinned.sh build/bin/egk ../shared/data DIR --write` and says why in its
# commit. Exit 77 (skipped) where the datasets are absent.
#   tests/kernels_pinned.sh EGK_BINARY DATA_DIR WORK_DIR [--write]
set -euo pipefail
egk=$1 data=$2 work=$3 mode=${4:-check}
pin=$(cd "$(dirname "$0")" && pwd)/pinned/kernels.sha256
[ -f "$data/bluntfinxyz.bin" ] && [ -f "$data/combxyz.bin" ] || { echo "datasets absent in $data: skipped"; exit 77; }
mkdir -p "$work"
for dataset in bluntfin comb; do
  for topology in cells delaunay; do
    "$egk" fit "$data/${dataset}xyz.bin" --q "$data/${dataset}q.bin" --topology "$topology" \
      -o "$work/${dataset}_$topology.csv" > /dev/null
  done
done
actual=$(cd "$work" && sha256sum bluntfin_cells.csv bluntfin_delaunay.csv comb_cells.csv comb_delaunay.csv)
if [ "$mode" = --write ]; then
  echo "$actual" > "$pin"
  echo "wrote $pin"
  exit 0
fi
if [ "$actual" = "$(cat "$pin")" ]; then
  echo "kernels: 4 fits bit-identical to the pin"
  echo "1 passed, 0 failed"
else
  echo "kernels differ from the pin (< pin, > now):"
  diff <(cat "$pin") <(echo "$actual") || true
  echo "0 passed, 1 failed"
  exit 1
fi
