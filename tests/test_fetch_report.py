"""The CPU-budget section (kgrl_min.lab.fetch_cpu) computed from hand-built runs:
the target is judged on the final 100-episode evaluations, 3 seeds, an hour each."""
import json

import numpy as np

from kgrl_min.lab import fetch as fetch_cpu


def fetch_run(root, method, seed, curve, final, wall_s, every=2000):
    d = root / "fetch_cpu" / "FetchPush" / method / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"frames": every * len(curve),
                                               "interrupted": False}))
    rows = ["frames,episodes,fps,return_mean,success_rate,eval_return_mean,"
            "eval_success_rate"]
    for i, s in enumerate(curve, 1):  # an episode row without evaluation, then one with
        rows += [f"{every * i - 50},{40 * i},80,-30,0.5,,",
                 f"{every * i},{40 * i + 1},80,-30,0.5,-20,{s}"]
    (d / "metrics.csv").write_text("\n".join(rows) + "\n")
    if final is not None:
        (d / "eval_FetchPush.json").write_text(json.dumps({"success_rate": final}))
    (d / "provenance.json").write_text(json.dumps(
        {"train": {"wall_s": wall_s, "frames_per_s": 80.0}}))


def test_rows_read_the_curve_and_the_final_evaluation(tmp_path):
    fetch_run(tmp_path, "sac", 0, [0.1, 0.5, 0.8, 0.9, 1.0], 0.93, 3000)
    (r,) = fetch_cpu.rows(tmp_path)["sac"]
    assert r["first_at_target"] == 6000 and r["final"] == 0.93
    assert np.array_equal(r["frames"], [2000, 4000, 6000, 8000, 10000])
    # late: the evaluations of the last 20K steps (here all five)
    assert np.isclose(r["late"], np.mean([0.1, 0.5, 0.8, 0.9, 1.0]))


def test_target_needs_three_seeds_each_learned_and_within_the_hour(tmp_path):
    for seed in (0, 1):
        fetch_run(tmp_path, "sac", seed, [0.5, 0.9], 0.9, 3000)
    t = fetch_cpu.target(tmp_path)
    assert not t["met"] and "1 more seed" in fetch_cpu.target_sentence(tmp_path)
    fetch_run(tmp_path, "sac", 2, [0.5, 0.9], 0.85, 3500)
    assert fetch_cpu.target(tmp_path)["met"]
    assert "is met" in fetch_cpu.target_sentence(tmp_path)


def test_a_slow_or_failing_seed_misses_the_target(tmp_path):
    fetch_run(tmp_path, "sac", 0, [0.9], 0.9, 3000)
    fetch_run(tmp_path, "sac", 1, [0.9], 0.9, 3000)
    fetch_run(tmp_path, "sac", 2, [0.2], 0.4, 3000)
    t = fetch_cpu.target(tmp_path)
    assert t["learned"] == [0, 1] and not t["met"]
    fetch_run(tmp_path, "sac_no_norm", 0, [0.1], 0.1, 9000)  # a lever: not judged
    assert fetch_cpu.target(tmp_path)["learned"] == [0, 1]
    slow = tmp_path / "slow"
    for seed in (0, 1, 2):
        fetch_run(slow, "sac", seed, [0.9], 0.9, 3700 if seed == 1 else 3000)
    t = fetch_cpu.target(slow)
    assert t["within_hour"] == [0, 2] and not t["met"]


def test_markdown_has_a_row_per_cell_with_its_numbers(tmp_path):
    fetch_run(tmp_path, "sac", 0, [0.5, 0.9], 0.9, 3000)
    fetch_run(tmp_path, "sac_ratio0.2", 0, [0.1, 0.3], 0.25, 2000)
    md = "\n".join(fetch_cpu.markdown(tmp_path))
    assert "| sac | --preset cpu" in md and "| sac_ratio0.2 |" in md
    assert "0.90 (1 seed)" in md and "0.25 (1 seed)" in md and "4,000" in md
    assert fetch_cpu.figure(tmp_path, tmp_path / "f.png").exists()


def test_reach_counts_the_seeds_that_learn(tmp_path):
    for seed, (k, s) in enumerate([(1.0, 1.0), (0.6, 1.0), (0.95, 0.9)]):
        for method, v in (("kian", k), ("sac", s)):
            d = tmp_path / "fetch_reach" / "FetchReach" / method / f"seed_{seed}"
            d.mkdir(parents=True)
            (d / "config.json").write_text(json.dumps({"interrupted": False}))
            (d / "metrics.csv").write_text("frames,eval_success_rate\n10000,1.0\n")
            (d / "eval_FetchReach.json").write_text(json.dumps({"success_rate": v}))
    md = "\n".join(fetch_cpu.reach_lines(tmp_path))
    assert "| kian | 1.00 | 0.60 | 0.95 | 2 of 3 |" in md
    assert "| sac | 1.00 | 1.00 | 0.90 | 3 of 3 |" in md
    assert "below it: seed 1 (0.60)" in md


def test_sb3_rate_is_the_median_over_intervals(tmp_path):
    # a stretch paused for 1000 s (the third interval) does not move the rate
    curve = [[2000, 0.0, 20.0], [4000, 0.1, 40.0], [6000, 0.1, 1060.0],
             [8000, 0.2, 1080.0]]
    data = {"sb3": {"curve": curve, "frames": 8000, "steps_per_s": 7.4},
            "ours": {"run": "r", "curve": [[2000, 0.1]], "frames": 8000,
                     "steps_per_s": 50.0},
            "first_at_threshold": {"ours": None, "sb3": None},
            "last_20k_success": {"ours": 0.1, "sb3": 0.1},
            "finished": False, "provenance": {"commit": "abc"}}
    (tmp_path / "benchmarks").mkdir()
    (tmp_path / "benchmarks" / "fetch_sb3_cpu.json").write_text(json.dumps(data))
    md = "\n".join(fetch_cpu.sb3_lines(tmp_path))
    assert "| SB3 | 100.0 |" in md and "ours / SB3: 0.50" in md
    assert "stopped at 8,000" in md
