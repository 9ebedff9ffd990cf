"""Whether MultiRoom and KeyCorridor can rank methods (kgrl_min.lab.hard_tasks), on
hand-made run folders: nothing learns -> a tie of failures; a peer or a compared method
that learns -> the task ranks; the oracle's programs-only and drop-step rows apart."""

from __future__ import annotations

import json

from helpers import fake_run
from kgrl_min.lab import hard_tasks as H
from kgrl_min.lab import paper as P

CORRIDOR = "KeyCorridorS3R2"


def oracle(root, rows):
    (root / "oracle").mkdir(parents=True)
    keys = ("task", "view_size", "conditions", "actions", "drop_step", "success_rate")
    full = [dict(zip(keys, r), episodes=100, return_mean=r[-1] / 2) for r in rows]
    (root / "oracle" / "oracle_bound.json").write_text(json.dumps(
        {"rows": full, "provenance": {"commit": "abcdef0", "date": "2026-12-25"}}))


def peer(root, task, seed, level):
    d = root / H.PEER / P.mg(task) / H.PEER_IMPL / f"seed_{seed}"
    d.mkdir(parents=True)
    rows = ["update,frames,fps,return_mean,episodes"]
    # torch-ac's episodes column counts one update's log: it must not mask the curve
    rows += [f"{u},{2048 * u},1000,{level},3" for u in (1, 2)]
    (d / "metrics.csv").write_text("\n".join(rows) + "\n")
    (d / "provenance.json").write_text(json.dumps({"commit": "1234567"}))
    (d / "DONE").write_text("1.0\n")


def test_nothing_learns_is_a_tie_of_failures(tmp_path):
    oracle(tmp_path, [(CORRIDOR, 7, "paper", "seven", False, 0.0),
                      (CORRIDOR, 5, "reference", "seven", True, 0.73)])
    for s in range(5):
        fake_run(tmp_path, "fig3", CORRIDOR, "kian", s, 0.0)
        fake_run(tmp_path, "fig3", CORRIDOR, "ppo", s, 0.01)
        peer(tmp_path, CORRIDOR, s, 0.0)
    v = H.verdict(tmp_path, CORRIDOR)
    assert not v["can_rank"] and v["learners"] == []
    assert v["methods"] == ["kian", "ppo", "torch-ac PPO"]
    assert v["oracle_best"]["success_rate"] == 0.0  # programs only
    assert v["oracle_drop"]["success_rate"] == 0.73
    text = H.sentence(v)
    assert text.startswith(f"{CORRIDOR} cannot rank methods")
    assert "0.00 of 100 episodes" in text and "drop step" in text
    lines = H.section(tmp_path)
    assert "| KeyCorridorS3R2 | 1,000,000 | 0.00 [0.00, 0.00] (5 seeds), 0 reach 0.5 |" \
        in lines
    assert any("5 runs, commit 1234567" in line for line in lines)


def test_a_learning_peer_or_variant_counts(tmp_path):
    for s in range(4):
        fake_run(tmp_path, "fig3", CORRIDOR, "kian", s, 0.0)
        peer(tmp_path, CORRIDOR, s, (0.9, 0.8, 0.1, 0.0)[s])  # 2 of 4: learns
        fake_run(tmp_path, "fig3", CORRIDOR, "kian_naive", s, 0.6)
    v = H.verdict(tmp_path, CORRIDOR)
    assert v["can_rank"] and v["learners"] == ["torch-ac PPO"]
    assert v["variants"] == ["fig5's kian_naive (eq. 3)"]
    assert v["oracle_best"] is None
    assert "can rank methods: torch-ac PPO learns it" in H.sentence(v)
    # a peer run without DONE (still training) is not read
    (tmp_path / H.PEER / P.mg(CORRIDOR) / H.PEER_IMPL / "seed_0" / "DONE").unlink()
    assert len(H.peer_runs(tmp_path, CORRIDOR)) == 3
    assert not H.verdict(tmp_path, CORRIDOR)["can_rank"]  # 1 of 3


def test_no_data_no_section(tmp_path):
    assert H.section(tmp_path) == []
