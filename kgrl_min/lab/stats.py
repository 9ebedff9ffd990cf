"""Scores of a run and statistics over runs: what REPORT.md, the README and the chapters
compute from a stored run (a dict of :func:`kgrl_min.lab.runs.load_run`).

* per run: the learning curve (:func:`curve`), its area (:func:`auc`), the final
  return, frames to a return threshold, a zero-shot evaluation's score;
* over runs: the mean with its t-interval (the verdict rules' own,
  :func:`kgrl_min.lab.verdicts.mean_ci`), the mean curve with its 95% band, rliable's
  IQM and probability of improvement with stratified-bootstrap intervals;
* the words a caption uses for them (:func:`seed_text`, :func:`curve_source`).

Numbers only: the figures and tables that show them are drawn elsewhere.
"""
from __future__ import annotations

import math

import numpy as np

from . import verdicts as V

#: a running mean over fewer finished episodes than this is not counted (16 envs)
MIN_EPISODES = 16
THRESHOLDS = (0.5, 0.8, 0.9)
#: a method "learns" a task when its running return reaches this in half its seeds
LEARNED = 0.5
#: the final return is the mean running return over this many last updates
FINAL_UPDATES = 5
#: rliable's bootstrap size, the verdict rules' own
BOOTSTRAP_REPS = V.BOOTSTRAP_REPS
#: the mean and its t-interval over seeds, and the bootstrap interval of P(X > Y):
#: defined once, by the verdict rules that decide on them
mean_ci = V.mean_ci
poi_interval = V.poi_interval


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


# --- over runs ------------------------------------------------------------------------
def prob_improvement(x, y) -> float:
    """P(X > Y) + P(X = Y) / 2 for one run of each: rliable's probability of improvement
    on a single task (the Mann-Whitney U statistic over all pairs)."""
    x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[None, :]
    return float(((x > y) + 0.5 * (x == y)).mean())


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


def score_matrix(runs_by_method: dict, score) -> dict:
    """method -> (runs, tasks) array for rliable; ``score(run, task)`` per cell.

    ``runs_by_method[m][task]`` lists runs; only the tasks every method has, and the
    seeds every method has in all of them, are kept (rliable needs full matrices;
    matched seeds, ``kgrl_min.lab.verdicts``)."""
    out = {}
    if not runs_by_method:
        return out
    tasks = sorted(set.intersection(*(set(d) for d in runs_by_method.values())))
    # matched seeds (kgrl_min.lab.verdicts): those every method has in every task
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


# --- the words for them -------------------------------------------------------------
def seed_text(seeds) -> str:
    """Seeds as ranges: ``0-4,7,9``."""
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
    seeds = seed_text(r["seed"] for r in runs)
    frames = sorted({int(r["config"].get("frames", 0)) for r in runs})
    commits = sorted({(r["provenance"].get("commit") or "?")[:7] for r in runs})
    dates = sorted({(r["provenance"].get("finished") or "?")[:10] for r in runs})
    n = len({r["seed"] for r in runs})
    date = dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"
    return (f"{'/'.join(exps)} runs: {', '.join(methods)}; seeds {seeds} ({n}); "
            f"{', '.join(f'{f:,}' for f in frames)} frames; "
            f"commit {', '.join(commits)}; {date}")


def never_text(v: float) -> str:
    """Frames as text: ``never`` for inf."""
    return "never" if math.isinf(v) else f"{v:,.0f}"


def ci_text(t) -> str:
    """(mean, lo, hi) as ``m [lo, hi]``."""
    return f"{t[0]:.2f} [{t[1]:.2f}, {t[2]:.2f}]"


def mean_ci_text(values) -> str:
    """The mean over seeds with its t-interval and the seed count."""
    m, lo, hi = mean_ci(values)
    if math.isnan(lo):
        return f"{m:.2f} (1 seed)"
    return f"{m:.2f} [{lo:.2f}, {hi:.2f}] ({len(values)} seeds)"
