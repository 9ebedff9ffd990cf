"""The figures of REPORT.md drawn from stored runs: learning curves with their 95% bands
and rliable's performance profiles, one colour per method (:data:`COLORS`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plotting import COLORS as METHOD_COLORS
from ..plotting import band, book_style
from .stats import BOOTSTRAP_REPS, mean_curve

#: the methods' colours, and App. F's curves: KIAN with each knowledge set
COLORS = {**METHOD_COLORS,
          **{f"kian, G = {g}{k}": c
             for g, c in (("2", "C0"), ("2+2", "C9"), ("2+4", "C6"))
             for k in ("", "random")}}


def _pyplot():
    """pyplot on the Agg backend: the report writes files and opens no window (chosen
    when a figure is drawn, not on import, so that a notebook importing the lab keeps
    its own backend until then, as before)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def curves_figure(by_method: dict, path: Path, title: str) -> Path:
    """method -> runs as mean learning curves with 95% t-bands, saved to ``path``."""
    plt = _pyplot()
    book_style()
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    for m, runs in sorted(by_method.items()):
        x, y, lo, hi = mean_curve(runs)
        band(ax, x, y, lo, hi, COLORS.get(m), f"{m} ({len(runs)})")
    ax.set_xlabel("frames")
    ax.set_ylabel("running mean return")
    ax.set_title(title)
    ax.legend()
    fig.savefig(path)
    plt.close(fig)
    return path


def performance_profile(scores: dict, path: Path, title: str,
                        xlabel: str = "zero-shot return tau") -> Path:
    """rliable's score distribution: fraction of runs above each return threshold."""
    from rliable import library as rly  # rliable pulls in seaborn and arch: on use only

    plt = _pyplot()
    book_style()
    taus = np.linspace(0, 1, 51)
    prof, cis = rly.create_performance_profile(scores, taus, reps=BOOTSTRAP_REPS)
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    for m in scores:
        band(ax, taus, prof[m], cis[m][0], cis[m][1], COLORS.get(m), m)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of runs > tau")
    ax.set_title(title)
    ax.legend()
    fig.savefig(path)
    plt.close(fig)
    return path
