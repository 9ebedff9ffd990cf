"""kgrl_min.lab.findings: each sentence chapter 10 shows is a rule on rows, checked here
on rows made by hand (no results/ needed)."""
from __future__ import annotations

import numpy as np
import pytest

from kgrl_min.lab import fidelity as F
from kgrl_min.lab import findings


def row(method, verdict="no clear effect", gap=None, verdicts=None, means=None):
    """One row of fidelity.study with what the conclusions read."""
    return {"method": method, "verdict": verdict, "gap": gap,
            "verdicts": {g: "too few runs" for g in F.GROUPS} | (verdicts or {}),
            "means": means or {}, "effects": {g: None for g in F.GROUPS}}


def study(*options, default_gap=0.3, ref_gap=0.25):
    return [row("kian", "reference", default_gap), row("ppo", "reference"),
            row("kian_naive", "hurts"),
            row("kian_reference", "no clear effect", ref_gap),
            *options]


def test_conclusions_group_options_by_verdict_and_name_the_closest():
    rows = study(row("kian_query_gain4", "helps", 0.2),
                 row("kian_norm_adv", "helps", 0.15),
                 row("kian_temp0.25", "hurts", 0.4))
    said = findings.study_conclusions(rows, [])
    assert said[0].startswith("These options make our KIAN better") \
        and "`kian_query_gain4`, `kian_norm_adv`" in said[0]
    assert any(s.startswith("These options make it worse: `kian_temp0.25`")
               for s in said)
    assert ("As in Fig. 5, the naive fusion of eq. (3) scores lower than eq. (5)."
            in said)
    assert any("`kian_norm_adv` (mean gap 0.15, default KIAN 0.30)" in s for s in said)
    # both helping options are outside the reference code: it does not explain the gap
    assert any(s.startswith("None of the options that help is what the reference")
               for s in said)
    assert said[-1].startswith("No option brings the five zero-shot cells within 0.1")


def test_conclusions_credit_the_reference_only_for_its_own_options():
    rows = study(row("kian_multihot", "helps", 0.05), row("kian_query_gain4", "helps"))
    said = findings.study_conclusions(rows, [])
    ref = next(s for s in said if s.startswith("Of the options that help, `kian_multi"))
    assert "is what the reference code does; `kian_query_gain4` are not" in ref
    assert any(s.startswith("A reading (not a measurement): multi-hot") for s in said)
    assert not any("within 0.1" in s for s in said)  # 0.05: within it
    assert not any(s.startswith("None of the options") for s in said)


def test_conclusions_without_gaps_or_runs():
    rows = [row("kian", "reference"), row("ppo", "reference"),
            row("kian_naive", "not yet run"), row("kian_reference", "not yet run"),
            row("kian_multihot", "not yet run")]
    assert findings.study_conclusions(rows, []) == [
        "Not yet run (or fewer than 5 seeds): `kian_naive`, `kian_reference`, "
        "`kian_multihot`."]


def test_smallest_set_is_the_part_the_combination_does_not_beat():
    rows = study(row("kian_gain4_norm_adv", "helps", 0.1),
                 row("kian_query_gain4", "helps", 0.2), row("kian_norm_adv", "helps"))
    combos = [{"combined": "kian_gain4_norm_adv", "part": p, "compared": True,
               "others_add": add} for p, add in (("kian_query_gain4", True),
                                                  ("kian_norm_adv", False))]
    said = findings.study_conclusions(rows, combos)
    assert ("Of the options that help, the smallest set that does what their "
            "combination does: `kian_norm_adv`; it is not the variant closest to the "
            "paper's zero-shot numbers.") in said
    combos[1]["others_add"] = True  # every part needed: the combination itself
    said = findings.study_conclusions(rows, combos)
    assert any("`kian_gain4_norm_adv` (all of its parts); it is also the variant" in s
               for s in said)


def test_obstacle_options_ranked_by_mean_auc():
    score = F.GROUPS["obstacles"][0][0]
    rows = [row("kian", "reference", means={score: (0.1, 0, 0)}),
            row("ppo", "reference"),
            row("kian_naive"), row("kian_reference"),
            *(row(m, verdicts={"obstacles": "better"}, means={score: (a, 0, 0)})
              for m, a in (("kian_temp0.25", 0.5), ("kian_norm_adv", 0.7)))]
    said = findings.study_conclusions(rows, [])
    assert said[-1] == ("On Dynamic-Obstacles-16x16, the task the default KIAN fails "
                        "(AUC 0.10), these options raise its area under the curve "
                        "(mean AUC): `kian_norm_adv` (0.70), `kian_temp0.25` (0.50); "
                        "the highest is `kian_norm_adv`'s.")


def weights(method, verdict):
    return F.FetchWeights(method, "h", (0, 1), (0.1, 0.1, 0.1), (0.0, 0.0, 0.0), 0.0,
                          verdict)


def test_fetch_reading_from_the_verdicts_not_from_rendered_text():
    assert findings.fetch_reading([F.FetchWeights("kian", "h")]) == ""
    both = [weights("kian", "collapses"), weights("kian_alpha0.01", "collapses")]
    text = findings.fetch_reading(both)
    assert text.startswith("Every run collapses, the default's and those with "
                           "alpha_0 = 0.01:")
    assert text.endswith("The critic's gradient through the straight-through choice "
                         "remains the suspect.")
    text = findings.fetch_reading([*both, weights("kian_expected_q", "collapses")])
    assert "the straight-through estimate is not the cause" in text
    text = findings.fetch_reading([*both, weights("kian_expected_q", "alive")])
    assert text.startswith("Weights stay on the knowledge with: `kian_expected_q`.")


def test_inner_takeover_is_the_first_update_past_the_level():
    run = {"seed": 3, "metrics": {"w_inner": np.array([np.nan, 0.5, 0.995, 1.0]),
                                  "updates": np.array([0, 10, 20, 30])}}
    assert findings.inner_takeover([run]) == [(3, 20)]
    run["metrics"]["w_inner"][2] = 0.9
    assert findings.inner_takeover([run]) == [(3, 30)]


def test_baselines_reading_and_the_normalisation_caveat():
    def vs(variant, baseline, verdict):
        return {"variant": variant, "baseline": baseline, "verdict": verdict,
                "effect": (0.6, 0.4, 0.8)}

    rows = [vs("kian_gain4_norm_adv", "ppo", "better"),
            vs("kian_gain4_norm_adv", "a2t", "better"),
            vs("kian_gain4_norm_adv", "a2t_norm_adv", "no clear effect"),
            {**vs("kian", "ppo", "better"), "effect": None}]
    said = findings.baselines_reading(rows)
    assert said[0] == ("`kian_gain4_norm_adv`: ahead of `ppo`, `a2t`; behind none; no "
                       "clear difference from `a2t_norm_adv`.")
    assert said[1].startswith("So `kian_gain4_norm_adv`'s lead over A2T goes with")
    assert len(said) == 2  # kian: no effect stored, nothing to say


def test_door_and_multiroom_readings():
    said = findings.door_reading({"a2t": (0.3, 0.1, 0.97, 5), "kian_naive": (0.3, 0.2,
                                                                            0.5, 5)},
                                 {}, {})
    assert "drifts to uniform" in said[0] and said[1] == (
        "`kian_naive`: door weight 0.30 -> 0.20, final entropy 0.50 of its maximum.")
    learner = [{"metrics": {"frames": np.array([1.0, 2.0]),
                            "return_mean": np.array([0.6, 0.9])}}]
    said = findings.multiroom_reading([("ppo", [], learner)], {"v0": 0.01, "v1": 0.2})
    assert said == [
        "The programs' mean succeeds 20.0% of the time on v1 and 1.0% on v0.",
        "On v0, no method learns the task (none reaches 0.5 in half its seeds).",
        "On v1, the paper's task, these learn it: ppo."]


def test_fetch_reading_when_both_named_suspects_are_measured():
    rows = [weights(m, "collapses") for m in
            ("kian", "kian_alpha0.01", "kian_expected_q", "kian_detached_inner")]
    floor = F.FetchWeights("kian_cosine", "h", (0, 1), (0.36, 0.3, 0.4),
                           (0.22, 0.21, 0.23), 0.0, "collapses", 0.213)
    text = findings.fetch_reading([*rows, floor])
    assert "Suspects left" not in text
    assert text.endswith("the knowledge keeps 0.22 of the weight late, at the least "
                         "the bound allows (0.21): the training drives every "
                         "program's logit to its lower bound.")
    above = F.FetchWeights("kian_cosine", "h", (0, 1), (0.36, 0.3, 0.4),
                           (0.3, 0.25, 0.35), 0.0, "collapses", 0.213)
    assert findings.fetch_reading([*rows, above]).endswith(
        "and so they do with bounded cosine logits.")


def test_the_knowledge_floor_of_bounded_logits():
    def run(logits, temperature=None, k=2):
        return {"config": {"sac": {"weight_logits": logits}, "temperature": temperature,
                           "knowledge": ["p"] * k}}

    assert F.knowledge_floor(run("dot")) == 0.0
    e = np.e
    assert F.knowledge_floor(run("cosine")) == pytest.approx((2 / e) / (e + 2 / e))
    # a larger c flattens the bound: the floor rises toward K / (K + 1)
    assert F.knowledge_floor(run("cosine", 4.0)) > F.knowledge_floor(run("cosine"))
    assert F.knowledge_floor({}) == 0.0
