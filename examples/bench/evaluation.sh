#!/usr/bin/env bash
# The reconstruction table of docs/evaluation.md: `egk eval --field F --json` on Blunt Fin and Combustion
# (default pipeline: LM shapes, ghosts, refinement, interpolating terms), errors at 100,000 held-out points
# drawn uniformly by volume inside the cells (fixed seed) for the ensemble, its plain normalised sum,
# linear interpolation in the same tetrahedra, isotropic and PCA kernels; ratios to linear in the same run.
#   examples/bench/evaluation.sh [DATA_DIR] [EGK]     (defaults ../shared/data, build/bin/egk)
set -euo pipefail
data=${1:-../shared/data}
egk=${2:-build/bin/egk}
declare -A names=([bluntfin]="Blunt Fin" [comb]="Combustion")


echo "| dataset | field | ensemble RMS (× linear) | max (× linear) | plain RMS (× linear) | linear RMS / max | isotropic RMS (×) | PCA RMS (×) | S | max weight | overshoot |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
for set in bluntfin comb; do
  for field in wave blob; do
    json=$("$egk" eval "$data/${set}xyz.bin" --q "$data/${set}q.bin" --field "$field" --json)
    python3 - "$json" "${names[$set]}" "$field" <<'PY'
import json, sys
d = json.loads(sys.argv[1]); rms = d["rms_error"]; mx = d["max_error"]; lin = rms["linear"]
ratio = lambda v, ref: f"{v:.4g} ({v / ref:.2f}×)"
print(f"| {sys.argv[2]} | {sys.argv[3]} | {ratio(rms['ensemble'], lin)} | {ratio(mx['ensemble'], mx['linear'])} | "
      f"{ratio(rms['plain'], lin)} | {lin:.4g} / {mx['linear']:.4g} | {ratio(rms['isotropic'], lin)} | "
      f"{ratio(rms['pca'], lin)} | {d['S']:.4f} | {d['max_weight']:.3f} | {100 * d['overshoot']['ensemble']:.2f} % |")
PY
  done
done
echo
echo "Made by \`examples/bench/evaluation.sh $data\` with $("$egk" --version 2>/dev/null | head -1), $(nproc) cores."
