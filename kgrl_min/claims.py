"""Claims a chapter checks, each with the evidence it needs.

Budgets change sizes, never which checks run. A check that is only meaningful with enough data
(a learning curve needs finished episodes, a comparison needs frames) states that quantity:
``Claims.check`` asserts the claim whenever the run has at least that much evidence and, when it
has less, records that the claim was *not tested at this size* and says so in the chapter's
output, never silently. Every value is NaN-safe: a quantity that is NaN (no episode finished
yet) counts as no evidence, never as a pass or a failure.

The recorded outcomes feed the chapter's prose (``Claims.markdown``), so the text never states
a verdict that the run did not reach.
"""
from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass

import numpy as np


@dataclass
class Claim:
    name: str
    status: str  # "holds" | "not tested at this size"
    have: float
    need: float
    unit: str
    detail: str


class ClaimFailed(AssertionError):
    """A claim was tested with enough evidence and did not hold."""


class Claims:
    """The claims of one chapter, in the order they were checked."""

    def __init__(self):
        self.items: list[Claim] = []

    def check(self, name: str, holds, *, have, need, unit: str, detail: str = "") -> None:
        """Assert ``holds`` when ``have >= need`` (evidence counted in ``unit``).

        ``holds`` may be a bool or a zero-argument callable (evaluated only with enough
        evidence, so it may use values that are NaN at small sizes). Nothing is returned (a
        notebook would print it); ``tested(name)`` says whether the claim was tested.
        """
        have_f = float(have) if have is not None else math.nan
        if not math.isfinite(have_f) or have_f < need:
            self.items.append(Claim(name, "not tested at this size", have_f, need, unit, detail))
            _say(f"claim not tested at this size: {name} (needs {need:g} {unit}, "
                 f"has {0 if not math.isfinite(have_f) else have_f:g})")
            return None
        ok = holds() if callable(holds) else holds
        if ok is None or (isinstance(ok, float) and math.isnan(ok)):
            raise ClaimFailed(f"{name}: the check returned {ok!r} with enough evidence")
        if not bool(ok):
            raise ClaimFailed(f"claim failed: {name} ({detail})" if detail else f"claim failed: {name}")
        self.items.append(Claim(name, "holds", have_f, need, unit, detail))
        _say(f"claim holds: {name}" + (f" ({detail})" if detail else ""))
        return None

    def tested(self, name: str) -> bool:
        return any(c.name == name and c.status == "holds" for c in self.items)

    def markdown(self) -> str:
        """A Markdown table of every claim checked so far, with its evidence."""
        rows = ["| claim | evidence needed | evidence in this build | outcome |",
                "|---|---:|---:|---|"]
        for c in self.items:
            have = "none" if not math.isfinite(c.have) else f"{c.have:g} {c.unit}"
            outcome = "holds" + (f" ({c.detail})" if c.detail else "") if c.status == "holds" \
                else "not tested at this size"
            rows.append(f"| {c.name} | {c.need:g} {c.unit} | {have} | {outcome} |")
        return "\n".join(rows)


def _say(text: str) -> None:
    # printed lines stay within the book's 88 columns
    print(textwrap.fill(text, width=88, subsequent_indent="    "))


def finite_mean(values) -> float:
    """Mean of the finite entries (NaN when there is none)."""
    a = np.asarray(list(values), dtype=float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else math.nan


def first_with_episodes(history, n_episodes: int):
    """The first update row of a PPO history after which at least ``n_episodes`` episodes had
    finished (None if none did): its running mean return is then a mean over real episodes."""
    return next((r for r in history if r.get("episodes", 0) >= n_episodes
                 and math.isfinite(r["return_mean"])), None)


def history(metrics: dict, cols) -> list[dict] | None:
    """A stored run's metrics (column -> array, as the lab reads ``metrics.csv``) as the
    rows ``kgrl_min.ppo.train`` returns for a live run, so that one measurement reads
    both; None when a column of ``cols`` is missing."""
    if not all(c in metrics for c in cols):
        return None
    rows = [dict(zip(cols, row)) for row in zip(*(metrics[c] for c in cols))]
    return [{**r, "frames": int(r["frames"])} if "frames" in r else r for r in rows]


def early_and_late(group: dict, n_early: int):
    """``group``: method -> list of histories (one per seed; rows with "frames",
    "episodes", "return_mean", "w_inner").

    Returns the first frame count at which every run had finished ``n_early`` episodes
    (None if there is none) and, per method, the running mean return there, that of the
    last 3 updates and the inner weight of the last 3 updates, each a NaN-safe mean over
    the method's runs (NaN: no evidence)."""
    ok = [{r["frames"] for r in h if r["episodes"] >= n_early}
          for hs in group.values() for h in hs]
    common = sorted(set.intersection(*ok)) if ok else []
    at = common[0] if common else None
    early = {m: finite_mean(r["return_mean"] for h in hs for r in h if r["frames"] == at)
             for m, hs in group.items()}
    late = {m: finite_mean(finite_mean(r["return_mean"] for r in h[-3:]) for h in hs)
            for m, hs in group.items()}
    w_end = {m: finite_mean(finite_mean(r["w_inner"] for r in h[-3:]) for h in hs)
             for m, hs in group.items()}
    return at, early, late, w_end


def paper_verdict(claim: dict) -> str:
    """One sentence on a claim of the paper judged on the stored runs (a row of
    ``kgrl_min.lab.paper_claims.claims``): the claim, its verdict, our number."""
    return (f"{claim['claim']} **{claim['verdict']}**"
            + (f" (ours: {claim['ours']})." if claim["ours"] else "."))
