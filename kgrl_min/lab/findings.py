"""What the stored runs say, in sentences: the readings chapter 10 shows beside its
tables.

Each function takes the rows the lab computes (:func:`kgrl_min.lab.fidelity.study`,
:func:`~kgrl_min.lab.fidelity.versus_baselines`,
:func:`~kgrl_min.lab.fidelity.continuous_rows`, :func:`kgrl_min.lab.report.sparse_rows`,
...) and returns the sentences that follow from them, one per finding, without Markdown
bullets: the chapter renders them. Nothing is parsed back from rendered text, and every
sentence is a rule on the rows, so tests/test_findings.py can check each rule on rows
made by hand. An empty list means: nothing to say yet (too few runs).
"""
from __future__ import annotations

import numpy as np

from . import fidelity as F
from .stats import LEARNED, final_return, learns, prob_improvement


def _names(methods) -> str:
    return ", ".join(f"`{m}`" for m in methods)


# --- against Fig. 3's baselines -------------------------------------------------------
def baselines_reading(vs: list[dict]) -> list[str]:
    """Per variant of :func:`~kgrl_min.lab.fidelity.versus_baselines`: the baselines it
    is ahead of, behind and level with; then, for a combined variant ahead of A2T but
    not of A2T with the same advantage normalisation, that the lead is the
    normalisation's."""
    said = []
    for v in dict.fromkeys(r["variant"] for r in vs):
        mine = [r for r in vs if r["variant"] == v and r["effect"] is not None]
        if not mine:
            continue
        ahead = [r["baseline"] for r in mine if r["verdict"] == "better"]
        behind = [r["baseline"] for r in mine if r["verdict"] == "worse"]
        level = [r["baseline"] for r in mine if r["verdict"] == "no clear effect"]
        said.append(f"`{v}`: ahead of {_names(ahead) or 'none'}; behind "
                    f"{_names(behind) or 'none'}"
                    + (f"; no clear difference from {_names(level)}" if level else "")
                    + ("; the paper's ranking." if len(ahead) == len(F.BASELINES)
                       else "."))
    verdict = {(r["variant"], r["baseline"]): r["verdict"] for r in vs}
    for v in F.COMBINED:
        if (verdict.get((v, "a2t")) == "better"
                and verdict.get((v, "a2t_norm_adv")) in ("no clear effect", "worse")):
            said.append(f"So `{v}`'s lead over A2T goes with the advantage "
                        "normalisation: A2T trained with it too (`a2t_norm_adv`) is "
                        "not clearly behind. With the same PPO on both sides, the "
                        "paper's clear lead over A2T is not reproduced.")
    return said


def obstacles_reading(vs_do: list[dict], study: list[dict]) -> list[str]:
    """Per obstacle variant compared with A2T on Dynamic-Obstacles-16x16: P(variant >
    A2T) and, for an option, P(option > default KIAN) on the same group."""
    by_method = {r["method"]: r for r in study}
    said = []
    for v in F.OBSTACLE_VARIANTS:
        mine = {r["baseline"]: r for r in vs_do if r["variant"] == v and r["effect"]}
        if "a2t" not in mine:
            continue
        p = mine["a2t"]["effect"]
        line = (f"`{v}` against A2T: P = {p[0]:.2f} [{p[1]:.2f}, {p[2]:.2f}] "
                f"({mine['a2t']['verdict']})")
        e = by_method[v]["effects"]["obstacles"] if v != F.DEFAULT else None
        if e is not None:
            line += (f"; against the default KIAN: P = {e[0]:.2f} [{e[1]:.2f}, "
                     f"{e[2]:.2f}] ({by_method[v]['verdicts']['obstacles']})")
        said.append(line + ".")
    return said


# --- MultiRoom and KeyCorridor --------------------------------------------------
def door_reading(trends: dict, finals: dict, learned: dict) -> list[str]:
    """The door program's weight across training, from the stored MultiRoom runs.

    ``trends``: label -> (door weight first, last, fused entropy at the end over its
    maximum or None, seeds); ``finals``: label -> final returns; ``learned``: label ->
    :func:`~kgrl_min.lab.stats.learns`. A fused-entropy row whose door weight halves
    while the entropy ends above 0.95 of its maximum drifts to uniform."""
    said = []
    for label in ("a2t", "kian_naive"):
        if label not in trends:
            continue
        w0, w1, h1, _ = trends[label]
        if w1 < w0 / 2 and h1 > 0.95:
            said.append(
                f"`{label}`: the door program's weight falls from {w0:.2f} to "
                f"{w1:.2f} while the entropy ends at {h1:.2f} of its maximum: it "
                "drifts to uniform. A reading, which the runs with the bonus on "
                "pi_in test: with almost no rewards, the entropy bonus on the fused "
                "policy is the strongest gradient, and the silent programs (uniform "
                "rows) are where it points.")
        else:
            said.append(f"`{label}`: door weight {w0:.2f} -> {w1:.2f}, final "
                        f"entropy {h1:.2f} of its maximum.")
    for label in ("kian_naive, pi_in bonus", "kian, pi_in bonus"):
        if label not in trends:
            continue
        w0, w1, _, k = trends[label]
        scoring = sum(f > 0 for f in finals[label])
        said.append(
            f"`{label}` ({k} seeds): door weight {w0:.2f} -> {w1:.2f}; final return "
            f"{np.mean(finals[label]):.2f}, above 0 in {scoring} of {k} seeds; "
            + ("reaches" if learned[label] else "does not reach")
            + f" {LEARNED} in half of them.")
    return said


def multiroom_reading(rows: list[tuple], success: dict) -> list[str]:
    """:func:`kgrl_min.lab.report.multiroom_rows` and the programs' success on each id
    (``success``: "v0" / "v1" -> share of episodes won): which methods learn each."""
    v1_learn = [label for label, _, v1 in rows if v1 and learns(v1)]
    v0_learn = [label for label, v0, _ in rows if v0 and learns(v0)]
    v1_runs = sum(len(v1) for _, _, v1 in rows)
    said = [f"The programs' mean succeeds {success['v1']:.1%} of the time on v1 "
            f"and {success['v0']:.1%} on v0."]
    said.append("On v0, these learn the task: " + "; ".join(v0_learn) + "." if v0_learn
                else "On v0, no method learns the task (none reaches 0.5 in half its "
                     "seeds).")
    if v1_runs:
        said.append("On v1, the paper's task, "
                    + (("these learn it: " + "; ".join(v1_learn)) if v1_learn else
                       f"no method learns it ({v1_runs} runs stored)") + ".")
    return said


#: the sparse-task rows set against the default KIAN (eq. 3 and the bonus on pi_in)
SPARSE_ALTERNATIVES = ("kian_naive (eq. 3)", "kian, bonus on pi_in",
                       "kian_naive, bonus on pi_in")


def sparse_reading(rows: list[tuple], tasks) -> list[str]:
    """Per sparse task: does the default KIAN learn it, does each alternative
    (P(its final return > KIAN's)), and which rows learn it at all.
    ``rows``: :func:`kgrl_min.lab.report.sparse_rows`."""
    by_label = dict(rows)
    said = []
    for task in tasks:
        base = by_label.get("kian", {}).get(task, [])
        parts = []
        for label in SPARSE_ALTERNATIVES:
            runs = by_label.get(label, {}).get(task, [])
            if not (runs and base):
                continue
            p = prob_improvement([final_return(r) for r in runs],
                                 [final_return(r) for r in base])
            verb = "learns it" if learns(runs) else "does not learn it"
            parts.append(f"`{label}` {verb} (P(> KIAN) {p:.2f}, {len(runs)} seeds)")
        if not parts:
            continue
        kian_verb = "learns it" if learns(base) else "does not learn it"
        learners = [label for label, by in by_label.items()
                    if by.get(task) and learns(by[task])]
        said.append(f"{task}: default KIAN {kian_verb}; " + "; ".join(parts)
                    + f". Rows whose seeds reach {LEARNED} in at least half: "
                    + (_names(learners) or "none") + ".")
    return said


# --- continuous KIAN on FetchPush -----------------------------------------------
def inner_takeover(runs: list[dict], level: float = 0.99) -> list[tuple[int, int]]:
    """(seed, SAC updates) at which each run's inner weight first exceeded ``level``."""
    out = []
    for r in runs:
        w_in = np.asarray(r["metrics"].get("w_inner", []), float)
        first = np.flatnonzero(np.isfinite(w_in) & (w_in > level))
        if len(first) and "updates" in r["metrics"]:
            out.append((r["seed"], int(r["metrics"]["updates"][first[0]])))
    return out


#: each fidelity_fetch variant in words
FETCH_PHRASE = {"kian_alpha0.1": "alpha_0 = 0.1", "kian_alpha0.01": "alpha_0 = 0.01",
                "kian_c4": "c = 4", "kian_alpha0.1_c4": "alpha_0 = 0.1 with c = 4",
                "kian_naive": "eq. (9)",
                "kian_expected_q": "the expected-Q choice gradient",
                "kian_detached_inner": "the inner action detached from the choice's Q",
                "kian_cosine": "cosine weight logits"}


def fetch_reading(rows: list[F.FetchWeights]) -> str:
    """What :func:`~kgrl_min.lab.fidelity.continuous_rows` rule out or point to: which
    candidates keep the weights on the knowledge; "" while nothing is decided."""
    alive = [r.method for r in rows if r.verdict == "alive"]
    collapsed = [r.method for r in rows if r.verdict == "collapses"]
    tried = [FETCH_PHRASE[m] for m in collapsed if m in FETCH_PHRASE]
    if alive:
        text = f"Weights stay on the knowledge with: {_names(alive)}."
        if "kian_expected_q" in alive:
            text += (" Scoring every candidate by its own Q keeps them where the "
                     "straight-through estimate loses them: the linearised choice "
                     "gradient is what drives the collapse.")
        return text
    if not (collapsed and tried):
        return ""
    text = ("Every run collapses, the default's and those with " + ", ".join(tried)
            + ": none of these keeps the weights on the knowledge.")
    if "kian_alpha0.01" in collapsed:
        text += (" With the entropy term nearly off it still happens, so SAC's entropy "
                 "bonus is not what drives it.")
    if "kian_expected_q" in collapsed:
        text += (" Scoring every candidate by its own Q does not keep them either, so "
                 "the straight-through estimate is not the cause.")
        left = [what for m, what in (
            ("kian_detached_inner", "the inner policy is trained to maximise the same "
             "critic that judges the choice (option kian_detached_inner)"),
            ("kian_cosine", "the unbounded dot products saturate the softmax (option "
             "kian_cosine)")) if m not in collapsed]
        if left:
            text += (" Suspects left, not measured in the stored runs: "
                     + "; ".join(left) + ".")
        else:
            text += (" Both named suspects are measured, and neither is the cause "
                     "alone: with the inner action a constant in the choice's Q the "
                     "weights collapse as before")
            cos = next(r for r in rows if r.method == "kian_cosine")
            if cos.floor > 0 and cos.late[2] < cos.floor + 0.05:
                text += (", and with bounded cosine logits the knowledge keeps "
                         f"{cos.late[0]:.2f} of the weight late, at the least the bound "
                         f"allows ({cos.floor:.2f}): the training drives every "
                         "program's logit to its lower bound.")
            else:
                text += ", and so they do with bounded cosine logits."
    elif "kian_alpha0.01" in collapsed:
        text += (" The critic's gradient through the straight-through choice remains "
                 "the suspect.")
    return text


# --- the fidelity study as a whole ----------------------------------------------------
#: how each option verdict reads in a sentence ("These options ...")
VERDICT_SAYS = {
    "helps": "make our KIAN better than the default (the direction of the paper's "
             "reported advantage)",
    "hurts": "make it worse",
    "mixed": "help on one score group and hurt on the other",
    "no clear effect": "change nothing we can tell from the spread",
}
#: options that help which the reference code does not have (docs/reference_code.md:
#: its PPO is rl-starter-files without advantage normalisation, with the entropy of the
#: fused policy; its query has the same rl-starter init as ours, so the same beta)
NOT_IN_REFERENCE = {"kian_query_gain4", "kian_query_gain8", "kian_norm_adv",
                    "kian_gain4_norm_adv", "kian_temp0.25", "kian_temp0.25_norm_adv",
                    "kian_inner_entropy", "kian_naive_inner_entropy"}
#: rows 1, 2 and 5 of the suspects: what --preset reference bundles on 7-action tasks
#: (row 8, the logit fusion, is the reference's on its 3-action task only)
IN_REFERENCE = {"kian_key_head", "kian_multihot", "kian_ref_programs"}


def study_conclusions(rows: list[dict], combos: list[dict]) -> list[str]:
    """What the fidelity study says as a whole: which options help or hurt, the Fig. 5
    ablation, the option closest to the paper, what the reference code accounts for,
    the smallest helpful set, Dynamic-Obstacles, and what is not yet run.

    ``rows``: :func:`~kgrl_min.lab.fidelity.study`; ``combos``:
    :func:`~kgrl_min.lab.fidelity.minimal_set`."""
    by_method = {r["method"]: r for r in rows}
    default, naive = by_method[F.DEFAULT], by_method["kian_naive"]
    options = [r for r in rows if r["method"] not in (F.DEFAULT, "ppo", "kian_naive")]
    said = []
    for verdict, says in VERDICT_SAYS.items():
        hits = [r["method"] for r in options if r["verdict"] == verdict]
        if hits:
            said.append(f"These options {says}: {_names(hits)}.")
    if naive["verdict"] in ("helps", "mixed"):
        said.append(
            "The Fig. 5 ablation runs the other way here: the naive fusion of eq. "
            "(3) (`kian_naive`) scores higher than eq. (5) on at least one group, "
            "where the paper reports that eq. (3) hurts.")
    elif naive["verdict"] == "hurts":
        said.append("As in Fig. 5, the naive fusion of eq. (3) scores lower than "
                    "eq. (5).")
    gaps = [(r["gap"], r["method"]) for r in rows
            if r["gap"] is not None and r["method"] != "ppo"]
    if gaps and default["gap"] is not None:
        said += _reference_and_gap(by_method, options, combos, min(gaps))
    said += _obstacles_options(default, options)
    missing = [r["method"] for r in rows if r["verdict"] == "not yet run"]
    if missing:
        said.append(f"Not yet run (or fewer than {F.MIN_SEEDS} seeds): "
                    + _names(missing) + ".")
    return said


def _reference_and_gap(by_method, options, combos, closest) -> list[str]:
    """The sentences on the paper gap, the reference code and the smallest set."""
    best_gap, best = closest
    ref = by_method["kian_reference"]
    said = [f"Closest to the paper's zero-shot numbers: `{best}` (mean gap "
            f"{best_gap:.2f}, default KIAN {by_method[F.DEFAULT]['gap']:.2f})."]
    if ref["gap"] is not None:
        said.append("The reference code's choices together (`--preset reference`): "
                    f"gap {ref['gap']:.2f}; verdict **{ref['verdict']}**.")
    logit = next((r for r in options if r["method"] == "kian_logit_fusion"), None)
    if logit is not None and logit["verdict"] != "not yet run":
        groups = ", ".join(f"{g} {v}" for g, v in logit["verdicts"].items()
                           if v != "too few runs")
        said.append(
            "The reference's fusion for its 3-action task (`kian_logit_fusion`: "
            f"logits weighted by raw dot products): **{logit['verdict']}** "
            f"({groups}). The reference uses it on Dynamic-Obstacles only; on the "
            "7-action tasks it is a change neither the paper nor the reference makes.")
    helping = [r["method"] for r in options if r["verdict"] == "helps"
               and r["method"] != "kian_logit_fusion"]
    if helping and set(helping) <= NOT_IN_REFERENCE:
        said.append(
            "None of the options that help is what the reference code does (it "
            "normalises no advantages, initialises the query as we do and puts the "
            "entropy bonus on the fused policy), so the reference code does not "
            "account for the paper's numbers either.")
    ref_help = [m for m in helping if m in IN_REFERENCE]
    other = [m for m in helping if m in NOT_IN_REFERENCE]
    if ref_help:
        said.append(
            f"Of the options that help, {_names(ref_help)} "
            + ("is" if len(ref_help) == 1 else "are")
            + " what the reference code does; "
            + (_names(other) + " are not (it normalises no advantages, "
               "initialises the query as we do and puts the entropy bonus on the "
               "fused policy)" if other else "no other is")
            + f". The reference's choices together: **{ref['verdict']}**.")
    if {"kian_multihot", "kian_query_gain4"} <= set(helping):
        said.append(
            "A reading (not a measurement): multi-hot rows act on eq. (5) like a "
            "doubled beta (the plot above), and the query gains raise beta itself, so "
            "these options may help the same way: the knowledge enters less flat at "
            "the start of training.")
    # the minimal set: the combination, unless it is no better than one of its parts
    if combos and all(r["compared"] for r in combos):
        combo = combos[0]["combined"]
        smaller = [r["part"] for r in combos if not r["others_add"]]
        chosen = f"`{smaller[0]}`" if smaller else f"`{combo}` (all of its parts)"
        said.append(
            "Of the options that help, the smallest set that does what their "
            f"combination does: {chosen}; it is "
            + ("also " if (smaller[0] if smaller else combo) == best else "not ")
            + "the variant closest to the paper's zero-shot numbers.")
    if best_gap > 0.1:
        said.append(
            "No option brings the five zero-shot cells within 0.1 of the paper on "
            "average: with what is stored, none of these differences explains the gap.")
    return said


def _obstacles_options(default: dict, options: list[dict]) -> list[str]:
    """The options that raise the default KIAN's AUC on Dynamic-Obstacles-16x16, by
    their mean AUC (P saturates at 1 when every run beats every default run)."""
    score = F.GROUPS["obstacles"][0][0]  # the group's one score
    better = sorted(((r["means"][score][0], r["method"]) for r in options
                     if r["verdicts"]["obstacles"] == "better"), reverse=True)
    if not (better and score in default["means"]):
        return []
    return ["On Dynamic-Obstacles-16x16, the task the default KIAN fails (AUC "
            f"{default['means'][score][0]:.2f}), these options raise its area under "
            "the curve (mean AUC): "
            + ", ".join(f"`{m}` ({a:.2f})" for a, m in better)
            + f"; the highest is `{better[0][1]}`'s."]
