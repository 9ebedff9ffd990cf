"""The ``--help`` of ``python -m kgrl_min.train`` and ``kgrl_min.evaluate``, byte for
byte.

The flags are generated from the config dataclasses (kgrl_min.cli.flags); this pins what
a user reads, so that a change in how they are generated cannot change the text
unnoticed. The snapshots in tests/golden/cli_help/ were taken before the parsers moved
into cli/. After a deliberate change of a flag, regenerate them with ``COLUMNS=100
python -m kgrl_min.train --help > tests/golden/cli_help/train.txt``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden" / "cli_help"


@pytest.mark.parametrize("command", ["train", "evaluate"])
def test_help_is_unchanged(command):
    # argparse wraps at $COLUMNS: fix it, or the text depends on the terminal
    env = {**os.environ, "COLUMNS": "100"}
    proc = subprocess.run(
        [sys.executable, "-m", f"kgrl_min.{command}", "--help"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    want = (GOLDEN / f"{command}.txt").read_text()
    assert proc.stdout == want, f"python -m kgrl_min.{command} --help changed"


def test_every_config_field_is_a_flag():
    # a setting added to a config dataclass is on the command line with no other edit
    from dataclasses import fields

    from kgrl_min.cli.flags import build_parser
    from kgrl_min.configs import PPOConfig, SACConfig

    dests = {a.dest: a for a in build_parser()._actions}
    for cls, prefix in ((PPOConfig, "ppo_"), (SACConfig, "sac_")):
        for f in fields(cls):
            action = dests[prefix + f.name]
            assert action.default is None, f.name  # a flag given is told from a default
            if "help" in f.metadata:
                assert action.help == f.metadata["help"], f.name
