#!/usr/bin/env bash
# Formats every C++ file of the repository with .clang-format (clang-format from Debian's
# clang-format package); --check lists the files that differ and fails instead.
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cpp' '*.h' | grep -v '^tests/gltf_validator/')
if [ "${1:-}" = "--check" ]; then
  clang-format --dry-run --Werror "${files[@]}"
else
  clang-format -i "${files[@]}"
fi
