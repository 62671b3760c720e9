#!/usr/bin/env bash
# check_needed.sh <program> <pattern>: fails when the program needs a shared library whose
# name matches the extended regular expression (its NEEDED entries, as readelf lists them).
set -euo pipefail
program=${1:?usage: check_needed.sh <program> <pattern>}
pattern=${2:?usage: check_needed.sh <program> <pattern>}
needed=$(readelf -d "$program" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p')
[ -n "$needed" ] || { echo "$program: no NEEDED entries read"; exit 1; }
if bad=$(printf '%s\n' "$needed" | grep -E "$pattern"); then
  echo "$(basename "$program") needs $(echo $bad)"
  exit 1
fi
echo "$(basename "$program") needs: $(echo $needed)"
