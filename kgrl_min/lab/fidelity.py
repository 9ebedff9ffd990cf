"""The fidelity study: which choice makes our KIAN behave like the paper's?

Each hypothesis of the study is one KIAN option (``kgrl_min.lab.experiments.FIDELITY_VARIANTS``)
trained in the ``fidelity`` experiment beside the default KIAN (the paper's text as we read
it), plain PPO and ``kian_naive``. This module reads those runs from ``results/`` and turns
them into one row per hypothesis: its effect, with intervals, and a verdict.

Scores, per run (higher is better for all):
* sample efficiency: the area under the learning curve (mean running return over the
  budget, ``kgrl_min.lab.stats.auc``) on DoorKey-5x5, Empty-Random-5x5 and Unlock;
* zero-shot transfer: the mean return of 100 sampled episodes on the bigger grids of
  Table 1 (Empty-Random-5x5 -> 6x6, 8x8, 16x16; DoorKey-5x5 -> 8x8, 16x16);
* obstacles: the AUC on Dynamic-Obstacles-16x16, the task our default KIAN fails (a
  group of its own, for a few options and seeds 0-4).

Effect of a variant: rliable's probability of improvement P(variant > kian), over the
scores of one group (tasks stratified), with a stratified-bootstrap 95% interval. Verdict
per group: "better" when the interval lies above 1/2, "worse" when below, "no clear
effect" otherwise; per hypothesis "helps" (better somewhere, worse nowhere), "hurts"
(the reverse), "mixed" or "no clear effect". A group needs ``MIN_SEEDS`` runs of both
the variant and the default on every one of its scores, on matched seeds (the rules:
``kgrl_min.lab.verdicts``), else it is "too few runs".
Distance to the paper: the mean over the zero-shot cells of |paper KIAN - our mean|.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..plotting import book_style, finish
from . import experiments as E
from . import paper as P
from . import verdicts as V
from .runs import load_runs
from .stats import (LEARNED, auc, curve_source, eval_score, final_return, mean_ci,
                    seed_text)
from .tables import cells, summary_text

MIN_SEEDS = V.SEED_MIN
EXPERIMENT = "fidelity"
DEFAULT = "kian"
#: group -> [(score id, training task, evaluation name or None for the AUC)]
GROUPS = {
    "efficiency": [("DoorKey-5x5 AUC", "DoorKey-5x5", None),
                   ("Empty-Random-5x5 AUC", "Empty-Random-5x5", None),
                   ("Unlock AUC", "Unlock", None)],
    "zero-shot": [(f"-> {t}", train, t) for train, t in P.TABLE1
                  if train in ("Empty-Random-5x5", "DoorKey-5x5")],
    # apart from "efficiency": the fig3 baselines there have seeds 0-4 only, and one
    # score with 5 seeds would cut the three-task comparison from 10 seeds to 5
    "obstacles": [("Dynamic-Obstacles-16x16 AUC", "Dynamic-Obstacles-16x16", None)],
    # the same for MultiRoom-N4-S5 and KeyCorridorS3R2, where the fig3 methods end at
    # 0 return (seeds 0-4)
    "multiroom": [("MultiRoom-N4-S5 AUC", "MultiRoom-N4-S5", None)],
    "keycorridor": [("KeyCorridorS3R2 AUC", "KeyCorridorS3R2", None)],
}
#: a group's column title in the tables
GROUP_TITLES = {"efficiency": "efficiency (tasks)", "zero-shot": "zero-shot",
                "obstacles": "Dynamic-Obstacles", "multiroom": "MultiRoom",
                "keycorridor": "KeyCorridor"}
PAPER_KIAN = {f"-> {t}": P.TABLE1[(train, t)]["KIAN"][0]
              for train, t in P.TABLE1 if train in ("Empty-Random-5x5", "DoorKey-5x5")}
#: evaluation-protocol variants of the zero-shot cells (same agents, other protocol)
PROTOCOLS = {"sampled": "", "greedy": "-greedy", "first-finished": "-first"}
PROTOCOL_CELLS = ("Empty-16x16", "DoorKey-8x8")


def methods() -> list[str]:
    """The study's rows: every method of the experiment but the baseline variants."""
    exp = E.get(EXPERIMENT)
    return [m for m in exp.methods if m not in E.FIDELITY_BASELINE_VARIANTS]


def load(results_dir) -> dict:
    """method -> task -> finished runs (fig3's shared runs for the plain methods)."""
    out: dict = {}
    for r in load_runs(results_dir, EXPERIMENT):
        out.setdefault(r["method"], {}).setdefault(r["task"], []).append(r)
    return out


def run_scores(by_task: dict, group: str, ids=None) -> dict[int, list[float]]:
    """seed -> the group's scores (those named in ``ids``, default all), for the seeds
    that have every one of them."""
    per_seed: dict = {}
    need = [g[0] for g in GROUPS[group] if ids is None or g[0] in ids]
    for sid, task, ev in GROUPS[group]:
        if sid not in need:
            continue
        for r in by_task.get(task, []):
            v = auc(r) if ev is None else eval_score(r, ev)
            if v is not None and math.isfinite(v):
                per_seed.setdefault(r["seed"], {})[sid] = v
    return {s: [d[k] for k in need] for s, d in sorted(per_seed.items())
            if all(k in d for k in need)}


def shared_scores(a: dict, b: dict, group: str) -> list[str]:
    """The group's scores that both methods have for at least MIN_SEEDS runs: a task
    not yet run for one of them (e.g. Unlock) leaves the comparison, not the study."""
    return [sid for sid, _, _ in GROUPS[group]
            if len(run_scores(a, group, [sid])) >= MIN_SEEDS
            and len(run_scores(b, group, [sid])) >= MIN_SEEDS]


def score_means(by_task: dict) -> dict[str, tuple]:
    """score id -> (mean, 95% t-interval low, high, runs) over every run that has it."""
    out = {}
    for group in GROUPS.values():
        for sid, task, ev in group:
            vals = [auc(r) if ev is None else eval_score(r, ev)
                    for r in by_task.get(task, [])]
            vals = [v for v in vals if v is not None and math.isfinite(v)]
            if vals:
                out[sid] = (*mean_ci(vals), len(vals))
    return out


def poi(x: np.ndarray, y: np.ndarray, seed: int = 0,
        reps: int | None = None) -> tuple[float, float, float]:
    """rliable's probability of improvement with its interval
    (``kgrl_min.lab.verdicts.poi_interval``)."""
    return V.poi_interval(x, y, seed, reps)


def group_verdict(effect) -> str:
    """``kgrl_min.lab.verdicts.rank``, with "undecided" called "no clear effect"."""
    r = V.rank(effect)
    return "no clear effect" if r == "undecided" else r


def hypothesis_verdict(verdicts: list[str]) -> str:
    if all(v == "too few runs" for v in verdicts):
        return "not yet run"
    better, worse = "better" in verdicts, "worse" in verdicts
    if better and worse:
        return "mixed"
    return "helps" if better else "hurts" if worse else "no clear effect"


def paper_gap(means: dict) -> float | None:
    """Mean |paper KIAN - ours| over the zero-shot cells (None unless all are run)."""
    if not all(k in means for k in PAPER_KIAN):
        return None
    return float(np.mean([abs(PAPER_KIAN[k] - means[k][0]) for k in PAPER_KIAN]))


def effect(a: dict, b: dict, group: str):
    """(P(a run of ``a`` beats one of ``b``) with its interval, the score ids used), on
    the group's scores both have for MIN_SEEDS runs; (None, []) when they have too few.
    ``a`` and ``b`` are ``load(...)[method]``."""
    ids = shared_scores(a, b, group)
    mine, ref = run_scores(a, group, ids), run_scores(b, group, ids)
    e = V.poi_matched(mine, ref) if ids else None  # matched seeds only
    return (e[:3], ids) if e is not None else (None, [])


def study(results_dir) -> list[dict]:
    """One row per method of the fidelity grid: scores, effects against the default
    KIAN, verdicts. The default KIAN's and PPO's rows have no effect (they are the
    references)."""
    runs = load(results_dir)
    default = runs.get(DEFAULT, {})
    rows = []
    for m in methods():
        by_task = runs.get(m, {})
        means = score_means(by_task)
        row = {"method": m, "hypothesis": E.FIDELITY_HYPOTHESES.get(m, ""),
               "means": means, "gap": paper_gap(means), "effects": {},
               "verdicts": {}, "scores": {},
               "seeds": sorted({r["seed"] for t in by_task.values() for r in t})}
        for g in GROUPS:
            eff, ids = effect(by_task, default, g) if m != DEFAULT else (None, [])
            row["effects"][g], row["scores"][g] = eff, ids
            row["verdicts"][g] = group_verdict(eff)
        row["verdict"] = ("reference" if m in (DEFAULT, "ppo")
                          else hypothesis_verdict(list(row["verdicts"].values())))
        rows.append(row)
    return rows


#: variants that combine others (label -> its parts): is the combination better than
#: each part alone? If not, the part it does not beat is the smaller set of changes
COMBINED = {"kian_gain4_norm_adv": ("kian_query_gain4", "kian_norm_adv")}


def minimal_set(results_dir) -> list[dict]:
    """Per combined variant and part: the combination's effect over the part alone
    (per group), the group verdicts, and "others_add": the combination beats the part
    alone on some group, so the part is not enough by itself."""
    runs = load(results_dir)
    rows = []
    for combo, parts in COMBINED.items():
        for part in parts:
            effects = {g: effect(runs.get(combo, {}), runs.get(part, {}), g)
                       for g in GROUPS}
            verdicts = {g: group_verdict(e) for g, (e, _) in effects.items()}
            rows.append({"combined": combo, "part": part, "effects": effects,
                         "verdicts": verdicts,
                         "compared": any(e is not None for e, _ in effects.values()),
                         "others_add": "better" in verdicts.values()})
    return rows


def minimal_set_markdown(results_dir) -> str:
    """The combination against each of its parts, then what that says."""
    rows = minimal_set(results_dir)
    lines = ["| combination | against the part alone | P(combination > part): "
             f"efficiency (tasks) | zero-shot | {GROUP_TITLES['obstacles']} |",
             "|---|---|---|---|---|"]
    for r in rows:
        (ee, ei), (ze, zi) = r["effects"]["efficiency"], r["effects"]["zero-shot"]
        oe = r["effects"]["obstacles"][0]
        lines.append(f"| `{r['combined']}` | `{r['part']}` | "
                     f"{_eff(ee) or 'too few runs'}{_tasks(ei)} | "
                     f"{_eff(ze) or 'too few runs'}{_partial(zi)} | "
                     f"{_eff(oe) or 'too few runs'} |")
    said = []
    for combo in COMBINED:
        mine = [r for r in rows if r["combined"] == combo]
        if not all(r["compared"] for r in mine):
            said.append(f"`{combo}`: too few runs to compare with its parts.")
        elif all(r["others_add"] for r in mine):
            said.append(f"`{combo}` beats each of its parts alone: every part is "
                        "needed.")
        else:
            enough = [f"`{r['part']}`" for r in mine if not r["others_add"]]
            said.append(f"`{combo}` is not clearly better than {' or '.join(enough)} "
                        "alone: adding the other change adds nothing the spread lets "
                        "us see, so the smaller set is " + " or ".join(enough) + ".")
    return "\n".join(lines + [""] + said)


#: Fig. 3's baselines (their fig3 runs, the same tasks and seeds), then the baselines
#: given a variant's PPO change (their fidelity runs)
BASELINES = (*P.BASELINES["minigrid"], *E.FIDELITY_BASELINE_VARIANTS)


#: the rows of the efficiency table against the baselines: the default KIAN, the
#: combined variants and the reference's logit fusion
VERSUS = (DEFAULT, *COMBINED, "kian_logit_fusion")
#: the rows of the Dynamic-Obstacles table against the baselines
OBSTACLE_VARIANTS = (DEFAULT, *(v for v in E.FIDELITY_OBSTACLE_VARIANTS
                                if v not in E.FIDELITY_BASELINE_VARIANTS))


def baseline_runs(results_dir) -> dict:
    """method -> task -> finished runs, for the baselines."""
    out: dict = {}
    for m in BASELINES:
        home = EXPERIMENT if m in E.FIDELITY_BASELINE_VARIANTS else "fig3"
        for r in load_runs(results_dir, home, method=m):
            out.setdefault(m, {}).setdefault(r["task"], []).append(r)
    return out


def versus_baselines(results_dir, variants=None, group="efficiency") -> list[dict]:
    """P(a run of the variant beats one of the baseline) on the group's scores (AUCs)
    both have: does an option turn Fig. 3's ranking (KIAN ahead of every baseline)
    around? ``variants`` default: ``VERSUS``."""
    runs, base = load(results_dir), baseline_runs(results_dir)
    rows = []
    for v in variants or VERSUS:
        for b in BASELINES:
            eff, ids = effect(runs.get(v, {}), base.get(b, {}), group)
            rows.append({"variant": v, "baseline": b, "effect": eff, "scores": ids,
                         "verdict": group_verdict(eff)})
    return rows


def versus_baselines_markdown(results_dir, variants=None, group="efficiency") -> str:
    rows = versus_baselines(results_dir, variants, group)
    names = list(dict.fromkeys(r["variant"] for r in rows))
    head = " | ".join(f"`{b}`" for b in BASELINES)
    lines = [f"| P(row > column): {GROUP_TITLES[group]} | {head} |",
             "|---" * (len(BASELINES) + 1) + "|"]
    for v in names:
        # the tasks used only where a group has several (one task: the title says it)
        cells = [_eff(r["effect"]) + (_tasks(r["scores"]) if len(GROUPS[group]) > 1
                                      else "") if r["effect"]
                 else "too few runs" for r in rows if r["variant"] == v]
        lines.append(f"| `{v}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# --- App. B's settings on both sides (issue 29) -------------------------------------
#: the methods that have App. B setting cells, each read against its own default runs
SETTING_METHODS = ("kian", "ppo", "a2t")


def settings_rows(results_dir) -> list[dict]:
    """Per App. B setting and method that has its cell: P(a run with the setting beats
    one of the same method under the default settings), on the efficiency and
    zero-shot scores both have, matched seeds, with the verdict of each group."""
    runs, base = load(results_dir), baseline_runs(results_dir)
    plain = {**base, **runs}
    every = {m: {} for m in E.FIDELITY_SETTING_BASELINES}
    for r in load_runs(results_dir, EXPERIMENT):
        if r["method"] in every:
            every[r["method"]].setdefault(r["task"], []).append(r)
    rows = []
    for k in E.APPENDIX_B_SETTINGS:
        for m in SETTING_METHODS:
            label = f"{m}_{k}"
            cell = runs.get(label) if m == DEFAULT else every.get(label)
            if cell is None and label not in E.FIDELITY_VARIANTS and (
                    label not in E.FIDELITY_SETTING_BASELINES):
                continue
            cell = cell or {}
            row = {"setting": k, "method": m, "label": label,
                   "seeds": sorted({r["seed"] for t in cell.values() for r in t}),
                   "effects": {}, "verdicts": {}}
            for g in ("efficiency", "zero-shot"):
                eff, ids = effect(cell, plain.get(m, {}), g)
                row["effects"][g] = (eff, ids)
                row["verdicts"][g] = group_verdict(eff)
            rows.append(row)
    return rows


def chosen_ent_coef(results_dir) -> list[tuple[str, str, float, int]]:
    """The entropy search (E.ENT_COEF_SELECTION) per pair and training task, on the
    seeds both coefficients have: (the 0.01 cell, task, the coefficient kept, seeds)."""
    runs, base = load(results_dir), baseline_runs(results_dir)
    every: dict = {}
    for r in load_runs(results_dir, EXPERIMENT):
        every.setdefault(r["method"], {}).setdefault(r["task"], []).append(r)
    cells = {**base, **every, **runs}
    out = []
    for at001, at0 in E.ENT_COEF_PAIRS.items():
        a, b = cells.get(at001, {}), cells.get(at0, {})
        for task in sorted(set(a) & set(b)):
            # matched seeds: the seeds both coefficients were run with
            both = {r["seed"] for r in a[task]} & {r["seed"] for r in b[task]}
            x = [auc(r) for r in a[task] if r["seed"] in both]
            y = [auc(r) for r in b[task] if r["seed"] in both]
            if both:
                out.append((at001, task, E.better_ent_coef(x, y), len(both)))
    return out


def _zero_shot_verdicts(by_task: dict) -> list[tuple[str, dict]]:
    """(zero-shot cell, verdicts.value_verdict against the paper's KIAN) for each cell
    of PAPER_KIAN that ``by_task`` has runs of."""
    out = []
    for sid, task, ev in GROUPS["zero-shot"]:
        vals = [eval_score(r, ev) for r in by_task.get(task, [])]
        vals = [v for v in vals if v is not None and math.isfinite(v)]
        if vals:
            out.append((sid, V.value_verdict(vals, PAPER_KIAN[sid])))
    return out


def _against_paper(cells) -> list[str]:
    """The sentence on KIAN's setting cells ``(label, cell, value verdict)`` against the
    paper's KIAN."""
    count = {k: sum(v["verdict"] == k for _, _, v in cells)
             for k in ("reproduced", "inconclusive", "not reproduced")}
    lab, sid, v = min(cells, key=lambda c: abs(c[2]["mean"] - c[2]["paper"]))
    return [f"Against the paper: of the {len(cells)} zero-shot cells (setting x test) "
            f"that KIAN's App. B settings have at {MIN_SEEDS}+ seeds, "
            f"{count['reproduced']} reproduce the paper's KIAN (within "
            f"±{V.DELTA:g}), {count['inconclusive']} are inconclusive and "
            f"{count['not reproduced']} are not reproduced. The closest is `{lab}` "
            f"{sid}: {v['mean']:.2f} [{v['lo']:.2f}, {v['hi']:.2f}] against "
            f"{v['paper']:.2f}."]


def settings_reading(results_dir) -> list[str]:
    """Issue 29's question about App. B's settings, answered from the stored runs: does
    one bring a KIAN zero-shot cell to the paper's value (the value rule of
    ``kgrl_min.lab.verdicts``), and is a setting that helps KIAN a change for KIAN or
    for every method (the same setting's verdict on PPO and A2T)?"""
    runs = load(results_dir)
    rows = settings_rows(results_dir)
    labels = [f"{DEFAULT}_{k}" for k in E.APPENDIX_B_SETTINGS]
    cells = [(lab, sid, v) for lab in labels
             for sid, v in _zero_shot_verdicts(runs.get(lab, {}))
             if v["verdict"] != "not yet run"]
    out = (_against_paper(cells) if cells else
           [f"No App. B setting of KIAN has a zero-shot cell at {MIN_SEEDS} seeds yet."])
    gaps = {lab: paper_gap(score_means(runs.get(lab, {}))) for lab in [DEFAULT, *labels]}
    gaps = {k: g for k, g in gaps.items() if g is not None}
    if gaps.get(DEFAULT) is not None and len(gaps) > 1:
        best = min((k for k in gaps if k != DEFAULT), key=gaps.get)
        every = {m: paper_gap(score_means(t)) for m, t in runs.items()
                 if m.startswith("kian")}
        overall = min((g for g in every.values() if g is not None), default=None)
        where = ("the smallest of every KIAN row of the study"
                 if overall is not None and gaps[best] <= overall
                 else "the smallest of the settings")
        out.append(f"Mean distance to the paper's KIAN over all {len(PAPER_KIAN)} "
                   f"zero-shot cells: `{best}` {gaps[best]:.2f}, {where}, against "
                   f"{gaps[DEFAULT]:.2f} for the default KIAN ("
                   + ", ".join(f"`{k}` {g:.2f}" for k, g in gaps.items()
                               if k not in (best, DEFAULT)) + ").")
    by = {(r["setting"], r["method"]): r for r in rows}
    shared, own = [], []
    for k in E.APPENDIX_B_SETTINGS:
        kian = by.get((k, DEFAULT))
        if kian is None or hypothesis_verdict(list(kian["verdicts"].values())) != "helps":
            continue
        others = [(m, hypothesis_verdict(list(by[(k, m)]["verdicts"].values())))
                  for m in SETTING_METHODS[1:] if (k, m) in by]
        run = [(m, verdict) for m, verdict in others if verdict != "not yet run"]
        if not run:
            continue
        text = f"`{k}` ({', '.join(f'{m} {verdict}' for m, verdict in run)})"
        (shared if all(verdict == "helps" for _, verdict in run) else own).append(text)
    if shared:
        out.append("Settings that help KIAN help every baseline run with them too, each "
                   "against its own default runs (a change for every method, not one "
                   "that sets KIAN apart): " + "; ".join(shared) + ".")
    if own:
        out.append("Settings that help KIAN but not every baseline: "
                   + "; ".join(own) + ".")
    base, stored = baseline_runs(results_dir), _setting_cells(results_dir)
    out += _ranking_under_settings(runs, {**base, **stored})
    unlock = {lab: stored.get(lab, {}).get("Unlock", [])
              for lab in E.FIDELITY_UNLOCK_BASELINES}
    unlock = {"ppo": base.get("ppo", {}).get("Unlock", []), **unlock}
    missing = [lab for lab in E.FIDELITY_UNLOCK_BASELINES if not unlock[lab]]
    ran = {lab: [final_return(r) for r in rs] for lab, rs in unlock.items() if rs}
    if len(ran) > 1 and "ppo" in ran:
        rl = P.TABLE2[("DoorKey-8x8", "Unlock")]["RL"][0]
        out.append(f"PPO trained on Unlock itself (Table 2's RL row, {rl:g} on Unlock, "
                   "is a DoorKey-8x8 agent tested there: these runs ask the easier "
                   "question, whether PPO learns Unlock under each setting): seeds whose "
                   f"final return reaches {LEARNED:g}, by setting: "
                   + "; ".join(f"`{lab}` {sum(v >= LEARNED for v in vals)} of "
                               f"{len(vals)} (mean {np.mean(vals):.2f})"
                               for lab, vals in ran.items()) + ".")
    if missing:
        out.append(f"The RL row (PPO on Unlock) with these settings: {len(missing)} of "
                   f"{len(E.FIDELITY_UNLOCK_BASELINES)} PPO cells are not run yet.")
    return out


def _setting_cells(results_dir) -> dict:
    """The setting baselines' runs (ppo_view5, a2t_paper_text, ...): method -> task ->
    runs."""
    out: dict = {}
    for r in load_runs(results_dir, EXPERIMENT):
        if r["method"] in E.FIDELITY_SETTING_BASELINES:
            out.setdefault(r["method"], {}).setdefault(r["task"], []).append(r)
    return out


def _ranking_under_settings(runs: dict, others: dict) -> list[str]:
    """Fig. 3's ranking (KIAN learns faster than the baseline: P on the efficiency AUCs,
    matched seeds) under each App. B setting that both KIAN and a baseline were run
    with, beside the same comparison under the default settings on the same tasks and
    seeds: does a setting change the verdict?"""
    plain = {**others, **runs}
    parts = []
    for k in E.APPENDIX_B_SETTINGS:
        for b in SETTING_METHODS[1:]:
            mine, ref = runs.get(f"{DEFAULT}_{k}", {}), others.get(f"{b}_{k}", {})
            ids = shared_scores(mine, ref, "efficiency")
            e = V.poi_matched(run_scores(mine, "efficiency", ids),
                              run_scores(ref, "efficiency", ids)) if ids else None
            if e is None:
                continue
            seeds = set(e[3])
            d_mine, d_ref = (
                {s: v for s, v in run_scores(plain.get(m, {}), "efficiency", ids).items()
                 if s in seeds} for m in (DEFAULT, b))
            d = V.poi_matched(d_mine, d_ref)
            was = "not run" if d is None else f"{_eff(d[:3])} ({V.rank(d[:3])})"
            now = f"{_eff(e[:3])} ({V.rank(e[:3])})"
            changed = d is not None and V.rank(d[:3]) != V.rank(e[:3])
            parts.append(f"`{k}`, KIAN over {b.upper()}: {now} against {was} under the "
                         f"defaults ({', '.join(i.split()[0] for i in ids)}, seeds "
                         f"{seed_text(sorted(seeds))})"
                         + (": **the verdict changes**" if changed else ""))
    if not parts:
        return []
    changed = sum("verdict changes" in p for p in parts)
    return ["Fig. 3's ranking under a setting, KIAN and the baseline both run with it "
            "(P that a KIAN run learns faster, efficiency AUCs, matched seeds): "
            + "; ".join(parts) + ". "
            + (f"{changed} of {len(parts)} comparisons change their verdict."
               if changed else "No setting changes a verdict.")]


def settings_markdown(results_dir) -> str:
    rows = settings_rows(results_dir)
    if not any(r["seeds"] for r in rows):
        return "No App. B setting runs are stored yet."
    lines = ["| setting | method | seeds | P(setting > default): efficiency (tasks) | "
             "zero-shot | verdict |", "|---|---|---|---|---|---|"]
    for r in rows:
        cells = []
        for g in ("efficiency", "zero-shot"):
            eff, ids = r["effects"][g]
            cells.append(_eff(eff) + (_tasks(ids) if g == "efficiency" else
                                      _partial(ids)) if eff else "too few runs")
        verdict = hypothesis_verdict(list(r["verdicts"].values()))
        lines.append(f"| {r['setting']} | `{r['method']}` | "
                     f"{seed_text(r['seeds']) or '-'} | " + " | ".join(cells)
                     + f" | **{verdict}** |")
    chosen = chosen_ent_coef(results_dir)
    if chosen:
        lines += ["", E.ENT_COEF_SELECTION, "", "| cell at 0.01 | training task | "
                  "coefficient kept | seeds |", "|---|---|---|---|"]
        lines += [f"| `{m}` | {t} | {c:g} | {n} |" for m, t, c, n in chosen]
    return "\n".join(lines)


def _cell(t) -> str:
    if t is None:
        return ""
    m, lo, hi, n = t
    return f"{m:.2f}" if math.isnan(lo) else f"{m:.2f} [{lo:.2f}, {hi:.2f}]"


def _tasks(ids) -> str:
    short = [i.split("-")[0].replace(" AUC", "") for i in ids]
    return f" ({', '.join(short)})" if ids else ""


def _partial(ids) -> str:
    """The zero-shot cells used, when not all of them are stored yet."""
    every = [g[0] for g in GROUPS["zero-shot"]]
    if not ids or ids == every:
        return ""
    return " (only " + ", ".join(i.removeprefix("-> ") for i in ids) + ")"


def _eff(t) -> str:
    return "" if t is None else f"{t[0]:.2f} [{t[1]:.2f}, {t[2]:.2f}]"


def markdown(results_dir) -> str:
    """The hypothesis -> effect -> verdict table, then every score per method."""
    rows = study(results_dir)
    if not any(r["seeds"] for r in rows):
        return ("No fidelity runs are stored yet: `python -m kgrl_min.sweep run "
                "fidelity --out results`.")
    head = ("| hypothesis | method | seeds | "
            + " | ".join(f"P(> KIAN): {GROUP_TITLES[g]}" for g in GROUPS)
            + " | gap to paper | verdict |")
    lines = [head, "|---" * (len(GROUPS) + 5) + "|"]
    for r in rows:
        gap = "" if r["gap"] is None else f"{r['gap']:.2f}"
        lines.append(
            f"| {r['hypothesis'] or '(reference: ' + r['method'] + ')'} | "
            f"`{r['method']}` | {seed_text(r['seeds']) or '-'} | "
            f"{_eff(r['effects']['efficiency'])}{_tasks(r['scores']['efficiency'])} | "
            f"{_eff(r['effects']['zero-shot'])}{_partial(r['scores']['zero-shot'])} | "
            + "".join(f"{_eff(r['effects'][g])} | " for g in GROUPS
                      if g not in ("efficiency", "zero-shot"))
            + f"{gap} | **{r['verdict']}** |")
    ids = [g[0] for grp in GROUPS.values() for g in grp]
    lines += ["", "| method | " + " | ".join(ids) + " |",
              "|---" * (len(ids) + 1) + "|",
              "| paper KIAN | " + " | ".join(f"{PAPER_KIAN[i]:.2f}" if i in PAPER_KIAN
                                             else "" for i in ids) + " |"]
    for r in rows:
        lines.append(f"| `{r['method']}` | "
                     + " | ".join(_cell(r["means"].get(i)) for i in ids) + " |")
    return "\n".join(lines)


def protocol_rows(results_dir) -> list[dict]:
    """Per method and cell: the seeds that have every protocol's evaluation, and the
    mean [95% t-interval] of each protocol on exactly those seeds."""
    runs = load(results_dir)
    out = []
    for m in E._PROTOCOL_EVALS:
        for cell in PROTOCOL_CELLS:
            train = "Empty-Random-5x5" if cell.startswith("Empty") else "DoorKey-5x5"
            per = {name: {r["seed"]: eval_score(r, cell + suffix)
                          for r in runs.get(m, {}).get(train, [])
                          if cell + suffix in r["evals"]}
                   for name, suffix in PROTOCOLS.items()}
            seeds = sorted(set.intersection(*(set(v) for v in per.values())))
            out.append({"method": m, "train": train, "cell": cell, "seeds": seeds,
                        "protocols": {name: mean_ci([v[s] for s in seeds])
                                      for name, v in per.items()} if seeds else {}})
    return out


def protocol_table(results_dir) -> str:
    """The same agents under three evaluation protocols (hypothesis 5b), every column
    on the same seeds."""
    rows = protocol_rows(results_dir)
    if not any(r["seeds"] for r in rows):
        return "No protocol evaluations stored yet."
    lines = ["| method | cell | seeds | " + " | ".join(PROTOCOLS) + " |",
             "|---" * (len(PROTOCOLS) + 3) + "|"]
    for r in rows:
        vals = [_cell((*r["protocols"][p], len(r["seeds"]))) if r["seeds"] else ""
                for p in PROTOCOLS]
        lines.append(f"| `{r['method']}` | {r['train']} -> {r['cell']} | "
                     f"{seed_text(r['seeds']) or '-'} | " + " | ".join(vals) + " |")
    return "\n".join(lines)


# --- hypothesis 7: continuous KIAN on FetchPush ---------------------------------------
FETCH_EXPERIMENT = "fidelity_fetch"
#: the last this fraction of a run's rows: "where the weights ended up"
LAST = 0.25


def knowledge_weight(run) -> tuple[float, float] | None:
    """(mean weight on the knowledge, 1 - w_inner, over the first and the last quarter
    of the rows that log weights: SAC's random warm-up rows log none), or None."""
    m = run["metrics"]
    w = 1.0 - np.asarray(m.get("w_inner", []), float)
    w = w[np.isfinite(w)]
    if not len(w):
        return None
    n = max(1, int(len(w) * LAST))
    return float(w[:n].mean()), float(w[-n:].mean())


#: a method keeps the knowledge "alive" when, in every seed, the knowledge's late weight
#: is at least this far above the least its logits allow (:func:`knowledge_floor`)
ALIVE_MARGIN = 0.1


def knowledge_floor(run) -> float:
    """The least weight the K programs can get together. Dot-product logits are
    unbounded: 0. Cosine logits lie in [-1/c, 1/c], so with the inner policy's at +1/c
    and every program's at -1/c the knowledge still gets K e^{-1/c} / (e^{1/c} +
    K e^{-1/c}) (0.21 for Push's two programs at c = 1): a weight there has collapsed
    as far as the bound lets it."""
    cfg = run.get("config") or {}
    if (cfg.get("sac") or {}).get("weight_logits") != "cosine":
        return 0.0
    c = cfg.get("temperature") or 1.0
    k = len(cfg.get("knowledge") or [])
    lo, hi = math.exp(-1.0 / c), math.exp(1.0 / c)
    return k * lo / (hi + k * lo)


@dataclass(frozen=True)
class FetchWeights:
    """One method of ``fidelity_fetch``: where its weights went. ``early`` and ``late``
    are (mean, min, max) over seeds of :func:`knowledge_weight`'s two numbers, ``floor``
    the least weight its logits allow (:func:`knowledge_floor`); a method with no stored
    weights has ``seeds == ()`` and verdict "not yet run"."""
    method: str
    hypothesis: str
    seeds: tuple[int, ...] = ()
    early: tuple[float, float, float] | None = None
    late: tuple[float, float, float] | None = None
    success: float | None = None
    verdict: str = "not yet run"
    floor: float = 0.0


def continuous_rows(results_dir) -> list[FetchWeights]:
    """Per method of ``fidelity_fetch``: the knowledge's weight early and late, the
    training success rate at the end, and the verdict "alive" (late weight on the
    knowledge at least ``ALIVE_MARGIN`` above its floor in every seed) or "collapses"
    (to the floor a bounded logit allows, where it has one)."""
    rows = []
    for m in E.get(FETCH_EXPERIMENT).methods:
        runs = load_runs(results_dir, FETCH_EXPERIMENT, method=m)
        ws = [w for w in (knowledge_weight(r) for r in runs) if w is not None]
        succ = [float(np.nanmean(r["metrics"]["success_rate"][-3:])) for r in runs
                if "success_rate" in r["metrics"]]
        if not ws:
            rows.append(FetchWeights(m, E.FIDELITY_FETCH_HYPOTHESES[m]))
            continue
        early, late = np.array(ws).T
        floor = max(knowledge_floor(r) for r in runs)
        rows.append(FetchWeights(
            m, E.FIDELITY_FETCH_HYPOTHESES[m], tuple(r["seed"] for r in runs),
            *((float(v.mean()), float(v.min()), float(v.max())) for v in (early, late)),
            float(np.mean(succ)),
            "alive" if late.min() >= floor + ALIVE_MARGIN else "collapses", floor))
    return rows


def continuous_table(results_dir) -> str:
    """:func:`continuous_rows` as a Markdown table."""
    rows = continuous_rows(results_dir)
    if all(r.verdict == "not yet run" for r in rows):
        return ("No `fidelity_fetch` runs are stored yet: `python -m kgrl_min.sweep run "
                "fidelity_fetch --out results`.")
    lines = ["| hypothesis | method | seeds | knowledge weight, first quarter | "
             "last quarter | least it can be | success, last rows | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.early is None:
            lines.append(f"| {r.hypothesis} | `{r.method}` | - | | | | | "
                         "**not yet run** |")
            continue
        (em, elo, ehi), (lm, llo, lhi) = r.early, r.late
        verdict = r.verdict + (" to its floor" if r.floor > 0 and r.verdict ==
                               "collapses" else "")
        lines.append(
            f"| {r.hypothesis} | `{r.method}` | {seed_text(r.seeds)} | {em:.2f} "
            f"({elo:.2f}-{ehi:.2f}) | {lm:.2f} ({llo:.2f}-{lhi:.2f}) | {r.floor:.2f} | "
            f"{r.success:.2f} | **{verdict}** |")
    return "\n".join(lines)


def figure(results_dir, path: Path | None = None, ax=None):
    """P(variant > default KIAN) per hypothesis and group, with 95% intervals."""
    import matplotlib.pyplot as plt

    book_style()
    rows = [r for r in study(results_dir)
            if r["verdict"] not in ("reference", "not yet run")]
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(6.4, 0.45 * max(len(rows), 2) + 1.2),
                               layout="constrained")
    for j, (g, color) in enumerate(zip(GROUPS, ("C0", "C3", "C2"))):
        labelled = False  # one legend entry per group, on its first plotted row
        for i, r in enumerate(rows):
            e = r["effects"][g]
            if e is None:
                continue
            y = i + (j - (len(GROUPS) - 1) / 2) * 0.25
            ax.errorbar(e[0], y, xerr=[[e[0] - e[1]], [e[2] - e[0]]], fmt="o",
                        color=color, capsize=3, label=None if labelled else g)
            labelled = True
    ax.axvline(0.5, color="0.4", lw=1, ls="--")
    ax.set_yticks(range(len(rows)), [r["method"] for r in rows])
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("P(variant > default KIAN), 95% bootstrap interval")
    ax.invert_yaxis()
    # above the axes: inside, it would hide a row's interval
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=len(GROUPS),
              frameon=False)
    return finish(ax, own, path)


def section(root: Path, figdir: Path) -> list[str]:
    """The fidelity study for REPORT.md."""
    lines = ["## Fidelity study (why our KIAN trails the paper's)", "",
             "Each row changes one thing from the default KIAN (`kgrl_min.lab.fidelity`: "
             "scores, effect, verdict rules).", "", markdown(root), "",
             "### Evaluation protocol: the same agents, three protocols", "",
             "Each row: the seeds that have all three evaluations, every column on "
             "those seeds.", "", protocol_table(root), "",
             "### Continuous KIAN: do the knowledge weights stay alive? (FetchPush)", "",
             "Weight on the knowledge = 1 - w_inner, averaged over the first and the "
             "last quarter of the logged rows (range over seeds in brackets); "
             "'collapses': some seed ends below 0.1.", "",
             continuous_table(root), "",
             "### App. B's settings, on KIAN and on the baselines", "",
             "Each setting's runs against the same method's runs under the default "
             "settings (7x7 view, seven actions, entropy 0.01), by the same measure "
             "as above:", "", settings_markdown(root), "",
             *(line for p in settings_reading(root) for line in (p, "")),
             "### Do the options that help add up?", "", minimal_set_markdown(root), "",
             "### Against Fig. 3's baselines (fig3 runs, same tasks and seeds)", "",
             versus_baselines_markdown(root), "",
             "### Dynamic-Obstacles-16x16", "",
             "The same comparison on its AUC, for the options run there (seeds "
             f"{_obstacle_seeds(root)}):",
             "", versus_baselines_markdown(root, OBSTACLE_VARIANTS, "obstacles"), ""]
    rows = study(root)
    if any(r["effects"][g] for r in rows for g in GROUPS):
        fig = figure(root, figdir / "fidelity_effects.png")
        lines += [f"![fidelity effects]({fig.relative_to(root).as_posix()})", ""]
    return lines


def _obstacle_seeds(root) -> str:
    """The seeds of the stored Dynamic-Obstacles-16x16 runs of the obstacle variants."""
    task = GROUPS["obstacles"][0][1]
    runs = load(root)
    return seed_text(r["seed"] for m in OBSTACLE_VARIANTS
                        for r in runs.get(m, {}).get(task, [])) or "none"


# --- the README's copy of the table -------------------------------------------------
README_BEGIN = "<!-- fidelity table: written by `python -m kgrl_min.sweep report results` -->"
README_END = "<!-- end of fidelity table -->"


def readme_block(results_dir) -> str:
    """The README's fidelity section body: the table and where it comes from."""
    rows = study(results_dir)
    runs = [run for m in load(results_dir).values() for t in m.values() for run in t]
    src = curve_source(runs) if runs else "no stored runs"
    n = sum(r["verdict"] not in ("reference", "not yet run") for r in rows)
    return "\n".join([README_BEGIN, "", summary_text(cells(results_dir)), "",
                       markdown(results_dir), "",
                       f"{n} options compared; source: results/ ({src}).", "",
                       "Do the options that help add up?", "",
                       minimal_set_markdown(results_dir), "",
                       "Against Fig. 3's baselines (their fig3 runs, same tasks and "
                       "seeds, the default PPO without advantage normalisation; "
                       "`a2t_norm_adv`: A2T with it, the fair column for a variant "
                       "that has it):", "", versus_baselines_markdown(results_dir), "",
                       "The same on Dynamic-Obstacles-16x16 (seeds "
                       f"{_obstacle_seeds(results_dir)}):", "",
                       versus_baselines_markdown(results_dir, OBSTACLE_VARIANTS,
                                                 "obstacles"), "",
                       "App. B's settings, each read against its own method's default "
                       "runs (the table: REPORT.md):", "",
                       *(line for p in settings_reading(results_dir)
                         for line in (p, "")),
                       README_END])


def update_readme(readme: Path, results_dir) -> bool:
    """Replace the block between the markers in ``readme``; False if it has none."""
    text = readme.read_text()
    if README_BEGIN not in text or README_END not in text:
        return False
    head, rest = text.split(README_BEGIN, 1)
    tail = rest.split(README_END, 1)[1]
    new = head + readme_block(results_dir) + tail
    if new != text:
        readme.write_text(new)
    return True
