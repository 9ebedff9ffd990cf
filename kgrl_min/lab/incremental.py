"""The ``incremental`` experiment read back from ``results/`` (Def. 3.5 (1)): one task,
DoorKey-8x8, while the knowledge set changes within the run.

Four conditions (``kgrl_min.lab.experiments.INCREMENTAL_SCHEDULES``): (a) the goal rule
arrives late, (b) a wrong rule (a fixed random rule) is there at first and removed, (c)
the full set from the start and (d) no knowledge, the last two fig3's runs over their
first ``INCREMENTAL_FRAMES`` frames. What is measured, per condition and method:

* sample efficiency after the change: the mean running return over the frames from the
  change to the end (the area under that part of the curve over its length), and the
  frames from the change until the running return first reaches 0.8;
* the weights across the change: each policy's mean weight over the ``WINDOW`` updates
  before the change and the ``WINDOW`` after it;
* the verdicts use Fig. 3's rule (``kgrl_min.lab.verdicts.versus``: P(KIAN > method) of
  the area under the whole curve, its bootstrap interval above 1/2 for every other
  method, KIAN learning the task), over matched seeds.

Data first: :func:`rows` returns dicts; :func:`section` renders them for REPORT.md.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import experiments as E
from .figures import curves_figure
from .runs import by_method, load_runs
from .stats import (ci_text, curve, curve_source, final_return, mean_ci, never_text,
                    seed_text)

#: updates on each side of a change whose weights are averaged
WINDOW = 10
EXPERIMENT = "incremental"
THRESHOLD = 0.8
CONDITIONS = {
    "DoorKey-8x8-goal-late": "(a) go_to_the_goal arrives at the change",
    "DoorKey-8x8-wrong-first": f"(b) {E.INCREMENTAL_WRONG} is removed at the change",
    "DoorKey-8x8": "(c) the full set from the start (fig3), (d) ppo: no knowledge",
}


def condition_of(label: str, method: str) -> str:
    """The condition's letter and name for one row: (a), (b), (c) or, for PPO on the
    fig3 task, (d)."""
    if label == "DoorKey-8x8":
        return "(d) no knowledge" if method == "ppo" else "(c) the full set"
    return CONDITIONS[label]


def truncate(run: dict, frames: int = E.INCREMENTAL_FRAMES) -> dict:
    """``run`` with its metrics cut after the first update at or past ``frames``: a
    fig3 run of 3M frames, as long as the schedule runs."""
    m = run["metrics"]
    hit = np.flatnonzero(m["frames"] >= frames)
    n = int(hit[0]) + 1 if len(hit) else len(m["frames"])
    return {**run, "metrics": {k: v[:n] for k, v in m.items()}}


def runs_by_condition(root) -> dict[str, dict[str, list]]:
    """condition label -> method -> runs (each cut to ``INCREMENTAL_FRAMES``)."""
    out = {}
    seeds = set(E.get(EXPERIMENT).seeds)  # matched seeds: fig3 holds more for some
    for label in CONDITIONS:
        runs = [truncate(r) for r in load_runs(root, EXPERIMENT, task=label)
                if r["seed"] in seeds]
        if runs:
            out[label] = by_method(runs)
    return out


def change_index(run: dict) -> int | None:
    """The row index of the first update trained with the changed set (None: a run
    without a schedule)."""
    marks = run["metrics"].get("knowledge_change")
    if marks is None:
        return None
    hit = [i for i, c in enumerate(marks) if c]
    return hit[0] if hit else None


def after_change(run: dict, start: int = E.INCREMENTAL_CHANGE) -> tuple[float, float]:
    """(mean running return after ``start`` frames, frames from ``start`` to the first
    running return of ``THRESHOLD``: inf if never)."""
    x, y = curve(run)
    keep = x > start
    hit = np.flatnonzero(keep & (y >= THRESHOLD))
    return float(y[keep].mean()), (float(x[hit[0]] - start) if len(hit) else math.inf)


def weights_across(run: dict) -> dict[str, tuple[float, float]]:
    """policy -> (mean weight over ``WINDOW`` updates before the change, after it); a
    policy absent on one side has nan there."""
    i = change_index(run)
    if i is None:
        return {}
    m = run["metrics"]
    out = {}
    for col in (c for c in m if c.startswith("w_")):
        before, after = m[col][max(0, i - WINDOW):i], m[col][i:i + WINDOW]
        out[col[2:]] = tuple(float(np.mean(v)) if len(v) and not np.isnan(v).all()
                             else math.nan for v in (before, after))
    return out


def rows(root) -> list[dict]:
    """One dict per (condition, method): seeds, the after-change efficiency (mean and
    95% interval over seeds), frames to 0.8 after the change (median; seeds reaching)
    and, for schedule runs, the mean weights across the change."""
    out = []
    for label, by_m in runs_by_condition(root).items():
        for method, runs in sorted(by_m.items()):
            eff = [after_change(r) for r in runs]
            ws = [weights_across(r) for r in runs]
            names = sorted({n for w in ws for n in w})
            out.append({
                "condition": label, "method": method,
                "seeds": sorted(r["seed"] for r in runs),
                "after": mean_ci([e[0] for e in eff]),
                "to_threshold": float(np.median([e[1] for e in eff])),
                "reaching": sum(math.isfinite(e[1]) for e in eff),
                "final": mean_ci([final_return(r) for r in runs]),
                "weights": {n: tuple(float(np.nanmean([w[n][k] for w in ws if n in w]))
                                     if any(n in w and not math.isnan(w[n][k])
                                            for w in ws) else math.nan
                                     for k in (0, 1)) for n in names},
            })
    return out


def _weights_text(weights: dict) -> str:
    parts = []
    for n, (b, a) in weights.items():
        fmt = [("absent" if math.isnan(v) else f"{v:.2f}") for v in (b, a)]
        parts.append(f"{n} {fmt[0]} -> {fmt[1]}")
    return "; ".join(parts)


def section(root: Path, figdir: Path) -> list[str]:
    """REPORT.md's section on the incremental experiment (empty when nothing is
    stored)."""
    groups = runs_by_condition(root)
    if not any(label in groups for label in E.INCREMENTAL_SCHEDULES):
        return []
    lines = ["## Incremental learning within one run (Def. 3.5 (1))", "",
             f"DoorKey-8x8, {E.INCREMENTAL_FRAMES:,} frames, the set changing at "
             f"{E.INCREMENTAL_CHANGE:,} frames (the first update boundary past it). "
             "KIAN adds or drops one key and keeps every other parameter; A2T and KoGuN "
             "rebuild their set-dependent networks (App. C). 'after': the mean running "
             "return from the change to the end (95% t-interval over seeds); 'frames "
             f"to {THRESHOLD}': from the change (median; seeds reaching); weights: "
             f"the mean over {WINDOW} updates before and after the change.", ""]
    for label, by_m in groups.items():
        runs = [r for rs in by_m.values() for r in rs]
        fig = curves_figure(by_m, figdir / f"incremental_{label}.png",
                              f"{label} (incremental)")
        lines += [f"### {CONDITIONS[label]}: {label}", "",
                  f"![curves]({fig.relative_to(root).as_posix()})", "",
                  f"Source: {curve_source(runs)}; cut at {E.INCREMENTAL_FRAMES:,} "
                  "frames.", "",
                  f"| method | seeds | after | final return | frames to {THRESHOLD} "
                  "| weights before -> after |", "|---|---|---|---|---|---|"]
        for row in (r for r in rows(root) if r["condition"] == label):
            lines.append(
                f"| {row['method']} | {seed_text(row['seeds'])} | "
                f"{ci_text(row['after'])} | {ci_text(row['final'])} | "
                f"{never_text(row['to_threshold'])}; "
                f"{row['reaching']}/{len(row['seeds'])} | "
                f"{_weights_text(row['weights']) or '-'} |")
        lines.append("")
    return lines
