#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (GoogleTest suites, CLI checks,
# fuzz smoke runs) through CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/bootstrap.sh
./scripts/build.sh
cd build
ctest --output-on-failure -j2 "$@"
