"""Which stored runs' weights (``model.safetensors``) are needed, and which are not.

A run's weights are needed when a stored evaluation or a later experiment reads its
agent: a Table 1-2 agent (its zero-shot numbers can then be re-evaluated without
retraining) and Fig. 4's M1 KIAN agents (``--init-keys``). Everything else can go.
:func:`audit` only reports; deleting is left to the user (and the weights of the Table
1-2 agents trained before this rule are not stored: they need retraining).
"""
from __future__ import annotations

from pathlib import Path

from . import experiments as E
from . import paper as P

WEIGHTS = "model.safetensors"


def needed_folders() -> set[str]:
    """``<home>/<task>/<method>`` folders whose runs' weights are needed."""
    out = set()
    for name in ("table1", "table2"):
        exp = E.get(name)
        for t in exp.tasks:
            if any(not ev.blocked for ev in t.evals):
                for m in t.methods or exp.methods:
                    out.add(f"{t.home or exp.home or exp.name}/{t.label}/{m}")
    # the seeds-that-fail agents: probed by kgrl_min.lab.transfer
    exp = E.get("transfer_seeds")
    for t in exp.tasks:
        out.update(f"{exp.name}/{t.label}/{m}" for m in exp.methods)
    for s in E.FIG4_SETUPS:
        if s.m1 in P.MINIGRID_FRAMES:
            out.add(f"fig3/{s.m1}/kian")
    return out


def audit(root) -> dict[str, list[str]]:
    """"kept": needed and stored; "missing": a finished needed run without weights;
    "unneeded": stored weights no rule asks for (run folders relative to ``root``)."""
    root = Path(root)
    need = needed_folders()
    out = {"kept": [], "missing": [], "unneeded": []}
    for cfg in sorted(root.glob("*/*/*/seed_*/config.json")):
        run = cfg.parent
        rel = run.relative_to(root).as_posix()
        has = (run / WEIGHTS).exists()
        if run.parent.relative_to(root).as_posix() in need:
            out["kept" if has else "missing"].append(rel)
        elif has:
            out["unneeded"].append(rel)
    return out


# --- retraining a run for its weights, with its record kept ---------------------------
#: what goes when a run is superseded: the trainer's and the evaluations' files (the
#: record of them stays in provenance.json, the files themselves in git)
SUPERSEDED_FILES = ("config.json", "metrics.csv", "metrics.csv.gz", "status.json",
                    "eval_*.json", WEIGHTS)
#: the top-level provenance of a training that moves into its superseded record
TRAINING_KEYS = ("commit", "dirty", "versions", "sweep_command", "machine", "train",
                 "finished")


def _scores(ev: dict) -> dict:
    return {k: ev[k] for k in ("return_mean", "success_rate", "episodes") if k in ev}


def supersede(run_dir, reason: str, files_at: str) -> dict:
    """Make the finished run in ``run_dir`` a cell to train again, keeping its record:
    its training's provenance (commit, command, machine, steps), its evaluations'
    scores, ``reason`` and ``files_at`` (the git commit that holds its files) move to
    ``provenance["superseded"]``; its trainer's and evaluations' files go, so that the
    sweep trains and evaluates the cell anew. Returns the new provenance."""
    from ..files import read_json
    from .runs import write_json
    from .steps import now

    run = Path(run_dir)
    prov = read_json(run / "provenance.json")
    if not prov:
        raise ValueError(f"{run}: no provenance.json, nothing to supersede")
    old = {k: prov.pop(k) for k in TRAINING_KEYS if k in prov}
    old["steps"] = prov.get("steps", [])
    old["evals"] = {p.stem[len("eval_"):]: _scores(read_json(p) or {})
                    for p in sorted(run.glob("eval_*.json"))}
    old.update(reason=reason, superseded_at=now(), files_at=files_at)
    prov["steps"] = []
    prov.setdefault("superseded", []).append(old)
    write_json(run / "provenance.json", prov)
    for pattern in SUPERSEDED_FILES:
        for f in run.glob(pattern):
            f.unlink()
    return prov


def supersede_missing(root) -> list[str]:
    """Supersede every finished run whose weights are needed and not stored (``audit``'s
    "missing"), so that ``sweep run table1`` / ``table2`` retrain them with weights.
    Refuses (ValueError naming the first) while such a run's files differ from git's
    HEAD: the record must point at a commit that holds them."""
    import subprocess

    root = Path(root)
    missing = audit(root)["missing"]

    def git(*a):
        return subprocess.run(["git", "-C", str(root), *a], capture_output=True,
                              text=True)

    head = git("rev-parse", "HEAD").stdout.strip()
    for rel in missing:
        changed = git("status", "--porcelain", "--", rel).stdout.strip()
        if not head or changed:
            raise ValueError(f"{root / rel}: not committed as it is (commit it first, "
                             "so that its superseded record names a commit holding it)")
    for rel in missing:
        supersede(root / rel, "retrained to store its weights (a stored evaluation "
                  "reads this agent)", head)
    return missing
