"""The verdict rules: one module for REPORT.md, the fidelity study, chapters 9-10 and the
README (each calls these functions and states these constants).

* A **value claim** (a number of Tables 1-2): *reproduced* only when equivalence is shown,
  our 95% t-interval over seeds inside paper +- ``DELTA``; *not reproduced* when the
  interval lies wholly outside paper +- ``DELTA``; else *inconclusive*, with the seeds
  that would decide it at the spread measured (:func:`seeds_to_decide`).
* ``DELTA`` is computed from the paper: the median of the margins by which the paper's
  KIAN beats its best baseline in the MiniGrid cells of Tables 1-2 where it leads
  (:func:`paper_margins`). A margin any wider would call "the same" two numbers that
  the paper's own "KIAN is best" claims tell apart.
* A **ranking claim** ("KIAN best", "learns faster", "an option helps") is judged on
  matched seeds only (the seeds both methods have) by rliable's probability of
  improvement with its stratified-bootstrap 95% interval (``BOOTSTRAP_REPS``, rliable's
  default); decided only when the interval excludes 1/2.
* Every verdict needs at least ``SEED_MIN`` seeds per compared method (matched, for a
  ranking); fewer: *not yet run*.
* A verdict that differs between the sampled and the first-finished evaluation of the
  same agents on the same seeds is *protocol-dependent*, reported with both numbers.

The functions return plain data; report.py and the chapters render it.
"""
from __future__ import annotations

import math

import numpy as np

from . import paper as P

#: every verdict a claim can get
VERDICTS = ("reproduced", "not reproduced", "inconclusive", "protocol-dependent",
            "not yet run")
#: seeds per compared method for any verdict (the paper used 10)
SEED_MIN = 5
#: interval level (t-intervals over seeds, bootstrap percentiles)
LEVEL = 0.95
#: rliable's default bootstrap size (``get_interval_estimates(reps=2000)``)
BOOTSTRAP_REPS = 2000
#: "seeds that would decide" are searched up to this many
MAX_SEEDS = 200


# --- the margin ------------------------------------------------------------------------
def paper_margins() -> dict[tuple, float]:
    """(table, train, test) -> paper KIAN minus its best baseline, MiniGrid cells where
    KIAN leads (the cells our CLI runs; Fetch margins are of another scale)."""
    out = {}
    for name, table in (("table1", P.TABLE1), ("table2", P.TABLE2)):
        for (train, test), row in table.items():
            if train in P.FETCH_FRAMES:
                continue
            best = max(v[0] for k, v in row.items() if k != "KIAN")
            if row["KIAN"][0] > best:
                out[(name, train, test)] = round(row["KIAN"][0] - best, 4)
    return out


DELTA = round(float(np.median(list(paper_margins().values()))), 2)


# --- value claims ------------------------------------------------------------------------
def mean_ci(values, level: float = LEVEL) -> tuple[float, float, float]:
    """Mean and its t-interval over seeds."""
    from scipy import stats

    v = np.asarray(values, dtype=float)
    m = float(v.mean())
    if len(v) < 2:
        return m, math.nan, math.nan
    half = float(stats.t.ppf(0.5 + level / 2, len(v) - 1) * v.std(ddof=1)
                 / math.sqrt(len(v)))
    return m, m - half, m + half


def seeds_to_decide(values, paper: float, delta: float = DELTA) -> int | None:
    """The fewest seeds whose t-interval, at the spread of ``values``, would lie inside
    (mean near the paper) or outside paper +- delta; None: more than ``MAX_SEEDS`` (or
    no spread to scale)."""
    from scipy import stats

    v = np.asarray(values, float)
    s, gap = float(v.std(ddof=1)), abs(float(v.mean()) - paper)
    room = delta - gap if gap < delta else gap - delta
    if s == 0 or room <= 0:
        return None
    for n in range(max(len(v), 2), MAX_SEEDS + 1):
        if stats.t.ppf(0.5 + LEVEL / 2, n - 1) * s / math.sqrt(n) < room:
            return n
    return None


def value_verdict(values, paper: float, delta: float = DELTA) -> dict:
    """One value claim: verdict, mean, interval, seeds, delta, seeds that would
    decide (for an inconclusive one)."""
    out = {"paper": paper, "delta": delta, "n": len(values), "mean": None, "lo": None,
           "hi": None, "verdict": "not yet run", "decide": None}
    if len(values) < SEED_MIN:
        return out
    m, lo, hi = mean_ci(values)
    out.update(mean=m, lo=lo, hi=hi)
    if paper - delta <= lo and hi <= paper + delta:
        out["verdict"] = "reproduced"
    elif hi < paper - delta or lo > paper + delta:
        out["verdict"] = "not reproduced"
    else:
        out["verdict"] = "inconclusive"
        out["decide"] = seeds_to_decide(values, paper, delta)
    return out


def value_text(v: dict) -> str:
    if v["mean"] is None:
        return f"{v['n']} seeds (fewer than {SEED_MIN})"
    txt = f"{v['mean']:.3f} [{v['lo']:.3f}, {v['hi']:.3f}] ({v['n']} seeds)"
    if v["verdict"] == "inconclusive":
        txt += ("; more than " + str(MAX_SEEDS) if v["decide"] is None
                else f"; about {v['decide']}") + " seeds would decide"
    return txt


def protocol_verdict(sampled: dict, first: dict) -> str:
    """The verdict of a cell given the same agents under both protocols (same seeds)."""
    a, b = sampled["verdict"], first["verdict"]
    return a if a == b or "not yet run" in (a, b) else "protocol-dependent"


def equivalence(diffs, delta: float = DELTA) -> dict:
    """Paired differences (one per matched seed): "same" when their t-interval lies in
    +- delta, "differs" when outside it, else "undecided"."""
    v = value_verdict(diffs, 0.0, delta)
    v["verdict"] = {"reproduced": "same", "not reproduced": "differs",
                    "inconclusive": "undecided"}.get(v["verdict"], v["verdict"])
    return v


def below(values, threshold: float) -> str:
    """"below" / "above" when the t-interval excludes ``threshold``, else "undecided";
    "too few seeds" under SEED_MIN."""
    if len(values) < SEED_MIN:
        return "too few seeds"
    _, lo, hi = mean_ci(values)
    return "below" if hi < threshold else "above" if lo > threshold else "undecided"


# --- ranking claims ----------------------------------------------------------------------
def matched(a: dict, b: dict) -> list:
    """The seeds both ``a`` and ``b`` (seed -> score) have."""
    return sorted(set(a) & set(b))


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 per task, averaged over tasks: ``x`` (..., n_x, tasks),
    ``y`` (..., n_y, tasks) -> (...)."""
    gt = (x[..., :, None, :] > y[..., None, :, :]).mean(axis=(-3, -2))
    eq = (x[..., :, None, :] == y[..., None, :, :]).mean(axis=(-3, -2))
    return (gt + 0.5 * eq).mean(-1)


def poi_interval(x, y, seed: int = 0, reps: int | None = None):
    """rliable's probability of improvement P(X > Y) of runs ``x`` (n_x, tasks) over
    ``y`` (n_y, tasks) with the percentile 95% interval of a stratified bootstrap (runs
    resampled within each task). Vectorised: rliable's loop takes ~25 s per pair here
    (tests/test_fidelity_report.py checks the point estimate against rliable's)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.ndim == 1:
        x, y = x[:, None], y[:, None]
    reps = reps or BOOTSTRAP_REPS
    g = np.random.default_rng(seed)
    tasks = np.arange(x.shape[1])
    ix = g.integers(0, len(x), size=(reps, len(x), x.shape[1]))
    iy = g.integers(0, len(y), size=(reps, len(y), y.shape[1]))
    boot = _poi(x[ix, tasks], y[iy, tasks])
    lo, hi = np.percentile(boot, [100 * (1 - LEVEL) / 2, 100 * (1 + LEVEL) / 2])
    return float(_poi(x, y)), float(lo), float(hi)


def poi_matched(a: dict, b: dict):
    """(P, lo, hi, seeds) of ``a`` over ``b`` (seed -> score or list of scores) on
    their matched seeds; None under SEED_MIN matched seeds."""
    seeds = matched(a, b)
    if len(seeds) < SEED_MIN:
        return None
    x = np.array([np.atleast_1d(a[s]) for s in seeds], float)
    y = np.array([np.atleast_1d(b[s]) for s in seeds], float)
    return (*poi_interval(x, y), seeds)


def rank(effect) -> str:
    """"better" (interval above 1/2), "worse" (below), "undecided"; "too few runs"."""
    if effect is None:
        return "too few runs"
    return "better" if effect[1] > 0.5 else "worse" if effect[2] < 0.5 else "undecided"


def versus(effects: dict, kian_learns: bool, any_learns: bool) -> str:
    """"KIAN learns faster than every other method": a task nothing compared learns
    (``any_learns`` False) is inconclusive; else not reproduced when some P interval
    lies below 1/2, reproduced when every one lies above it and KIAN learns the task,
    inconclusive otherwise; a method under SEED_MIN matched seeds (and no interval
    below), not yet run."""
    ranks = [rank(e) for e in effects.values()]
    if not ranks or (not any_learns and "too few runs" in ranks):
        return "not yet run"
    if not any_learns:  # which failure has the larger area is not evidence either way
        return "inconclusive"
    if "worse" in ranks:
        return "not reproduced"
    if "too few runs" in ranks:
        return "not yet run"
    return "reproduced" if all(r == "better" for r in ranks) and kian_learns \
        else "inconclusive"


def most(cells: list[str]) -> str:
    """"KIAN best in most cells" from per-cell ranks ("better" on every baseline,
    "worse" on some, else "undecided")."""
    if not cells:
        return "not yet run"
    best = sum(c == "better" for c in cells)
    open_ = sum(c == "undecided" for c in cells)
    if 2 * best > len(cells):
        return "reproduced"
    return "not reproduced" if 2 * (best + open_) <= len(cells) else "inconclusive"


# --- what changed ------------------------------------------------------------------------
def report_verdicts(text: str) -> dict[str, str]:
    """claim id -> verdict from a REPORT.md's claims table (``| id | ... | **v** |``),
    and ``fidelity/<method>`` -> verdict from its fidelity table."""
    out = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 5 or not cells[-1].startswith("**"):
            continue
        if "/" in cells[0] and " " not in cells[0]:  # a claim id
            out[cells[0]] = cells[-1].strip("*")
        elif cells[1].startswith("`") and cells[1].endswith("`"):
            # the fidelity table's row (the first table with the method's row)
            out.setdefault("fidelity/" + cells[1].strip("`"), cells[-1].strip("*"))
    return out


def changes(old: dict[str, str], new: dict[str, str]) -> list[tuple[str, str, str]]:
    """(claim id, old verdict, new verdict) for each claim whose verdict changed (a claim
    new to ``new`` counts from "absent", unless it is still "not yet run")."""
    return [(cid, old.get(cid, "absent"), v) for cid, v in new.items()
            if old.get(cid, "absent") != v
            and not (cid not in old and v == "not yet run")]


def rules_markdown() -> list[str]:
    """The rules with their numbers, as REPORT.md and chapter 9 state them."""
    margins = paper_margins()
    listed = ", ".join(f"{tr} -> {te} {m:.2f}" for (_, tr, te), m in margins.items())
    return [
        f"* **Value claims** (a number of Tables 1-2): *reproduced* only when our "
        f"{LEVEL:.0%} t-interval over seeds lies inside paper ± δ; *not reproduced* "
        "when it lies wholly outside paper ± δ; otherwise *inconclusive*, with the "
        "seeds that would decide it at the spread measured.",
        f"* **δ = {DELTA}**: the median of the margins by which the paper's KIAN beats "
        f"its best baseline in the MiniGrid cells where it leads ({listed}). A wider "
        "margin would call \"the same\" two numbers that the paper's own \"KIAN is "
        "best\" claims tell apart.",
        "* **Ranking claims** (\"KIAN best\", \"learns faster\", \"an option helps\"): "
        "matched seeds only (the seeds both methods have), by rliable's probability "
        f"of improvement with a stratified-bootstrap {LEVEL:.0%} interval of "
        f"{BOOTSTRAP_REPS} resamples (rliable's default); decided only when the "
        "interval excludes 1/2. \"Learns faster\" on a task no compared method learns "
        "(running return 0.5 in half its seeds) is *inconclusive*.",
        f"* **Seeds**: at least {SEED_MIN} per compared method (matched, for a "
        "ranking) for any verdict; fewer: *not yet run*. The paper used 10.",
        "* **App. F**: judged on final return and on sample efficiency (AUC), each "
        "knowledge set minus the 2 relevant programs on the same seed, the "
        "differences' interval inside ± δ (*same*) or outside it (*differs*); frames "
        "to 0.9 reported beside them.",
        "* **Protocol**: where the same agents also have first-finished evaluations, "
        "a cell whose verdict differs between the protocols on the same seeds is "
        "*protocol-dependent*, with both numbers.",
    ]
