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
