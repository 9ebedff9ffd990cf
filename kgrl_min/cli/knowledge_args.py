"""The knowledge set a command line names: ``--knowledge``, ``--key-map``,
``--knowledge-schedule``, and the set a run folder or checkpoint records.

One rule throughout: code is imported only when the user names it on the command line
now (``--knowledge package.module:NAME``). What a run folder or a checkpoint says is
data: its names are looked up among the built-in programs only, and a user program it
records is a one-line error that gives the ``--knowledge`` to repeat.
"""

from __future__ import annotations

import argparse

from torch import nn

from ..actors.kian import INNER
from ..checkpoint import check_knowledge
from ..knowledge import (
    KnowledgeSet,
    recorded_import_paths,
    recorded_knowledge,
    repeat_argument,
    resolve_knowledge,
)
from ..knowledge.schedule import resolve_schedule, subset
from .errors import UsageError

SCHEDULE_HELP = (
    "a knowledge set that changes while the agent learns, e.g. "
    "'0:pick_up_the_key,open_the_door;40000:+go_to_the_goal;120000:-open_the_door' "
    "(items as --knowledge takes them; +X adds, -X removes, plain items name the "
    "whole set; a change takes effect at the next update boundary)"
)


def parse_knowledge(text):
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError("--knowledge needs at least one name")
    return names


def parse_key_map(text):
    """``"new=old,name"`` -> ``{"new": "old", "name": "name"}`` (a bare name maps to
    itself)."""
    out = {}
    for item in (i.strip() for i in text.split(",")):
        new, _, old = item.partition("=")
        new, old = new.strip(), (old or new).strip()
        if not new or not old or new in out:
            raise argparse.ArgumentTypeError(
                f"bad key map entry {item!r} (use NEW=OLD,NAME,...)")
        out[new] = old
    return out


def training_knowledge(args, uses: bool, n_actions=None, conditions: str = "paper"):
    """The knowledge set train's command line names (imports user code it names, only
    then) and where each policy came from; with ``--resume`` and no ``--knowledge``, the
    built-in programs the run folder names. Sets ``args.schedule`` (None without
    ``--knowledge-schedule``)."""
    args.schedule = None
    if args.knowledge_schedule is not None:
        if not uses:
            raise UsageError(f"--knowledge-schedule: --method {args.method} never "
                             "reads the knowledge set")
        if args.init_keys is not None:
            # a reused key is frozen for the whole run; which keys exist changes here
            raise UsageError("--knowledge-schedule and --init-keys cannot be combined "
                             "(yet): keys reused from another run are fixed for a "
                             "whole run, and a schedule changes which keys exist")
        from_run = getattr(args, "schedule_from_run", False)
        args.schedule, sources = resolve_schedule(
            args.env, args.knowledge_schedule, args.knowledge, n_actions, conditions,
            recorded=from_run, where=f"{args.resume}/config.json")
        kset = subset(args.schedule.pool, args.schedule.initial)
        check_names(args.schedule.pool)
        return kset, sources
    if not uses and args.knowledge is None:
        # a method that ignores knowledge needs no default set
        return KnowledgeSet(), {}
    more = () if n_actions is None else (n_actions, conditions)
    if getattr(args, "knowledge_from_run", False):
        kset = recorded_knowledge(args.env, args.knowledge, *more,
                                  where=f"{args.resume}/config.json",
                                  flag=f"--resume {args.resume} --knowledge")
        sources = {} if args.knowledge is None else {n: None for n in kset.names}
    else:
        kset, sources = resolve_knowledge(args.env, args.knowledge, *more)
    check_names(kset)
    return kset, sources


def check_names(kset) -> None:
    """Names no knowledge policy may have (KIAN's inner key, torch's own attributes)."""
    if INNER in kset.names:
        raise UsageError(
            f"a knowledge policy may not be called {INNER!r}: KIAN's inner "
            "policy has that name"
        )
    # KIAN keeps a key per policy in a torch ParameterDict, whose own attributes
    # (keys, update, forward, ...) no key may shadow
    taken = [n for n in kset.names if hasattr(nn.ParameterDict(), n)]
    if taken:
        raise UsageError(f"a knowledge policy may not be called {taken[0]!r}: torch "
                         "keeps that name for itself; rename it")


def schedule_config(args) -> dict:
    """config.json's record of a schedule: its text (what --resume reads again) and the
    pool of every policy it may hold; nothing for a run without one."""
    if args.schedule is None:
        return {}
    return {"knowledge_schedule": args.knowledge_schedule,
            "knowledge_pool": args.schedule.pool.names}


def check_resumed_knowledge(resumed, kset, uses) -> None:
    if resumed is None or not uses:
        return
    saved = sorted(resumed.get("knowledge", []))
    if saved and sorted(kset.names) != saved:
        raise UsageError(
            f"--knowledge names {sorted(kset.names)}, but the run was trained "
            f"with {saved}"
        )


def agent_knowledge(args, meta: dict, n_actions=None):
    """The knowledge set an agent acts with (evaluate): from ``--knowledge`` when the
    user gives it now (the only way user code is imported), else the built-in programs
    its checkpoint names.

    What the checkpoint says is data, never code: its names are looked up among the
    built-in programs only, whatever they look like; one that is not there (a program of
    the user's, or anything else) is a one-line error that gives the ``--knowledge`` to
    pass, and nothing is imported."""
    names = meta.get("knowledge", [])
    config = meta.get("config")
    config = config if isinstance(config, dict) else {}
    sources = config.get("knowledge_sources") or {}
    kw = {} if n_actions is None else {"n_actions": n_actions}
    if config.get("knowledge_conditions", "paper") != "paper":  # fidelity study runs
        kw["conditions"] = config["knowledge_conditions"]
    if args.knowledge is not None:  # typed now: the only items ever imported
        kset, _ = resolve_knowledge(args.env, args.knowledge, **kw)
        check_knowledge(meta, kset.names, args.run_dir)
        return kset
    if not names:
        return KnowledgeSet()
    listed = [n for n in names if isinstance(n, str)] if isinstance(names, list) else []
    user = recorded_import_paths(sources, config.get("knowledge_arg"), listed)
    if user:
        raise UsageError(
            f"{args.run_dir} was trained with your own knowledge "
            f"({', '.join(user)}); kgrl_min never imports code named in a "
            "checkpoint, so name it: --knowledge "
            f"{repeat_argument(sources, config.get('knowledge_arg'))}"
        )
    return recorded_knowledge(args.env, names, where=f"{args.run_dir}'s checkpoint",
                              **kw)
