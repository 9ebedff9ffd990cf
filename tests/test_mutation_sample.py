"""CI's slice of the mutation test: the bugs issue 15 names, one per update rule or
check (``sample = true`` in tests/mutants/*.toml), must each be caught by the specific
tests.

The full run (every planned mutant, every relevant test) is ``python
scripts/mutation_test.py`` (README, "Mutation testing"); it takes several minutes, so CI
runs only this sample. ``KGRL_SKIP_MUTATION_SAMPLE=1`` skips it while iterating on
something else.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_every_planned_mutant_still_applies():
    # cheap: a library edit that moves a mutant's text shows here, before a full run
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import mutation_test
    finally:
        sys.path.pop(0)
    mutants = mutation_test.load_mutants()
    assert not mutation_test.stale(mutants), (
        "update tests/mutants/*.toml to the library"
    )
    for m in mutants:  # every mutant knows which tests answer for it
        assert mutation_test.tests_for(m), m.id


@pytest.mark.skipif(
    os.environ.get("KGRL_SKIP_MUTATION_SAMPLE") == "1",
    reason="KGRL_SKIP_MUTATION_SAMPLE=1",
)
def test_sampled_mutants_are_killed(tmp_path):
    out = tmp_path / "mutation.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "mutation_test.py"),
            "--sample",
            "--quick",
            "--jobs",
            "2",
            "--json",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.exists(), (
        f"the harness stopped early:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )
    report = json.loads(out.read_text())
    results = {r["id"]: r for r in report["results"]}
    assert len(results) >= 10, "the sample lost its mutants"
    stale = {k: r["detail"] for k, r in results.items() if r["status"] == "stale"}
    assert not stale, (
        f"mutants no longer match the library; update tests/mutants/*.toml: {stale}"
    )
    survived = sorted(k for k, r in results.items() if r["status"] == "survived")
    assert not survived, f"bugs the tests no longer catch: {survived}"
    assert proc.returncode == 0, proc.stdout[-2000:]
