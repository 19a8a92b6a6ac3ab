#!/usr/bin/env bash
# Set up .venv (and the browser the HTML-report test needs) and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if [ -f scripts/install_chromium.sh ]; then
  bash scripts/install_chromium.sh
fi
export MPLBACKEND=Agg
exec .venv/bin/python -m pytest "$@"
