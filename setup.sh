#!/usr/bin/env bash
# egk set-up: installs the Debian packages egk needs (only those missing; apt-get, as root or with
# sudo), then configures and builds into build/. Safe to run again: it only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")"

packages=(build-essential cmake pkg-config libcgal-dev libtbb-dev libgmp-dev libmpfr-dev libboost-dev
          libeigen3-dev libnlopt-dev libcmocka-dev libpng-dev libopenvdb-dev libboost-iostreams-dev
          libtinygltf-dev libstb-dev nlohmann-json3-dev blender python3-numpy
          gfortran libopenmpi-dev openmpi-bin
          paraview python3-paraview xvfb xauth  # tests/paraview_check.sh (pvbatch needs python3-paraview)
          groff-base  # tests/install_check.sh renders the man page
          libexpat1-dev zlib1g-dev liblz4-dev liblzma-dev libcgns-dev libexodusii-dev  # reader plugins
          python3-pytest  # tests: the Python package (VTK's own writers come with python3-paraview,
                          # whose vtkmodules Debian's python3 imports; python3-vtk9 conflicts with it)
          valgrind clang libclang-rt-14-dev)  # check.sh: memcheck, and libFuzzer/sanitizer runtimes
missing=()
for package in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The Khronos glTF validator and three.js (its GLTFLoader) for the glTF tests (npm registry; only if
# not there yet).
if ! command -v npm > /dev/null; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends nodejs npm
fi
node_packages=(gltf-validator@2.0.0-dev.3.10 three@0.187.0)
for package in "${node_packages[@]}"; do
  if [ ! -d "build/node/node_modules/${package%@*}" ]; then
    mkdir -p build/node
    npm install --prefix build/node --silent --no-audit --no-fund --save-exact "$package" > /dev/null
  fi
done

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release > build.log 2>&1 || { cat build.log; exit 1; }
cmake --build build -j"$(nproc)" >> build.log 2>&1 || { tail -50 build.log; exit 1; }
echo "setup: built into build/ (log in build.log)"
