#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job on the bundled default species,
# writing every result under out/.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/bootstrap.sh
./scripts/build.sh
species=${SPECIES:-black_tupelo}
seed=${SEED:-1}
tk=./build/bin/treekit
mkdir -p out

echo "== grow $species (seed $seed)"
$tk grow --species "$species" --seed "$seed" -o "out/$species.tree"
$tk convert "out/$species.tree" "out/$species.tree.json"
$tk info "out/$species.tree"
