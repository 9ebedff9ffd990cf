"""Tables 1 and 2 as the paper prints them: rows train -> test, columns the methods, each
cell paper / ours [interval] with its value verdict (:mod:`kgrl_min.lab.verdicts`), and the
forest plot of every value claim.

:func:`cells` returns one dict per (table, train, test, method); :func:`markdown` and
:func:`forest` render them. A cell whose agents also have first-finished evaluations
(``<test>-first``) is judged under both protocols on the seeds that have both.
"""
from __future__ import annotations

from pathlib import Path

from ..plotting import book_style, finish
from . import paper as P
from . import verdicts as V
from .runs import load_runs
from .stats import eval_score

TABLES = {"table1": P.TABLE1, "table2": P.TABLE2}
TITLES = {"table1": "Table 1 (zero-shot S2C)", "table2": "Table 2 (zero-shot C2S)"}
FIRST = "-first"
#: verdict -> cell shade (Markdown has none: a mark in the text; figures: the colour)
MARKS = {"reproduced": "✓", "not reproduced": "✗", "inconclusive": "?",
         "protocol-dependent": "±", "not yet run": ""}
SHADES = {"reproduced": "#b7e1b0", "not reproduced": "#f4b6b0",
          "inconclusive": "#f3e3a1", "protocol-dependent": "#c9c3ee",
          "not yet run": "#e6e6e6"}


def methods(train: str) -> tuple[str, ...]:
    return (P.TABLE_FETCH_METHODS if train in P.FETCH_FRAMES
            else P.TABLE_MINIGRID_METHODS)


def cells(root, tables=("table1", "table2")) -> list[dict]:
    """One dict per table cell: table, train, test, method, paper (mean, std), scores
    (seed -> our zero-shot mean return), value (verdicts.value_verdict), first (the
    same on the first-finished protocol, or None), sampled_matched (sampled, on the
    seeds that have both), verdict."""
    out = []
    for name in tables:
        for (train, test), row in TABLES[name].items():
            runs = load_runs(root, name, task=train)
            for m in methods(train):
                paper = row[P.PAPER_NAME[m]]
                mine = [r for r in runs if r["method"] == m]
                scores = {r["seed"]: eval_score(r, test) for r in mine
                          if test in r["evals"]}
                first = {r["seed"]: eval_score(r, test + FIRST) for r in mine
                         if test + FIRST in r["evals"]}
                c = {"table": name, "train": train, "test": test, "method": m,
                     "paper": paper, "scores": scores,
                     "value": V.value_verdict(list(scores.values()), paper[0]),
                     "first": None, "sampled_matched": None, "protocol_seeds": [],
                     "runs": [r for r in mine if r["seed"] in scores]}
                both = V.matched(scores, first)
                if len(both) >= V.SEED_MIN:
                    c["protocol_seeds"] = both
                    c["first"] = V.value_verdict([first[s] for s in both], paper[0])
                    c["sampled_matched"] = V.value_verdict([scores[s] for s in both],
                                                           paper[0])
                    c["verdict"] = V.protocol_verdict(c["sampled_matched"], c["first"])
                    if c["verdict"] != "protocol-dependent":
                        c["verdict"] = c["value"]["verdict"]
                else:
                    c["verdict"] = c["value"]["verdict"]
                out.append(c)
    return out


def _cell_text(c: dict) -> str:
    pm, ps = c["paper"]
    v = c["value"]
    ours = ("not run" if not c["scores"] else
            f"{v['mean']:.2f} [{v['lo']:.2f}, {v['hi']:.2f}]" if v["mean"] is not None
            else f"{len(c['scores'])} seeds")
    txt = f"{pm:.2f} / {ours}"
    if c["first"] is not None:
        f = c["first"]
        txt += f"; first-finished {f['mean']:.2f} [{f['lo']:.2f}, {f['hi']:.2f}]"
    mark = MARKS[c["verdict"]]
    return f"{mark} {txt}" if mark else txt


def markdown(root, name: str, rows: list[dict] | None = None) -> list[str]:
    """Markdown lines of one table in the paper's shape, one block per family."""
    rows = [c for c in (rows if rows is not None else cells(root, (name,)))
            if c["table"] == name]
    lines = [f"### {TITLES[name]}", "",
             "Each cell: paper mean / ours: mean [95% t-interval over seeds]; mark: "
             + ", ".join(f"{m} {v}" for v, m in MARKS.items() if m) + ".", ""]
    fams: dict = {}
    for c in rows:
        fams.setdefault(c["train"] in P.FETCH_FRAMES, []).append(c)
    for fetch, cs in sorted(fams.items()):
        ms = methods(cs[0]["train"])
        lines += ["| train -> test | " + " | ".join(P.PAPER_NAME[m] for m in ms) + " |",
                  "|---" * (len(ms) + 1) + "|"]
        keys = list(dict.fromkeys((c["train"], c["test"]) for c in cs))
        for train, test in keys:
            row = {c["method"]: c for c in cs if (c["train"], c["test"]) == (train, test)}
            lines.append(f"| {train} -> {test} | "
                         + " | ".join(_cell_text(row[m]) for m in ms) + " |")
        lines.append("")
    return lines


def forest(rows: list[dict], path: Path | None = None, ax=None):
    """Every value claim with runs: paper (a cross) vs ours (mean, 95% interval), the
    band paper +- DELTA drawn, the verdict as colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    book_style()
    rows = [c for c in rows if c["value"]["mean"] is not None]
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(6.4, 0.22 * max(len(rows), 4) + 1.0),
                               layout="constrained")
    for i, c in enumerate(rows):
        v, p = c["value"], c["paper"][0]
        ax.axhspan(i - 0.45, i + 0.45, xmin=0, xmax=1, color=SHADES[c["verdict"]],
                   alpha=0.35, lw=0)
        ax.plot([p - V.DELTA, p + V.DELTA], [i, i], color="0.35", lw=5, alpha=0.35,
                solid_capstyle="butt")
        ax.plot(p, i, "x", color="k", ms=5)
        ax.errorbar(v["mean"], i, xerr=[[v["mean"] - v["lo"]], [v["hi"] - v["mean"]]],
                    fmt="o", ms=3, color="C0", capsize=2)
    ax.set_yticks(range(len(rows)),
                  [f"{c['train']}->{c['test']} {P.PAPER_NAME[c['method']]}"
                   for c in rows], fontsize=6)
    ax.invert_yaxis()
    ax.set_xlabel(f"return: paper (x, band ±{V.DELTA}), ours (mean, 95% t-interval)")
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(color=SHADES[k], label=k) for k in V.VERDICTS],
              loc="lower left", bbox_to_anchor=(0, 1), ncol=3, frameon=False,
              fontsize=7)
    return finish(ax, own, path)


def summary(rows: list[dict]) -> dict:
    """Counts for prose: per method, value verdicts over the MiniGrid cells with runs;
    and KIAN against PPO per cell (P(KIAN > PPO) on matched seeds, verdicts.rank)."""
    mg = [c for c in rows if c["train"] not in P.FETCH_FRAMES and c["scores"]]
    out = {"methods": {}, "kian_vs_ppo": {"better": 0, "worse": 0, "undecided": 0,
                                          "too few runs": 0}}
    for c in mg:
        d = out["methods"].setdefault(c["method"], {v: 0 for v in V.VERDICTS})
        d[c["verdict"]] += 1
    for key in {(c["table"], c["train"], c["test"]) for c in mg}:
        by = {c["method"]: c for c in mg if (c["table"], c["train"], c["test"]) == key}
        if "kian" in by and "ppo" in by:
            e = V.poi_matched(by["kian"]["scores"], by["ppo"]["scores"])
            out["kian_vs_ppo"][V.rank(e)] += 1
    return out


def summary_text(rows: list[dict]) -> str:
    """The sentences chapters 9-10 and the README state about Tables 1-2, with their
    numbers (every one computed here)."""
    s = summary(rows)

    def counts(m):
        d = s["methods"].get(m, {})
        n = sum(d.values())
        return (f"{d.get('reproduced', 0)} reproduced, {d.get('not reproduced', 0)} not "
                f"reproduced, {d.get('inconclusive', 0)} inconclusive"
                + (f", {d['protocol-dependent']} protocol-dependent"
                   if d.get("protocol-dependent") else "") + f" of {n} cells")
    k = s["kian_vs_ppo"]
    return (f"Tables 1-2, MiniGrid cells with runs, rules of `kgrl_min.lab.verdicts` (δ = "
            f"{V.DELTA}): our PPO against the paper's RL row: {counts('ppo')}; our "
            f"KIAN against the paper's KIAN: {counts('kian')}. Our KIAN against our "
            f"PPO (P(KIAN > PPO) on matched seeds): ahead in {k['better']} cells, behind "
            f"in {k['worse']}, undecided in {k['undecided']}"
            + (f", too few matched seeds in {k['too few runs']}"
               if k["too few runs"] else "") + ".")


def table_figure(rows: list[dict], name: str, fetch: bool = False, path=None):
    """One table (its MiniGrid or Fetch block) as a figure: the paper's shape, each
    cell "paper / ours [interval]" shaded by its verdict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    book_style()
    cs = [c for c in rows if c["table"] == name
          and (c["train"] in P.FETCH_FRAMES) == fetch]
    ms = methods(cs[0]["train"])
    keys = list(dict.fromkeys((c["train"], c["test"]) for c in cs))
    by = {(c["train"], c["test"], c["method"]): c for c in cs}

    def text(c):
        v = c["value"]
        if v["mean"] is None:
            return f"{c['paper'][0]:.2f} / -"
        return f"{c['paper'][0]:.2f} / {v['mean']:.2f}\n[{v['lo']:.2f}, {v['hi']:.2f}]"

    fig, ax = plt.subplots(figsize=(7.2, 0.55 * len(keys) + 0.7))
    ax.axis("off")
    tab = ax.table(cellText=[[text(by[k + (m,)]) for m in ms] for k in keys],
                   cellColours=[[SHADES[by[k + (m,)]["verdict"]] for m in ms]
                                for k in keys],
                   rowLabels=[f"{tr} -> {te}" for tr, te in keys],
                   colLabels=[P.PAPER_NAME[m] for m in ms], loc="center",
                   cellLoc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(7)
    tab.scale(1, 2.2)
    ax.set_title(f"{TITLES[name]}: paper / ours [95% t-interval]", fontsize=9)
    if path is not None:
        fig.savefig(path, bbox_inches="tight")
        plt.close(fig)
        return path
    return fig
