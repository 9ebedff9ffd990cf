"""What is left to run, and what it costs: core-hours priced from the stored runs' own
frames/s.

A stored run's rate (provenance ``train.frames_per_s``) already holds whatever else
shared the machine while it ran (sweeps here run two at a time), so pricing the rest at
the median of those rates says what the rest will take on this machine, not on an idle
one. The results README shows :func:`compute_left_markdown`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..files import read_json
from . import experiments as E
from .runs import cell_state, frames_trained, training_done


def preset(train_args) -> str | None:
    """The ``--preset`` a cell's training passes, or None."""
    args = list(train_args)
    return args[args.index("--preset") + 1] if "--preset" in args else None


def measured_fps(root: Path) -> dict:
    """(env id, method, --preset) -> median training frames/s over the stored finished
    runs.

    The method is part of the key because it sets most of the cost: BC's supervised
    epochs run several times faster than any PPO actor on the same env."""
    rates: dict = {}
    for prov_path in root.glob("*/*/*/seed_*/provenance.json"):
        prov = read_json(prov_path) or {}
        fps = (prov.get("train") or {}).get("frames_per_s")
        cell = prov.get("cell") or {}
        if fps and cell.get("env") and training_done(prov_path.parent):
            kind = preset(cell.get("train_args") or ())
            key = (cell["env"], cell.get("method"), kind)
            rates.setdefault(key, []).append(float(fps))
    return {k: float(np.median(v)) for k, v in rates.items()}


def rate(fps: dict, env: str, method: str, kind: str | None,
         base: str | None = None) -> float | None:
    """The frames/s to price a cell with preset ``kind``: its own (env, method, preset)
    if measured. Else, on MiniGrid without a preset, where the nets and not the grid set
    the cost: the method's median over the MiniGrid envs; for a variant never run
    (``base``: the trainer's --method it runs, e.g. ``kian`` for ``kian_t0.5``), the
    base method's rate by these same rules; then the median of every MiniGrid rate.
    Elsewhere (Fetch): any method's median on the env and preset. None when nothing
    applies (unmeasured)."""
    def median(keep):
        v = [r for (e, m, p), r in fps.items() if keep(e, m, p)]
        return float(np.median(v)) if v else None

    def plain(e, p):
        return e.startswith("MiniGrid-") and p is None

    if (env, method, kind) in fps:
        return fps[(env, method, kind)]
    if not plain(env, kind):
        return median(lambda e, m, p: e == env and p == kind)
    found = median(lambda e, m, p: m == method and plain(e, p))
    if found is None and base and base != method:
        return rate(fps, env, base, kind)
    return found if found is not None else median(lambda e, m, p: plain(e, p))


def compute_left(root, first=None) -> dict:
    """Per experiment (and ``"all"``, each run counted once): trainings still to do at
    its default seeds (only the ``first`` of them if given), their frames, and the
    core-hours they need.

    Hours use :func:`measured_fps` for the cell's env, method and preset, with the
    fallbacks of :func:`rate`. Cells with no rate at all count in ``unmeasured``.
    A cell whose training is done but an evaluation is missing needs no frames."""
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
            frames = 0 if training_done(run) else max(0, c.frames - frames_trained(run))
            fs = rate(fps, c.env, c.method, preset(c.train_args), c.cli_method)
            part = {"runs": int(frames > 0), "frames": frames,
                    "hours": frames / fs / 3600 if fs and frames else 0.0,
                    "unmeasured": int(frames > 0 and not fs)}
            for k, v in part.items():
                row[k] += v
            # a run that fig3, fig5 and the tables share is one training, counted once
            seen[c.rel_dir] = part
        out[name] = row
    out["all"] = {k: sum(p[k] for p in seen.values())
                  for k in ("runs", "frames", "hours", "unmeasured")}
    return out


def compute_left_markdown(root) -> list[str]:
    """The results README's table of :func:`compute_left` (first 5 seeds, all)."""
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
        "stored runs with the same env, method and preset (`kgrl_min.lab.cost."
        "measured_fps`; where a MiniGrid env has no run of that method yet, the "
        "method's median over the other MiniGrid envs; for a fidelity variant run "
        "nowhere yet, its base method's rate), one core per "
        "run as the sweep runs them; divide by the cores (or Ray workers) for wall "
        "hours. Unmeasured: no stored run has that env and preset (Fetch at `--preset "
        "paper`), so there is no rate to use. Experiments share runs (fig3's are Table "
        "1-2's and Fig. 5's too); the last row counts each once.", ""]
