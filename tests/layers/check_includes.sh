#!/usr/bin/env bash
# No library includes a header of a library above it, nor a third-party header it does not
# link: every `#include "treekit/<lib>/..."` and every include of CGAL, OpenMesh, OpenVDB,
# Embree and tinygltf in each library folder is checked against the layer table below.
# Prints each offending line as file:line and exits 1 when there is one.
set -euo pipefail
root=${1:?usage: check_includes.sh <source folder>}
cd "$root"

# library: the treekit libraries and third-party header roots it may include.
declare -A allowed=(
  [tree]="tree"
  [mesh]="tree mesh tiny_gltf"
  [meshops]="tree mesh meshops OpenMesh CGAL"
  [skin]="tree mesh skin tiny_gltf"
  [fillet]="tree mesh meshops fillet OpenMesh openvdb"
  [render]="tree mesh render embree3 stb"
)
third_party="OpenMesh CGAL openvdb embree3 tiny_gltf stb"

status=0
for lib in tree mesh meshops skin fillet render; do
  while IFS= read -r hit; do
    file=${hit%%:*}
    rest=${hit#*:}
    line=${rest%%:*}
    text=${rest#*:}
    if [[ $text =~ \#include[[:space:]]*[\<\"]treekit/([a-z_]+)/ ]]; then
      used=${BASH_REMATCH[1]}
    elif [[ $text =~ \#include[[:space:]]*[\<\"]([A-Za-z0-9_]+)[/.] ]]; then
      used=${BASH_REMATCH[1]}
      [[ " $third_party " == *" $used "* ]] || continue
    else
      continue
    fi
    if [[ " ${allowed[$lib]} " != *" $used "* ]]; then
      echo "$file:$line: the $lib library includes $used: ${text#"${text%%[![:space:]]*}"}"
      status=1
    fi
  done < <(grep -rn --include='*.h' --include='*.cpp' '#include' "$lib")
done
# The command line only parses and prints: it may include any library, but no third-party
# geometry header.
while IFS= read -r hit; do
  echo "$hit: the command line includes a geometry library's header directly"
  status=1
done < <(grep -rnE --include='*.h' --include='*.cpp' '#include\s*[<"](OpenMesh|CGAL|openvdb|embree3|tiny_gltf)' apps || true)
exit $status
