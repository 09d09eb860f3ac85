#!/usr/bin/env bash
# Energy study (docs/fitting.md): how the paper's energy and the default penalised energy shape the
# kernels on the paper's datasets. Prints a Markdown table. Usage: energy_study.sh [DATA_DIR] [EGK]
set -euo pipefail
data=${1:-../shared/data}
egk=${2:-build/bin/egk}
echo "| dataset | topology | energy | axis bound | mean eq. 6 energy (PCA guess -> fit) | change | largest axis > 2x guide radius | at the bound |"
echo "|---|---|---|---|---|---|---|---|"
for set in bluntfin comb; do
  for topology in cells delaunay; do
    for variant in "paper 1000000" "paper 3" "default 3 0.01" "default 3 0.05" "default 3 0.2"; do
      read -r energy bound penalty <<<"$variant"
      json=$("$egk" fit "$data/${set}xyz.bin" --q "$data/${set}q.bin" --topology "$topology" --energy "$energy" \
             --axis-bound "$bound" ${penalty:+--penalty $penalty} --json)
      field() { sed -E "s/.*\"$1\": ([-0-9.e+]+).*/\1/" <<<"$json"; }
      points=$(field unique_points)
      awk -v set="$set" -v t="$topology" -v e="$energy${penalty:+ μ=$penalty}" -v b="$bound" -v fit="$(field paper_mean)" \
          -v pca="$(field pca_mean)" -v over="$(field oversized)" -v bounded="$(field bounded)" -v n="$points" \
          'BEGIN { printf "| %s | %s | %s | %s | %.4g -> %.4g | %+.1f %% | %.2f %% | %d |\n", set, t, e, b, pca, fit,
                   100 * (fit - pca) / pca, 100 * over / n, bounded }'
    done
  done
done
