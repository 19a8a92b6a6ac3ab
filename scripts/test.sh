#!/usr/bin/env bash
# What CI runs. Sets up .venv (and the browser the HTML-report test needs) and runs the whole
# test suite on the default Python (the first of 3.11, 3.12, 3.13 found, or $PYTHON); then, for
# every other supported version on the machine, sets up .venv3XX and runs the smoke selection
# below (models, scenarios, the sampled-data loop, results I/O, figures, animation, CLI
# tables, doctests; not the per-study figure checks, pure Python the full run covers): the
# full suite once, the cross-version check in a few minutes.
#   FLEXARM_OTHER_PYTHONS="3.12 3.13"   versions for the smoke runs (default: all others found;
#                                       "" for none)
# Arguments are passed to the full run's pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
SMOKE=(tests/test_scenario.py tests/test_sim_timing.py tests/test_models_elastic_joint.py
       tests/test_metrics.py tests/test_result_io.py tests/test_figure_style.py tests/test_animate.py
       tests/test_cli_tables.py tests/test_doctests.py)

bash scripts/setup.sh
if [ -f scripts/install_chromium.sh ]; then
  bash scripts/install_chromium.sh
fi
export MPLBACKEND=Agg
default="$(.venv/bin/python -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
# one worker per CPU and one more (pytest-xdist; the extra one runs while others wait on
# subprocesses and Dask clusters), a test file's tests in the same worker (its fixtures once)
workers=$(( $(nproc) + 1 ))
echo "test: full suite on Python $default (.venv), $workers workers"
.venv/bin/python -m pytest -n "$workers" --dist loadfile "$@"

# the smoke runs side by side, one process each (a version's set-up runs beside the runs
# before it); each one's output is printed when it ends
others="${FLEXARM_OTHER_PYTHONS-3.11 3.12 3.13}"
pids=() logs=() names=()
for v in $others; do
  [ "$v" = "$default" ] && continue
  py="$(bash scripts/find_python.sh "$v")" || { echo "test: Python $v not on this machine, skipped"; continue; }
  venv=".venv${v//./}"
  PYTHON="$py" VENV="$venv" bash scripts/setup.sh
  echo "test: smoke selection on Python $v ($venv) started"
  log="$(mktemp)"
  "$venv/bin/python" -m pytest -q -p no:xdist "${SMOKE[@]}" -k "not house_style" > "$log" 2>&1 &
  pids+=("$!") logs+=("$log") names+=("$v")
done
status=0
for i in "${!pids[@]}"; do
  wait "${pids[$i]}" || status=1
  echo "test: smoke selection on Python ${names[$i]}:"
  cat "${logs[$i]}"
  rm -f "${logs[$i]}"
done
exit "$status"
