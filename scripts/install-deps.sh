#!/usr/bin/env bash
# Install the Debian 12 packages cml needs, only those that are missing.
#   scripts/install-deps.sh build   compilers, libraries, test and benchmark frameworks
#   scripts/install-deps.sh demo    build + what the reproduction uses (plots, video)
#   scripts/install-deps.sh fuzz    build + clang and its libFuzzer/sanitizer runtime
#   scripts/install-deps.sh lint    build + clang-format and clang-tidy (scripts/lint.sh)
set -euo pipefail

build_packages=(
  # ninja: the generator of new build trees (Makefile, .ci/run)
  cmake g++ make ninja-build
  libeigen3-dev nlohmann-json3-dev libcli11-dev
  # OpenBLAS and its LAPACK for large fits (CMake option CML_USE_BLAS, src/core/dense.h)
  libopenblas-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libmujoco-dev libqhull-dev libgl1-mesa-dev libglvnd-dev
  # MuJoCo's sample models: plants/arm26.json and plants/humanoid.json run on them
  libmujoco-samples
  libegl-dev libegl-mesa0 libgl1-mesa-dri
  python3 python3-dev pybind11-dev python3-numpy python3-pytest
  # scikit-learn for the parity tests and cml.LassoLarsIC's check_estimator (20 MB of .debs)
  python3-sklearn
  # Open MPI for cml-mpi (optional at build time: CMake skips the driver without it) and its test
  libopenmpi-dev openmpi-bin
)
demo_packages=(python3-matplotlib ffmpeg)
fuzz_packages=(clang libclang-rt-14-dev)
# clang-tidy brings run-clang-tidy; both tools are version 14 on Debian 12
lint_packages=(clang-format clang-tidy)

packages=("${build_packages[@]}")
case "${1:-build}" in
  build) ;;
  demo) packages+=("${demo_packages[@]}") ;;
  fuzz) packages+=("${fuzz_packages[@]}") ;;
  lint) packages+=("${lint_packages[@]}") ;;
  *) echo "usage: scripts/install-deps.sh [build|demo|fuzz|lint]" >&2; exit 2 ;;
esac

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
((${#missing[@]})) || exit 0

echo "cml: installing missing Debian packages: ${missing[*]}"
if [[ $(id -u) -eq 0 ]]; then
  sudo=()
elif command -v sudo >/dev/null; then
  sudo=(sudo)
else
  echo "cml: run as root: apt-get install ${missing[*]}" >&2
  exit 1
fi
"${sudo[@]}" apt-get update -qq
DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
