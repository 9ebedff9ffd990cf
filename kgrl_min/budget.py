"""The book's budget switch: ``KGRL_BUDGET`` = ``smoke`` | ``tutorial`` | ``paper``.

``smoke``: seconds per chapter (CI checks that everything runs); ``tutorial`` (default): minutes
on a laptop CPU, where learning visibly happens; ``paper``: the paper's frames and seeds.
"""
from __future__ import annotations

import os

BUDGETS = ("smoke", "tutorial", "paper")


def current_budget(default: str = "tutorial") -> str:
    budget = os.environ.get("KGRL_BUDGET", default)
    if budget not in BUDGETS:
        raise ValueError(f"KGRL_BUDGET={budget!r}: choose one of {', '.join(BUDGETS)}")
    return budget
