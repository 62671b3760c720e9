#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (GoogleTest suites, CLI checks,
# fuzz smoke runs) through CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/bootstrap.sh
./scripts/build.sh
if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1 && [ -z "${TREEKIT_CHROMIUM:-}" ]; then
  echo "test.sh: no Chromium installed: the browser tests of treekit view (ViewBrowser.*) are skipped"
fi
cd build
ctest --output-on-failure -j2 "$@"
