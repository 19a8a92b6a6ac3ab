#!/usr/bin/env bash
# Set up .venv and reproduce every study: tables paper vs ours, figures under results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/flexarm reproduce all --out "${FLEXARM_RESULTS:-results}" "$@"
