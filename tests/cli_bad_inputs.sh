#!/usr/bin/env bash
# The egk program against bad input: every case runs under a time cap (EGK_CAP_SECONDS, default 10 s)
# and an address-space cap (EGK_CAP_MEMORY_KB, default 1 GiB; 0 = none, for sanitizer builds whose
# shadow memory needs more), and must end with the expected exit code and a message that says why.
# After each case: the protected input files are unchanged, no temporary file (.egk-*.tmp) is left,
# and a case that hit a cap fails. EGK_CLI_WRAPPER runs the program under a tool (valgrind; its own
# error exit code 99 then fails the case).
#   tests/cli_bad_inputs.sh EGK_BINARY WORK_FOLDER
set -uo pipefail
egk=$1
work=$2
seconds=${EGK_CAP_SECONDS:-10}
memory_kb=${EGK_CAP_MEMORY_KB:-1048576}
wrapper=${EGK_CLI_WRAPPER:-}
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1

passed=0 failed=0 capped=0
say_fail() { echo "FAIL $id: $*"; failed=$((failed + 1)); }

# --- inputs made here ----------------------------------------------------------------------------
printf 'x,y,z,value\n0,0,0,1\n1,0,0,2\n0,1,0,3\n0,0,1,4\n1,1,0,5\n1,0,1,6\n0,1,1,7\n1,1,1,8\n' > in.csv
python3 - << 'EOF'
import random, struct
random.seed(5)
with open("cloud.csv", "w") as f:
    f.write("x,y,z,value\n")
    for i in range(300):
        x, y, z = random.random(), random.random(), random.random()
        f.write(f"{x},{y},{z},{x + 2 * y}\n")
# PLOT3D whole single-grid 3D, little endian: 4x3x3 grid and a q file
nx, ny, nz = 4, 3, 3
n = nx * ny * nz
xyz = [float(i % nx) for i in range(n)] + [float((i // nx) % ny) for i in range(n)] + \
      [float(i // (nx * ny)) + 0.1 * (i % 2) for i in range(n)]
with open("grid.xyz", "wb") as f:
    f.write(struct.pack("<3i", nx, ny, nz) + struct.pack(f"<{3 * n}f", *xyz))
with open("grid.q", "wb") as f:
    f.write(struct.pack("<3i", nx, ny, nz) + struct.pack("<4f", 0.5, 0, 1, 0))
    f.write(struct.pack(f"<{5 * n}f", *[float(i % 7) for i in range(5 * n)]))
# 5 collinear points and 2 off the line
with open("needles.csv", "w") as f:
    f.write("x,y,z,value\n" + "".join(f"{t},{2 * t},{3 * t},{t}\n" for t in range(5)) +
            "0.3,0,1,1\n2,1,0,2\n")
with open("bom.csv", "wb") as f:
    f.write(b"\xef\xbb\xbfx,y,z,value\n" + open("in.csv", "rb").read().split(b"\n", 1)[1])
with open("cr.csv", "wb") as f:
    f.write(open("in.csv", "rb").read().replace(b"\n", b"\r"))
with open("binary.csv", "wb") as f:
    f.write(b"x,y,z,value\n0,0,0,1\n1,\x01\x9b[2J\xff,0,2\n")
with open("huge.csv", "w") as f:
    f.write("x,y,z,value\n" + "".join(f"{i % 2},{(i // 2) % 2},{i // 4},1\n" for i in range(7)) + "1e200,0,0,1\n")
with open("overclaim.vtk", "w") as f:
    f.write("# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 50000000 float\n0 0 0 1 0 0\n")
with open("badindex.vtk", "w") as f:
    f.write("# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n"
            "0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 1 5\n4 0 1 2 9\nCELL_TYPES 1\n10\n")
with open("tf.txt", "w") as f:
    f.write("0 0 0 0 0\n1 1 1 1 0.5\n")
with open("garbage.vdb", "wb") as f:
    f.write(b"\x20\x42\x44\x56" + bytes(random.randrange(256) for _ in range(400)))
EOF
"$egk" fit in.csv -o kernels.csv > /dev/null || { echo "cannot make kernels.csv"; exit 1; }
"$egk" fit grid.xyz --q grid.q --topology cells --voxel-size 0.25 -o part.vdb > /dev/null ||
  { echo "cannot make part.vdb"; exit 1; }
awk -F, 'NR == 1 {print; next} NR == 2 {$6 = "1e300"} {print}' OFS=, kernels.csv > wide_kernels.csv
ln -sf in.csv link_to_input.csv
ln -f in.csv hardlink_to_input.csv
ln -sf missing/target.csv dangling.csv
mkdir -p folder.csv a_folder
printf 'x,y,z\n' > noextension
printf 'precious\n' > readonly.csv && chmod 0444 readonly.csv
printf 'precious\n' > precious.png
printf 'precious\n' > precious_b.glb
rm -f fifo.csv && mkfifo fifo.csv
protected="in.csv grid.xyz grid.q kernels.csv part.vdb tf.txt readonly.csv precious.png precious_b.glb"
checksums() { for f in $protected; do cksum < "$f"; done; }
reference=$(checksums)

# --- one case: ID EXIT FRAGMENT [ulimit -f KB] -- egk arguments ------------------------------------
# EXIT is the expected exit code; FRAGMENT must appear in stderr (empty: anything). File size limit in
# KiB blocks ("-" for none).
case_() {
  id=$1 expect=$2 fragment=$3 fsize=$4
  shift 5
  local started=$SECONDS
  (
    [ "$memory_kb" != 0 ] && ulimit -v "$memory_kb"
    [ "$fsize" != - ] && ulimit -f "$fsize"
    exec timeout -s KILL "$seconds" $wrapper "$egk" "$@"
  ) > "$id.out" 2> "$id.err" < /dev/null
  local code=$?
  local elapsed=$((SECONDS - started))
  if [ $code -eq 137 ] || grep -q "std::bad_alloc\|out of memory" "$id.err"; then
    say_fail "hit a cap (exit $code after ${elapsed} s): $*"
    capped=$((capped + 1))
  elif [ $code -ne "$expect" ]; then
    say_fail "exit $code, expected $expect: egk $*"
    sed 's/^/    /' "$id.err" | head -5
  elif [ -n "$fragment" ] && ! grep -qF -- "$fragment" "$id.err"; then
    say_fail "stderr lacks '$fragment': egk $*"
    sed 's/^/    /' "$id.err" | head -5
  elif [ "$(checksums)" != "$reference" ]; then
    say_fail "a protected input changed: egk $*"
    reference=$(checksums)
  elif ls -A | grep -q '^\.egk-.*\.tmp$'; then
    say_fail "a temporary file was left: $(ls -A | grep '^\.egk-') : egk $*"
    rm -f .egk-*.tmp
  else
    passed=$((passed + 1))
  fi
}

# Outputs that are inputs: refused before any work, the input untouched.
case_ C01 2 "is the input in.csv" - -- fit in.csv -o in.csv
case_ C02 2 "is the input grid.q" - -- fit grid.xyz --q grid.q --format ply -o grid.q
case_ C03 2 "is the input in.csv" - -- render in.csv -o in.csv
case_ C04 2 "is the input part.vdb" - -- merge part.vdb part.vdb -o part.vdb
case_ C05 2 "is the input in.csv" - -- fit in.csv -o link_to_input.csv
case_ C06 2 "is the input in.csv" - -- fit in.csv -o hardlink_to_input.csv
case_ C07 2 "is the input kernels.csv" - -- eval in.csv --kernels kernels.csv -o kernels.csv
case_ C08 2 "is the input tf.txt" - -- render in.csv --mode composite --tf tf.txt -o tf.txt
case_ C09 2 "named twice as an output" - -- fit in.csv -o out.csv -o ./out.csv
case_ C10 2 "named twice as an output" - -- eval in.csv --slice z=0.5 --png-weight s.png --png-density s.png
# Outputs egk may not replace: refused before any work.
case_ C11 1 "is read-only" - -- fit in.csv -o readonly.csv
case_ C12 1 "symbolic link to a missing file" - -- fit in.csv -o dangling.csv
case_ C13 1 "not a regular file" - -- fit in.csv -o /dev/null
case_ C14 1 "is a folder" - -- fit in.csv -o folder.csv
case_ C15 1 "does not exist" - -- fit in.csv -o no_such_folder/out.csv
case_ C16 1 "not a regular file" - -- fit in.csv -o fifo.csv
case_ C17 1 "is read-only" - -- render in.csv -o readonly.csv
# A full disk (the file size limit): the old file stays, nothing is left behind, no SIGXFSZ death.
case_ C18 1 "File too large" 1 -- render in.csv -o precious.png
case_ C19 1 "File too large" 1 -- eval in.csv --slice z=0.5 --png-weight precious.png
case_ C20 1 "1 of 3 outputs failed and were left as they were; written: c1.csv c3.ply" 6 -- \
  fit in.csv -o c1.csv -o precious_b.glb -o c3.ply
[ -s c1.csv ] && [ -s c3.ply ] || say_fail "C20: the outputs that could be written were not"
# Bounded in time and memory.
case_ C21 0 "" - -- fit needles.csv -o needles.vdb
case_ C22 1 "use at most" - -- render in.csv --mode composite --sheets 100000 -o sheets.png
case_ C23 1 "" - -- fit overclaim.vtk -o overclaim.csv
case_ C24 1 "not a regular file" - -- fit fifo.csv -o fifo_out.csv
case_ C25 1 "not a regular file" - -- fit /dev/zero --input-format csv -o zero_out.csv
case_ C26 1 "not a regular file" - -- render in.csv --mode composite --tf /dev/zero -o tf_zero.png
case_ C27 1 "fifo.csv: not a regular file" - -- render in.csv --kernels fifo.csv -o kernels_fifo.png
case_ C28 1 "" - -- merge garbage.vdb part.vdb -o garbage_merged.vdb
case_ C29 1 "/dev/zero: not a regular file" - -- render in.csv --kernels /dev/zero -o kernels_zero.png
case_ C30a 1 "voxel visits (the budget is" - -- fit needles.csv --voxel-size 0.001 -o needles_fine.vdb
awk -F, 'NR == 1 {print; next} NR == 2 {$7 = "1e-300"} {print}' OFS=, kernels.csv > thin_kernels.csv
case_ C30b 1 "is a semi-axis outside [1e-100, 1e100]" - -- eval in.csv --kernels thin_kernels.csv
# Wrong or unclear answers.
case_ C30 1 "1e-100, 1e100" - -- render in.csv --kernels wide_kernels.csv -o wide.png
case_ C31 1 "index or magnitude out of range" - -- fit huge.csv -o huge_out.csv
case_ C32 1 "has no extension" - -- fit noextension -o noext_out.csv
case_ C33 1 "is a folder, not a file" - -- fit a_folder -o folder_out.csv
case_ C34 0 "" - -- fit bom.csv -o bom_out.csv
case_ C35 0 "" - -- fit cr.csv -o cr_out.csv
case_ C36 1 "\\x" - -- fit binary.csv -o binary_out.csv
if grep -q $'\x01\|\x9b\|\xff' C36.err; then say_fail "C36: raw binary bytes in the message"; fi
case_ C37 1 "cell 0" - -- fit badindex.vtk -o badindex_out.csv
# Non-finite numbers in every numeric option.
n=38
for option in "--azimuth nan" "--elevation inf" "--zoom 1e999" "--voxel-size nan" "--vdb-threshold inf" \
  "--iso nan" "--every inf" "--value-range nan:1" "--value-range 0:inf" "--region 0,0,0:1,nan,1" \
  "--far-factor nan" "--axis-bound inf" "--penalty nan" "--restarts nan" "--threads inf" "--grid nan" \
  "--cutoff nan" "--outside-weight inf" "--perspective nan" "--sheets inf" "--slice z=nan"; do
  # shellcheck disable=SC2086
  case_ "C$n" 2 "${option%% *}" - -- render in.csv $option -o nonfinite.png
  n=$((n + 1))
done
# Names of 245-255 bytes: the temporary name does not grow with the target's.
for length in 245 250 255; do
  name=$(printf 'k%.0s' $(seq 1 $((length - 4)))).csv
  case_ "C$n" 0 "" - -- fit in.csv -o "$name"
  [ -s "$name" ] || say_fail "C$n: the $length-byte name was not written"
  n=$((n + 1))
done

echo "cli bad inputs: $((passed + failed)) cases, caps ${seconds} s and ${memory_kb} KiB, $capped hit a cap"
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
