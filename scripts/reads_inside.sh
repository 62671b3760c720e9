#!/usr/bin/env bash
# Runs a command under strace and fails if it, or any process it starts, touched a path
# outside the folders allowed: those given with --allow (the source and build folders), the
# system (/usr, /lib, /etc, /proc, /sys, /dev, /run, ...) and the temporary folder ($TMPDIR
# and /tmp). Every successful path system call counts (open, stat, access, exec, mkdir, ...);
# failed look-ups do not.
#
#   scripts/reads_inside.sh [--untraced-ok] --allow SRC --allow BUILD -- COMMAND [ARG...]
#
# Exits 77 (a skip for CTest) when strace is missing or may not trace here, or with
# --untraced-ok runs the command untraced and exits with its status.
set -euo pipefail

allowed=()
untraced_ok=""
while [ $# -gt 0 ]; do
  case "$1" in
    --allow) allowed+=("$2"); shift 2 ;;
    --untraced-ok) untraced_ok=1; shift ;;
    --) shift; break ;;
    *) echo "reads_inside: unknown option $1" >&2; exit 2 ;;
  esac
done
[ $# -gt 0 ] || { echo "usage: reads_inside.sh --allow DIR... -- COMMAND [ARG...]" >&2; exit 2; }

why=""
if ! command -v strace >/dev/null 2>&1; then
  why="strace not found (scripts/bootstrap.sh installs it)"
elif ! strace -qq -o /dev/null true 2>/dev/null; then
  why="strace may not trace processes here (ptrace not permitted)"
fi
if [ -n "$why" ]; then
  echo "reads_inside: $why"
  [ -n "$untraced_ok" ] || exit 77
  echo "reads_inside: running $1 untraced"
  exec "$@"
fi

allowed+=(/usr /lib /lib32 /lib64 /libx32 /bin /sbin /etc /proc /sys /dev /run /tmp)
[ -n "${TMPDIR:-}" ] && allowed+=("$TMPDIR")
# Each folder as given and as the kernel names it (symlinks resolved), without a final slash.
roots=""
for d in "${allowed[@]}"; do
  for form in "$d" "$(realpath -m -- "$d")"; do
    [ "$form" = "/" ] || form="${form%/}"
    roots+="$form"$'\n'
  done
done

log="$(mktemp "${TMPDIR:-/tmp}/reads_inside.XXXXXX")"
trap 'rm -f "$log"' EXIT
status=0
# A shell started under the trace stats $OLDPWD, the caller's previous folder, which says
# nothing about what the test reads: it is left out of the traced environment.
strace -f -qq -y -s 4096 --seccomp-bpf -e trace=%file -e status=successful -o "$log" -- env -u OLDPWD "$@" || status=$?

# One line per process and system call; -y names the folder of a dirfd (AT_FDCWD<cwd>) and
# the file behind a returned descriptor (= 3</path>). Paths are normalised lexically.
outside="$(ROOTS="$roots" START="$PWD" awk '
  function normal(p,    n, parts, out, i, k) {
    n = split(p, parts, "/"); k = 0
    for (i = 1; i <= n; i++) {
      if (parts[i] == "" || parts[i] == ".") continue
      if (parts[i] == "..") { if (k > 0) k--; continue }
      out[++k] = parts[i]
    }
    p = ""
    for (i = 1; i <= k; i++) p = p "/" out[i]
    return p == "" ? "/" : p
  }
  function inside(p,    r) {
    for (r in root) {
      if (r == "/" ) { if (p == "/") return 1; continue }
      if (p == r || index(p, r "/") == 1) return 1
      if (index(r, p "/") == 1) return 1      # an ancestor of an allowed folder
    }
    return p == "/"
  }
  BEGIN {
    n = split(ENVIRON["ROOTS"], list, "\n")
    for (i = 1; i <= n; i++) if (list[i] != "") root[list[i]] = 1
    start = ENVIRON["START"]
  }
  /^[0-9]+ +(---|\+\+\+)/ { next }
  {
    pid = $1
    line = $0
    sub(/^[0-9]+ +/, "", line)
    call = line; sub(/\(.*/, "", call); sub(/^<\.\.\. /, "", call); sub(/ resumed>.*/, "", call)
    # The folder of this process: any AT_FDCWD<...> it shows.
    if (match(line, /AT_FDCWD<[^>]*>/)) cwd[pid] = substr(line, RSTART + 9, RLENGTH - 10)
    if (call == "chdir" && match(line, /"[^"]*"/)) {
      d = substr(line, RSTART + 1, RLENGTH - 2)
      if (substr(d, 1, 1) != "/") d = ((pid in cwd) ? cwd[pid] : start) "/" d
      cwd[pid] = normal(d)
    }
    path = ""
    if (match(line, /= [0-9]+<[^>]*>$/)) {              # an opened descriptor
      path = substr(line, RSTART, RLENGTH); sub(/^= [0-9]+</, "", path); sub(/>$/, "", path)
    } else if (match(line, /"[^"]*"/)) {                # a path argument
      path = substr(line, RSTART + 1, RLENGTH - 2)
      if (path == "") next                             # fstatat(fd, "", AT_EMPTY_PATH)
      if (substr(path, 1, 1) != "/") {
        dir = ""
        if (match(line, /^[a-z0-9_]+\([A-Z_0-9]*<[^>]*>, "/)) {
          dir = substr(line, RSTART, RLENGTH); sub(/^[^<]*</, "", dir); sub(/>, "$/, "", dir)
        } else dir = (pid in cwd) ? cwd[pid] : start
        path = dir "/" path
      }
    } else next
    path = normal(path)
    if (!inside(path) && !(path in seen)) { seen[path] = 1; print call ": " path }
  }' "$log")"

if [ -n "$outside" ]; then
  echo "reads_inside: $* touched paths outside the source, build, system and temporary folders:"
  echo "$outside" | head -50 | sed 's/^/  /'
  exit 1
fi
if [ "$status" -ne 0 ]; then
  echo "reads_inside: $* exited with status $status"
  exit "$status"
fi
echo "reads_inside: every path $1 touched is inside the allowed folders"
