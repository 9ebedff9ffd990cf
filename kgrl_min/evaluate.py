"""``python -m kgrl_min.evaluate DIR --env ENV_ID --episodes N --seed S``

Runs a trained agent on any env with the same action space (zero-shot transfer, Tables 1-2),
with its own knowledge set, and prints as the last stdout line one JSON object:
``{"env", "episodes", "return_mean", "return_std", "success_rate", ...}``.
A MiniGrid episode is a success when it terminates with a positive reward (the goal reached).
The JSON is strict: ``null`` where a number is not finite. A bad argument or run folder is one
line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from .envs import UnknownEnvError, check_env_id, is_fetch, is_minigrid, make_vec_env
from .metrics import json_line


PROTOCOLS = ("quota", "first-finished")


class UsageError(ValueError):
    """A bad command line or a run that cannot be evaluated as asked: one line, exit 2."""


@torch.no_grad()
def evaluate_actor(
    actor,
    kset,
    env_id: str,
    episodes: int,
    seed: int = 0,
    greedy: bool = False,
    n_envs: int = 16,
    protocol: str = "quota",
    view_size: int = 7,
    actions: str = "seven",
):
    """Per-episode returns and successes of ``actor`` on ``env_id``.

    ``protocol="quota"``: each of the ``n_envs`` copies plays a fixed quota of episodes, so
    short episodes are not over-counted. ``"first-finished"``: the reference code's
    protocol, the first ``episodes`` episodes to finish in any copy (biased toward short
    episodes, which are the successful ones; kept to measure that bias).
    ``view_size``, ``actions``: the agent's view and action set, as it was trained.
    """
    from .envs import agent_actions
    from .ppo import knowledge_tensor

    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose from {PROTOCOLS}")
    if protocol == "first-finished":
        n_envs = max(1, n_envs)
        quota = np.full(n_envs, episodes)  # any copy may supply all of them
    else:
        n_envs = max(1, min(n_envs, episodes))
        quota = np.full(n_envs, episodes // n_envs)
        quota[: episodes % n_envs] += 1
    envs = make_vec_env(env_id, n_envs, seed, view_size=view_size)
    n_actions = agent_actions(int(envs.single_action_space.n), actions)
    if n_actions != actor.n_actions:
        envs.close()
        raise ValueError(
            f"agent has {actor.n_actions} actions, {env_id} has {n_actions}"
            + (" (done dropped: --actions six)" if actions == "six" else "")
            + ": not transferable"
        )
    obs, _ = envs.reset(seed=seed)
    ret, done_count = np.zeros(n_envs), np.zeros(n_envs, dtype=int)
    returns, successes = [], []
    g = torch.Generator().manual_seed(seed)
    while (done_count < quota).any() and len(returns) < episodes:
        know = (
            knowledge_tensor(kset, obs, n_actions)
            if kset is not None and len(kset)
            else None
        )
        probs, _, _ = actor(
            torch.from_numpy(obs), know if actor.uses_knowledge else None
        )
        action = (
            probs.argmax(-1)
            if greedy
            else torch.multinomial(probs, 1, generator=g).squeeze(1)
        )
        obs, reward, term, trunc, _ = envs.step(action.numpy())
        ret += reward
        for i in np.flatnonzero(term | trunc):
            if done_count[i] < quota[i] and len(returns) < episodes:
                returns.append(float(ret[i]))
                successes.append(bool(term[i] and reward[i] > 0))
                done_count[i] += 1
            ret[i] = 0.0
    envs.close()
    return np.array(returns), np.array(successes)


def build_parser() -> argparse.ArgumentParser:
    from .train import OneLineParser, _folder, _positive_int, _seed, parse_knowledge

    p = OneLineParser(
        prog="python -m kgrl_min.evaluate",
        description=__doc__.split("\n\n")[0].strip("`"),
    )
    p.add_argument("run_dir", type=_folder, help="a folder written by kgrl_min.train")
    p.add_argument("--env", required=True)
    p.add_argument("--episodes", type=_positive_int, default=100)
    p.add_argument("--seed", type=_seed, default=0, help="0 <= S < 2**31 (default 0)")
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
    p.add_argument("--threads", type=_positive_int, default=1)
    p.add_argument(
        "--knowledge",
        type=parse_knowledge,
        default=None,
        help="the agent's knowledge set again, as given to kgrl_min.train; needed "
        "(and only then imported) when it includes your own programs",
    )
    return p


def agent_knowledge(args, meta: dict, n_actions=None):
    """The knowledge set an agent acts with: from ``--knowledge`` when the user gives it now
    (the only way user code is imported), else the built-in programs its checkpoint names.

    What the checkpoint says is data, never code: its names are looked up among the
    built-in programs only, whatever they look like; one that is not there (a program of
    the user's, or anything else) is a one-line error that gives the ``--knowledge`` to
    pass, and nothing is imported."""
    from .checkpoint import check_knowledge
    from .knowledge import (
        KnowledgeSet,
        recorded_import_paths,
        recorded_knowledge,
        repeat_argument,
        resolve_knowledge,
    )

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
    return recorded_knowledge(args.env, names, where=f"{args.run_dir}'s checkpoint", **kw)


def main(argv=None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    from .checkpoint import CheckpointError
    from .knowledge import KnowledgeError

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
        from .train import UsageError as TrainUsageError, check_fetch_id

        try:
            check_fetch_id(args.env)
        except TrainUsageError as exc:
            raise UsageError(str(exc)) from None
    from .checkpoint import read_tensors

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
    from .checkpoint import load_actor

    actor, meta = load_actor(args.run_dir)
    actor.eval()
    # the agent keeps its own knowledge set on the new task: the programs read any MiniGrid view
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
    from .envs import ACTION_SETS, VIEW_SIZES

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
        raise UsageError("--protocol first-finished is for MiniGrid agents (vector envs)")
    from .sac import evaluate_policy, load_fetch_actor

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


if __name__ == "__main__":
    sys.exit(main())
