"""Read stored sweep runs, compute statistics, compare with the paper, write REPORT.md.

* :func:`load_runs` reads the runs of one experiment from ``results/`` (layout: see
  :mod:`kgrl_min.experiments`).
* :func:`claims` gives one verdict per claim of Sec. 5 and App. F (one of
  ``kgrl_min.verdicts.VERDICTS``; "not yet run": no stored runs, too few seeds, or a
  cell our CLI cannot run yet).
* :func:`write_report` writes ``REPORT.md`` and its figures (``python -m kgrl_min.sweep
  report DIR``): its rules, Tables 1-2 in the paper's shape (``kgrl_min.tables``),
  the claims, the verdicts these rules changed (:func:`verdict_changes`), learning
  curves with 95% bands, rliable's IQM with stratified-bootstrap intervals, performance
  profiles, probability of improvement, frames to thresholds.

Verdict rules: :mod:`kgrl_min.verdicts` (the one rule module; REPORT.md states them
with their numbers).
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from . import experiments as E
from . import verdicts as V

#: metrics.csv columns that measure time, not learning (they differ between reruns)
TIMING_COLUMNS = ("fps",)
#: a running mean over fewer finished episodes than this is not counted (16 envs)
MIN_EPISODES = 16
THRESHOLDS = (0.5, 0.8, 0.9)
#: a method "learns" a task when its running return reaches this in half its seeds
LEARNED = 0.5
#: every verdict a claim can get
VERDICTS = V.VERDICTS
FINAL_UPDATES = 5
#: a verdict needs this many seeds per method (kgrl_min.verdicts)
MIN_SEEDS = V.SEED_MIN
BASELINES = {"minigrid": ("ppo", "ppo_bc", "kogun", "a2t"),
             "fetch": ("sac", "sac_bc", "kogun", "a2t")}
#: one colour per method in every figure
COLORS = {"kian": "C0", "ppo": "C1", "sac": "C1", "ppo_bc": "C2", "sac_bc": "C2",
          "kogun": "C3", "a2t": "C4", "bc": "C7", "kian_naive": "C5",
          # App. F: KIAN with each knowledge set
          **{f"kian, G = {g}{k}": c
             for g, c in (("2", "C0"), ("2+2", "C9"), ("2+4", "C6"))
             for k in ("", "random")}}
PAPER_NAME = {"ppo": "RL", "sac": "RL", "ppo_bc": "RL+BC", "sac_bc": "RL+BC",
              "kogun": "KoGuN", "a2t": "A2T", "kian": "KIAN"}


# --- reading runs -------------------------------------------------------------------
#: metrics.csv columns of text: a knowledge schedule's set in use and its changes
TEXT_COLUMNS = ("knowledge", "knowledge_change")


def read_metrics(path: Path) -> dict[str, np.ndarray]:
    """metrics.csv -> column -> float array (empty cells are nan); the text columns
    (``TEXT_COLUMNS``) as arrays of strings."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}
    cols = {}
    for k in rows[0]:
        vals = [r[k] for r in rows]
        if k in TEXT_COLUMNS:
            cols[k] = np.array([v or "" for v in vals], dtype=object)
            continue
        cols[k] = np.array([float(v) if v not in ("", None) else math.nan
                            for v in vals])
    return cols


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def run_state(run_dir: Path) -> str:
    """done / running / failed / interrupted / missing (the runner's status.json)."""
    st = _read_json(run_dir / "status.json")
    if st is None:
        return "missing"
    return st.get("state", "missing")


def training_done(run_dir: Path) -> bool:
    cfg = _read_json(run_dir / "config.json")
    return (bool(cfg) and not cfg.get("interrupted", False)
            and (run_dir / "metrics.csv").exists())


def load_run(run_dir: Path, task: str, method: str) -> dict:
    seed = E.seed_of(run_dir)
    evals = {}
    for p in sorted(run_dir.glob("eval_*.json")):
        data = _read_json(p)
        if data is not None:
            evals[p.stem[len("eval_"):]] = data
    return {"task": task, "method": method, "seed": seed, "dir": str(run_dir),
            "config": _read_json(run_dir / "config.json") or {},
            "metrics": read_metrics(run_dir / "metrics.csv"), "evals": evals,
            "provenance": _read_json(run_dir / "provenance.json") or {}}


def _pairs(experiment: str, task, method):
    """(home folder, task, method) triples of a known experiment, else None."""
    if experiment in E.EXPERIMENTS:
        exp = E.get(experiment)
        seen = []
        for t in exp.tasks:
            for m in t.methods or exp.methods:
                home = exp.name if m in exp.variants else t.home or exp.home or exp.name
                item = (home, t.label, m)
                if item not in seen:
                    seen.append(item)
        return [p for p in seen if (task is None or p[1] == task)
                and (method is None or p[2] == method)]
    return None


def load_runs(results_dir, experiment: str, task: str | None = None,
              method: str | None = None) -> list[dict]:
    """The finished training runs of ``experiment`` stored under ``results_dir``.

    Each: "task", "method", "seed", "config", "metrics" (column -> array), "evals"
    (name -> the evaluation's JSON), "provenance", "dir". Every seed on disk counts, not
    only the experiment's default seeds; unfinished runs are left out."""
    root = Path(results_dir)
    pairs = _pairs(experiment, task, method)
    if pairs is None:  # a folder written by an experiment this module does not know
        pairs = [(experiment, d.parent.name, d.name)
                 for d in sorted(root.glob(f"{experiment}/*/*")) if d.is_dir()]
        pairs = [p for p in pairs if (task is None or p[1] == task)
                 and (method is None or p[2] == method)]
    # a known experiment's cell per folder, so that a stored run of some other training
    # (the grid changed under it: kgrl_min.experiments.mismatch) is left out
    protos = ({c.key[:3]: c for c in E.cells(E.get(experiment))}
              if experiment in E.EXPERIMENTS else {})
    runs = []
    for home, t, m in pairs:
        seeds = sorted((d for d in (root / home / t / m).glob("seed_*")
                        if E.seed_of(d) is not None), key=E.seed_of)
        proto = protos.get((home, t, m))
        loaded = [load_run(d, t, m) for d in seeds if training_done(d)]
        runs += [r for r in loaded
                 if not (proto and E.mismatch(proto, r["provenance"].get("cell")))]
    return runs


def _seed_text(seeds) -> str:
    seeds = sorted(set(seeds))
    parts, i = [], 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(str(seeds[i]) if i == j else f"{seeds[i]}-{seeds[j]}")
        i = j + 1
    return ",".join(parts)


def curve_source(runs: list[dict]) -> str:
    """One caption fragment: experiment, methods, seeds, frames, commit and date."""
    if not runs:
        return "no stored runs"
    exps = sorted({r["provenance"].get("experiment", "?") for r in runs})
    methods = sorted({r["method"] for r in runs})
    seeds = _seed_text(r["seed"] for r in runs)
    frames = sorted({int(r["config"].get("frames", 0)) for r in runs})
    commits = sorted({(r["provenance"].get("commit") or "?")[:7] for r in runs})
    dates = sorted({(r["provenance"].get("finished") or "?")[:10] for r in runs})
    n = len({r["seed"] for r in runs})
    date = dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"
    return (f"{'/'.join(exps)} runs: {', '.join(methods)}; seeds {seeds} ({n}); "
            f"{', '.join(f'{f:,}' for f in frames)} frames; "
            f"commit {', '.join(commits)}; {date}")


# --- per-run scores -----------------------------------------------------------------
def curve(run) -> tuple[np.ndarray, np.ndarray]:
    """(frames, running mean return) with updates before MIN_EPISODES episodes at 0."""
    m = run["metrics"]
    y = np.nan_to_num(m["return_mean"].copy(), nan=0.0)
    if "episodes" in m:
        y[m["episodes"] < MIN_EPISODES] = 0.0
    return m["frames"], y


def auc(run) -> float:
    """Mean running-mean return over training: the area under the curve / budget."""
    return float(curve(run)[1].mean())


def final_return(run) -> float:
    return float(curve(run)[1][-FINAL_UPDATES:].mean())


def frames_to(run, threshold: float) -> float:
    """First frames at which the running mean return reaches ``threshold`` (inf:
    never)."""
    x, y = curve(run)
    hit = np.flatnonzero(y >= threshold)
    return float(x[hit[0]]) if len(hit) else math.inf


def learns(runs) -> bool:
    """True when at least half of ``runs`` reach a running return of ``LEARNED``."""
    hits = sum(math.isfinite(frames_to(r, LEARNED)) for r in runs)
    return bool(runs) and 2 * hits >= len(runs)


def eval_score(run, name: str) -> float | None:
    ev = run["evals"].get(name)
    return None if ev is None else float(ev["return_mean"])


# --- statistics ---------------------------------------------------------------------
mean_ci = V.mean_ci


def prob_improvement(x, y) -> float:
    """P(X > Y) + P(X = Y) / 2 for one run of each: rliable's probability of improvement
    on a single task (the Mann-Whitney U statistic over all pairs)."""
    x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[None, :]
    return float(((x > y) + 0.5 * (x == y)).mean())


# --- claims -------------------------------------------------------------------------
def _cmd(exp: str, tasks=(), methods=(), seeds: str = "0-9") -> str:
    parts = [f"python -m kgrl_min.sweep run {exp} --out results"]
    if tasks:
        parts.append("--tasks " + " ".join(tasks))
    if methods:
        parts.append("--methods " + " ".join(methods))
    parts.append(f"--seeds {seeds}")
    return " ".join(parts) + " && python -m kgrl_min.sweep report results"


def _fmt_ci(values) -> str:
    m, lo, hi = mean_ci(values)
    if math.isnan(lo):
        return f"{m:.2f} (1 seed)"
    return f"{m:.2f} [{lo:.2f}, {hi:.2f}] ({len(values)} seeds)"


def _family(task: str) -> str:
    return "fetch" if task in E.FETCH_FRAMES else "minigrid"


def _cell_rank(effects: dict) -> str:
    """One table cell of "KIAN best": better than every baseline, worse than one, or
    undecided (each P(KIAN > baseline) on matched seeds, kgrl_min.verdicts.rank)."""
    ranks = [V.rank(e) for e in effects.values()]
    return "worse" if "worse" in ranks else "better" if all(
        r == "better" for r in ranks) else "undecided"


def _table_claims(root: Path, name: str, table: dict) -> list[dict]:
    """One value claim per cell (KIAN's number, kgrl_min.verdicts.value_verdict; the
    protocol check where first-finished evaluations exist) and one ranking claim per
    family ("KIAN best in most cells", matched seeds)."""
    from .tables import cells

    rows = cells(root, (name,))
    out, ranked = [], []
    for (train, test), paper in table.items():
        fam = _family(train)
        cid = f"{name}/{train}->{test}"
        best_name, (best_v, _) = max(((k, v) for k, v in paper.items() if k != "KIAN"),
                                     key=lambda kv: kv[1][0])
        claim = (f"Trained on {train}, KIAN's zero-shot mean return on {test} is "
                 f"{paper['KIAN'][0]:.2f}; the best baseline ({best_name}) has "
                 f"{best_v:.2f}.")
        paper_txt = (f"KIAN {paper['KIAN'][0]:.2f}±{paper['KIAN'][1]:.2f}, {best_name} "
                     f"{best_v:.2f}; equivalence margin ±{V.DELTA}")
        ev = next(e for e in E.get(name).task(train).evals if e.name == test)
        mine = {c["method"]: c for c in rows if (c["train"], c["test"]) == (train, test)}
        k = mine["kian"]
        c = {"id": cid, "experiment": name, "claim": claim, "paper": paper_txt,
             "ours": None, "verdict": "not yet run", "command": _cmd(name, [train]),
             "source": None}
        if ev.blocked:
            c["ours"] = f"blocked: {ev.blocked}"
        elif k["value"]["mean"] is not None:
            ours = [f"KIAN {V.value_text(k['value'])}"]
            if k["first"] is not None:
                seeds = _seed_text(k["protocol_seeds"])
                ours.append(f"seeds {seeds}, sampled {V.value_text(k['sampled_matched'])}"
                            f" {k['sampled_matched']['verdict']}, first-finished "
                            f"{V.value_text(k['first'])} {k['first']['verdict']}")
            for meth in BASELINES[fam]:
                vals = list(mine[meth]["scores"].values())
                if vals:
                    ours.append(f"{PAPER_NAME[meth]} {np.mean(vals):.2f} ({len(vals)})")
            runs = [r for m in mine.values() for r in m["runs"]]
            c.update(ours="; ".join(ours), verdict=k["verdict"],
                     command=_cmd(name, [train],
                                  seeds=_seed_text(r["seed"] for r in runs)),
                     source=curve_source(runs))
        if not ev.blocked:
            effects = {b: V.poi_matched(k["scores"], mine[b]["scores"])
                       for b in BASELINES[fam]}
            if all(e is not None for e in effects.values()):
                ranked.append((fam, cid, _cell_rank(effects), effects,
                               [r for m in mine.values() for r in m["runs"]]))
        out.append(c)
    for fam in ("minigrid", "fetch"):
        cells_ = [(tr, te) for tr, te in table if _family(tr) == fam]
        best = sum(max(table[k], key=lambda r: table[k][r][0]) == "KIAN" for k in cells_)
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
                weakest.append(f"{cid.split('/', 1)[1]}: P(KIAN > {PAPER_NAME[b]}) "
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


def _group(runs) -> dict[str, list]:
    by_m: dict[str, list] = {}
    for r in runs:
        by_m.setdefault(r["method"], []).append(r)
    return by_m


def _versus_claim(root, exp, task, kian_method, others, cid, claim, paper,
                  others_task=None) -> dict:
    """KIAN's runs on ``task`` against ``others`` (on ``others_task``, default the same
    task: Fig. 4 compares a setup's KIAN with the baselines' from-scratch M2 runs): P(a
    KIAN run's AUC > the other's) on matched seeds, ``kgrl_min.verdicts.versus``."""
    tasks = [task] if others_task is None else [task, others_task]
    c = {"id": cid, "experiment": exp, "claim": claim, "paper": paper, "ours": None,
         "verdict": "not yet run", "command": _cmd(exp, tasks), "source": None}
    runs = [r for t in tasks for r in load_runs(root, exp, task=t)]
    by_m = _group(runs)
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
                     f"(seeds {_seed_text(seeds)})")
    if not used_seeds:
        return c
    pool = set().union(*map(set, used_seeds.values()))
    mine = [r for r in by_m[kian_method] if r["seed"] in pool]
    med = np.median([frames_to(r, 0.9) for r in mine])
    parts.append(f"{kian_method} frames to 0.9 (median) {_fmt_never(float(med))}")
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
             command=_cmd(exp, tasks, seeds=_seed_text(r["seed"] for r in used)),
             source=curve_source(used))
    return c


def claims(results_dir) -> list[dict]:
    """One dict per claim of the paper's experiments (keys: id, experiment, claim,
    paper, ours, verdict, command, source); all "not yet run" when nothing is stored."""
    root = Path(results_dir)
    out = (_table_claims(root, "table1", E.TABLE1)
           + _table_claims(root, "table2", E.TABLE2))
    fig3 = E.get("fig3")
    bc_parts, bc_ok, bc_runs = [], [], []
    for t in fig3.tasks:
        fam = _family(t.label)
        out.append(_versus_claim(
            root, "fig3", t.label, "kian", BASELINES[fam], f"fig3/{t.label}",
            f"On {t.label}, KIAN learns faster (larger area under its learning curve) "
            f"than {', '.join(BASELINES[fam])}.",
            "KIAN more sample-efficient than every baseline (Fig. 3, 10 seeds; the "
            "curves' values are not in the source)"))
        by_m = _group(load_runs(root, "fig3", task=t.label))
        if by_m.get("bc"):
            finals = [final_return(r) for r in by_m["bc"]]
            bc_parts.append(f"{t.label} {_fmt_ci(finals)}")
            bc_ok.append(V.below(finals, 0.9))
            bc_runs += by_m["bc"]
    c = {"id": "fig3/bc", "experiment": "fig3", "claim": E.FIGURE_CLAIMS["fig3/bc"] +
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
                              seeds=_seed_text(r["seed"] for r in bc_runs)),
                 source=curve_source(bc_runs))
    out.append(c)
    for t in E.get("fig5").tasks:
        out.append(_versus_claim(
            root, "fig5", t.label, "kian", ("kian_naive",), f"fig5/{t.label}",
            f"On {t.label}, KIAN with the modified fusion learns faster than with the "
            "naive one (kian_naive).", E.FIGURE_CLAIMS["fig5"]))
    fig4 = E.get("fig4")
    for s in E.FIG4_SETUPS:
        t = fig4.task(f"{s.name}-{s.m1}-to-{s.m2}")
        claim = (f"{s.m1} -> {s.m2}: KIAN reusing its M1 keys needs fewer samples on "
                 "M2 than RL, KoGuN and A2T.")
        if t.blocked:
            out.append({"id": f"fig4/{s.name}", "experiment": "fig4", "claim": claim,
                        "paper": E.FIGURE_CLAIMS["fig4"], "ours": f"blocked: {t.blocked}",
                        "verdict": "not yet run", "command": _cmd("fig4", [t.label]),
                        "source": None})
            continue
        out.append(_versus_claim(root, "fig4", t.label, "kian", ("ppo", "kogun", "a2t"),
                                 f"fig4/{s.name}", claim, E.FIGURE_CLAIMS["fig4"],
                                 others_task=s.m2))
    out.append(_appf_claim(root))
    out.append(_appf_claim(root, "random"))
    from .incremental import claims as incremental_claims

    out += incremental_claims(root)
    return out


def _appf_claim(root: Path, kind: str = "") -> dict:
    """App. F with the other tasks' programs (``kind=""``) or random rules ("random"):
    on final return and on sample efficiency (AUC), each set's runs minus the 2-program
    runs of the same seed, ``kgrl_min.verdicts.equivalence`` (inside +- DELTA); frames
    to 0.9 reported beside them."""
    what = "random rules" if kind else "irrelevant programs"
    labels = ("Unlock", f"Unlock-2+2{kind}", f"Unlock-2+4{kind}")
    c = {"id": f"appF/Unlock{'-' + kind if kind else ''}", "experiment": "appF",
         "claim": f"With 2+2 and 2+4 {what}, KIAN on Unlock ends as high and learns as "
                  "fast as with the 2 relevant ones (final return and AUC, per matched "
                  f"seed, within ±{V.DELTA}).",
         "paper": E.FIGURE_CLAIMS["appF"], "ours": None, "verdict": "not yet run",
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
            parts.append(f"{label} - Unlock {score}: {V.value_text(eq)} {eq['verdict']}")
        to9 = [float(np.median([frames_to(r[s], 0.9) for s in seeds]))
               for r in (base, runs[label])]
        parts.append(f"frames to 0.9 (median) {_fmt_never(to9[0])} -> "
                     f"{_fmt_never(to9[1])}")
    verdict = ("not reproduced" if "differs" in found else "reproduced"
               if all(v == "same" for v in found) else "inconclusive")
    used = list({r["dir"]: r for r in used}.values())
    c.update(ours="; ".join(parts), verdict=verdict,
             command=_cmd("appF", list(labels), methods=["kian"],
                          seeds=_seed_text(r["seed"] for r in used)),
             source=curve_source(used))
    return c


# --- rliable aggregates ---------------------------------------------------------------
BOOTSTRAP_REPS = V.BOOTSTRAP_REPS


def score_matrix(runs_by_method: dict, score) -> dict:
    """method -> (runs, tasks) array for rliable; ``score(run, task)`` per cell.

    ``runs_by_method[m][task]`` lists runs; only the tasks every method has, and the
    seeds every method has in all of them, are kept (rliable needs full matrices;
    matched seeds, ``kgrl_min.verdicts``)."""
    out = {}
    if not runs_by_method:
        return out
    tasks = sorted(set.intersection(*(set(d) for d in runs_by_method.values())))
    # matched seeds (kgrl_min.verdicts): those every method has in every task
    matched_seeds = set.intersection(*({r["seed"] for r in d[t]}
                                       for d in runs_by_method.values() for t in tasks)
                                     ) if tasks else set()
    for m, by_task in runs_by_method.items():
        if not tasks:
            break
        common = matched_seeds
        if len(common) < 2:
            continue
        cols = []
        for t in tasks:
            vals = {r["seed"]: score(r, t) for r in by_task[t]}
            cols.append([vals[s] for s in sorted(common)])
        out[m] = np.array(cols, dtype=float).T
    return out


_poi, poi_interval = V._poi, V.poi_interval


def rliable_summary(scores: dict, kian: str = "kian", seed: int = 0) -> dict:
    """IQM and mean with stratified-bootstrap 95% CIs per method, and the probability of
    improvement of ``kian`` over every other method (rliable)."""
    from rliable import library as rly
    from rliable import metrics

    np.random.seed(seed)  # rliable's bootstrap draws from numpy's global generator
    agg = {"IQM": metrics.aggregate_iqm, "mean": metrics.aggregate_mean}
    out = {"methods": {}, "poi": {}}
    point, ci = rly.get_interval_estimates(
        scores, lambda x: np.array([f(x) for f in agg.values()]), reps=BOOTSTRAP_REPS)
    for m in scores:
        out["methods"][m] = {k: (float(point[m][i]), float(ci[m][0, i]),
                                 float(ci[m][1, i])) for i, k in enumerate(agg)}
    if kian in scores:
        for m in scores:
            if m != kian:  # the same statistic as rliable's, vectorised (poi_interval)
                out["poi"][m] = poi_interval(scores[kian], scores[m], seed)
    return out


def performance_profile(scores: dict, path: Path, title: str,
                        xlabel: str = "zero-shot return tau") -> Path:
    """rliable's score distribution: fraction of runs above each return threshold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import library as rly

    from .plotting import book_style

    book_style()
    taus = np.linspace(0, 1, 51)
    prof, cis = rly.create_performance_profile(scores, taus, reps=BOOTSTRAP_REPS)
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    for m in scores:
        ax.plot(taus, prof[m], label=m, color=COLORS.get(m))
        ax.fill_between(taus, cis[m][0], cis[m][1], alpha=0.2, color=COLORS.get(m))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of runs > tau")
    ax.set_title(title)
    ax.legend()
    fig.savefig(path)
    plt.close(fig)
    return path


# --- learning curves ------------------------------------------------------------------
def mean_curve(runs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """frames, mean and 95% t-interval over runs (on the shortest run's frames)."""
    from scipy import stats

    n = min(len(r["metrics"]["frames"]) for r in runs)
    x = runs[0]["metrics"]["frames"][:n]
    ys = np.stack([curve(r)[1][:n] for r in runs])
    m = ys.mean(0)
    if len(runs) < 2:
        return x, m, m, m
    half = stats.t.ppf(0.975, len(runs) - 1) * ys.std(0, ddof=1) / np.sqrt(len(runs))
    return x, m, m - half, m + half


def curves_figure(by_method: dict, path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import book_style

    book_style()
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    for m, runs in sorted(by_method.items()):
        x, y, lo, hi = mean_curve(runs)
        ax.plot(x, y, label=f"{m} ({len(runs)})", color=COLORS.get(m))
        ax.fill_between(x, lo, hi, alpha=0.2, color=COLORS.get(m))
    ax.set_xlabel("frames")
    ax.set_ylabel("running mean return")
    ax.set_title(title)
    ax.legend()
    fig.savefig(path)
    plt.close(fig)
    return path


# --- REPORT.md ------------------------------------------------------------------------
def _fmt_never(v: float) -> str:
    return "never" if math.isinf(v) else f"{v:,.0f}"


def _ci_txt(t) -> str:
    return f"{t[0]:.2f} [{t[1]:.2f}, {t[2]:.2f}]"


def _table_section(root: Path, name: str, table: dict, figdir: Path) -> list[str]:
    """rliable over the cells of one table (the table itself heads the report)."""
    title = "Table 1 (zero-shot S2C)" if name == "table1" else "Table 2 (zero-shot C2S)"
    lines = [f"## {title}: rliable over its cells", "",
             "Mean return over 100 sampled episodes per run; the cells, paper beside "
             "ours, are at the top of this report.", ""]
    fams = {}
    for train, test in table:
        fams.setdefault(_family(train), []).append((train, test))
    for fam, keys in fams.items():
        methods = E.TABLE_FETCH_METHODS if fam == "fetch" else E.TABLE_MINIGRID_METHODS
        by_method: dict = {}
        for train, test in keys:
            runs = [r for r in load_runs(root, name, task=train) if test in r["evals"]]
            for m in methods:
                for r in runs:
                    if r["method"] == m:
                        by_method.setdefault(m, {}).setdefault(f"{train}->{test}",
                                                               []).append(r)
        scores = score_matrix(by_method, lambda r, t: eval_score(r, t.split("->")[1]))
        if len(scores) >= 2:
            summ = rliable_summary(scores)
            ntask = next(iter(scores.values())).shape[1]
            seeds = next(iter(scores.values())).shape[0]
            lines += [f"rliable over the {ntask} {fam} cells with runs, {seeds} "
                      f"matched seeds (stratified bootstrap, {BOOTSTRAP_REPS} reps, "
                      "95% CIs):", "",
                      "| method | runs x cells | IQM | mean | P(KIAN > method) |",
                      "|---|---|---|---|---|"]
            for m, s in summ["methods"].items():
                poi = _ci_txt(summ["poi"][m]) if m in summ["poi"] else ""
                shape = "x".join(map(str, scores[m].shape))
                lines.append(f"| {m} | {shape} | {_ci_txt(s['IQM'])} | "
                             f"{_ci_txt(s['mean'])} | {poi} |")
            fig = performance_profile(scores, figdir / f"{name}_{fam}_profile.png",
                                      f"{title}: performance profile")
            lines += ["", f"![performance profile]({fig.relative_to(root).as_posix()})",
                      ""]
    return lines


def _appf_groups(root: Path) -> list[tuple[str, dict]]:
    """App. F's figures, as the paper draws it: PPO and KIAN with each knowledge set on
    one plot (once with the other tasks' programs, once with random rules)."""
    out = []
    for kind, what in (("", "irrelevant programs"), ("random", "random rules")):
        by_m = {}
        for m, label in (("ppo", "Unlock"), ("kian", "Unlock"),
                         ("kian", f"Unlock-2+2{kind}"), ("kian", f"Unlock-2+4{kind}")):
            runs = load_runs(root, "appF", task=label, method=m)
            if runs:
                by_m["ppo" if m == "ppo" else f"kian, G = {label[7:] or '2'}"] = runs
        if len(by_m) > 2:  # more than the fig3 Unlock runs themselves
            out.append((f"Unlock{'-' + kind if kind else ''} ({what})", by_m))
    return out


def _curves_section(root: Path, exp_name: str, figdir: Path) -> list[str]:
    exp = E.get(exp_name)
    if exp_name == "appF":
        groups = _appf_groups(root)
    else:
        groups = [(t.label, _group(load_runs(root, exp_name, task=t.label)))
                  for t in exp.tasks]
    lines = []
    for title, by_m in groups:
        if not by_m or (len(by_m) < 2 and exp_name != "fig3"):  # lone: fig3 has it
            continue
        runs = [r for rs in by_m.values() for r in rs]
        name = title.split(" ")[0]
        fig = curves_figure(by_m, figdir / f"{exp_name}_{name}.png",
                            f"{name} ({exp_name})")
        lines += [f"### {exp_name}: {title}", "",
                  f"![curves]({fig.relative_to(root).as_posix()})", "",
                  f"Source: {curve_source(runs)}. Bands: 95% t-interval over "
                  "seeds.", "", *curve_table(by_m)]
        scores = score_matrix({m: {title: rs} for m, rs in by_m.items()},
                              lambda r, _: auc(r))
        if "kian" in scores and len(scores) >= 2:
            summ = rliable_summary(scores)
            lines += ["", "AUC (mean running return over training), rliable IQM and "
                      "P(KIAN > method) with stratified-bootstrap 95% CIs: "
                      + "; ".join(f"{m} IQM {_ci_txt(s['IQM'])}"
                                  + (f", P {_ci_txt(summ['poi'][m])}"
                                     if m in summ["poi"] else "")
                                  for m, s in summ["methods"].items())]
        lines.append("")
    return lines


def curve_table(by_m: dict) -> list[str]:
    """Markdown rows: per method, seeds, final return, AUC and frames to each of
    ``THRESHOLDS`` (median over seeds; seeds reaching)."""
    lines = ["| method | seeds | final return | AUC | "
             + " | ".join(f"frames to {th} (median; seeds reaching)"
                          for th in THRESHOLDS) + " |",
             "|---" * (4 + len(THRESHOLDS)) + "|"]
    for m, rs in sorted(by_m.items()):
        cols = []
        for th in THRESHOLDS:
            f = [frames_to(r, th) for r in rs]
            cols.append(f"{_fmt_never(float(np.median(f)))}; "
                        f"{sum(not math.isinf(v) for v in f)}/{len(f)}")
        lines.append(f"| {m} | {_seed_text(r['seed'] for r in rs)} | "
                     f"{_fmt_ci([final_return(r) for r in rs])} | "
                     f"{np.mean([auc(r) for r in rs]):.3f} | " + " | ".join(cols) + " |")
    return lines


def _aggregate_section(root: Path, exp_name: str, figdir: Path) -> list[str]:
    """rliable over the tasks of an experiment: AUC per run, tasks every method has."""
    by_method: dict = {}
    for r in load_runs(root, exp_name):
        by_method.setdefault(r["method"], {}).setdefault(r["task"], []).append(r)
    scores = score_matrix(by_method, lambda r, _: auc(r))
    if len(scores) < 2:
        return []
    tasks = sorted(set.intersection(*(set(d) for d in by_method.values())))
    summ = rliable_summary(scores)
    fig = performance_profile(scores, figdir / f"{exp_name}_auc_profile.png",
                              f"{exp_name}: AUC profile", "AUC tau")
    lines = [f"### {exp_name}: all tasks together (rliable)", "",
             f"Score: area under the learning curve (mean running return over the "
             f"budget) on {', '.join(tasks)}; stratified bootstrap over runs within "
             f"tasks, {BOOTSTRAP_REPS} reps, 95% CIs.", "",
             "| method | runs x tasks | IQM | mean | P(KIAN > method) |",
             "|---|---|---|---|---|"]
    for m, st in summ["methods"].items():
        poi = _ci_txt(summ["poi"][m]) if m in summ["poi"] else ""
        shape = "x".join(map(str, scores[m].shape))
        lines.append(f"| {m} | {shape} | {_ci_txt(st['IQM'])} | {_ci_txt(st['mean'])} "
                     f"| {poi} |")
    return lines + ["", f"![AUC profile]({fig.relative_to(root).as_posix()})", ""]


def _final_and_hits(runs) -> str:
    """One table cell: final return (mean [95% CI] over seeds) and how many seeds reach a
    running return of ``LEARNED``; "not run" without runs."""
    if not runs:
        return "not run"
    hits = sum(math.isfinite(frames_to(r, LEARNED)) for r in runs)
    return f"{_fmt_ci([final_return(r) for r in runs])}, {hits} reach {LEARNED}"


def multiroom_rows(root) -> list[tuple[str, list, list]]:
    """(row label, v0 runs, v1 runs) for MultiRoom-N4-S5: each method's runs on the
    legacy 6-room id (experiment ``multiroom_v0``) beside the same cells on the paper's
    4-room task (fig3, and fig4's S3 / S4 KIAN)."""
    v0, v1 = "multiroom_v0", "MultiRoom-N4-S5"
    rows = [(m, load_runs(root, v0, f"{v1}-v0", m), load_runs(root, "fig3", v1, m))
            for m in E.MINIGRID_METHODS]
    for t in E.get(v0).tasks[1:]:
        label = t.label.removesuffix("-v0")
        rows.append((f"kian, {label.split('-')[0]} (keys from M1)",
                     load_runs(root, v0, t.label, "kian"),
                     load_runs(root, "fig4", label, "kian")))
    return rows


def multiroom_table(root) -> list[str]:
    """Markdown rows of :func:`multiroom_rows`: final return (mean [95% CI] over seeds)
    and how many seeds reach a running return of ``LEARNED``; [] when nothing is
    stored."""
    rows = multiroom_rows(root)
    if not any(a or b for _, a, b in rows):
        return []
    return ["| method | v0: 6 rooms, 120 steps | v1: 4 rooms, 80 steps (the paper's) |",
            "|---|---|---|",
            *(f"| {label} | {_final_and_hits(a)} | {_final_and_hits(b)} |"
              for label, a, b in rows)]


def _multiroom_section(root: Path) -> list[str]:
    table = multiroom_table(root)
    if not table:
        return []
    return ["## MultiRoom-N4-S5: minigrid's v0 id is not the paper's task", "",
            "The paper ran gym-minigrid 1.0.2, where MultiRoom-N4-S5 is 4 rooms and 80 "
            "steps. minigrid 3 keeps the id `MiniGrid-MultiRoom-N4-S5-v0` for a 6-room, "
            "120-step grid (Farama-Foundation/Minigrid issue #471) and calls the "
            "4-room task v1. Our first MultiRoom runs used v0; they are kept, "
            "unchanged, as experiment `multiroom_v0`, and fig3/fig4 now run v1 "
            "(`kgrl_min.experiments.MINIGRID_VERSION`). Final return (mean [95% CI] "
            f"over seeds) and the seeds whose running return reaches {LEARNED}:", "",
            *table, ""]


#: the two tasks whose reward is rare in the paper's budget, and the stored rows that
#: say what learns them: fig3's methods, eq. 3 (fig5's ablation, stored under fig3) and
#: the fidelity runs with the entropy bonus on pi_in (suspect 6)
SPARSE_TASKS = ("MultiRoom-N4-S5", "KeyCorridorS3R2")
SPARSE_ROWS = (*((m, "fig3", m) for m in E.MINIGRID_METHODS),
               ("kian_naive (eq. 3)", "fig5", "kian_naive"),
               ("kian, bonus on pi_in", "fidelity", "kian_inner_entropy"),
               ("kian_naive, bonus on pi_in", "fidelity", "kian_naive_inner_entropy"))


def sparse_rows(root) -> list[tuple[str, dict]]:
    """(row label, task -> runs) for :data:`SPARSE_ROWS` on :data:`SPARSE_TASKS`; rows
    with no stored run on either task are left out."""
    rows = [(label, {t: load_runs(root, exp, t, m) for t in SPARSE_TASKS})
            for label, exp, m in SPARSE_ROWS]
    return [(label, by_task) for label, by_task in rows if any(by_task.values())]


def sparse_table(root) -> list[str]:
    """Markdown rows of :func:`sparse_rows`: final return (mean [95% CI] over seeds)
    and the seeds whose running return reaches ``LEARNED``; [] when nothing is
    stored."""
    rows = sparse_rows(root)
    if not rows:
        return []
    return ["| method | " + " | ".join(SPARSE_TASKS) + " |",
            "|---" * (len(SPARSE_TASKS) + 1) + "|",
            *(f"| {label} | " + " | ".join(_final_and_hits(by[t]) for t in SPARSE_TASKS)
              + " |" for label, by in rows)]


def _sparse_section(root: Path) -> list[str]:
    table = sparse_table(root)
    if not table:
        return []
    return ["## Sparse rewards: MultiRoom-N4-S5 and KeyCorridorS3R2", "",
            "Every stored method on the two tasks whose reward is rare in the paper's "
            "budget: Fig. 3's methods, the naive fusion of eq. 3 (Fig. 5's ablation) "
            "and the fidelity runs that put PPO's entropy bonus on pi_in instead of "
            "the fused policy. Final return (mean [95% CI] over seeds) and the seeds "
            f"whose running return reaches {LEARNED}:", "", *table, ""]


def write_report(results_dir) -> Path:
    """Write ``results_dir/REPORT.md``, ``figures/*.png`` and ``README.md``."""
    from .sweep import STATES, status

    root = Path(results_dir)
    root.mkdir(parents=True, exist_ok=True)
    _check_own(root)
    figdir = root / "figures"
    figdir.mkdir(exist_ok=True)
    for old in figdir.glob("*.png"):  # ours only: a figure of runs now gone goes too
        old.unlink()
    cl = claims(root)
    from . import tables as T

    cells = T.cells(root)
    forest = T.forest(cells, figdir / "value_claims_forest.png")
    shaded = {n: T.table_figure(cells, n, path=figdir / f"{n}_cells.png")
              .relative_to(root).as_posix() for n in T.TABLES}
    lines = ["# Reproduction report", "",
             "Written by `python -m kgrl_min.sweep report results` from the runs "
             "stored here; every number below is computed from them. Paper numbers: "
             "`kgrl_min/experiments.py`. Verdict rules: `kgrl_min/verdicts.py`, "
             "stated here:", "", *V.rules_markdown(), "",
             "## Tables 1 and 2: paper / ours", "",
             *T.markdown(root, "table1", cells), *T.markdown(root, "table2", cells),
             "The MiniGrid blocks shaded by verdict (green reproduced, red not "
             "reproduced, yellow inconclusive, violet protocol-dependent):", "",
             *(f"![{n}]({shaded[n]})" for n in T.TABLES), "",
             "Every value claim, paper (x, with the band ± δ) beside ours (mean and "
             "95% t-interval), coloured by verdict:", "",
             f"![value claims]({forest.relative_to(root).as_posix()})", "",
             "## Coverage (`python -m kgrl_min.sweep status results`)", "",
             "| experiment | " + " | ".join(STATES) + " |",
             "|---" * (len(STATES) + 1) + "|"]
    for name, row in status(root).items():
        if name == "smoke":
            continue
        lines.append(f"| {name} | " + " | ".join(str(row["counts"][s]) for s in STATES)
                     + " |")
    n = {v: sum(c["verdict"] == v for c in cl) for v in VERDICTS}
    lines += ["", "## Claims", "",
              ", ".join(f"{n[v]} {v}" for v in VERDICTS) + ".", "",
              "| id | claim | paper | ours | verdict |", "|---|---|---|---|---|"]
    for c in cl:
        ours = (c["ours"] or "").replace("|", "/")
        lines.append(f"| {c['id']} | {c['claim']} | {c['paper']} | {ours} | "
                     f"**{c['verdict']}** |")
    lines.append("")
    lines += _table_section(root, "table1", E.TABLE1, figdir)
    lines += _table_section(root, "table2", E.TABLE2, figdir)
    from .fidelity import section as fidelity_section

    lines += fidelity_section(root, figdir)
    lines += _multiroom_section(root)
    lines += _sparse_section(root)
    from .incremental import section as incremental_section

    lines += incremental_section(root, figdir)
    lines += ["## Learning curves (Fig. 3 / Fig. 5 / App. F)", ""]
    for exp in ("fig3", "fig5", "appF"):
        lines += _curves_section(root, exp, figdir)
        if exp != "appF":
            lines += _aggregate_section(root, exp, figdir)
    lines += changed_section(root, cl)
    lines += ["## Reproduce", "", "Each claim's command is in `claims()` "
              "(`kgrl_min.report`); the whole of it: `python -m kgrl_min.sweep run "
              "EXPERIMENT --out results` for each experiment, then "
              "`python -m kgrl_min.sweep report results`.", ""]
    path = root / "REPORT.md"
    _write_own(path, "\n".join(lines))
    write_readme(root)
    return path


#: the verdicts under the rules before kgrl_min.verdicts (scripts/verdict_snapshot.py)
VERDICT_HISTORY = "verdict_history.json"


def verdict_changes(root: Path, cl: list[dict] | None = None) -> list[tuple]:
    """(claim id, old verdict, new verdict) against ``VERDICT_HISTORY``; [] without
    it."""
    old = _read_json(Path(root) / VERDICT_HISTORY)
    if not old:
        return []
    from .fidelity import study

    cl = claims(root) if cl is None else cl
    new = {c["id"]: c["verdict"] for c in cl}
    new.update({f"fidelity/{r['method']}": r["verdict"] for r in study(root)})
    return V.changes(old["verdicts"], new)


def changed_section(root: Path, cl: list[dict]) -> list[str]:
    old = _read_json(root / VERDICT_HISTORY)
    if not old:
        return []
    ch = verdict_changes(root, cl)
    return ["## Verdicts changed by these rules", "",
            f"Against {old['source']} (`{VERDICT_HISTORY}`, written by "
            f"`{old['command']}`): {len(ch)} verdicts changed (claims, and the "
            "fidelity study's rows as `fidelity/<method>`).", "",
            "| claim | old | new |", "|---|---|---|",
            *(f"| {cid} | {a} | {b} |" for cid, a, b in ch), ""]


#: measurements stored beside the runs (not sweep runs): file -> what it holds
LOOSE_FILES = {
    VERDICT_HISTORY: "each claim's verdict under the rules before `kgrl_min.verdicts` "
                     "(`scripts/verdict_snapshot.py`), for REPORT.md's list of changed "
                     "verdicts",
    "verify_sample.json": "`python -m kgrl_min.sweep verify` on a sample of stored "
                          "runs: each rerun at HEAD against the stored one",
    "fetch_goal_ranges.json": "the share of Fetch goals on the table at 1x, 5x, 10x "
                              "`target_range` (`scripts/fetch_goal_ranges.py`; why "
                              "Table 1's Fetch goal-range cells are blocked)",
}


def _loose_files(root: Path) -> list[str]:
    found = [f"* `{name}`: {what}." for name, what in LOOSE_FILES.items()
             if (root / name).is_file()]
    return ["Other measurements (each file names its commit and command):", "",
            *found, ""] if found else []


# --- what is left to run -------------------------------------------------------------
def _preset(train_args) -> str | None:
    args = list(train_args)
    return args[args.index("--preset") + 1] if "--preset" in args else None


def measured_fps(root: Path) -> dict:
    """(env id, method, --preset) -> median training frames/s over the stored finished
    runs.

    The rate of a run is its own (provenance ``train.frames_per_s``), so it already holds
    whatever else shared the machine while it ran (sweeps here run two at a time). The
    method is part of the key because it sets most of the cost: BC's supervised epochs
    run several times faster than any PPO actor on the same env."""
    rates: dict = {}
    for prov_path in root.glob("*/*/*/seed_*/provenance.json"):
        prov = _read_json(prov_path) or {}
        fps = (prov.get("train") or {}).get("frames_per_s")
        cell = prov.get("cell") or {}
        if fps and cell.get("env") and training_done(prov_path.parent):
            preset = _preset(cell.get("train_args") or ())
            key = (cell["env"], cell.get("method"), preset)
            rates.setdefault(key, []).append(float(fps))
    return {k: float(np.median(v)) for k, v in rates.items()}


def _rate(fps: dict, env: str, method: str, preset: str | None,
          base: str | None = None) -> float | None:
    """The frames/s to price a cell: its own (env, method, preset) if measured. Else, on
    MiniGrid without a preset, where the nets and not the grid set the cost: the
    method's median over the MiniGrid envs; for a variant never run (``base``: the
    trainer's --method it runs, e.g. ``kian`` for ``kian_t0.5``), the base method's
    rate by these same rules; then the median of every MiniGrid rate. Elsewhere
    (Fetch): any method's median on the env and preset. None when nothing applies
    (unmeasured)."""
    def median(keep):
        v = [r for (e, m, p), r in fps.items() if keep(e, m, p)]
        return float(np.median(v)) if v else None

    def plain(e, p):
        return e.startswith("MiniGrid-") and p is None

    if (env, method, preset) in fps:
        return fps[(env, method, preset)]
    if not plain(env, preset):
        return median(lambda e, m, p: e == env and p == preset)
    rate = median(lambda e, m, p: m == method and plain(e, p))
    if rate is None and base and base != method:
        return _rate(fps, env, base, preset)
    return rate if rate is not None else median(lambda e, m, p: plain(e, p))


def _frames_trained(run: Path) -> int:
    """Frames an unfinished run has trained so far (its partial metrics.csv), else 0."""
    from .sweep import TRAIN_DIR

    path = run / TRAIN_DIR / "metrics.csv"
    frames = read_metrics(path).get("frames") if path.exists() else None
    return int(frames[-1]) if frames is not None and len(frames) else 0


def compute_left(root, first=None) -> dict:
    """Per experiment (and ``"all"``, each run counted once): trainings still to do at
    its default seeds (only the ``first`` of them if given), their frames, and the
    core-hours they need.

    Hours use :func:`measured_fps` for the cell's env, method and preset, with the
    fallbacks of :func:`_rate`. Cells with no rate at all count in ``unmeasured``.
    A cell whose training is done but an evaluation is missing needs no frames."""
    from .sweep import cell_state

    root = Path(root)
    fps = measured_fps(root)
    out, seen = {}, {}
    for name, exp in E.EXPERIMENTS.items():
        if name == "smoke":
            continue
        row = {"runs": 0, "frames": 0, "hours": 0.0, "unmeasured": 0}
        for c in E.cells(exp, seeds=tuple(exp.seeds)[:first]):
            if cell_state(root, c) in ("done", "blocked"):
                continue
            run = root / c.rel_dir
            frames = 0 if training_done(run) else max(0, c.frames - _frames_trained(run))
            rate = _rate(fps, c.env, c.method, _preset(c.train_args), c.cli_method)
            part = {"runs": int(frames > 0), "frames": frames,
                    "hours": frames / rate / 3600 if rate and frames else 0.0,
                    "unmeasured": int(frames > 0 and not rate)}
            for k, v in part.items():
                row[k] += v
            seen[c.rel_dir] = part
        out[name] = row
    out["all"] = {k: sum(p[k] for p in seen.values())
                  for k in ("runs", "frames", "hours", "unmeasured")}
    return out


def compute_left_markdown(root) -> list[str]:
    first5, full = compute_left(root, first=5), compute_left(root)
    lines = ["| experiment | trainings left, first 5 seeds | core-hours | trainings "
             "left, default seeds | frames | core-hours |",
             "|---|---:|---:|---:|---:|---:|"]

    def hours(r):
        return f"{r['hours']:,.1f}" + (f" + {r['unmeasured']} runs unmeasured"
                                       if r["unmeasured"] else "")

    for name, r in full.items():
        a = first5[name]
        label = "all (each run once)" if name == "all" else name
        lines.append(f"| {label} | {a['runs']} | {hours(a)} | {r['runs']} | "
                     f"{r['frames']:,} | {hours(r)} |")
    return lines + [
        "", "Core-hours: each training's frames left over the median frames/s of the "
        "stored runs with the same env, method and preset (`kgrl_min.report."
        "measured_fps`; where a MiniGrid env has no run of that method yet, the "
        "method's median over the other MiniGrid envs; for a fidelity variant run "
        "nowhere yet, its base method's rate), one core per "
        "run as the sweep runs them; divide by the cores (or Ray workers) for wall "
        "hours. Unmeasured: no stored run has that env and preset (Fetch at `--preset "
        "paper`), so there is no rate to use. Experiments share runs (fig3's are Table "
        "1-2's and Fig. 5's too); the last row counts each once.", ""]


def write_readme(results_dir) -> Path:
    """``results_dir/README.md``: what is stored, how it was made, what is missing."""
    from .sweep import status

    root = Path(results_dir)
    rows, commands, machines = [], set(), set()
    for home in sorted(p for p in root.iterdir() if p.is_dir() and p.name != "figures"):
        for d in sorted(home.glob("*/*")):
            if not d.is_dir():
                continue
            done = [E.seed_of(s) for s in d.glob("seed_*")
                    if E.seed_of(s) is not None and training_done(s)]
            evals = sorted({p.stem[5:] for p in d.glob("seed_*/eval_*.json")})
            for s in d.glob("seed_*/provenance.json"):
                prov = _read_json(s) or {}
                if prov.get("sweep_command"):
                    commands.add(prov["sweep_command"])
                m = prov.get("machine") or {}
                if m:
                    machines.add(f"{m.get('host')} ({m.get('cpus')} cpus, "
                                 f"{m.get('platform')})")
            rows.append(f"| {d.relative_to(root).as_posix()} | "
                        f"{_seed_text(done) or '-'} | {', '.join(evals) or '-'} |")
    lines = [
        "# Stored sweep results", "",
        "Written by `python -m kgrl_min.sweep report results` (with `REPORT.md`). Runs "
        "are made by `python -m kgrl_min.sweep run EXPERIMENT --out results`; the "
        "layout, provenance and resume rules are in the README's sweep section and in "
        "`kgrl_min/sweep.py`. Model weights are not committed except the M1 agents "
        "that Fig. 4 starts from (`.gitignore`).", "",
        "Each run folder `<home>/<task>/<method>/seed_<s>/` holds `config.json`, "
        "`metrics.csv` (one row per PPO update), `eval_<test>.json` (zero-shot "
        "evaluations), `provenance.json` (commit, commands, versions, machine, wall "
        "times, frames/s) and `status.json`.", "",
        "## What is here (finished trainings; seeds and evaluations)", "",
        "| run folder | seeds trained | evaluations |", "|---|---|---|", *rows, "",
        *_loose_files(root),
        "## Made by", "", *(f"* `{c}`" for c in sorted(commands)), "",
        "On: " + ("; ".join(sorted(machines)) or "-"), "",
        "## Missing (cells of each experiment at its default seeds)", "",
        "| experiment | done | missing | interrupted | failed | blocked |",
        "|---|---|---|---|---|---|"]
    for name, row in status(root).items():
        if name == "smoke":
            continue
        c = row["counts"]
        lines.append(f"| {name} | {c['done']} | {c['missing']} | {c['interrupted']} | "
                     f"{c['failed']} | {c['blocked']} |")
    lines += ["", "Blocked cells cannot run as the paper describes them yet; each "
              "block says why (`kgrl_min/experiments.py`: `FIG4_BLOCK`, a missing "
              "option; `GOAL_RANGE_BLOCK` and `REACH_BLOCK`, what the paper leaves "
              "undefined).", ""]
    lines += ["## Compute still needed (default seeds, this machine's measured rates)",
              "", *compute_left_markdown(root)]
    path = root / "README.md"
    _write_own(path, "\n".join(lines))
    return path


OWN_HEADS = {"REPORT.md": "# Reproduction report",
             "README.md": "# Stored sweep results"}


def _check_own(root: Path) -> None:
    """Refuse to replace a REPORT.md or README.md this module did not write (a report
    aimed at the repository root must not overwrite the project's README)."""
    for name, head in OWN_HEADS.items():
        path = root / name
        if path.exists() and path.read_text().split("\n", 1)[0] != head:
            raise SystemExit(f"error: {path} exists and was not written by "
                             "kgrl_min.report; report into a results folder")


def _write_own(path: Path, text: str) -> None:
    _check_own(path.parent)
    path.write_text(text)
