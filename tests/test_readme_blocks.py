"""The README's result blocks are what `python -m kgrl_min.sweep report results` writes
from results/, never typed (kgrl_min.lab.readme_blocks); and update() replaces only them."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import fake_run
from kgrl_min.lab import fidelity as F
from kgrl_min.lab import readme_blocks as B

ROOT = Path(__file__).resolve().parents[1]


def test_readme_blocks_are_the_ones_results_give():
    if not (ROOT / "README.md").is_file():  # scripts/mutation_test.py's copy
        pytest.skip("no README.md beside tests/ (not a checkout)")
    text = (ROOT / "README.md").read_text()
    for name, want in B.blocks(ROOT / "results").items():
        assert B.body(text, name) is not None, f"README has no {name} block"
        assert B.body(text, name).strip() == want.strip(), (
            f"README's {name} block is stale: python -m kgrl_min.sweep report results")
    start = text.index(F.README_BEGIN)
    end = text.index(F.README_END) + len(F.README_END)
    assert text[start:end] == F.readme_block(ROOT / "results")


def test_update_replaces_only_the_blocks(tmp_path):
    for s in range(2):
        fake_run(tmp_path / "results", "fig3", "DoorKey-8x8", "ppo", s, 0.95 * s)
    readme = tmp_path / "README.md"
    b, e = B.markers("ppo-doorkey8")
    readme.write_text(f"before\n{b}\nold\n{e}\nafter\n")
    assert B.update(readme, tmp_path / "results") == ["ppo-doorkey8"]
    text = readme.read_text()
    assert text.startswith("before\n") and text.endswith("\nafter\n")
    assert "old" not in text and "seeds reaching 0.9: 1 of 2 (seed 1 at" in text


def test_speed_tables_live_only_in_their_blocks():
    """The numerics, throughput and breakdown tables are the benchmarks' stored JSON
    (kgrl_min.lab.benchmarks): no typed copy of them outside the blocks."""
    if not (ROOT / "README.md").is_file():
        pytest.skip("no README.md beside tests/ (not a checkout)")
    text = (ROOT / "README.md").read_text()
    for name in ("numerics-cost", "throughput", "update-breakdown"):
        begin, end = B.markers(name)
        assert begin in text, f"README has no {name} block"
        head, rest = text.split(begin, 1)
        text = head + rest.split(end, 1)[1]
    for header in ("| | portable | avx2 |", "| | frames/s | ratio |", "| term | PPO "):
        assert header not in text, f"a typed table outside the blocks: {header!r}"
