"""The README's speed tables (kgrl_min.lab.benchmarks) on small hand-made JSON: issue
14's targets judged on the stored rates, the time budget of an update, the numerics
rows, and a missing file said plainly."""
from __future__ import annotations

import json

import pytest

from kgrl_min.lab import benchmarks as B
from kgrl_min.lab import readme_blocks

PROV = {"commit": "abc1234", "dirty": False, "date": "2026-12-25T10:00:00+0000",
        "command": "python benchmarks/throughput.py --no-sweep", "cpus": 2,
        "cpu": {"model": "Some CPU", "avx512f": True}, "load_average": [3.4, 2, 1]}
TERMS = {"env stepping": 0.2, "knowledge programs": 0.0, "acting": 0.1,
         "learn: forward": 0.1, "learn: backward": 0.2, "learn: optimiser": 0.05,
         "learn: loss and minibatches": 0.05, "bookkeeping": 0.01, "total": 0.71}


def throughput_json(**over) -> dict:
    data = {"env_fps": 2048.0, "env_stock_fps": 1024.0, "ppo_fps": 1400.0,
            "kian_fps": 1200.0, "sb3_ppo_fps": 1000.0, "sb3_ppo_fast_view_fps": 1300.0,
            "sweep_measured": False, "per_repeat": {"ppo_fps": [1400.0, 1000.0],
                                                    "kian_fps": [1200.0, 950.0]},
            "breakdown_ppo_s": TERMS,
            "breakdown_kian_s": {**TERMS, "knowledge programs": 0.012, "acting": 0.15},
            "env": "MiniGrid-DoorKey-5x5-v0", "n_envs": 16, "n_steps": 128,
            "repeats": 2, "numerics": "portable",
            "versions": {"stable_baselines3": "2.9.2"}, "provenance": PROV}
    return {**data, **over}


def store(root, name, data):
    (root / "benchmarks").mkdir(exist_ok=True)
    (root / "benchmarks" / f"{name}.json").write_text(json.dumps(data))


def test_targets_are_judged_on_the_rates():
    data = throughput_json()
    # 1400 / 2048 = 0.68 >= 0.6; 1200 / 1400 = 0.857 < 0.9; 1400 / 1000 = 1.4 >= 1.4
    assert B.verdicts(data) == {"ppo_over_env": True, "kian_over_ppo": False,
                                "ppo_over_sb3": True, "sweep_scaling": None}
    slow = throughput_json(ppo_fps=1100.0)  # 0.54 x env, 1.1 x SB3; KIAN 1.09 x PPO
    assert B.verdicts(slow) == {"ppo_over_env": False, "kian_over_ppo": True,
                                "ppo_over_sb3": False, "sweep_scaling": None}
    swept = throughput_json(sweep_single_fps=1000.0, sweep_total_fps=1900.0,
                            sweep_workers=2)
    assert B.verdicts(swept)["sweep_scaling"] is True


def test_throughput_table(tmp_path):
    store(tmp_path, "throughput", throughput_json())
    md = B.throughput(tmp_path)
    assert ("| our PPO | 1,400 | 0.68 x env (1.37 x the stock env) | >= 0.6 x env "
            "| met |") in md
    assert "| 0.86 x PPO | >= 0.9 x PPO | not met (per repeat: 0.86, 0.95) |" in md
    assert "| SB3 2.9.2 PPO, same settings and CNN | 1,000 | PPO = 1.40 x SB3 |" in md
    assert "not measured in this JSON (`--no-sweep`) |" in md
    assert "commit abc1234, 2026-12-25, Some CPU (AVX-512), 2 cores, load average 3.4" \
        in md


def test_breakdown_and_its_time_budget(tmp_path):
    store(tmp_path, "throughput", throughput_json())
    md = B.update_breakdown(tmp_path)
    assert "| knowledge programs | - | 0.012 |" in md
    assert "| learn: backward | 0.200 | 0.200 |" in md
    # 2,048 frames at 2,048 frames/s: 1 s; at 0.6 x that rate 1.67 s, 0.67 s left
    assert "The env alone needs 1.00 s per 2,048 frames, so 0.6 x env (1.67 s per " \
        "update) leaves 0.67 s for acting and learning, which take 0.50 s here." in md
    assert "Learning takes 0.40 s of PPO's 0.71 s" in md
    assert "KIAN minus PPO: acting +0.05 s, learning +0.00 s, total +0.00 s" in md


def test_numerics_rows(tmp_path):
    store(tmp_path, "numerics_cost", {
        "training": {"frames": {"ppo": 32768, "sac": 2048}, "repeats": 2,
                     "fps": {"ppo": {"fast": [100.0, 120.0]}},
                     "ratio_to_fast": {
                         "ppo": {"fast": 1.0, "avx2": 1.1, "portable": 0.5},
                         "sac": {"fast": 1.0, "avx2": 1.4, "portable": 0.3}}},
        "micro": {"repeats": 2, "fast_over_setting": {
            "ppo_update_256": {"fast": 1.0, "avx2": 0.9, "portable": 0.8}}},
        "provenance": PROV})
    md = B.numerics_cost(tmp_path)
    assert ("| PPO training, DoorKey-5x5 (median of 2 interleaved runs, 32,768 frames "
            "each) | 0.50 | 1.10 |") in md
    assert "`--micro`, best of 2 interleaved processes) | 0.80 | 0.90 |" in md
    assert "KIAN" not in md  # a row not measured is left out, not left blank
    assert "differed by up to 18% of their median" in md  # (120 - 100) / 110
    assert ("Portable is slower than `fast` in 3 of 3 rows, most in SAC + HER "
            "training, FetchReach, tutorial preset (at 0.30 of its speed).") in md


def test_numerics_when_portable_costs_nothing(tmp_path):
    store(tmp_path, "numerics_cost", {
        "training": {"frames": {"ppo": 32768}, "repeats": 1, "fps": {},
                     "ratio_to_fast": {
                         "ppo": {"fast": 1.0, "avx2": 1.2, "portable": 1.1}}},
        "provenance": PROV})
    assert "Portable is slower than `fast` in 0 of 1 rows." in B.numerics_cost(tmp_path)


@pytest.mark.parametrize("name", ["numerics-cost", "throughput", "update-breakdown"])
def test_missing_json_is_said(tmp_path, name):
    assert B.blocks(tmp_path)[name].startswith("No `results/benchmarks/")
    assert name in readme_blocks.blocks(tmp_path)
