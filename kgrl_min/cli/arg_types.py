"""argparse ``type=`` functions shared by every command line (train, evaluate, sweep),
and the check of a task id that train and evaluate share.

Each type turns one bad value into argparse's one-line error (exit status 2) instead of
a traceback later, and names what it expected.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..envs import FETCH_IDS
from .errors import UsageError

#: the seeds every command line takes: 0 <= seed < SEED_LIMIT (numpy takes seeds below
#: 2**32, and the trainers seed their envs and evaluations at small offsets from the
#: seed)
SEED_LIMIT = 2**31


def positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer, got {text!r}"
        ) from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def count(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 0 or a positive integer, got {text!r}"
        ) from None
    if v < 0:
        raise argparse.ArgumentTypeError(
            f"expected 0 or a positive integer, got {text!r}"
        )
    return v


def minutes(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected minutes (a number >= 0), got {text!r}"
        ) from None
    # "nan" parses as a float and fails every comparison: `not v >= 0` catches it
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(
            f"expected minutes (a number >= 0), got {text!r}"
        )
    return v


def seed(text):
    try:
        v = int(text)
    except ValueError:
        v = None
    if v is None or not 0 <= v < SEED_LIMIT:
        raise argparse.ArgumentTypeError(
            f"expected an integer 0 <= S < 2**31, got {text!r}")
    return v


def folder(text):
    # Path("") is Path("."): an empty --out would write a run into the current folder
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a folder, got {text!r}")
    return Path(text)


def check_fetch_id(env_id: str) -> None:
    """Of the registered Fetch ids, the agents run the four sparse-reward v4 tasks (the
    ``Dense`` variants have other rewards; v1 needs the old mujoco_py bindings)."""
    if env_id not in FETCH_IDS:
        raise UsageError(f"--env {env_id}: kgrl_min's Fetch agents run the paper's "
                         f"tasks {', '.join(FETCH_IDS)} only")
