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


def seed_offset() -> int:
    """``KGRL_SEED_OFFSET`` (default 0): an integer the book adds to every seed it uses.

    A chapter's claims must hold whatever the seeds are; building the book at offsets 0, 1
    and 2 (``scripts/book_seed_offsets.py``) is how a claim is shown not to depend on the
    runs one machine happened to make.
    """
    text = os.environ.get("KGRL_SEED_OFFSET", "0").strip() or "0"
    try:
        offset = int(text)
    except ValueError:
        raise ValueError(f"KGRL_SEED_OFFSET={text!r}: expected an integer") from None
    if not 0 <= offset < 2**31:
        raise ValueError(f"KGRL_SEED_OFFSET={offset}: expected 0 <= offset < 2**31")
    return offset


def seed(base: int) -> int:
    """The seed a chapter uses where its text says ``base``: ``base + seed_offset()``."""
    return int(base) + seed_offset()
