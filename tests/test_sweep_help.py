"""The ``--help`` of ``python -m kgrl_min.sweep`` and each subcommand, byte for byte.

The snapshots in tests/golden/cli_help/sweep*.txt were taken before the sweep moved
into kgrl_min/lab/ (kgrl_min/sweep.py is now a thin entry point). After a deliberate
change of a flag, regenerate them with ``COLUMNS=100 python -m kgrl_min.sweep run
--help > tests/golden/cli_help/sweep_run.txt`` (and so on for each subcommand).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden" / "cli_help"


@pytest.mark.parametrize("sub", ["", "run", "status", "report", "verify", "weights"])
def test_sweep_help_is_unchanged(sub):
    # argparse wraps at $COLUMNS: fix it, or the text depends on the terminal
    env = {**os.environ, "COLUMNS": "100"}
    argv = [sub] if sub else []
    proc = subprocess.run([sys.executable, "-m", "kgrl_min.sweep", *argv, "--help"],
                          cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    name = f"sweep_{sub}.txt" if sub else "sweep.txt"
    assert proc.stdout == (GOLDEN / name).read_text(), \
        f"python -m kgrl_min.sweep {sub} --help changed"
