#!/usr/bin/env bash
# Installs every Debian package that treekit's build, tests and benchmarks need.
# Idempotent and quiet when everything is already there.
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config
  clang libclang-rt-14-dev          # libFuzzer targets
  libglm-dev libtbb-dev
  libcgal-dev libgmp-dev libmpfr-dev
  libopenmesh-dev
  libopenvdb-dev libboost-iostreams-dev libblosc-dev zlib1g-dev
  libtinygltf-dev nlohmann-json3-dev libstb-dev
  libcli11-dev libpugixml-dev
  libembree-dev                     # treekit render (Embree 3 ray tracing)
  libgtest-dev libgmock-dev libbenchmark-dev
  nodejs                            # glTF validator (npm package) in the tests
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "bootstrap: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo_cmd apt-get update -qq
  $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
