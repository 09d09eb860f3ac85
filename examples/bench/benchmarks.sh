#!/usr/bin/env bash
# Regenerates docs/benchmarks.md: runs egk's benchmark programs and scripts (build/bin/egk_bench, the egk
# program, examples/bench/peers.sh; the export rows as examples/bench/export.sh, the scattered rows as
# examples/bench/scattered.sh) and prints the whole document, with the tables measured in this run
# inserted into the text below. Nothing in that document is written by hand: change this
# script and run it again.
#
#   examples/bench/benchmarks.sh [DATA_DIR] [--quick] [--repeats N] [-o FILE]
#
#   DATA_DIR     the paper's datasets (bluntfinxyz.bin, bluntfinq.bin, combxyz.bin, combq.bin);
#                default ../shared/data (relative to the repository root)
#   --quick      PCA and LM only in the fit table, no million-point rows, no SciPy row: about 5 minutes on 2 cores
#                (the full run: about 15)
#   --repeats N  runs per figure, the median reported (default 3)
#   -o FILE      write the document to FILE, replaced only once every measurement succeeded
#                (examples/bench/benchmarks.sh ../shared/data -o docs/benchmarks.md); default: standard output
#
# EGK_PEERS_SKIP_SCIPY=1 leaves out SciPy's row in a full run too. The peers' rows need Debian's
# python3-vtk9 and python3-scipy; without them that table says it was not measured. Uses the existing
# build in build/ (./setup.sh makes it) and /usr/bin/time -v for peak memory. Progress goes to stderr.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
caller=$PWD
cd "$root"

data_arg=../shared/data quick=0 repeats=3 out_file=""
while [ $# -gt 0 ]; do
  case $1 in
    --quick) quick=1 ;;
    --repeats) repeats=$2; shift ;;
    -o) out_file=$2; shift; case $out_file in /*) ;; *) out_file=$caller/$out_file ;; esac ;;
    -h | --help) sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "benchmarks.sh: unknown option $1" >&2; exit 2 ;;
    *) data_arg=$1 ;;
  esac
  shift
done
data=$(cd "$data_arg" && pwd)
for f in bluntfinxyz.bin bluntfinq.bin combxyz.bin combq.bin; do
  [ -f "$data/$f" ] || { echo "benchmarks.sh: $data/$f missing" >&2; exit 1; }
done
egk=build/bin/egk bench=build/bin/egk_bench
for b in "$egk" "$bench"; do
  [ -x "$b" ] || { echo "benchmarks.sh: $b missing: build first (./setup.sh)" >&2; exit 1; }
done
[ -x /usr/bin/time ] || { echo "benchmarks.sh: /usr/bin/time missing (apt-get install time)" >&2; exit 1; }
py=/usr/bin/python3
bf=("$data/bluntfinxyz.bin" --q "$data/bluntfinq.bin")
comb=("$data/combxyz.bin" --q "$data/combq.bin")

tmp=$(mktemp -d /tmp/egk-benchmarks.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
started=$(date +%s)
load_start=$(cut -d' ' -f1-3 /proc/loadavg)
log() { printf '[benchmarks %s] %s\n' "$(date +%T)" "$*" >&2; }
# section NAME: notes the 1-minute load average as NAME starts (printed under the machine line)
loads=""
section() { loads="$loads${loads:+, }$1 $(cut -d' ' -f1 /proc/loadavg)"; }

# timed NAME CMD...: runs CMD under /usr/bin/time -v; its stdout goes to $tmp/NAME.out and its peak RSS
# (KiB) is appended to $tmp/NAME.rss.
timed() {
  local name=$1; shift
  /usr/bin/time -v -o "$tmp/$name.time" "$@" > "$tmp/$name.out"
  sed -n 's/.*Maximum resident set size (kbytes): //p' "$tmp/$name.time" >> "$tmp/$name.rss"
}
# json FILE KEY.KEY...: one field of a JSON object
json() {
  "$py" -c 'import json, sys
d = json.load(open(sys.argv[1]))
for k in sys.argv[2].split("."): d = d[k]
print(d)' "$1" "$2"
}
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
# peak_mib NAME: the largest peak RSS of NAME's runs, MiB
peak_mib() { sort -g "$tmp/$1.rss" | tail -1 | awk '{printf "%.0f", $1 / 1024}'; }
fmt() { awk -v x="$1" -v f="$2" 'BEGIN {printf f, x}'; }
faster() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.2fx faster", a / b}'; }

# --- machine --------------------------------------------------------------------------------------
cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1)
mem=$(awk '/^MemTotal/ {printf "%.0f GiB", $2 / 1048576}' /proc/meminfo)
os=$(. /etc/os-release && echo "$PRETTY_NAME")
compiler=$(grep -h 'set(CMAKE_CXX_COMPILER_\(ID\|VERSION\) ' build/CMakeFiles/*/CMakeCXXCompiler.cmake 2>/dev/null |
           sed -E 's/.*"(.*)".*/\1/' | paste -sd' ')
build_type=$(sed -n 's/^CMAKE_BUILD_TYPE:STRING=//p' build/CMakeCache.txt)
flags=$(sed -n "s/^CMAKE_CXX_FLAGS_$(tr a-z A-Z <<<"$build_type"):STRING=//p" build/CMakeCache.txt)
version=$("$egk" --version)
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
if [ -n "$(git --no-optional-locks status --porcelain --untracked-files=no 2>/dev/null)" ]; then
  commit="$commit with uncommitted changes"
fi
mode_word=full; [ $quick = 1 ] && mode_word=quick
quick_flag=""; [ $quick = 1 ] && quick_flag=" --quick"
log "$mode_word run, $repeats repeats, data $data; load average $load_start"

# --- fit time -------------------------------------------------------------------------------------
methods=pca,lm,praxis; [ $quick = 1 ] && methods=pca,lm
fit_cmd="build/bin/egk_bench --data $data_arg --methods $methods --threads 1,2 --repeats $repeats"
section "fit time"; log "fit: $fit_cmd"
"$bench" --data "$data" --methods $methods --threads 1,2 --repeats "$repeats" > "$tmp/fit.md"

# --- fit phases and peak memory -------------------------------------------------------------------
section phases; log "fit phases"
{
  echo "| dataset | topology | threads | total s | triangulate s | guides s | fit s | refinement + terms s | tetrahedra | peak RSS MiB |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
  for set in bf comb; do
    for topology in cells delaunay; do
      name=phase_${set}_$topology
      declare -a total=() tri=() guides=() fit=() terms=()
      for ((r = 0; r < repeats; ++r)); do
        if [ $set = bf ]; then input=("${bf[@]}"); else input=("${comb[@]}"); fi
        timed "$name" "$egk" fit "${input[@]}" --topology $topology --json
        total+=("$(json "$tmp/$name.out" seconds.total)") tri+=("$(json "$tmp/$name.out" seconds.triangulate)")
        guides+=("$(json "$tmp/$name.out" seconds.guides)") fit+=("$(json "$tmp/$name.out" seconds.fit)")
        terms+=("$(json "$tmp/$name.out" seconds.terms)")
      done
      label="Blunt Fin"; [ $set = comb ] && label=Combustion
      printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n' "$label" $topology "$(json "$tmp/$name.out" threads)" \
        "$(fmt "$(median "${total[@]}")" %.3f)" "$(fmt "$(median "${tri[@]}")" %.3f)" \
        "$(fmt "$(median "${guides[@]}")" %.3f)" "$(fmt "$(median "${fit[@]}")" %.3f)" \
        "$(fmt "$(median "${terms[@]}")" %.3f)" \
        "$(json "$tmp/$name.out" tetrahedra | sed -E ':a;s/([0-9])([0-9]{3})($|,)/\1,\2\3/;ta')" "$(peak_mib "$name")"
    done
  done
} > "$tmp/phases.md"

# --- the kernels that evaluation and rendering read ------------------------------------------------
log "kernels for evaluation and rendering"
"$egk" fit "${bf[@]}" -o "$tmp/bf.csv" > /dev/null
"$egk" fit "${bf[@]}" --faithful -o "$tmp/bf_faithful.csv" > /dev/null

# --- evaluation -----------------------------------------------------------------------------------
section evaluation; log "evaluation"
{
  echo "| ensemble | threads | median s | vs 1 thread | S (eq. 10) | peak RSS MiB |"
  echo "|---|---|---|---|---|---|"
  for ensemble in bf bf_faithful; do
    label="default (ghosts, refined, interpolating terms)"; [ $ensemble = bf_faithful ] && label="faithful (the paper's method)"
    one=""
    for threads in 1 2; do
      name=eval_${ensemble}_$threads seconds=()
      for ((r = 0; r < repeats; ++r)); do
        timed "$name" "$egk" eval "${bf[@]}" --kernels "$tmp/$ensemble.csv" --grid 128 --threads $threads --json
        seconds+=("$(json "$tmp/$name.out" seconds.evaluate)")
      done
      m=$(median "${seconds[@]}") versus=-
      if [ $threads = 1 ]; then one=$m; else versus=$(faster "$one" "$m"); fi
      printf '| %s | %s | %s | %s | %s | %s |\n' "$label" $threads "$(fmt "$m" %.3f)" "$versus" \
        "$(json "$tmp/$name.out" S)" "$(peak_mib "$name")"
    done
  done
} > "$tmp/eval.md"

# --- rendering ------------------------------------------------------------------------------------
section rendering; log "rendering"
{
  echo "| render | threads | median s | vs 1 thread | peak RSS MiB |"
  echo "|---|---|---|---|---|"
  for spec in "xray 1024x1024" "composite 512x512"; do
    set -- $spec
    render_mode=$1 size=$2 one=""
    label="X-ray 1024²"; [ "$render_mode" = composite ] && label="composite 512², 128 sheets"
    for threads in 1 2; do
      name=render_${render_mode}_$threads seconds=()
      for ((r = 0; r < repeats; ++r)); do
        timed "$name" "$egk" render "${bf[@]}" --kernels "$tmp/bf.csv" --mode "$render_mode" --size "$size" \
          --threads $threads -o "$tmp/render.png" --json
        seconds+=("$(json "$tmp/$name.out" seconds)")
      done
      m=$(median "${seconds[@]}") versus=-
      if [ $threads = 1 ]; then one=$m; else versus=$(faster "$one" "$m"); fi
      printf '| %s | %s | %s | %s | %s |\n' "$label" $threads "$(fmt "$m" %.3f)" "$versus" "$(peak_mib "$name")"
    done
  done
} > "$tmp/render.md"

# --- export and merge -----------------------------------------------------------------------------
# As examples/bench/export.sh (one fit per run and output), with every output kept under its own name.
section export; log "export"
mkdir -p "$tmp/export"
{
  echo "| output | median s | size MB | peak RSS MiB |"
  echo "|---|---|---|---|"
  for spec in "bf.vdb" "bf_whole.vdb --no-inside-only" "bf.glb" "bf_instanced.glb --gltf-instancing" "bf.ply" "bf.vtu" "bf.vtk"; do
    set -- $spec
    file=$1; shift
    name=export_${file//./_} seconds=()
    for ((r = 0; r < repeats; ++r)); do
      timed "$name" "$egk" fit "${bf[@]}" "$@" -o "$tmp/export/$file" --json
      seconds+=("$(json "$tmp/$name.out" seconds.export)")
    done
    printf '| `%s` | %s | %s | %s |\n' "$spec" "$(fmt "$(median "${seconds[@]}")" %.3f)" \
      "$(awk -v b="$(stat -c %s "$tmp/export/$file")" 'BEGIN {printf "%.1f", b / 1e6}')" "$(peak_mib "$name")"
  done
} > "$tmp/export.md"
rm -rf "$tmp/export"
section merge; log "merge"
mkdir -p "$tmp/merge"
"$egk" fit "${bf[@]}" --vdb-threshold 0 --no-inside-only -o "$tmp/merge/part1.vdb" > /dev/null
cp "$tmp/merge/part1.vdb" "$tmp/merge/part2.vdb"
seconds=()
for ((r = 0; r < repeats; ++r)); do
  rm -f "$tmp/merge/merged.vdb"
  timed merge "$egk" merge "$tmp/merge/part1.vdb" "$tmp/merge/part2.vdb" -o "$tmp/merge/merged.vdb" --json
  seconds+=("$(json "$tmp/merge.out" seconds)")
done
{
  echo "| merge | parts MB | median s | output MB | peak RSS MiB |"
  echo "|---|---|---|---|---|"
  printf '| 2 parts (Blunt Fin, threshold 0, default voxel) | 2 x %s | %s | %s | %s |\n' \
    "$(awk -v b="$(stat -c %s "$tmp/merge/part1.vdb")" 'BEGIN {printf "%.1f", b / 1e6}')" \
    "$(fmt "$(median "${seconds[@]}")" %.3f)" \
    "$(awk -v b="$(stat -c %s "$tmp/merge/merged.vdb")" 'BEGIN {printf "%.1f", b / 1e6}')" "$(peak_mib merge)"
} > "$tmp/merge.md"
rm -rf "$tmp/merge" "$tmp/export"

# --- in situ --------------------------------------------------------------------------------------
section "in situ"; log "in situ"
"$bench" --mode insitu --data "$data" --repeats "$repeats" > "$tmp/insitu.md"

# --- the Python binding ---------------------------------------------------------------------------
section python; log "python binding"
python_cmd="PYTHONPATH=build/python /usr/bin/python3 examples/bench/python_overhead.py --data $data_arg --repeats $((3 * repeats)) --markdown"
{
  echo "| input | C egk_fit median s | Python egk.fit median s (/ C) | egk.fit + kernel arrays median s (/ C) | egk.fit outside egk_fit's clock (/ C median) | reading the kernels | load 1, 5, 15 min |"
  echo "|---|---|---|---|---|---|---|"
  PYTHONPATH=build/python "$py" examples/bench/python_overhead.py --data "$data" --repeats $((3 * repeats)) --markdown
} > "$tmp/python.md"

# --- scattered points -----------------------------------------------------------------------------
section scattered
# The default pipeline and the shapes alone (no refinement, no terms) at every size.
runs_list="10000:default 10000:shapes 100000:default 100000:shapes"
[ $quick = 1 ] || runs_list="$runs_list 1000000:default 1000000:shapes"
{
  echo "| points | kind | pipeline | tetrahedra | threads | median s | µs per point | triangulate s | guides s | fit s | refinement + terms s | peak RSS MiB |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
  for spec in $runs_list; do
    n=${spec%%:*} pipeline=${spec#*:}
    for kind in uniform clustered; do
      log "scattered: $n $kind $pipeline"
      name=scattered_${n}_${kind}_$pipeline
      timed "$name" "$bench" --mode scattered --kind $kind --n $n --repeats "$repeats" --pipeline $pipeline
      "$py" - "$(cat "$tmp/$name.out")" "$(peak_mib "$name")" <<'PY'
import json, sys
d = json.loads(sys.argv[1])
print(f"| {d['points']:,} | {d['kind']} | {d['pipeline']} | {d['tetrahedra']:,} | {d['threads']} | {d['seconds']:.3f} | "
      f"{d['microseconds_per_point']:.1f} | {d['triangulate']:.3f} | {d['guides']:.3f} | {d['fit']:.3f} | "
      f"{d['terms']:.3f} | {sys.argv[2]} |")
PY
    done
  done
} > "$tmp/scattered.md"

# --- peers ----------------------------------------------------------------------------------------
skip_scipy=${EGK_PEERS_SKIP_SCIPY:-0}; [ $quick = 1 ] && skip_scipy=1
peers_cmd="examples/bench/peers.sh $data_arg OUT $repeats"
[ "$skip_scipy" = 1 ] && peers_cmd="EGK_PEERS_SKIP_SCIPY=1 $peers_cmd"
section peers
if "$py" -c 'import vtk, scipy' 2> /dev/null; then
  log "peers: $peers_cmd"
  EGK_PEERS_SKIP_SCIPY=$skip_scipy examples/bench/peers.sh "$data" "$tmp/peers" "$repeats" > "$tmp/peers.md"
  rm -rf "$tmp/peers"
else
  log "peers: not measured (python3-vtk9 or python3-scipy missing)"
  echo "Not measured in this run: Debian's python3-vtk9 and python3-scipy are not installed for /usr/bin/python3." \
    > "$tmp/peers.md"
fi

# --- the document ---------------------------------------------------------------------------------
minutes=$(( ($(date +%s) - started + 30) / 60 ))
load_end=$(cut -d' ' -f1-3 /proc/loadavg)
log "measured in $minutes min; load average $load_end"
runs="$repeats runs" fits="$repeats fits"
[ "$repeats" = 1 ] && runs="1 run" fits="1 fit"
invocation="examples/bench/benchmarks.sh $data_arg$quick_flag"
[ "$repeats" = 3 ] || invocation="$invocation --repeats $repeats"
# text: a quoted here-document with @NAME@ placeholders filled in
text() {
  sed -e "s|@DATA@|$data_arg|g" -e "s|@RUNS@|$runs|g" -e "s|@FITS@|$fits|g" -e "s|@R@|$repeats|g" \
      -e "s|@FITCMD@|$fit_cmd|g" -e "s|@PEERSCMD@|$peers_cmd|g" -e "s|@PYTHONCMD@|$python_cmd|g"
}
doc=$tmp/benchmarks.md
{
  cat <<EOF
# Benchmarks

<!-- Generated by examples/bench/benchmarks.sh: change the script and run it again, do not edit this file. -->

Generated by \`$invocation -o docs/benchmarks.md\` on $(date -u '+%Y-%m-%d %H:%M UTC')
($mode_word run, $minutes min), $version, commit $commit. Running that command again regenerates every
table below; \`--quick\` leaves out PRAXIS, the million-point rows and SciPy.

Machine: \`nproc\` = $(nproc), $cpu, $mem, $os; $compiler, CMake build type $build_type (\`$flags\`).
Load average (1, 5, 15 min): $load_start at the start of the run, $load_end at its end; 1-minute load as
each section started: $loads.

EOF
  text <<'EOF'
## How to read these

The machine is a shared 2-core virtual machine, and its timings are noisy: the same command can differ by
tens of percent between runs, and more while other jobs run (the load average above shows how busy it
was). So every time below is the median of @RUNS@, and every ratio divides two figures measured in the same
run (one thread against two, a warm refit against a cold fit), or a figure by a published constant (the
paper's Table 1 fitting times). Figures from different runs, or other machines, compare only roughly.
Commands run from the repository root after `./setup.sh`; OUT stands for the script's scratch folder.

## Fit time

```sh
@FITCMD@
```

The wall time of `egk_fit` (triangulation + guide points + PCA + minimisation + partition-of-unity
refinement + interpolating terms; reading the file is excluded), default energy and options (`pca`: the PCA shapes, the default; `lm`: LM with its global search; `praxis`: NLopt's PRAXIS, as the
paper). "vs paper" divides the paper's Table 1
fitting time (Blunt Fin 27.8 min, Combustion 40.8 min, on a 3.0 GHz Pentium IV) by the median; "vs 1
thread" divides the 1-thread median of the same configuration in this run by the 2-thread median (below 1x:
the second thread was slower).

EOF
  cat "$tmp/fit.md"
  text <<'EOF'

The Delaunay mean energies are set by a few hull points whose tetrahedra span the concave parts of the
convex hull (docs/fitting.md); the median energies are small. Blunt Fin's Delaunay triangulation is
sequential: the grid's many cospherical points need CGAL's exact arithmetic, and they crowd CGAL's lock
grid, where the parallel insertion is slower, so it is used only where points spread over that grid
(docs/design.md). The phases below show the triangulation's share.

### Phases and peak memory

One `egk fit` process per run (default method PCA, all cores), median of @RUNS@ for each column separately, and the peak
RSS of the whole process (`/usr/bin/time -v`; reading the file included):

```sh
build/bin/egk fit @DATA@/bluntfinxyz.bin --q @DATA@/bluntfinq.bin --topology cells|delaunay --json
build/bin/egk fit @DATA@/combxyz.bin --q @DATA@/combq.bin --topology cells|delaunay --json
```

EOF
  cat "$tmp/phases.md"
  text <<'EOF'

## Evaluation

`egk_evaluate` of Blunt Fin's kernels on a 128³ grid (kernel sums for weight and value, the inside test and
linear interpolation), `seconds.evaluate` of the JSON, median of @RUNS@; S is eq. 10 (docs/evaluation.md).
Two ensembles, each made once beforehand: the default (PCA shapes, ghosts, refined amplitudes, interpolating
coefficients and gradients) and the paper's method as written (`--faithful`):

```sh
build/bin/egk fit @DATA@/bluntfinxyz.bin --q @DATA@/bluntfinq.bin -o OUT/bf.csv
build/bin/egk fit @DATA@/bluntfinxyz.bin --q @DATA@/bluntfinq.bin --faithful -o OUT/bf_faithful.csv
build/bin/egk eval @DATA@/bluntfinxyz.bin --q @DATA@/bluntfinq.bin --kernels OUT/bf.csv|OUT/bf_faithful.csv \
    --grid 128 --threads 1|2 --json
```

EOF
  cat "$tmp/eval.md"
  text <<'EOF'

The default ensemble's boundary kernels are smaller (ghost splats), which makes it faster to splat. Along a grid row a kernel's
exponent is quadratic in the column, so its Gaussian follows a two-multiplication recurrence instead of an
`exp` per voxel.

## Rendering

Blunt Fin, the default ensemble of the evaluation above, `seconds` of the JSON (rendering only), median of
@RUNS@:

```sh
build/bin/egk render @DATA@/bluntfinxyz.bin --q @DATA@/bluntfinq.bin --kernels OUT/bf.csv \
    --mode xray --size 1024x1024 --threads 1|2 -o OUT/x.png --json    # and --mode composite --size 512x512
```

EOF
  cat "$tmp/render.md"
  text <<'EOF'

Where the renderer's time goes (docs/rendering.md):

- The X-ray clipped to the mesh (the default) deals bands of 8 rows to the workers in turn, each with its
  own depth nodes; pairs whose chord lies inside the pixel's interval find their depth node once per
  stretch of pixels, and the normal CDF is a table of cubics read once per lookup. The unclipped X-ray
  deals rows in stripes of 4, so that kernels crowded into the middle of the image do not leave one
  worker with most of the work.
- The large arrays (images, ray domain, depth nodes) come in 2 MiB transparent huge pages: fresh memory
  costs about 1 ms per MB on this virtual machine.
- Along a row a footprint's exponent is quadratic in the column: `exp(-m²/2)` follows a
  two-multiplication recurrence, the row clipped to the quadratic's roots (a direct `exp` for footprints
  narrower than a pixel).
- The composite fills chunks of sheets kernel-major: each kernel computes its footprint and conditional
  depth mean once per pixel, then touches only the sheets within its depth spread of that mean; the normal
  CDF comes from a cubic-Hermite table (error < 2e-11). A pixel's sheets lie next to each other in the
  chunk buffers, and each worker zeroes its own rows of them, so the buffers (2 x 67 MB at 512², 32 sheets
  a chunk) are first touched in parallel.

## Export

Blunt Fin, the default pipeline, `seconds.export` of the JSON (the export only), one `egk fit` process per run and
output, median of @RUNS@, with the file's size and the process's peak RSS (`examples/bench/export.sh` times
the same commands):

```sh
build/bin/egk fit @DATA@/bluntfinxyz.bin --q @DATA@/bluntfinq.bin [EXPORT OPTIONS] -o OUT/FILE --json
```

EOF
  cat "$tmp/export.md"
  text <<'EOF'

The VDB exporter (default voxel: the longest side of the centres' box / 256) bins each kernel's truncated
support by the 8³ leaves it overlaps and fills whole leaves on worker threads (no write contention); by
default only voxels inside the mesh are active, from the core's inside test on the 128³-voxel bricks that
hold a binned leaf (`--no-inside-only`: the whole support, no inside test). Its time includes the eq. 10
statistics of the file's metadata (`egk_evaluate` on 64³ with the inside test) and OpenVDB's writing (zip
compression). The glb is one merged mesh of 6x8 UV spheres;
`--gltf-instancing` writes one sphere and a transform per kernel.

### Merge

Two VDB parts summed into one, as the parts of an MPI run are (docs/embedding.md): Blunt Fin's VDB written
with threshold 0 and its whole support (`--no-inside-only`, as parts to merge are) at the default voxel size, and a copy of it; `seconds` of the JSON, median of @RUNS@:

```sh
build/bin/egk fit @DATA@/bluntfinxyz.bin --q @DATA@/bluntfinq.bin --vdb-threshold 0 --no-inside-only -o OUT/part1.vdb
cp OUT/part1.vdb OUT/part2.vdb
build/bin/egk merge OUT/part1.vdb OUT/part2.vdb -o OUT/merged.vdb --json
```

EOF
  cat "$tmp/merge.md"
  text <<'EOF'

## In situ

Blunt Fin: a cold fit, new values without a refit (`egk_ensemble_set_values`), and a warm refit
(`warm_start`) after every point moved by at most 5 % of its spacing along a smooth field; medians of
@RUNS@ (101 for the value update), ratios against the cold fit of the same run:

```sh
build/bin/egk_bench --mode insitu --data @DATA@ --repeats @R@
```

EOF
  cat "$tmp/insitu.md"
  text <<'EOF'

The warm refit's iteration count does not depend on the machine (`tests/test_embedding.c` asserts at most
half the cold refit's, and the same mean energy within 1 %). Its wall-time saving is smaller than the
iteration ratio, because the guide points, the first trial of every point and the check of each warm kernel
against the PCA guess cost the same warm or cold (docs/embedding.md).

## Python binding

The same Blunt Fin fit (default options, cells, all cores) through the C API and through the Python
package (docs/python.md), alternating within one run: the C side is `build/bin/egk_python_overhead`
(`egk_read_file` once, then one `egk_fit` per request, in its own process), the Python side `egk.fit` on
an `egk.read` Dataset, and `egk.fit` followed by reading every kernel into numpy (`Ensemble.kernels`: one
ctypes call per kernel); each side fits once untimed first, and every other round runs the sides in the
reverse order. Reading the files is excluded. The two end-to-end ratios are within the machine's noise;
the binding's own cost is better seen in the last two columns: egk.fit's wall time less the fit's own
clock (`stats["seconds_total"]`), and the time of `Ensemble.kernels` alone.

```sh
@PYTHONCMD@
```

EOF
  cat "$tmp/python.md"
  text <<'EOF'

## Scattered points

N random points in the unit cube, uniform or clustered (20 Gaussian blobs, σ = 0.03), Delaunay topology,
all cores, the default pipeline (PCA shapes, refinement, interpolating terms) or the shapes alone
(`--pipeline shapes`: no refinement, plain terms); one process per row, the median of @FITS@ in it (the phases
are the last fit's), and the peak RSS of the whole process (`/usr/bin/time -v`):

```sh
build/bin/egk_bench --mode scattered --kind uniform|clustered --n N --repeats @R@ [--pipeline shapes]
```

Point-cloud kernels are compact (docs/evaluation.md: within 3 d8 and the convex hull), so the refinement's
sample-kernel matrix and the terms' neighbourhoods grow with the point count; they are still most of the
default pipeline's time and memory.

EOF
  cat "$tmp/scattered.md"
  [ $quick = 1 ] && printf '\n(A quick run: only the full run measures a million points.)\n'
  text <<'EOF'

From 10,000 points CGAL inserts in parallel (TBB) where the points spread over its lock grid, and the fit
visits the points along a Z-order curve. `examples/bench/scattered.sh` measures the same rows.

## Peers

Same points (Blunt Fin's 40,960), same analytic field (`egk eval`'s "wave"), same 128³ grid over the
points' box, error over the grid points inside the mesh. egk's time is the whole path from points to grid:
fit (default pipeline, cells) + resampling the kernel sums (`density_only`); the peers' time is their filter's `Update()`
(its point locator built inside) or SciPy's construction + evaluation. Median of @RUNS@ (a method slower
than 60 s runs once); VTK's point interpolators use both cores, SciPy one.

```sh
apt-get install python3-vtk9 python3-scipy        # Debian's, for /usr/bin/python3
@PEERSCMD@
```

EOF
  cat "$tmp/peers.md"
  [ "$skip_scipy" = 1 ] && printf '\n(SciPy'"'"'s row is left out of this run: it takes minutes; a full run without EGK_PEERS_SKIP_SCIPY=1 measures it.)\n'
  text <<'EOF'

SPH with a fixed smoothing length (h, the median distance to the nearest other point) leaves the grid
points far from every data point without neighbours (NaN, charged as the full error): Blunt Fin's spacing
varies by about 100x between its boundary layer and the far field. SciPy's linear interpolation on the
Delaunay tetrahedra is queried at the inside grid points only.
EOF
} > "$doc"

if [ -n "$out_file" ]; then
  mv "$doc" "$out_file"
  log "wrote $out_file"
else
  cat "$doc"
fi
