#!/usr/bin/env bash
# Formatting and lint of the C++ tree (docs/hardening.md, "Format and lint"). Any finding
# fails (exit 1).
#
#   scripts/lint.sh [--format] [--tidy] [--build DIR] [--jobs N] [PATH ...]
#
#   --format   every tracked .cc and .h file against .clang-format (clang-format --dry-run
#              --Werror): prints each place that would change
#   --tidy     clang-tidy (.clang-tidy) on the translation units of DIR/compile_commands.json
#              (default build/; configured here when missing), our headers included
#   PATH ...   limit clang-tidy to these translation units or those under these folders
#              (e.g. src, src/core/lars.cc); default every one of ours (src, tests, bench,
#              python), not generated files
# Neither flag: both. Needs clang-format and clang-tidy (scripts/install-deps.sh lint).
set -euo pipefail
cd "$(dirname "$0")/.."

build=build
jobs=2
do_format=0
do_tidy=0
paths=()
while (($#)); do
  case "$1" in
    --format) do_format=1 ;;
    --tidy) do_tidy=1 ;;
    --build) build="$2"; shift ;;
    --jobs) jobs="$2"; shift ;;
    -h | --help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "lint: unknown option $1" >&2; exit 2 ;;
    *) paths+=("${1%/}") ;;
  esac
  shift
done
((do_format || do_tidy)) || { do_format=1; do_tidy=1; }
((${#paths[@]})) || paths=(src tests bench python)

status=0

if ((do_format)); then
  start=$SECONDS
  # Tracked files; outside a git checkout, every .cc and .h of ours.
  if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    mapfile -t files < <(git ls-files -- '*.cc' '*.h')
  else
    mapfile -t files < <(find include src tests bench python examples \( -name '*.cc' -o -name '*.h' \) | sort)
  fi
  if clang-format --dry-run --Werror "${files[@]}"; then
    echo "lint: format: ${#files[@]} files clean ($((SECONDS - start)) s)"
  else
    echo "lint: format: findings above (fix: clang-format -i FILE)" >&2
    status=1
  fi
fi

if ((do_tidy)); then
  start=$SECONDS
  if [[ ! -f "$build/compile_commands.json" ]]; then
    cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON >/dev/null
  fi
  # Our translation units among the given paths (run-clang-tidy takes a regex on paths,
  # which are absolute, under the source folder the build was configured from).
  root=$(sed -n 's/^cml_SOURCE_DIR:STATIC=//p' "$build/CMakeCache.txt")
  root_regex=$(printf '%s' "${root:-$(pwd)}" | sed 's/[][\.^$*+?(){}|]/\\&/g')
  # A file matches itself, a folder what is under it.
  alternatives=()
  for path in "${paths[@]}"; do
    escaped=$(printf '%s' "$path" | sed 's/[][\.^$*+?(){}|]/\\&/g')
    if [[ -f $path ]]; then alternatives+=("$escaped\$"); else alternatives+=("$escaped/"); fi
  done
  regex="^${root_regex}/($(IFS='|'; echo "${alternatives[*]}"))"
  files_regex=${regex//\$/\"}  # in compile_commands.json a file's path ends at a quote
  count=$({ grep -Eo "\"file\": \"${files_regex#^}[^\"]*" "$build/compile_commands.json" || true; } | sort -u | wc -l)
  if ((count == 0)); then
    echo "lint: tidy: no translation unit of $build/compile_commands.json under ${paths[*]}" >&2
    exit 1
  fi
  log=$(mktemp)
  trap 'rm -f "$log"' EXIT
  if run-clang-tidy -p "$build" -j "$jobs" -quiet "$regex" >"$log" 2>&1; then
    echo "lint: tidy: $count translation units under ${paths[*]} clean ($((SECONDS - start)) s)"
  else
    # run-clang-tidy echoes each command line; keep the findings and the errors.
    sed 's/\x1b\[[0-9;]*m//g' "$log" | grep -v -e '^clang-tidy' -e '^[0-9]* warnings\? generated' \
      -e '^Suppressed' -e '^Use -header-filter' -e '^Running clang-tidy' >&2 || true
    echo "lint: tidy: findings above ($((SECONDS - start)) s)" >&2
    status=1
  fi
fi

exit "$status"
