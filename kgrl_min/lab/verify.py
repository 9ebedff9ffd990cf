"""Re-derive stored runs at HEAD: ``python -m kgrl_min.sweep verify DIR``.

Each run is trained again from the training command its provenance recorded (and, unless
``train_only``, evaluated again from its evaluation commands) in a scratch folder, then
compared with what is stored. One outcome per run:

* ``bit-identical``: every metrics.csv cell but the timing columns and every evaluation's
  return equal the stored ones;
* ``drifted``: not identical although the run was made under the current numeric pins
  (its config.json has ``numerics``, portable) on the same CPU class (x86-64 with AVX2,
  the class the pins make equal): the code changed what it computes;
* for a run from older numerics (no ``numerics`` in its config.json) or another CPU
  class, bits are not promised; ``within distribution`` when each of the rerun's k
  scores (final return, AUC, each evaluation's mean return) lies inside the prediction
  interval of the stored seeds of its cell at level 1 - 0.05 / k, mean +- t(1 - 0.025 /
  k, n-1) * s * sqrt(1 + 1/n), else ``drifted``; with fewer than ``MIN_SEEDS`` stored
  seeds, ``too few seeds``. A new seed of the same distribution falls in one such
  interval with probability 1 - 0.05 / k, so (Bonferroni) a run that did not drift is
  flagged with probability at most 5% however many scores it has; at 95% per score, a
  run with 5 scores would be flagged by chance up to 23% of the time;
* ``failed``: the rerun did not finish (its error is kept).

Data first: :func:`verify_run` returns a dict per run; the CLI prints them.
"""
from __future__ import annotations

import concurrent.futures as cf
import csv
import math
import random
import shlex
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from .. import numerics
from ..files import read_json
from .runs import (TIMING_COLUMNS, TRAIN_DIR, load_run, open_metrics, run_state,
                   training_done, write_json)
from .stats import auc, eval_score, final_return
from .steps import REPO, STOPPER, child_env, last_json

#: a distribution test needs this many stored seeds of the run's cell
MIN_SEEDS = 3
#: the family-wise level of a run's prediction intervals (each of k scores: 1 - 0.05/k)
LEVEL = 0.95
OUTCOMES = ("bit-identical", "within distribution", "drifted", "too few seeds",
            "failed")


def finished_runs(root: Path) -> list[Path]:
    """Every finished run folder under ``root`` (status done, training complete)."""
    return [p.parent for p in sorted(root.glob("*/*/*/seed_*/provenance.json"))
            if run_state(p.parent) == "done" and training_done(p.parent)]


def pick(root: Path, sample: int | None = None, cells=None, max_frames=None,
         seed: int = 0) -> list[Path]:
    """The runs to verify: ``cells`` (folders relative to ``root``), else a random
    ``sample`` (seeded) of the finished runs of at most ``max_frames`` frames."""
    if cells:
        return [root / c for c in cells]
    runs = finished_runs(root)
    if max_frames:
        runs = [r for r in runs
                if (read_json(r / "config.json") or {}).get("frames", 0) <= max_frames]
    return sorted(random.Random(seed).sample(runs, min(sample or 1, len(runs))))


def _steps(prov: dict, kind: str) -> list[dict]:
    return [s for s in prov.get("steps", []) if s.get("kind", "").startswith(kind)]


def _argv(command: str, python: str, replace: dict) -> list[str]:
    """A recorded command as argv: ``python`` -> this interpreter, paths replaced."""
    words = shlex.split(command)
    return [python if w == "python" else replace.get(w, w) for w in words]


def same_class(config: dict) -> bool:
    """The run was made under the portable pins on a CPU of this machine's class."""
    stored = config.get("numerics") or {}
    now = numerics.state()
    cpu = stored.get("cpu") or {}
    return bool(stored.get("portable") and now["portable"]
                and cpu.get("machine") == now["cpu"]["machine"]
                and cpu.get("avx2") and now["cpu"]["avx2"])


def _metric_rows(path: Path) -> list[dict]:
    with open_metrics(path) as fh:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS}
                for row in csv.DictReader(fh)]


def prediction_interval(values, level: float = LEVEL) -> tuple[float, float]:
    from scipy import stats

    v = np.asarray(values, float)
    n = len(v)
    half = stats.t.ppf(0.5 + level / 2, n - 1) * v.std(ddof=1) * math.sqrt(1 + 1 / n)
    return float(v.mean() - half), float(v.mean() + half)


def scores(run_dir: Path, evals) -> dict[str, float]:
    """final return, AUC and each named evaluation's mean return of a run folder."""
    run = load_run(run_dir, "", "")
    out = {"final return": final_return(run), "AUC": auc(run)}
    for name in evals:
        v = eval_score(run, name)
        if v is not None:
            out[f"eval {name}"] = v
    return out


def distribution_test(stored_dir: Path, rerun: dict[str, float]) -> dict:
    """Each rerun score against the prediction interval of the stored seeds of the
    cell (every finished seed folder beside ``stored_dir``)."""
    seeds = [d for d in sorted(stored_dir.parent.glob("seed_*")) if training_done(d)]
    per = [scores(d, [k[5:] for k in rerun if k.startswith("eval ")]) for d in seeds]
    out = {}
    tested = [k for k in rerun if sum(k in p for p in per) >= MIN_SEEDS]
    level = 1 - (1 - LEVEL) / max(len(tested), 1)  # Bonferroni over the run's scores
    for k, v in rerun.items():
        vals = [p[k] for p in per if k in p]
        if len(vals) < MIN_SEEDS:
            out[k] = (v, None, None, len(vals), None)
            continue
        lo, hi = prediction_interval(vals, level)
        out[k] = (v, lo, hi, len(vals), lo - 1e-12 <= v <= hi + 1e-12)
    return out


def verify_run(run_dir: Path, scratch: Path, train_only: bool = False,
               python: str | None = None) -> dict:
    """Re-run one stored run in ``scratch`` and compare (module doc)."""
    python = python or sys.executable
    prov = read_json(run_dir / "provenance.json") or {}
    config = read_json(run_dir / "config.json") or {}
    row = {"run": str(run_dir), "numerics": "numerics" in config,
           "same_class": same_class(config), "outcome": "failed", "error": None}
    train = [s for s in _steps(prov, "train") if s["kind"] == "train"]
    if not train:
        row["error"] = "no training command recorded"
        return row
    new = scratch / run_dir.name
    shutil.rmtree(new, ignore_errors=True)
    tdir = new / TRAIN_DIR
    words = shlex.split(train[-1]["command"])
    old_out = words[words.index("--out") + 1]
    env = child_env(str(REPO))
    rc, _, err, wall = STOPPER.run(_argv(train[-1]["command"], python,
                                         {old_out: str(tdir)}), str(REPO), env)
    row["train_wall_s"] = round(wall, 1)
    if rc != 0:
        row["error"] = f"train exited {rc}: {err.strip()[-400:]}"
        return row
    for f in tdir.iterdir():
        f.replace(new / f.name)
    evals = []
    if not train_only:
        for s in _steps(prov, "eval_"):
            name = s["kind"][len("eval_"):]
            if not (run_dir / f"eval_{name}.json").exists():
                continue
            old_dir = shlex.split(s["command"])[3]
            rc, out, err, _ = STOPPER.run(_argv(s["command"], python,
                                                {old_dir: str(new)}), str(REPO), env)
            data = last_json(out) if rc == 0 else None
            if data is None:
                row["error"] = f"eval {name} exited {rc}: {err.strip()[-400:]}"
                return row
            write_json(new / f"eval_{name}.json", data)
            evals.append(name)
    same = _metric_rows(new) == _metric_rows(run_dir)
    for name in evals:
        a = read_json(new / f"eval_{name}.json") or {}
        b = read_json(run_dir / f"eval_{name}.json") or {}
        same = same and a.get("return_mean") == b.get("return_mean")
    row["evals"] = evals
    if same:
        row["outcome"] = "bit-identical"
        return row
    if row["numerics"] and row["same_class"]:
        row["outcome"] = "drifted"
        row["error"] = "not bit-identical under the current pins on the same CPU class"
        return row
    test = distribution_test(run_dir, scores(new, evals))
    row["test"] = {k: list(v) for k, v in test.items()}
    if any(v[4] is None for v in test.values()):
        row["outcome"] = "too few seeds"
    else:
        row["outcome"] = ("within distribution" if all(v[4] for v in test.values())
                          else "drifted")
    return row


def verify(root: Path, runs: list[Path], train_only: bool = False, jobs: int = 1,
           scratch: Path | None = None, log=print) -> list[dict]:
    """:func:`verify_run` for each of ``runs`` (``jobs`` at once), in a scratch folder
    deleted afterwards unless given."""
    own = scratch is None
    scratch = Path(scratch or tempfile.mkdtemp(prefix="kgrl_verify_"))
    try:
        with cf.ThreadPoolExecutor(max_workers=jobs) as pool:
            futs = [pool.submit(verify_run, r, scratch / r.relative_to(root).parent,
                                train_only) for r in runs]
            rows = []
            for r, f in zip(runs, futs):
                row = f.result()
                row["run"] = r.relative_to(root).as_posix()
                log(f"{row['outcome']:20s} {row['run']}"
                    + (f": {row['error']}" if row.get("error") else ""))
                rows.append(row)
    finally:
        if own:
            shutil.rmtree(scratch, ignore_errors=True)
    return rows
