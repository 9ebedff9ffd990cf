"""The Fig. 3 / Fig. 5 verdict rule on hand-made run folders: a lead on the area under
the curve counts only when KIAN learns the task; a tie of failures is "inconclusive"."""

from __future__ import annotations

import pytest

from helpers import fake_run
from kgrl_min.lab import paper_claims, stats
from kgrl_min.lab import report as R
from kgrl_min.lab import runs as layout

TASK = "Dynamic-Obstacles-16x16"


def fig5_verdict(root, kian, naive):
    """The fig5 claim on TASK for 5 seeds of each at the given return levels."""
    for s in range(5):
        fake_run(root, "fig3", TASK, "kian", s, kian + 0.001 * s)
        fake_run(root, "fig3", TASK, "kian_naive", s, naive + 0.001 * s)
    c = next(c for c in paper_claims.claims(root) if c["id"] == f"fig5/{TASK}")
    assert c["verdict"] in R.VERDICTS
    return c


@pytest.mark.parametrize("kian, naive, want", [
    (0.9, 0.6, "reproduced"),  # both learn, KIAN's AUC is larger
    (0.6, 0.9, "not reproduced"),  # both learn, KIAN's AUC is smaller
    (0.3, 0.6, "not reproduced"),  # only the other method learns
    (-0.8, -0.85, "inconclusive"),  # KIAN ahead, but neither learns the task
    (0.0, 0.0, "inconclusive"),  # nobody gets a reward (MultiRoom at 500K)
    (0.49, 0.2, "inconclusive"),  # just below the floor
])
def test_a_lead_counts_only_when_kian_learns(tmp_path, kian, naive, want):
    c = fig5_verdict(tmp_path, kian, naive)
    assert c["verdict"] == want, c
    if want == "inconclusive":
        assert "no method reaches 0.5" in c["ours"]


def test_learns_needs_half_the_seeds(tmp_path):
    for s, level in enumerate((0.6, 0.6, 0.1, 0.1)):
        fake_run(tmp_path, "fig3", TASK, "kian", s, level)
    runs = layout.load_runs(tmp_path, "fig3", task=TASK, method="kian")
    assert stats.learns(runs)  # 2 of 4
    assert not stats.learns(runs[1:])  # 1 of 3
    assert not stats.learns([])


def test_report_counts_every_verdict(tmp_path):
    fig5_verdict(tmp_path, -0.8, -0.85)
    text = R.write_report(tmp_path).read_text()
    assert "1 inconclusive" in text and "0 reproduced" in text


def test_sparse_table_gathers_fig3_fig5_and_fidelity_rows(tmp_path):
    corridor = "KeyCorridorS3R2"
    for s in range(3):
        fake_run(tmp_path, "fig3", corridor, "kian", s, 0.0)
        fake_run(tmp_path, "fig3", corridor, "kian_naive", s, (0.6, 0.7, 0.1)[s])
        fake_run(tmp_path, "fidelity", corridor, "kian_inner_entropy", s, 0.3)
    table = R.sparse_table(tmp_path)
    cells = [line.strip("| ").split(" | ") for line in table[2:]]
    rows = {c[0]: c[1:] for c in cells}
    assert table[0] == "| method | MultiRoom-N4-S5 | KeyCorridorS3R2 |"
    # only the rows with stored runs, each under the task it ran
    assert set(rows) == {"kian", "kian_naive (eq. 3)", "kian, bonus on pi_in"}
    assert rows["kian"][0] == "not run"
    assert rows["kian"][1].startswith("0.00 [0.00, 0.00] (3 seeds), 0 reach 0.5")
    assert rows["kian_naive (eq. 3)"][1].startswith("0.47 [")
    assert "2 reach 0.5" in rows["kian_naive (eq. 3)"][1]
    assert rows["kian, bonus on pi_in"][1].startswith("0.30 [0.30, 0.30] (3 seeds)")
    assert R.sparse_table(tmp_path / "empty") == []
