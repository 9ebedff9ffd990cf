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
