#!/usr/bin/env bash
# Install Debian's chromium for the HTML-report test (tests/test_report_html.py). That test
# fails in CI (CI=true) without the browser and is skipped only outside CI.
# Idempotent and fast when already installed: it only checks for the binary then.
set -euo pipefail
for bin in chromium chromium-browser; do
  if command -v "$bin" >/dev/null 2>&1; then
    exit 0
  fi
done
if ! command -v apt-get >/dev/null 2>&1; then
  echo "install_chromium: no apt-get here; install chromium by hand (without it the report test fails in CI, and is skipped elsewhere)" >&2
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "install_chromium: not root and no sudo; without chromium the report test fails in CI (skipped elsewhere)" >&2
    exit 0
  fi
fi
echo "install_chromium: installing Debian's chromium (headless browser for the report test)"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends chromium >/dev/null
command -v chromium >/dev/null 2>&1
echo "install_chromium: $(chromium --version 2>/dev/null || echo installed)"
