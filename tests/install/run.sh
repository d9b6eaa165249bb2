#!/usr/bin/env bash
# Install the build tree into a scratch prefix, then build and run a consumer against it,
# and run the installed command line.
set -euo pipefail
build_dir=$1
source_dir=$(cd "$(dirname "$0")" && pwd)
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cmake --install "$build_dir" --prefix "$scratch/prefix" >/dev/null
cmake -S "$source_dir/example" -B "$scratch/build" -DCMAKE_PREFIX_PATH="$scratch/prefix" >/dev/null
cmake --build "$scratch/build" >/dev/null
"$scratch/build/consumer"
# The installed cml runs its learning commands itself and the simulation commands through
# the installed helper.
cml="$scratch/prefix/bin/cml"
if [[ -x $cml ]]; then
  "$cml" --help | grep -q "fit"
  if [[ -x $scratch/prefix/libexec/cml/cml-sim ]]; then
    "$cml" explore --help | grep -q "Usage: cml explore"
  fi
fi
