# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 9. Results: the paper's claims beside our measurements
#
# **Overview.** The chapters run small experiments at the reader's budget to show that the code
# works. This page is where the paper's own experiments are compared with ours: every claim of
# Sec. 5 and App. F, the paper's number or statement, our measurement on the same protocol, a
# verdict, and the command that reproduces ours. Nothing on this page is typed in: the table is
# computed by `kgrl_min.lab.paper_claims` from the runs stored in the repository's `results/`
# folder, each with its provenance (commit, command, package versions, machine, date), and a
# claim whose runs are not there yet says **not yet run**.
#
# The verdict rules are `kgrl_min.lab.verdicts`', the one module that REPORT.md, the fidelity
# study, chapter 10 and the README use; the cell below states them with their numbers.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # scripts/install.sh installs kgrl_min

import textwrap
import time

from kgrl_min.budget import current_budget

T0 = time.perf_counter()
BUDGET = current_budget()

from collections import Counter
from pathlib import Path

import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from kgrl_min.lab import paper_claims, report, stats
from kgrl_min.lab.figures import COLORS
from kgrl_min.lab.runs import load_runs
from kgrl_min.plotting import band, book_style, show, width

book_style()
RESULTS = Path(kgrl_min.__file__).resolve().parents[1] / "results"
print("budget:", BUDGET, "(this page trains nothing: it reads results/)")
print("results folder:", RESULTS, "(present)" if RESULTS.is_dir() else "(missing)")

# %% tags=["remove-input"]
from kgrl_min.lab import tables, verdicts

display(Markdown("\n".join(["**The rules** (`kgrl_min.lab.verdicts`):", "",
                             *verdicts.rules_markdown()])))

# %% [markdown]
# ## Tables 1 and 2: the paper's number beside ours
#
# The paper's shape: rows train -> test, columns the methods. Each cell holds the
# paper's mean and ours with its 95% interval over seeds, shaded by the verdict of that
# value.

# %% tags=["remove-input"]
cells = tables.cells(RESULTS)
for name in tables.TABLES:
    fig = tables.table_figure(cells, name)
    show(fig, f"{tables.TITLES[name]}, MiniGrid cells: paper / ours [95% t-interval "
              "over seeds], shaded by verdict (green reproduced, red not reproduced, "
              "yellow inconclusive, violet protocol-dependent). Source: results/ ("
              + stats.curve_source([r for c in cells if c["table"] == name
                                     for r in c["runs"]]) + ").")
display(Markdown(tables.summary_text(cells)))

# %% [markdown]
# Every value claim at once: the paper's number (a cross) with the band of plus or minus
# the margin, ours as a mean with its 95% interval, the row shaded by its verdict.

# %% tags=["remove-input"]
fig = tables.forest(cells)
show(fig, "Every value claim of Tables 1-2 with stored runs: paper (x) with the band "
          f"±{verdicts.DELTA}, ours (mean, 95% t-interval over seeds); shade: "
          "verdict. Source: results/.")

# %% [markdown]
# ## The claims
#
# REPORT.md's own claims table (`kgrl_min.lab.report.claims_table`), one per experiment,
# with the commands that reproduce it. (The cell that shows them is hidden in the book; it
# is in `chapters/09_results.py`.)

# %% tags=["remove-input"]
claims = paper_claims.claims(RESULTS)
counts = Counter(c["verdict"] for c in claims)
assert claims, "the paper's experiments define at least one claim"
assert set(counts) <= set(verdicts.VERDICTS), counts
for c in claims:
    # a verdict other than "not yet run" always comes with our measurement
    assert c["verdict"] == "not yet run" or c["ours"] is not None, c["id"]
    assert c["command"].startswith("python -m kgrl_min."), c["command"]
print(textwrap.fill(f"{len(claims)} claims: "
                    + ", ".join(f"{counts[v]} {v}" for v in verdicts.VERDICTS), 88))
by_experiment = {}
for c in claims:
    by_experiment.setdefault(c["experiment"], []).append(c)
# REPORT.md's own table, one per experiment, and the commands that reproduce it
display(Markdown("\n".join(
    line for exp, rows in by_experiment.items()
    for line in (f"### `{exp}`", "", *report.claims_table(rows), "",
                 *report.reproduce_markdown(rows)))))

# %% [markdown]
# ## The fidelity study: hypothesis, effect, verdict
#
# Why does our KIAN trail the paper's on the bigger grids? Each row is one difference
# between the paper's text and its reference code (or a choice the text leaves open), trained
# as an option beside the default KIAN; the effect is the probability that a run with the
# option beats a default-KIAN run, with a 95% stratified-bootstrap interval (rules:
# `kgrl_min.lab.fidelity`). Chapter 10 explains each option and what the runs say.

# %% tags=["remove-input"]
from kgrl_min.lab import fidelity

fidelity_rows = fidelity.study(RESULTS)
assert {r["method"] for r in fidelity_rows} >= {"kian", "ppo"}
display(Markdown(fidelity.markdown(RESULTS)))

# %% [markdown]
# ## Learning curves from the stored runs
#
# Every stored training run, once (Tables 1-2 and Fig. 5 evaluate the agents that the
# `fig3` sweep trained): the mean return over seeds against frames, with a 95% t-interval
# band over seeds, one panel per task. (Chapter 5 draws the same curves beside its own live runs.)

# %%
runs, seen = [], set()
for exp in by_experiment:
    for r in load_runs(RESULTS, exp):
        if r["dir"] not in seen and {"frames", "return_mean"} <= set(r["metrics"]):
            seen.add(r["dir"])
            runs.append(r)
n_figures = 0
for task in sorted({r["task"] for r in runs}):
    of_task = [r for r in runs if r["task"] == task]
    fig, ax = plt.subplots(figsize=(width(), 3.4))
    for method in sorted({r["method"] for r in of_task}):
        group = [r for r in of_task if r["method"] == method]
        # mean and its 95% t-interval over seeds, in REPORT.md's colours
        band(ax, *stats.mean_curve(group), COLORS.get(method),
             f"{method} ({len(group)} seeds)", alpha=0.15)
    ax.set_xlabel("frames")
    ax.set_ylabel("running mean return")
    ax.set_title(f"stored runs: {task}")
    ax.legend(loc="lower right", ncol=2)
    show(fig, f"Stored training runs on {task}, mean over seeds with a 95% t-interval "
              f"band (updates before {stats.MIN_EPISODES} finished episodes count as "
              f"0). Source: results/ ({stats.curve_source(of_task)}).")
    n_figures += 1
print(f"{n_figures} figure(s) from {len(runs)} stored runs")

# %%
stored = [e for e, rows in by_experiment.items() if any(c["source"] for c in rows)]
if stored:
    text = (
        f"Stored runs exist for {len(stored)} of the {len(by_experiment)} experiments "
        f"({', '.join(f'`{e}`' for e in stored)}); the others are not yet run."
    )
else:
    text = (
        "No experiment has stored runs in this checkout yet: every claim above is "
        "**not yet run**, and the chapters show their live runs only."
    )
display(Markdown(text))

# %% [markdown]
# ## Running more of the grid
#
# Every claim above names the command that produces its runs. The sweep runner skips what is
# done and resumes what was interrupted, so the same command extends a sweep:
#
# ```bash
# python -m kgrl_min.sweep run table1 --out results --seeds 0-9 --jobs 2
# python -m kgrl_min.sweep status results
# python -m kgrl_min.sweep report results     # rewrites results/REPORT.md and its figures
# ```
#
# On a Ray cluster the same runs go out as Ray tasks, one CPU each
# (`pip install -r requirements-ray.txt` on every node, then on the head node):
#
# ```bash
# python -m kgrl_min.sweep run fig3 --out results --backend ray --address auto
# ```
#
# Commit `results/` when runs finish; this page and Chapter 5 pick them up in the next build.
#
# ## Summary
#
# * The verdict of each claim is computed from stored runs with provenance, never typed.
# * "Not yet run" is a verdict too: it says what is missing and the command that fills it in.
#
# ## Exercises
#
# 1. Pick one claim that is not yet run, run its command for as many seeds as the rules ask
#    for, rebuild the book and watch its row change. An inconclusive value claim names the
#    seeds that would decide it: run that many and see whether it does.
# 2. Read `results/<experiment>/.../provenance.json` of one run and rerun exactly that command
#    on your machine. Are the metrics identical? (They should be, apart from the timing
#    column `fps`: same seed, same thread count, and `kgrl_min.numerics` pins the kernels, so
#    any x86-64 CPU with AVX2 sums in the same order; a run made since the pins records
#    them under `numerics` in its `config.json`.)

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
