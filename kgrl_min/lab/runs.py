"""The results tree: where a run lives, what its files hold, and what state it is in.

``<results>/<home>/<task>/<method>/seed_<s>/`` holds one run (the cell's folder,
:attr:`kgrl_min.lab.grid.Cell.rel_dir`): the trainer's ``config.json``,
``metrics.csv`` and weights, one ``eval_<name>.json`` per evaluation, the runner's
``provenance.json`` and ``status.json``. While training, the trainer writes to the
cell's ``_train/`` (``TRAIN_DIR``); the runner moves the files up when it has finished.
A finished run's ``metrics.csv`` is stored gzipped (``metrics.csv.gz``, the same bytes
inside, :func:`pack_metrics`); every reader here takes either.

This module owns that layout: the sweep writes through it, the report, the verifier and
the chapters read through it. Every file is written whole or not at all
(:func:`kgrl_min.files.atomic_write`), so a reader sees a consistent snapshot while a
sweep runs.
"""
from __future__ import annotations

import csv
import gzip
import io
import json
import math
import os
import socket
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..files import atomic_write, atomic_write_text, read_json
from ..metrics import finite
from . import experiments as E
from . import grid as G

#: the folder of a cell in which its trainer writes until the training has finished
TRAIN_DIR = "_train"
#: the trainer's log, and the form a finished run stores it in: gzip keeps every byte at
#: about a third of the disk (results/ is committed and must stay under 50 MB)
METRICS, METRICS_GZ = "metrics.csv", "metrics.csv.gz"
#: every state a cell can be in (``status.json``'s, and what the folder shows)
STATES = ("done", "running", "failed", "interrupted", "missing", "blocked", "stale")
#: metrics.csv columns that measure time, not learning (they differ between reruns)
TIMING_COLUMNS = ("fps",)
#: metrics.csv columns of text: a knowledge schedule's set in use and its changes
TEXT_COLUMNS = ("knowledge", "knowledge_change")


def write_json(path: Path, data) -> None:
    """Strict JSON (``null`` where a number is not finite), written atomically."""
    atomic_write_text(path, json.dumps(finite(data), indent=2, allow_nan=False) + "\n")


# --- one run's files -----------------------------------------------------------------
def metrics_file(path) -> Path:
    """The metrics log that ``path`` names: a run folder, or its ``metrics.csv``, which
    may be stored as ``metrics.csv.gz`` (the plain file wins where both exist)."""
    path = Path(path)
    if path.is_dir():
        path = path / METRICS
    if not path.exists() and path.name == METRICS and (path.parent / METRICS_GZ).exists():
        return path.parent / METRICS_GZ
    return path


def has_metrics(run_dir) -> bool:
    return metrics_file(run_dir).exists()


def open_metrics(path):
    """A text handle on a run's metrics log (plain or gzipped), for ``csv``."""
    path = metrics_file(path)
    if path.suffix == ".gz":
        return io.TextIOWrapper(gzip.open(path, "rb"), newline="")
    return open(path, newline="")


def pack_metrics(run_dir) -> bool:
    """Store a finished run's ``metrics.csv`` as ``metrics.csv.gz`` (the same bytes,
    gzip without a name or a time in its header, so that packing is reproducible);
    False when there is no plain file to pack."""
    run_dir = Path(run_dir)
    plain = run_dir / METRICS
    if not plain.exists():
        return False
    data = plain.read_bytes()
    packed = gzip.compress(data, compresslevel=9, mtime=0)
    atomic_write(run_dir / METRICS_GZ, lambda tmp: Path(tmp).write_bytes(packed))
    plain.unlink()
    return True


def read_metrics(path: Path) -> dict[str, np.ndarray]:
    """metrics.csv (or a run folder, or the gzipped log) -> column -> float array (empty
    cells are nan); the text columns (``TEXT_COLUMNS``) as arrays of strings."""
    with open_metrics(path) as fh:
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


def run_state(run_dir: Path) -> str:
    """done / running / failed / interrupted / missing (the runner's status.json)."""
    st = read_json(run_dir / "status.json")
    if st is None:
        return "missing"
    return st.get("state", "missing")


def training_done(run_dir: Path) -> bool:
    """The trainer finished here: its config says so and its metrics were moved up."""
    cfg = read_json(run_dir / "config.json")
    return (bool(cfg) and not cfg.get("interrupted", False)
            and has_metrics(run_dir))


def frames_trained(run: Path) -> int:
    """Frames an unfinished run has trained so far (its partial metrics.csv), else 0."""
    path = run / TRAIN_DIR / "metrics.csv"
    frames = read_metrics(path).get("frames") if path.exists() else None
    return int(frames[-1]) if frames is not None and len(frames) else 0


def load_run(run_dir: Path, task: str, method: str) -> dict:
    """One run as a dict: task, method, seed, dir, config, metrics, evals and
    provenance."""
    seed = G.seed_of(run_dir)
    evals = {}
    for p in sorted(run_dir.glob("eval_*.json")):
        data = read_json(p)
        if data is not None:
            evals[p.stem[len("eval_"):]] = data
    return {"task": task, "method": method, "seed": seed, "dir": str(run_dir),
            "config": read_json(run_dir / "config.json") or {},
            "metrics": read_metrics(run_dir), "evals": evals,
            "provenance": read_json(run_dir / "provenance.json") or {}}


# --- the runs of an experiment -------------------------------------------------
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
    # (the grid changed under it: kgrl_min.lab.grid.mismatch) is left out
    protos = ({c.key[:3]: c for c in E.cells(E.get(experiment))}
              if experiment in E.EXPERIMENTS else {})
    runs = []
    for home, t, m in pairs:
        seeds = sorted((d for d in (root / home / t / m).glob("seed_*")
                        if G.seed_of(d) is not None), key=G.seed_of)
        proto = protos.get((home, t, m))
        loaded = [load_run(d, t, m) for d in seeds if training_done(d)]
        runs += [r for r in loaded
                 if not (proto and G.mismatch(proto, r["provenance"].get("cell")))]
    return runs


def by_method(runs) -> dict[str, list]:
    """method -> its runs, in the order they come."""
    out: dict[str, list] = {}
    for r in runs:
        out.setdefault(r["method"], []).append(r)
    return out


# --- a cell's state ------------------------------------------------------------
def cell_state(out: Path, cell: G.Cell) -> str:
    """This experiment's view of a cell: done needs the training and its evaluations."""
    if cell.blocked:
        return "blocked"
    run = out / cell.rel_dir
    if stale_reason(out, cell):
        return "stale"
    st = read_json(run / "status.json") or {}
    state = st.get("state", "missing")
    if state == "running":
        alive = st.get("host") != socket.gethostname() or _pid_alive(st.get("pid"))
        return "running" if alive else "interrupted"
    if training_done(run) and all((run / f"eval_{e.name}.json").exists()
                                  for e in cell.runnable_evals()):
        return "done"
    if state == "done":  # trained, but this experiment asks for more evaluations
        return "missing"
    return state


def stale_reason(out: Path, cell: G.Cell) -> str | None:
    """Why the run stored in the cell's folder is some other training, or None."""
    prov = read_json(out / cell.rel_dir / "provenance.json") or {}
    return G.mismatch(cell, prov.get("cell"))


def _pid_alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except (TypeError, ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True


def status(out: Path) -> dict:
    """Per experiment: state -> count over its cells (its seeds and seeds on disk)."""
    table = {}
    for name, exp in E.EXPERIMENTS.items():
        cells = E.cells(exp)
        # seeds beyond the experiment's default that a sweep ran (--seeds 10-19) count
        extra = {}
        for c in cells:
            d = out / c.home / c.task / c.method
            for s in d.glob("seed_*") if d.is_dir() else ():
                seed = G.seed_of(s)  # None: a folder of the user's, not a run
                if seed is not None and seed not in exp.seeds:
                    extra[(c.task, c.method, seed)] = replace(c, seed=seed)
        cells += [extra[k] for k in sorted(extra)]
        counts = {s: 0 for s in STATES}
        failed = []
        for c in cells:
            st = cell_state(out, c)
            counts[st] += 1
            if st == "failed":
                st_file = read_json(out / c.rel_dir / "status.json") or {}
                err = (st_file.get("error") or "").strip()
                last = err.splitlines()[-1][:160] if err else ""
                failed.append(f"{c.rel_dir}: {last}")
        table[name] = {"counts": counts, "failed": failed}
    return table
