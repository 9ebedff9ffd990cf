"""Can MultiRoom-N4-S5 and KeyCorridorS3R2 rank methods? (issue 29 (a), (b))

Two numbers decide it, beside the sweep's own runs (REPORT.md's sparse-reward table):

* the **oracle bound** (``scripts/oracle_bound.py`` ->
  ``results/oracle/oracle_bound.json``): a phase oracle that hands each step to the one
  program that fits the task's phase. It learns nothing, so it says whether the
  programs, as we read them, can solve the task at all;
* the **paper's PPO code base** (``benchmarks/peer_ppo.py --impls torch_ac --out
  results/peer_ppo``): torch-ac with rl-starter-files' settings at the paper's frames,
  so that "nothing learns it" is not a bug of our PPO alone.

A task can rank methods when at least one compared method learns it (a running return
of ``LEARNED`` in at least half its seeds, the rule of the claims' "learns faster");
otherwise every comparison there is a tie of failures.
"""
from __future__ import annotations

import math
from pathlib import Path

from ..files import read_json
from . import paper as P
from .runs import has_metrics, load_runs, read_metrics
from .stats import LEARNED, final_return, frames_to, learns, mean_ci_text

TASKS = ("MultiRoom-N4-S5", "KeyCorridorS3R2")
ORACLE = Path("oracle") / "oracle_bound.json"
PEER = "peer_ppo"  # results/peer_ppo/<env id>/torch_ac/seed_<s>/
PEER_IMPL = "torch_ac"


def oracle_rows(root, task: str) -> list[dict]:
    """The stored oracle rows of ``task`` (every view, program reading and action set)."""
    data = read_json(Path(root) / ORACLE) or {}
    return [r for r in data.get("rows", []) if r["task"] == task]


def peer_runs(root, task: str) -> list[dict]:
    """torch-ac's finished runs on ``task`` as run dicts (``metrics``, ``seed``,
    ``provenance``) that :mod:`kgrl_min.lab.stats` reads like the sweep's."""
    base = Path(root) / PEER / P.mg(task) / PEER_IMPL
    runs = []
    for d in sorted(base.glob("seed_*"), key=lambda p: int(p.name[5:])):
        if (d / "DONE").exists() and has_metrics(d):
            m = read_metrics(d)
            # torch-ac's "episodes" counts one update's log, not the run's episodes
            m.pop("episodes", None)
            runs.append({"seed": int(d.name[5:]), "metrics": m,
                         "provenance": read_json(d / "provenance.json") or {}})
    return runs


def compared(root, task: str) -> dict[str, list]:
    """Every method whose runs bear on the task: fig3's, and torch-ac's PPO."""
    out = {m: load_runs(root, "fig3", task, m) for m in P.MINIGRID_METHODS}
    out["torch-ac PPO"] = peer_runs(root, task)
    return {m: runs for m, runs in out.items() if runs}


#: stored variants outside Fig. 3 that show whether the task is learnable at all
#: (label, experiment, method): eq. 3 (fig5) and the entropy bonus on pi_in (fidelity)
VARIANTS = (("fig5's kian_naive (eq. 3)", "fig5", "kian_naive"),
            ("kian_inner_entropy", "fidelity", "kian_inner_entropy"),
            ("kian_naive_inner_entropy", "fidelity", "kian_naive_inner_entropy"))


def verdict(root, task: str) -> dict:
    """Whether ``task`` can rank methods, with what decides it: which compared methods
    learn it, which variants do, and the oracle's best rows (programs only, and with
    the drop step that no program has)."""
    by = compared(root, task)
    learners = [m for m, runs in by.items() if learns(runs)]
    variants = [label for label, exp, m in VARIANTS
                if learns(load_runs(root, exp, task, m))]
    rows = oracle_rows(root, task)

    def best(drop):
        return max((r for r in rows if r["drop_step"] == drop),
                   key=lambda r: r["success_rate"], default=None)

    return {"task": task, "methods": sorted(by), "learners": learners,
            "variants": variants, "can_rank": bool(learners),
            "oracle_best": best(False), "oracle_drop": best(True)}


def _peer_cell(runs) -> str:
    if not runs:
        return "not run"
    hits = sum(math.isfinite(frames_to(r, LEARNED)) for r in runs)
    return f"{mean_ci_text([final_return(r) for r in runs])}, {hits} reach {LEARNED}"


def _oracle_text(o: dict) -> str:
    return (f"view {o['view_size']}x{o['view_size']}, {o['conditions']} programs, "
            f"{o['actions']} actions: {o['success_rate']:.2f} of {o['episodes']} "
            "episodes")


def sentence(v: dict) -> str:
    """The computed sentence of one task's verdict."""
    task, o, d = v["task"], v["oracle_best"], v["oracle_drop"]
    bound = ("no oracle row is stored" if o is None
             else f"the programs alone, switched by phase, succeed at best in "
                  f"{_oracle_text(o)}")
    if d is not None:
        bound += f" (with a drop step that no program has: {_oracle_text(d)})"
    if v["can_rank"]:
        verb = "learns" if len(v["learners"]) == 1 else "learn"
        head = (f"{task} can rank methods: {', '.join(v['learners'])} {verb} it (a "
                f"running return of {LEARNED} in half the seeds or more)")
    else:
        head = (f"{task} cannot rank methods at the paper's frames: none of the "
                f"{len(v['methods'])} compared methods ({', '.join(v['methods'])}) "
                f"learns it in half its seeds, so every comparison there is a tie of "
                "failures")
    learnable = (f"; of the variants, {', '.join(v['variants'])} "
                 f"{'learns' if len(v['variants']) == 1 else 'learn'} it"
                 if v["variants"] else "; no stored variant learns it either")
    return f"{head}{learnable}; {bound}."


def section(root) -> list[str]:
    """REPORT.md's section: the oracle rows, torch-ac's runs and one computed sentence
    per task; [] when neither the oracle nor a peer run is stored."""
    if not any(oracle_rows(root, t) or peer_runs(root, t) for t in TASKS):
        return []
    lines = ["## Can the sparse tasks rank methods?", "",
             "The knowledge's own upper bound (`python scripts/oracle_bound.py`: each step "
             "goes to the program that fits the task's phase, 100 episodes, no learning) "
             "and the paper's PPO code base at the paper's frames (`python "
             "benchmarks/peer_ppo.py --impls torch_ac --out results/peer_ppo`), beside "
             "fig3's methods. A task ranks methods only when one of them learns it.", "",
             "| task | view | programs | actions | drop step | oracle success | "
             "oracle return |", "|---|---|---|---|---|---|---|"]
    for t in TASKS:
        for r in oracle_rows(root, t):
            lines.append(f"| {t} | {r['view_size']}x{r['view_size']} | {r['conditions']} "
                         f"| {r['actions']} | {'yes' if r['drop_step'] else 'no'} | "
                         f"{r['success_rate']:.2f} | {r['return_mean']:.2f} |")
    lines += ["", "| task | frames | torch-ac PPO: final return, seeds reaching "
              f"{LEARNED} |", "|---|---|---|"]
    for t in TASKS:
        lines.append(f"| {t} | {P.MINIGRID_FRAMES[t]:,} | {_peer_cell(peer_runs(root, t))}"
                     " |")
    lines += [""]
    for t in TASKS:
        lines += [f"* {sentence(verdict(root, t))}"]
    src = read_json(Path(root) / ORACLE) or {}
    prov = src.get("provenance") or {}
    peer = [r["provenance"] for t in TASKS for r in peer_runs(root, t)]
    commits = sorted({p.get("commit", "?") for p in peer})
    lines += ["", f"Source: results/{ORACLE.as_posix()} (commit "
              f"{str(prov.get('commit', '?'))[:7]}, {str(prov.get('date', '?'))[:10]}); "
              f"results/{PEER}/ ({len(peer)} runs"
              + (f", commit {', '.join(commits)}" if commits else "") + ").", ""]
    return lines
