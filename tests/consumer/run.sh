#!/usr/bin/env bash
# run.sh installed|subdirectory <treekit build> <treekit source> <work folder> [compiler launcher]
# Builds and runs a consumer project: against `cmake --install` of the build (find_package),
# or with treekit's source as a subproject (add_subdirectory).
set -euo pipefail
mode=$1 build=$2 source=$3 work=$4 launcher=${5:-}
rm -rf "$work"
mkdir -p "$work"
generator=()
command -v ninja >/dev/null 2>&1 && generator=(-G Ninja)
flags=(-DCMAKE_BUILD_TYPE=Release)
[ -n "$launcher" ] && flags+=("-DCMAKE_CXX_COMPILER_LAUNCHER=$launcher")
case $mode in
  installed)
    cmake --install "$build" --prefix "$work/prefix" >/dev/null
    [ -f "$work/prefix/lib/cmake/treekit/treekitConfig.cmake" ] || { echo "no treekitConfig.cmake installed"; exit 1; }
    cmake -S "$source/tests/consumer" -B "$work/build" "${generator[@]}" "${flags[@]}" \
      "-DCMAKE_PREFIX_PATH=$work/prefix" >/dev/null
    cmake --build "$work/build" -j2
    "$work/build/hero_consumer"
    ;;
  subdirectory)
    cmake -S "$source/tests/consumer_subdirectory" -B "$work/build" "${generator[@]}" "${flags[@]}" \
      "-DTREEKIT_SOURCE_DIR=$source" >/dev/null
    cmake --build "$work/build" -j2 --target tube_consumer
    "$work/build/tube_consumer" "$work/tubes.obj"
    grep -q '^f ' "$work/tubes.obj"
    # A subproject builds no test, benchmark or command line of treekit's.
    if [ -e "$work/build/treekit/tests" ] || [ -e "$work/build/treekit/bench" ] || [ -e "$work/build/treekit/apps" ]; then
      echo "treekit built its tests, benchmarks or command line as a subproject"
      exit 1
    fi
    ;;
  *) echo "unknown mode $mode"; exit 2 ;;
esac
