#!/usr/bin/env bash
# Builds the libFuzzer targets (CMake preset "fuzz", clang) and runs each one for a bounded
# time from its seed corpus in tests/fuzz/corpus/<target>/. Fails on the first finding
# (crash, sanitizer report, leak, timeout, out-of-memory) and names the input that caused it.
#
#   scripts/run_fuzzers.sh [seconds per target, default 60] [target ...]
#
# Targets run CML_FUZZ_JOBS at a time (default: the number of cores): libFuzzer runs one
# process, so on 2 cores two targets of 30 s take 30 s, not 60.
#
# Inputs the fuzzer finds interesting go to build-fuzz/corpus/<target>/ (not the repository);
# findings to build-fuzz/findings/<target>/. Replay one with: build-fuzz/tests/fuzz/<target> FILE
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-60}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(csv_fuzzer model_json_fuzzer spec_fuzzer fit_fuzzer basis_fuzzer)
fi
build=build-fuzz

# clang and its fuzzer runtime when missing, then configure and build the targets only.
scripts/install-deps.sh fuzz
cmake --preset fuzz >/dev/null
cmake --build --preset fuzz --target "${targets[@]}"

# Run each target, CML_FUZZ_JOBS at a time; libFuzzer exits non-zero on any finding.
jobs="${CML_FUZZ_JOBS:-$(nproc)}"
run_target() {
  local target=$1 work="$build/corpus/$1" findings="$build/findings/$1"
  mkdir -p "$work" "$findings"
  ASAN_OPTIONS="detect_leaks=1:abort_on_error=1" UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1" \
    "$build/tests/fuzz/$target" "$work" "tests/fuzz/corpus/$target" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
    -artifact_prefix="$findings/" -print_final_stats=1 >"$build/$target.log" 2>&1
}
status=0
for ((i = 0; i < ${#targets[@]}; i += jobs)); do
  batch=("${targets[@]:i:jobs}")
  pids=()
  for target in "${batch[@]}"; do
    echo "== $target: ${seconds}s"
    run_target "$target" &
    pids+=($!)
  done
  for j in "${!batch[@]}"; do
    target=${batch[j]}
    if ! wait "${pids[j]}"; then
      echo "$target: FINDING (log $build/$target.log):"
      grep -E "ERROR|SUMMARY|runtime error|property violated|Test unit written" "$build/$target.log" | head -20 || true
      status=1
    else
      echo "$target:"
      grep -E "stat::number_of_executed_units|cov:" "$build/$target.log" | tail -2
    fi
  done
done
exit $status
