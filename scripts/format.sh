#!/usr/bin/env bash
# Formats every C++ source of the repository with clang-format and the project's .clang-format:
#   scripts/format.sh          rewrite the files
#   scripts/format.sh --check  change nothing; list the files that are not formatted and exit 1 if any
set -euo pipefail
cd "$(dirname "$0")/.."
command -v clang-format >/dev/null || { echo "format: clang-format is not installed (apt-get install clang-format)" >&2; exit 1; }
mapfile -t files < <(git ls-files '*.cpp' '*.h')
if [ "${1:-}" = "--check" ]; then
  bad=0
  for f in "${files[@]}"; do
    if ! clang-format --style=file "$f" | cmp -s - "$f"; then echo "format: $f is not formatted"; bad=1; fi
  done
  exit $bad
fi
clang-format -i --style=file "${files[@]}"
