#!/usr/bin/env bash
# Runs every ```sh block of README.md, in order and as written, the way the README tells a
# reader to: in a fresh empty folder holding a copy of the repository's data/ folder, with
# the built command line on PATH as `treekit`. Stops at the first command that fails and
# names its block and line. A block fenced as ```sh skip is not run (it is listed).
#
#   tests/readme/run_readme.sh README.md path/to/treekit path/to/data
#
# KEEP=1 keeps the working folder.
set -euo pipefail

[ $# -eq 3 ] || { echo "usage: run_readme.sh README.md TREEKIT DATA_DIR" >&2; exit 2; }
readme="$(realpath -- "$1")"
treekit="$(realpath -- "$2")"
data="$(realpath -- "$3")"
[ -x "$treekit" ] || { echo "run_readme: $treekit is not an executable" >&2; exit 2; }

work="$(mktemp -d "${TMPDIR:-/tmp}/treekit_readme.XXXXXX")"
bin="$(mktemp -d "${TMPDIR:-/tmp}/treekit_readme_bin.XXXXXX")"
cleanup() { rm -rf "$bin"; if [ -n "${KEEP:-}" ]; then echo "run_readme: kept $work"; else rm -rf "$work"; fi; }
trap cleanup EXIT
ln -s "$treekit" "$bin/treekit"
cp -R "$data" "$work/data"

# The script keeps the README's line numbers: line N of it is line N of the README (blank
# outside the runnable blocks), so bash's LINENO names the README line. Line 1 of a README is
# never inside a block, and holds the prologue.
script="$work/.readme.sh"
blocks="$work/.readme_blocks"
awk -v blocks="$blocks" '
  NR == 1 {
    print "set -eE -o pipefail; trap '\''__rc=$?; { set +x; } 2>/dev/null; printf \"%s\\n\" \"$LINENO\" > \"$README_FAILED\"; exit $__rc'\'' ERR; PS4=\"+ README.md:\\$LINENO: \"; set -x"
    if ($0 ~ /^```/) { print "run_readme: a README may not start with a code block" > "/dev/stderr"; exit 2 }
    next
  }
  /^```/ {
    if (!inside) {
      inside = 1; n++; info = substr($0, 4)
      run = (info ~ /^(sh|bash|shell)([ \t]|$)/) && (info !~ /(^|[ \t])skip([ \t]|$)/)
      if (info ~ /^(sh|bash|shell)([ \t]|$)/) printf "%d %d %s\n", n, NR, (run ? "run" : "skip") > blocks
      print ""; next
    }
    inside = 0; print ""; next
  }
  { print (inside && run) ? $0 : "" }
  END { if (inside) { print "run_readme: a code block is not closed" > "/dev/stderr"; exit 2 } }
' "$readme" > "$script"

runs=0
while read -r n line kind; do
  if [ "$kind" = skip ]; then
    echo "run_readme: skipping the block at README.md:$line (marked sh skip)"
  else
    runs=$((runs + 1))
  fi
done < "$blocks"

failed="$work/.readme_failed"
start=$(date +%s)
status=0
(cd "$work" && PATH="$bin:$PATH" README_FAILED="$failed" bash "$script") || status=$?
elapsed=$(( $(date +%s) - start ))

if [ "$status" -ne 0 ]; then
  line="$(cat "$failed" 2>/dev/null || true)"
  if [ -n "$line" ]; then
    block_line="$(awk -v l="$line" '$2 < l { b = $2 } END { print b }' "$blocks")"
    echo "run_readme: README.md:$line failed (exit $status), in the sh block that starts at line $block_line:"
    sed -n "${line}p" "$readme" | sed 's/^/    /'
  else
    echo "run_readme: the README commands failed (exit $status)"
  fi
  exit 1
fi
echo "run_readme: $runs sh blocks of README.md ran in ${elapsed} s"
