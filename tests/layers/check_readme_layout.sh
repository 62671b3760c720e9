#!/usr/bin/env bash
# The README's layout table names every top-level folder of the repository and no other,
# and each library row names the CMake target its folder defines.
set -euo pipefail
root=${1:?usage: check_readme_layout.sh <source folder>}
cd "$root"
git rev-parse --is-inside-work-tree >/dev/null 2>&1 || { echo "not a git checkout: skipped"; exit 77; }
table=$(sed -n '/^## Layout/,/^## /p' README.md | grep '^| `')
listed=$(printf '%s\n' "$table" | cut -d'|' -f2 | grep -o '`[^`]*/`' | tr -d '`/' | sort -u)
folders=$(git ls-files | grep / | cut -d/ -f1 | grep -v '^\.' | sort -u)  # hidden ones (.ci) aside
status=0
# Here-strings, not pipes: under pipefail, `printf | grep -q` fails when grep has matched
# and gone before printf wrote its last line (SIGPIPE), which a loaded machine makes happen.
for f in $folders; do
  grep -qx "$f" <<< "$listed" || { echo "README layout table: folder $f/ is missing"; status=1; }
done
for f in $listed; do
  grep -qx "$f" <<< "$folders" || { echo "README layout table: $f/ is not a folder of the repository"; status=1; }
done
while IFS='|' read -r _ folder library _; do
  library=$(printf '%s' "$library" | tr -d ' `')
  [[ $library == treekit::* ]] || continue  # the C++ libraries; not the Python module
  name=${library#treekit::}
  dir=$(printf '%s' "$folder" | tr -d ' `/')
  grep -q "treekit_add_library($name\b" "$dir/CMakeLists.txt" ||
    { echo "README layout table: $dir/CMakeLists.txt does not define $library"; status=1; }
done <<< "$table"
exit $status
