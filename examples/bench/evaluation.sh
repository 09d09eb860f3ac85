#!/usr/bin/env bash
# The reconstruction table of docs/evaluation.md: `egk eval --field F --json` on Blunt Fin and Combustion
# (default pipeline: PCA shapes, ghosts, refinement, interpolating terms), errors at 100,000 held-out points
# drawn uniformly by volume inside the cells (fixed seed) for the ensemble, its plain normalised sum,
# linear interpolation in the same tetrahedra, isotropic and PCA kernels; ratios to linear in the same run.
# Then --table pou: eq. 10 (S, max and mean weight, leakage; N = 128, cells) for the faithful method and the
# default pipeline with ghosts and refinement switched off and on, and for --outside-weight W.
#   examples/bench/evaluation.sh [DATA_DIR] [EGK] [--table errors|pou]
#                                 (defaults ../shared/data, build/bin/egk, both tables)
set -euo pipefail
data=${1:-../shared/data}
egk=${2:-build/bin/egk}
table=${3:-}
[ -z "$table" ] || [ "$table" = --table ] || { echo "usage: evaluation.sh [DATA_DIR] [EGK] [--table errors|pou]" >&2; exit 2; }
which=${4:-all}
declare -A names=([bluntfin]="Blunt Fin" [comb]="Combustion")


errors_table() {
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
}

pou_table() {
  echo "| dataset | mode | S | max weight | mean weight | leakage |"
  echo "|---|---|---|---|---|---|"
  for set in bluntfin comb; do
    for mode in "faithful|--faithful" "no ghosts, no refinement|--no-ghosts --no-refine" \
                "ghosts|--no-refine" "refinement|--no-ghosts" "default (ghosts + refinement)|" \
                "default, --outside-weight 0.5|--outside-weight 0.5" "default, --outside-weight 1|--outside-weight 1"; do
      label=${mode%%|*} flags=${mode#*|}
      # shellcheck disable=SC2086
      json=$("$egk" eval "$data/${set}xyz.bin" --q "$data/${set}q.bin" --topology cells --grid 128 $flags --json)
      python3 - "$json" "${names[$set]}" "$label" <<'PY'
import json, sys
d = json.loads(sys.argv[1])
print(f"| {sys.argv[2]} | {sys.argv[3]} | {d['S']:.4g} | {d['max_weight']:.3g} | {d['mean_weight']:.4g} | {d['leakage']:.4f} |")
PY
    done
  done
}

case $which in
  errors) errors_table ;;
  pou) pou_table ;;
  all) errors_table; echo; pou_table ;;
  *) echo "evaluation.sh: --table errors or pou" >&2; exit 2 ;;
esac
echo
echo "Made by \`examples/bench/evaluation.sh $data${table:+ $egk --table $which}\` with $("$egk" --version 2>/dev/null | head -1), $(nproc) cores."
