#!/usr/bin/env bash
# Print the path of a working Python interpreter of each version asked for ("3.12"), or of
# the first supported one (3.11, 3.12, 3.13) with no argument. Looks on PATH, then in pyenv.
# Exit 1 when none is found.
set -uo pipefail
SUPPORTED="3.11 3.12 3.13"
works() { "$1" -c "import sys; sys.exit(f'{sys.version_info[0]}.{sys.version_info[1]}' != '$2')" >/dev/null 2>&1; }
find_one() {
  local v="$1" cand
  for cand in "python$v"; do
    if command -v "$cand" >/dev/null 2>&1 && works "$cand" "$v"; then command -v "$cand"; return 0; fi
  done
  local root="${PYENV_ROOT:-$HOME/.pyenv}"
  for cand in "$root"/versions/"$v".*/bin/python"$v"; do
    if [ -x "$cand" ] && works "$cand" "$v"; then echo "$cand"; return 0; fi
  done
  return 1
}
if [ $# -eq 0 ]; then
  for v in $SUPPORTED; do find_one "$v" && exit 0; done
  exit 1
fi
status=0
for v in "$@"; do find_one "$v" || status=1; done
exit $status
