"""kgrl_min.lab.fidelity on hand-made run folders: effects point the right way, a variant
with too few runs gets no verdict, a task one method lacks leaves the comparison."""

from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import fake_run
from kgrl_min.lab import fidelity as F


def grid(root, levels: dict, seeds=range(6), tasks=("DoorKey-5x5", "Empty-Random-5x5")):
    """``levels``: method -> base level; seed s adds 0.01 s (a spread, no ties)."""
    evals = {"DoorKey-5x5": ("DoorKey-8x8", "DoorKey-16x16"),
             "Empty-Random-5x5": ("Empty-Random-6x6", "Empty-8x8", "Empty-16x16")}
    for m, level in levels.items():
        home = "fig3" if m in ("ppo", "kian", "kian_naive") else "fidelity"
        for t in tasks:
            for s in seeds:
                fake_run(root, home, t, m, s, level + 0.01 * s, evals[t])


def row(rows, method):
    return next(r for r in rows if r["method"] == method)


def test_a_variant_better_everywhere_helps_and_a_worse_one_hurts(tmp_path):
    grid(tmp_path, {"ppo": 0.2, "kian": 0.5, "kian_multihot": 0.8,
                    "kian_key_head": 0.3})
    rows = F.study(tmp_path)
    better, worse = row(rows, "kian_multihot"), row(rows, "kian_key_head")
    assert better["verdict"] == "helps" and worse["verdict"] == "hurts"
    assert better["effects"]["zero-shot"][1] > 0.5
    assert worse["effects"]["efficiency"][2] < 0.5
    # Unlock was not run: efficiency compares on the two tasks both have
    assert better["scores"]["efficiency"] == ["DoorKey-5x5 AUC", "Empty-Random-5x5 AUC"]
    assert row(rows, "kian")["verdict"] == "reference"
    assert row(rows, "kian_temp0.25")["verdict"] == "not yet run"


def test_same_distribution_is_no_clear_effect(tmp_path):
    grid(tmp_path, {"kian": 0.5, "kian_norm_adv": 0.5})
    r = row(F.study(tmp_path), "kian_norm_adv")
    assert r["verdict"] == "no clear effect"
    lo, hi = r["effects"]["zero-shot"][1:]
    assert lo < 0.5 < hi


def test_too_few_seeds_gives_no_verdict(tmp_path):
    grid(tmp_path, {"kian": 0.5})
    grid(tmp_path, {"kian_multihot": 0.9}, seeds=range(F.MIN_SEEDS - 1))
    r = row(F.study(tmp_path), "kian_multihot")
    assert r["verdicts"] == {g: "too few runs" for g in F.GROUPS}
    assert r["verdict"] == "not yet run"


def test_a_combination_better_than_each_part_needs_every_part(tmp_path):
    grid(tmp_path, {"kian": 0.5, "kian_query_gain4": 0.6, "kian_norm_adv": 0.6,
                    "kian_gain4_norm_adv": 0.8})
    rows = F.minimal_set(tmp_path)
    assert [r["part"] for r in rows] == list(F.COMBINED["kian_gain4_norm_adv"])
    assert all(r["others_add"] and r["effects"]["efficiency"][0][1] > 0.5 for r in rows)
    assert "every part is needed" in F.minimal_set_markdown(tmp_path)


def test_a_combination_no_better_than_a_part_names_the_smaller_set(tmp_path):
    grid(tmp_path, {"kian": 0.5, "kian_query_gain4": 0.8, "kian_norm_adv": 0.6,
                    "kian_gain4_norm_adv": 0.8})
    by_part = {r["part"]: r for r in F.minimal_set(tmp_path)}
    assert not by_part["kian_query_gain4"]["others_add"]
    assert by_part["kian_norm_adv"]["others_add"]
    text = F.minimal_set_markdown(tmp_path)
    assert "the smaller set is `kian_query_gain4`." in text


def test_a_combination_without_runs_is_not_compared(tmp_path):
    grid(tmp_path, {"kian": 0.5, "kian_query_gain4": 0.8})
    assert not any(r["compared"] for r in F.minimal_set(tmp_path))
    assert "too few runs to compare" in F.minimal_set_markdown(tmp_path)


def test_versus_baselines_compares_with_the_fig3_runs(tmp_path):
    grid(tmp_path, {"ppo": 0.2, "kian": 0.5, "kian_gain4_norm_adv": 0.9})
    for t in ("DoorKey-5x5", "Empty-Random-5x5"):
        for s in range(6):
            fake_run(tmp_path, "fig3", t, "a2t", s, 0.7 + 0.01 * s)
    by = {(r["variant"], r["baseline"]): r for r in F.versus_baselines(tmp_path)}
    assert by[("kian", "a2t")]["verdict"] == "worse"
    assert by[("kian_gain4_norm_adv", "a2t")]["verdict"] == "better"
    assert by[("kian", "ppo")]["verdict"] == "better"
    assert by[("kian", "kogun")]["effect"] is None  # no kogun runs stored
    table = F.versus_baselines_markdown(tmp_path)
    # ppo_bc, kogun and a2t_norm_adv have no runs here, for both variants; and the
    # logit-fusion row (a default row) has no runs at all
    assert table.count("too few runs") == 6 + len(F.BASELINES)
    assert [r["variant"] for r in F.versus_baselines(tmp_path)][::len(F.BASELINES)] \
        == list(F.VERSUS)


def test_dynamic_obstacles_is_a_group_of_its_own(tmp_path):
    """Its 5 seeds must not cut the three-task efficiency score to 5 seeds, and an
    option that fails there shows as "worse" in that group only."""
    do = "Dynamic-Obstacles-16x16"
    grid(tmp_path, {"kian": 0.5, "kian_query_gain4": 0.6}, seeds=range(10))
    for s in range(5):
        fake_run(tmp_path, "fig3", do, "kian", s, -0.8 + 0.01 * s)
        fake_run(tmp_path, "fidelity", do, "kian_query_gain4", s, -0.9 + 0.01 * s)
        fake_run(tmp_path, "fig3", do, "a2t", s, 0.4 + 0.01 * s)
    r = row(F.study(tmp_path), "kian_query_gain4")
    assert r["verdicts"]["efficiency"] == "better"
    assert r["verdicts"]["obstacles"] == "worse"
    assert r["verdict"] == "mixed"
    assert r["scores"]["obstacles"] == ["Dynamic-Obstacles-16x16 AUC"]
    assert do + " AUC" not in r["scores"]["efficiency"]
    # the efficiency score still uses all 10 seeds, not the 5 that have the DO score
    runs = F.load(tmp_path)
    ids = r["scores"]["efficiency"]
    assert len(F.run_scores(runs["kian"], "efficiency", ids)) == 10
    by = {(x["variant"], x["baseline"]): x
          for x in F.versus_baselines(tmp_path, F.OBSTACLE_VARIANTS, "obstacles")}
    assert by[("kian", "a2t")]["verdict"] == "worse"
    assert by[("kian", "a2t")]["scores"] == ["Dynamic-Obstacles-16x16 AUC"]
    assert by[("kian_gain4_norm_adv", "a2t")]["effect"] is None  # not run here
    assert "P(> KIAN): Dynamic-Obstacles" in F.markdown(tmp_path)
    table = F.versus_baselines_markdown(tmp_path, F.OBSTACLE_VARIANTS, "obstacles")
    assert table.startswith("| P(row > column): Dynamic-Obstacles |")


def test_gap_to_paper_is_the_mean_distance_on_the_zero_shot_cells(tmp_path):
    grid(tmp_path, {"kian": 0.5}, seeds=[0])
    means = F.study(tmp_path)[1]["means"]
    want = np.mean([abs(v - 0.5) for v in F.PAPER_KIAN.values()])
    assert F.paper_gap(means) == pytest.approx(want)
    assert "0.50" in F.markdown(tmp_path)


@pytest.mark.parametrize("verdicts, want", [
    (["better", "no clear effect"], "helps"), (["worse", "worse"], "hurts"),
    (["better", "worse"], "mixed"), (["no clear effect", "too few runs"],
                                      "no clear effect"),
    (["too few runs", "too few runs"], "not yet run")])
def test_hypothesis_verdict_combines_the_groups(verdicts, want):
    assert F.hypothesis_verdict(verdicts) == want


def test_poi_is_rliables_probability_of_improvement():
    from rliable import metrics

    g = np.random.default_rng(1)
    x, y = g.random((7, 3)), g.random((5, 3)) + 0.2
    x[0, 0] = y[0, 0]  # a tie counts one half
    p, lo, hi = F.poi(x, y, reps=4000)
    assert p == pytest.approx(metrics.probability_of_improvement(x, y))
    assert lo < p < hi
    # a bootstrap that resampled nothing would give a zero-width interval
    assert hi - lo > 0.1
    assert F.poi(x + 10, y)[1] == 1.0  # X always ahead: P = 1 in every resample


def fetch_run(root, method, seed, w_inner):
    d = root / "fidelity_fetch" / "FetchPush" / method / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"frames": 3000, "interrupted": False}))
    rows = ["frames,success_rate,w_inner", "50,0.0,", "100,0.0,"]  # warm-up: no weights
    rows += [f"{150 + 50 * i},0.1,{w}" for i, w in enumerate(w_inner)]
    (d / "metrics.csv").write_text("\n".join(rows) + "\n")


def test_continuous_table_reads_the_weights_after_the_warm_up(tmp_path):
    for s in range(2):
        fetch_run(tmp_path, "kian", s, [0.5, 0.5, 0.6, 0.99, 0.99, 0.99, 0.99, 0.98])
        fetch_run(tmp_path, "kian_c4", s, [0.5, 0.5, 0.6, 0.7, 0.7, 0.7, 0.7, 0.7])
    table = F.continuous_table(tmp_path)
    kian = next(line for line in table.splitlines() if "`kian`" in line)
    c4 = next(line for line in table.splitlines() if "`kian_c4`" in line)
    assert "**collapses**" in kian and "0.50 (0.50-0.50)" in kian
    assert "**alive**" in c4 and "0.30 (0.30-0.30)" in c4
    assert "**not yet run**" in table  # the variants without runs


def test_readme_fidelity_table_is_the_one_results_give():
    """The README's copy is regenerated by `sweep report results`, never typed: after
    adding runs to results/, run that command."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if not (root / "README.md").is_file():  # scripts/mutation_test.py's copy: no README
        pytest.skip("no README.md beside tests/ (not a checkout)")
    text = (root / "README.md").read_text()
    start = text.index(F.README_BEGIN)
    end = text.index(F.README_END) + len(F.README_END)
    assert text[start:end] == F.readme_block(root / "results"), (
        "README's fidelity table is stale: python -m kgrl_min.sweep report results")


def test_update_readme_replaces_only_the_block(tmp_path):
    grid(tmp_path / "results", {"kian": 0.5}, seeds=[0])
    readme = tmp_path / "README.md"
    readme.write_text(f"before\n{F.README_BEGIN}\nold\n{F.README_END}\nafter\n")
    assert F.update_readme(readme, tmp_path / "results")
    text = readme.read_text()
    assert text.startswith("before\n") and text.endswith("\nafter\n")
    assert "old" not in text and "| `kian` |" in text
    other = tmp_path / "OTHER.md"
    other.write_text("no markers\n")
    assert not F.update_readme(other, tmp_path / "results")


def test_app_b_settings_are_read_against_their_own_method(tmp_path):
    """ppo_view5 against ppo, kian_view5 against kian: P(setting > default) on matched
    seeds; and the entropy search keeps the coefficient with the higher training AUC."""
    from helpers import fake_run
    from kgrl_min.lab import fidelity as F

    for s in range(5):
        fake_run(tmp_path, "fig3", "DoorKey-5x5", "ppo", s, 0.3 + 0.01 * s)
        fake_run(tmp_path, "fidelity", "DoorKey-5x5", "ppo_view5", s, 0.8 + 0.01 * s)
        fake_run(tmp_path, "fig3", "DoorKey-5x5", "kian", s, 0.5 + 0.01 * s)
        fake_run(tmp_path, "fidelity", "DoorKey-5x5", "kian_ent0", s, 0.2 + 0.01 * s)
    rows = {r["label"]: r for r in F.settings_rows(tmp_path)}
    eff, ids = rows["ppo_view5"]["effects"]["efficiency"]
    assert eff[0] == 1.0 and ids == ["DoorKey-5x5 AUC"]
    assert rows["kian_ent0"]["effects"]["efficiency"][0][0] == 0.0
    assert rows["ppo_six_actions"]["seeds"] == []
    assert ("kian", "DoorKey-5x5", 0.01, 5) in F.chosen_ent_coef(tmp_path)
    md = F.settings_markdown(tmp_path)
    assert "| view5 | `ppo` | 0-4 | 1.00" in md and "coefficient kept" in md


def test_app_b_reading_counts_cells_against_the_paper_and_names_shared_effects(tmp_path):
    """settings_reading: the zero-shot cells of KIAN's settings by the value rule (the
    paper's KIAN +- delta), and a setting that helps KIAN and PPO alike said to be a
    change for every method; before any run, it says so."""
    assert "yet" in F.settings_reading(tmp_path)[0]
    evals = ("DoorKey-8x8", "DoorKey-16x16")

    def runs(root, ppo_paper_text):
        for s in range(5):
            for home, m, level in (("fig3", "kian", 0.2), ("fig3", "ppo", 0.1),
                                   ("fidelity", "kian_paper_text", 0.6),
                                   ("fidelity", "ppo_paper_text", ppo_paper_text)):
                fake_run(root, home, "DoorKey-5x5", m, s, level + 0.01 * s, evals)
        return F.settings_reading(root)

    text = runs(tmp_path / "a", 0.5)
    # fake_run's evaluations score the run's level: 0.60-0.64 against the paper's
    # 0.76 (-> DoorKey-8x8) and 0.42 (-> DoorKey-16x16): both outside +- delta
    assert text[0].startswith("Against the paper: of the 2 zero-shot cells")
    assert "0 reproduce" in text[0] and "2 are not reproduced" in text[0]
    assert any("`paper_text` (ppo helps" in p and "every method" in p for p in text)
    assert "5 of 5 PPO cells are not run yet" in text[-1]
    # KIAN ahead of PPO under the defaults and under the setting: the same verdict
    (rank,) = [p for p in text if p.startswith("Fig. 3's ranking")]
    assert "`paper_text`, KIAN over PPO: 1.00 [1.00, 1.00] (better) against 1.00" in rank
    assert rank.endswith("No setting changes a verdict.")
    # a setting under which PPO overtakes KIAN does change it
    (rank,) = [p for p in runs(tmp_path / "b", 0.9) if p.startswith("Fig. 3's")]
    assert "0.00 [0.00, 0.00] (worse) against 1.00 [1.00, 1.00] (better)" in rank
    assert "the verdict changes" in rank and rank.endswith("1 of 1 comparisons change "
                                                           "their verdict.")


def test_app_b_reading_names_the_setting_nearest_the_paper(tmp_path):
    """The mean distance to the paper's KIAN over the five zero-shot cells, per KIAN
    setting that has all of them, against the default KIAN's."""
    evals = {"DoorKey-5x5": ("DoorKey-8x8", "DoorKey-16x16"),
             "Empty-Random-5x5": ("Empty-Random-6x6", "Empty-8x8", "Empty-16x16")}
    for task, tests in evals.items():
        for s in range(5):
            fake_run(tmp_path, "fig3", task, "kian", s, 0.2 + 0.01 * s, tests)
            fake_run(tmp_path, "fidelity", task, "kian_paper_text_ent0", s,
                     0.7 + 0.01 * s, tests)
    text = F.settings_reading(tmp_path)
    (gap,) = [p for p in text if p.startswith("Mean distance")]
    want = np.mean([abs(v - 0.72) for v in F.PAPER_KIAN.values()])
    assert f"`kian_paper_text_ent0` {want:.2f}, the smallest of every KIAN row" in gap
    base = np.mean([abs(v - 0.22) for v in F.PAPER_KIAN.values()])
    assert f"against {base:.2f} for the default KIAN" in gap


def test_app_b_reading_counts_the_seeds_that_learn_unlock(tmp_path):
    """PPO trained on Unlock under a setting: how many seeds reach LEARNED, beside the
    default PPO's fig3 runs."""
    for s in range(5):
        fake_run(tmp_path, "fig3", "Unlock", "ppo", s, 0.2 + 0.01 * s)
        fake_run(tmp_path, "fidelity", "Unlock", "ppo_paper_text", s, 0.9 + 0.01 * s)
    (line,) = [p for p in F.settings_reading(tmp_path) if p.startswith("PPO trained")]
    assert "`ppo` 0 of 5 (mean 0.22); `ppo_paper_text` 5 of 5 (mean 0.92)" in line
