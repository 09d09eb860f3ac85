#!/usr/bin/env bash
# Renders the images of docs/rendering.md: X-ray and composited views of Blunt Fin and Combustion with
# the faithful and the improved ensembles. Usage: examples/bench/render_docs.sh [DATA_DIR]
set -euo pipefail
data=${1:-../shared/data}
egk=build/bin/egk
mkdir -p docs/renders
declare -A modes=([faithful]="--faithful --topology cells" [improved]="--topology cells")
for set in bluntfin comb; do
  for mode in faithful improved; do
    $egk fit "$data/${set}xyz.bin" --q "$data/${set}q.bin" ${modes[$mode]} -o "/tmp/egk_${set}_${mode}.csv" >/dev/null
    refine=""  # the kernel CSV carries the amplitudes and terms of the fit
    $egk render "$data/${set}xyz.bin" --q "$data/${set}q.bin" --kernels "/tmp/egk_${set}_${mode}.csv" $refine \
      --mode xray --channel normalised --size 512x512 --colorbar -o "docs/renders/${set}_${mode}_xray.png" --json
    $egk render "$data/${set}xyz.bin" --q "$data/${set}q.bin" --kernels "/tmp/egk_${set}_${mode}.csv" $refine \
      --mode composite --size 512x512 -o "docs/renders/${set}_${mode}_composite.png" --json
  done
done
