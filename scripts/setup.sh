#!/usr/bin/env bash
# Create a virtual environment with the pinned dependencies (requirements.lock and
# requirements-test.lock) and flexarm installed editable.
#   PYTHON=/path/to/python3.X   interpreter to use (3.11, 3.12 or 3.13; default: the first found)
#   VENV=.venv312               where to create it (default: .venv)
# Idempotent: a stamp records what was installed; re-running with nothing changed takes a second.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV="${VENV:-.venv}"
PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  PY="$(bash scripts/find_python.sh)" || {
    echo "setup: flexarm needs Python 3.11, 3.12 or 3.13 (set PYTHON=/path/to/python3.X)" >&2
    exit 1
  }
fi
if ! "$PY" -c 'import sys; sys.exit(not ((3, 11) <= sys.version_info[:2] <= (3, 13)))' 2>/dev/null; then
  echo "setup: PYTHON=$PY is not Python 3.11, 3.12 or 3.13" >&2
  exit 1
fi

stamp="$VENV/.flexarm-stamp"
want="$( (cat requirements.lock requirements-test.lock pyproject.toml; "$PY" --version) | sha256sum | cut -d' ' -f1)"
if [ -x "$VENV/bin/python" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
if [ -x "$VENV/bin/python" ] && ! cmp -s <("$VENV/bin/python" --version) <("$PY" --version); then
  echo "setup: $VENV was made with $("$VENV/bin/python" --version), recreating it with $("$PY" --version)"
  rm -rf "$VENV"
fi
if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating $VENV with $("$PY" --version)"
  "$PY" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip
echo "setup: installing pinned dependencies into $VENV (requirements-test.lock)"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements-test.lock
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps -e .
echo "$want" > "$stamp"
echo "setup: done ($VENV/bin/flexarm)"
