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


def _checked(text, parse, ok, what: str):
    """``parse(text)`` if it parses and passes ``ok``, else argparse's one-line error
    saying ``what`` was expected."""
    try:
        v = parse(text)
    except ValueError:
        v = None
    # "nan" parses as a float and fails every comparison, so `ok` refuses it
    if v is None or not ok(v):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def positive_int(text):
    return _checked(text, int, lambda v: v > 0, "a positive integer")


def count(text):
    return _checked(text, int, lambda v: v >= 0, "0 or a positive integer")


def minutes(text):
    return _checked(text, float, lambda v: 0 <= v < float("inf"),
                    "minutes (a number >= 0)")


def seed(text):
    return _checked(text, int, lambda v: 0 <= v < SEED_LIMIT,
                    "an integer 0 <= S < 2**31")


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
