"""``python -m kgrl_min.evaluate DIR --env ENV_ID --episodes N --seed S``

Runs a trained agent on any env with the same action space (zero-shot transfer, Tables
1-2), with its own knowledge set, and prints as the last stdout line one JSON object:
``{"env", "episodes", "return_mean", "return_std", "success_rate", ...}``. A MiniGrid
episode is a success when it terminates with a positive reward (the goal reached). The
JSON is strict: ``null`` where a number is not finite. A bad argument or run folder is
one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys

import torch

from ..checkpoint import CheckpointError, load_actor, load_fetch_actor, read_tensors
from ..envs import (
    ACTION_SETS,
    VIEW_SIZES,
    UnknownEnvError,
    check_env_id,
    is_fetch,
    is_minigrid,
)
from ..evaluation import PROTOCOLS, evaluate_actor, evaluate_policy
from ..knowledge import KnowledgeError
from ..metrics import json_line
from .arg_types import check_fetch_id, folder, positive_int, seed
from .errors import OneLineParser, UsageError
from .knowledge_args import agent_knowledge, parse_knowledge


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="python -m kgrl_min.evaluate",
        description=__doc__.split("\n\n")[0].strip("`"),
    )
    p.add_argument("run_dir", type=folder, help="a folder written by kgrl_min.train")
    p.add_argument("--env", required=True)
    p.add_argument("--episodes", type=positive_int, default=100)
    p.add_argument("--seed", type=seed, default=0, help="0 <= S < 2**31 (default 0)")
    p.add_argument(
        "--greedy",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="argmax actions instead of sampling",
    )
    p.add_argument(
        "--protocol",
        choices=PROTOCOLS,
        default="quota",
        help="quota: a fixed share of the episodes per parallel env (default); "
        "first-finished: the first N episodes to end (the reference code's)",
    )
    p.add_argument("--threads", type=positive_int, default=1)
    p.add_argument(
        "--knowledge",
        type=parse_knowledge,
        default=None,
        help="the agent's knowledge set again, as given to kgrl_min.train; needed "
        "(and only then imported) when it includes your own programs",
    )
    return p


def main(argv=None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    try:
        return _main(args)
    except (UsageError, CheckpointError, KnowledgeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. an env whose data files are missing: name the path
        print(f"error: {exc.filename or args.run_dir}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2


def _main(args) -> int:
    torch.set_num_threads(args.threads)
    try:
        check_env_id(args.env)
    except UnknownEnvError as exc:
        raise UsageError(str(exc)) from None
    if not (is_minigrid(args.env) or is_fetch(args.env)):
        raise UsageError(f"--env {args.env} is neither a MiniGrid nor a Fetch task")
    if is_fetch(args.env):
        check_fetch_id(args.env)
    if args.run_dir.exists() and not args.run_dir.is_dir():
        raise UsageError(
            f"{args.run_dir} is a file; pass the run folder kgrl_min.train wrote"
        )
    _, meta = read_tensors(args.run_dir)
    family = meta.get("family")
    if family == "fetch":
        return _evaluate_fetch(args, meta)
    if family != "minigrid":
        raise UsageError(
            f"{args.run_dir} holds a {family!r} model, not one of kgrl_min's"
        )
    if is_fetch(args.env):
        raise UsageError(
            f"{args.run_dir} holds a MiniGrid model; it cannot act in {args.env}"
        )
    actor, meta = load_actor(args.run_dir)
    actor.eval()
    # the agent keeps its own knowledge set on the new task: the programs read any
    # MiniGrid view
    kset = (
        agent_knowledge(args, meta, meta["n_actions"]) if actor.uses_knowledge else None
    )
    view_size, actions = agent_settings(args.run_dir, meta)
    try:
        returns, successes = evaluate_actor(
            actor, kset, args.env, args.episodes, args.seed, args.greedy,
            protocol=args.protocol, view_size=view_size, actions=actions,
        )
    except ValueError as exc:  # not transferable (another action set)
        raise UsageError(str(exc)) from None
    print(json_line(_result(args, meta, returns, successes)))
    return 0


def agent_settings(run_dir, meta: dict) -> tuple[int, str]:
    """The view size and action set the agent was trained with (its checkpoint's
    ``ppo`` settings; a run from before these options: 7 and seven)."""
    config = meta.get("config")
    ppo = config.get("ppo") if isinstance(config, dict) else None
    ppo = ppo if isinstance(ppo, dict) else {}
    view_size, actions = ppo.get("view_size", 7), ppo.get("actions", "seven")
    if isinstance(view_size, bool) or view_size not in VIEW_SIZES:
        raise UsageError(f"{run_dir}: its checkpoint gives view_size {view_size!r}, "
                         f"not one of {', '.join(map(str, VIEW_SIZES))}")
    if actions not in ACTION_SETS:
        raise UsageError(f"{run_dir}: its checkpoint gives actions {actions!r}, "
                         f"not one of {', '.join(ACTION_SETS)}")
    return int(view_size), actions


def _result(args, meta, returns, successes) -> dict:
    return {
        "env": args.env,
        "episodes": int(len(returns)),
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "success_rate": float(successes.mean()),
        "method": meta["method"],
        "train_env": (meta.get("config") or {}).get("env"),
        "knowledge": meta["knowledge"],
        "seed": args.seed,
        "greedy": bool(args.greedy),
        "protocol": getattr(args, "protocol", "quota"),
    }


def _evaluate_fetch(args, meta) -> int:
    if args.protocol != "quota":
        raise UsageError(
            "--protocol first-finished is for MiniGrid agents (vector envs)")
    if not is_fetch(args.env):
        raise UsageError(
            f"{args.run_dir} holds a Fetch model; {args.env} is not a Fetch task"
        )
    torch.manual_seed(args.seed)
    actor, meta = load_fetch_actor(args.run_dir)
    kset = agent_knowledge(args, meta) if actor.uses_knowledge else None
    try:
        returns, successes = evaluate_policy(
            actor.eval(), kset, args.env, args.episodes, args.seed, args.greedy
        )
    except ValueError as exc:  # not transferable (another observation size)
        raise UsageError(str(exc)) from None
    print(json_line(_result(args, meta, returns, successes)))
    return 0
