"""Each claim of the paper's experiments with its verdict from the stored runs: one dict
per claim (id, experiment, claim, paper, ours, verdict, command, source), "not yet run"
while too few seeds are stored.

* Tables 1-2: one value claim per cell (KIAN's number against the paper's,
  :func:`kgrl_min.lab.verdicts.value_verdict`) and one ranking claim per family;
* Fig. 3 / Fig. 5 / Fig. 4 and the incremental experiment: "KIAN learns faster", P(a
  KIAN run's AUC > another's) on matched seeds (:func:`kgrl_min.lab.verdicts.versus`);
* App. F: the irrelevant or random knowledge changes nothing (equivalence).

The rules are :mod:`kgrl_min.lab.verdicts`'; REPORT.md renders these rows
(:mod:`kgrl_min.lab.report`) and chapter 9 shows them.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import experiments as E
from . import paper as P
from . import tables as T
from . import verdicts as V
from .runs import by_method, load_runs
from .stats import (LEARNED, auc, curve_source, final_return, frames_to, learns,
                    mean_ci_text, never_text, seed_text)

#: a verdict needs this many seeds per method (kgrl_min.lab.verdicts)
MIN_SEEDS = V.SEED_MIN


def _cmd(exp: str, tasks=(), methods=(), seeds: str = "0-9") -> str:
    parts = [f"python -m kgrl_min.sweep run {exp} --out results"]
    if tasks:
        parts.append("--tasks " + " ".join(tasks))
    if methods:
        parts.append("--methods " + " ".join(methods))
    parts.append(f"--seeds {seeds}")
    return " ".join(parts) + " && python -m kgrl_min.sweep report results"


def _cell_rank(effects: dict) -> str:
    """One table cell of "KIAN best": better than every baseline, worse than one, or
    undecided (each P(KIAN > baseline) on matched seeds, kgrl_min.lab.verdicts.rank)."""
    ranks = [V.rank(e) for e in effects.values()]
    return "worse" if "worse" in ranks else "better" if all(
        r == "better" for r in ranks) else "undecided"


def _table_claims(root: Path, name: str, table: dict) -> list[dict]:
    """One value claim per cell (KIAN's number, kgrl_min.lab.verdicts.value_verdict; the
    protocol check where first-finished evaluations exist) and one ranking claim per
    family ("KIAN best in most cells", matched seeds)."""
    rows = T.cells(root, (name,))
    out, ranked = [], []
    for (train, test), paper in table.items():
        fam = P.family(train)
        cid = f"{name}/{train}->{test}"
        best_name, (best_v, _) = max(((k, v) for k, v in paper.items() if k != "KIAN"),
                                     key=lambda kv: kv[1][0])
        claim = (f"Trained on {train}, KIAN's zero-shot mean return on {test} is "
                 f"{paper['KIAN'][0]:.2f}; the best baseline ({best_name}) has "
                 f"{best_v:.2f}.")
        paper_txt = (f"KIAN {paper['KIAN'][0]:.2f}±{paper['KIAN'][1]:.2f}, {best_name} "
                     f"{best_v:.2f}; equivalence margin ±{V.DELTA}")
        ev = next(e for e in E.get(name).task(train).evals if e.name == test)
        mine = {c["method"]: c for c in rows
                if (c["train"], c["test"]) == (train, test)}
        k = mine["kian"]
        c = {"id": cid, "experiment": name, "claim": claim, "paper": paper_txt,
             "ours": None, "verdict": "not yet run", "command": _cmd(name, [train]),
             "source": None}
        if ev.blocked:
            c["ours"] = f"blocked: {ev.blocked}"
        elif k["value"]["mean"] is not None:
            ours = [f"KIAN {V.value_text(k['value'])}"]
            if k["first"] is not None:
                seeds = seed_text(k["protocol_seeds"])
                ours.append(f"seeds {seeds}, sampled "
                            f"{V.value_text(k['sampled_matched'])}"
                            f" {k['sampled_matched']['verdict']}, first-finished "
                            f"{V.value_text(k['first'])} {k['first']['verdict']}")
            for meth in P.BASELINES[fam]:
                vals = list(mine[meth]["scores"].values())
                if vals:
                    ours.append(f"{P.PAPER_NAME[meth]} {np.mean(vals):.2f} "
                                f"({len(vals)})")
            runs = [r for m in mine.values() for r in m["runs"]]
            c.update(ours="; ".join(ours), verdict=k["verdict"],
                     command=_cmd(name, [train],
                                  seeds=seed_text(r["seed"] for r in runs)),
                     source=curve_source(runs))
        if not ev.blocked:
            effects = {b: V.poi_matched(k["scores"], mine[b]["scores"])
                       for b in P.BASELINES[fam]}
            if all(e is not None for e in effects.values()):
                ranked.append((fam, cid, _cell_rank(effects), effects,
                               [r for m in mine.values() for r in m["runs"]]))
        out.append(c)
    for fam in ("minigrid", "fetch"):
        cells_ = [(tr, te) for tr, te in table if P.family(tr) == fam]
        best = sum(max(table[k], key=lambda r: table[k][r][0]) == "KIAN"
                   for k in cells_)
        mine = [x for x in ranked if x[0] == fam]
        c = {"id": f"{name}/{fam}/kian-best", "experiment": name,
             "claim": f"KIAN has the highest mean return in most {fam} cells of "
                      f"{'Table 1' if name == 'table1' else 'Table 2'}.",
             "paper": f"KIAN highest in {best} of {len(cells_)} cells",
             "ours": None, "verdict": "not yet run",
             "command": _cmd(name, sorted({tr for tr, _ in cells_})), "source": None}
        if mine:
            n = {r: sum(x[2] == r for x in mine) for r in ("better", "worse",
                                                           "undecided")}
            weakest = []
            for _, cid, _, eff, _ in mine:
                b, e = min(eff.items(), key=lambda kv: kv[1][0])
                weakest.append(f"{cid.split('/', 1)[1]}: P(KIAN > {P.PAPER_NAME[b]}) "
                               f"{e[0]:.2f} [{e[1]:.2f}, {e[2]:.2f}] ({len(e[3])})")
            runs = [r for x in mine for r in x[4]]
            c.update(ours=f"of {len(mine)} cells with {MIN_SEEDS}+ matched seeds (of "
                          f"{len(cells_)}): KIAN ahead of every baseline in "
                          f"{n['better']}, behind one in {n['worse']}, undecided in "
                          f"{n['undecided']}; lowest P per cell: " + "; ".join(weakest),
                     verdict=V.most([x[2] for x in mine]),
                     source=curve_source(runs))
        out.append(c)
    return out


def _versus_claim(root, exp, task, kian_method, others, cid, claim, paper,
                  others_task=None) -> dict:
    """KIAN's runs on ``task`` against ``others`` (on ``others_task``, default the same
    task: Fig. 4 compares a setup's KIAN with the baselines' from-scratch M2 runs): P(a
    KIAN run's AUC > the other's) on matched seeds, ``kgrl_min.lab.verdicts.versus``."""
    tasks = [task] if others_task is None else [task, others_task]
    c = {"id": cid, "experiment": exp, "claim": claim, "paper": paper, "ours": None,
         "verdict": "not yet run", "command": _cmd(exp, tasks), "source": None}
    runs = [r for t in tasks for r in load_runs(root, exp, task=t)]
    by_m = by_method(runs)
    if len(by_m.get(kian_method, [])) < MIN_SEEDS:
        return c
    k_auc = {r["seed"]: auc(r) for r in by_m[kian_method]}
    effects, parts = {}, [f"AUC {kian_method} {np.mean(list(k_auc.values())):.2f}"]
    used_seeds: dict = {}
    for m in others:
        effects[m] = V.poi_matched(k_auc, {r["seed"]: auc(r)
                                           for r in by_m.get(m, [])})
        if effects[m] is None:
            parts.append(f"{m}: fewer than {MIN_SEEDS} matched seeds")
            continue
        p_, lo, hi, seeds = effects[m]
        used_seeds[m] = seeds
        parts.append(f"P({kian_method} > {m}) {p_:.2f} [{lo:.2f}, {hi:.2f}] "
                     f"(seeds {seed_text(seeds)})")
    if not used_seeds:
        return c
    pool = set().union(*map(set, used_seeds.values()))
    mine = [r for r in by_m[kian_method] if r["seed"] in pool]
    med = np.median([frames_to(r, 0.9) for r in mine])
    parts.append(f"{kian_method} frames to 0.9 (median) {never_text(float(med))}")
    used = mine + [r for m, seeds in used_seeds.items() for r in by_m[m]
                   if r["seed"] in seeds]
    learners = [m for m in (kian_method, *used_seeds)
                if learns([r for r in used if r["method"] == m])]
    verdict = V.versus(effects, kian_method in learners, bool(learners))
    if not learners:
        parts.append(f"no method reaches {LEARNED} in half its seeds: a tie of "
                     "failures, not evidence either way")
    elif kian_method not in learners:
        parts.append(f"{kian_method} does not reach {LEARNED} in half its seeds; "
                     f"{', '.join(learners)} does")
    c.update(ours="; ".join(parts), verdict=verdict,
             command=_cmd(exp, tasks, seeds=seed_text(r["seed"] for r in used)),
             source=curve_source(used))
    return c


def claims(results_dir) -> list[dict]:
    """One dict per claim of the paper's experiments (keys: id, experiment, claim,
    paper, ours, verdict, command, source); all "not yet run" when nothing is stored."""
    root = Path(results_dir)
    out = (_table_claims(root, "table1", P.TABLE1)
           + _table_claims(root, "table2", P.TABLE2))
    fig3 = E.get("fig3")
    bc_parts, bc_ok, bc_runs = [], [], []
    for t in fig3.tasks:
        fam = P.family(t.label)
        out.append(_versus_claim(
            root, "fig3", t.label, "kian", P.BASELINES[fam], f"fig3/{t.label}",
            f"On {t.label}, KIAN learns faster (larger area under its learning curve) "
            f"than {', '.join(P.BASELINES[fam])}.",
            "KIAN more sample-efficient than every baseline (Fig. 3, 10 seeds; the "
            "curves' values are not in the source)"))
        by_m = by_method(load_runs(root, "fig3", task=t.label))
        if by_m.get("bc"):
            finals = [final_return(r) for r in by_m["bc"]]
            bc_parts.append(f"{t.label} {mean_ci_text(finals)}")
            bc_ok.append(V.below(finals, 0.9))
            bc_runs += by_m["bc"]
    c = {"id": "fig3/bc", "experiment": "fig3", "claim": P.FIGURE_CLAIMS["fig3/bc"] +
         " (BC's final return below 0.9 on every task: the 95% t-interval under 0.9)",
         "paper": "BC fails on every task (Fig. 3)", "ours": None,
         "verdict": "not yet run", "command": _cmd("fig3", methods=["bc"]),
         "source": None}
    if bc_parts and "too few seeds" not in bc_ok:
        c.update(ours="BC final return: " + ", ".join(bc_parts),
                 verdict=("reproduced" if all(v == "below" for v in bc_ok)
                          else "not reproduced" if "above" in bc_ok
                          else "inconclusive"),
                 command=_cmd("fig3", methods=["bc"],
                              seeds=seed_text(r["seed"] for r in bc_runs)),
                 source=curve_source(bc_runs))
    out.append(c)
    for t in E.get("fig5").tasks:
        out.append(_versus_claim(
            root, "fig5", t.label, "kian", ("kian_naive",), f"fig5/{t.label}",
            f"On {t.label}, KIAN with the modified fusion learns faster than with the "
            "naive one (kian_naive).", P.FIGURE_CLAIMS["fig5"]))
    fig4 = E.get("fig4")
    for s in E.FIG4_SETUPS:
        t = fig4.task(f"{s.name}-{s.m1}-to-{s.m2}")
        claim = (f"{s.m1} -> {s.m2}: KIAN reusing its M1 keys needs fewer samples on "
                 "M2 than RL, KoGuN and A2T.")
        if t.blocked:
            out.append({"id": f"fig4/{s.name}", "experiment": "fig4", "claim": claim,
                        "paper": P.FIGURE_CLAIMS["fig4"],
                        "ours": f"blocked: {t.blocked}",
                        "verdict": "not yet run", "command": _cmd("fig4", [t.label]),
                        "source": None})
            continue
        out.append(_versus_claim(root, "fig4", t.label, "kian", ("ppo", "kogun", "a2t"),
                                 f"fig4/{s.name}", claim, P.FIGURE_CLAIMS["fig4"],
                                 others_task=s.m2))
    out.append(_appf_claim(root))
    out.append(_appf_claim(root, "random"))
    out += incremental_claims(root)
    return out


def _appf_claim(root: Path, kind: str = "") -> dict:
    """App. F with the other tasks' programs (``kind=""``) or random rules ("random"):
    on final return and on sample efficiency (AUC), each set's runs minus the 2-program
    runs of the same seed, ``kgrl_min.lab.verdicts.equivalence`` (inside +- DELTA);
    frames to 0.9 reported beside them."""
    what = "random rules" if kind else "irrelevant programs"
    labels = ("Unlock", f"Unlock-2+2{kind}", f"Unlock-2+4{kind}")
    c = {"id": f"appF/Unlock{'-' + kind if kind else ''}", "experiment": "appF",
         "claim": f"With 2+2 and 2+4 {what}, KIAN on Unlock ends as high and learns as "
                  "fast as with the 2 relevant ones (final return and AUC, per matched "
                  f"seed, within ±{V.DELTA}).",
         "paper": P.FIGURE_CLAIMS["appF"], "ours": None, "verdict": "not yet run",
         "command": _cmd("appF", list(labels), methods=["kian"]), "source": None}
    runs = {label: {r["seed"]: r for r in load_runs(root, "appF", task=label,
                                                    method="kian")}
            for label in labels}
    base, parts, used, found = runs["Unlock"], [], [], []
    for label in labels[1:]:
        seeds = V.matched(base, runs[label])
        if len(seeds) < MIN_SEEDS:
            return c
        used += [base[s] for s in seeds] + [runs[label][s] for s in seeds]
        for score, f in (("final return", final_return), ("AUC", auc)):
            eq = V.equivalence([f(runs[label][s]) - f(base[s]) for s in seeds])
            found.append(eq["verdict"])
            parts.append(f"{label} - Unlock {score}: {V.value_text(eq)} "
                         f"{eq['verdict']}")
        to9 = [float(np.median([frames_to(r[s], 0.9) for s in seeds]))
               for r in (base, runs[label])]
        parts.append(f"frames to 0.9 (median) {never_text(to9[0])} -> "
                     f"{never_text(to9[1])}")
    verdict = ("not reproduced" if "differs" in found else "reproduced"
               if all(v == "same" for v in found) else "inconclusive")
    used = list({r["dir"]: r for r in used}.values())
    c.update(ours="; ".join(parts), verdict=verdict,
             command=_cmd("appF", list(labels), methods=["kian"],
                          seeds=seed_text(r["seed"] for r in used)),
             source=curve_source(used))
    return c


def incremental_claims(root) -> list[dict]:
    """Per schedule condition: KIAN (one key added or dropped) against A2T and KoGuN
    (their set-dependent networks rebuilt), Fig. 3's rule over the stored seeds."""
    out = []
    for label, schedule in E.INCREMENTAL_SCHEDULES.items():
        out.append(_versus_claim(
            root, "incremental", label, "kian", ("a2t", "kogun"),
            f"incremental/{label}",
            f"DoorKey-8x8 with the schedule {schedule}: KIAN, which adds or drops one "
            "key, learns faster than A2T and KoGuN, which rebuild their set-dependent "
            "networks at the change.", P.FIGURE_CLAIMS["incremental"]))
    return out
