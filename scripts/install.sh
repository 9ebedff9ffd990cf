#!/usr/bin/env bash
# Everything a fresh machine needs: a virtual env with the pinned Python packages (.venv/),
# the KaTeX files for the book's offline math (node_modules/) and Chromium for the book's
# browser test. Safe to run again: each step skips what is already there.
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -r requirements.txt
# kgrl_min itself, editable: chapters and notebooks import it from anywhere
.venv/bin/python -m pip install -q --no-deps --no-build-isolation -e .

# Optional: Ray, the sweep's --backend ray (python -m kgrl_min.sweep). The library and the
# local backend do not need it; CI (CI=true) installs it so tests/test_sweep.py checks
# that both backends give the same results. Elsewhere: KGRL_WITH_RAY=1 bash scripts/install.sh
if [ "${CI:-}" = true ] || [ "${KGRL_WITH_RAY:-0}" = 1 ]; then
  .venv/bin/python -m pip install -q -r requirements-ray.txt
fi

# KaTeX (npm registry) renders the book's math at build time, offline.
KATEX_VERSION=$(sed -n 's/^KATEX_VERSION = "\(.*\)"/\1/p' scripts/build_book.py)
if [ ! -f node_modules/katex/package.json ]; then
  npm install --no-save --no-package-lock --silent "katex@${KATEX_VERSION}"
fi

# Chromium for the book's browser test (Debian package); skipped where it is present.
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "note: chromium is not installed; the book's browser test needs it (apt-get install -y chromium)" >&2
  fi
fi
