"""``python -m kgrl_min.evaluate DIR --env ENV_ID --episodes N --seed S``

Runs a trained agent on any env with the same action space (zero-shot transfer, Tables 1-2),
with its own knowledge set, and prints as the last stdout line one JSON object:
``{"env", "episodes", "return_mean", "return_std", "success_rate", ...}``.
A MiniGrid episode is a success when it terminates with a positive reward (the goal reached).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from .envs import UnknownEnvError, check_env_id, is_fetch, make_vec_env


@torch.no_grad()
def evaluate_actor(actor, kset, env_id: str, episodes: int, seed: int = 0, greedy: bool = False, n_envs: int = 16):
    """Per-episode returns and successes of ``actor`` on ``env_id``.

    Each of the ``n_envs`` copies plays a fixed quota of episodes, so short episodes are not
    over-counted (the first N episodes to finish in a vector env are biased toward short ones).
    """
    from .ppo import knowledge_tensor

    n_envs = max(1, min(n_envs, episodes))
    quota = np.full(n_envs, episodes // n_envs)
    quota[: episodes % n_envs] += 1
    envs = make_vec_env(env_id, n_envs, seed)
    n_actions = int(envs.single_action_space.n)
    if n_actions != actor.n_actions:
        envs.close()
        raise ValueError(f"agent has {actor.n_actions} actions, {env_id} has {n_actions}: not transferable")
    obs, _ = envs.reset(seed=seed)
    ret, done_count = np.zeros(n_envs), np.zeros(n_envs, dtype=int)
    returns, successes = [], []
    g = torch.Generator().manual_seed(seed)
    while (done_count < quota).any():
        know = knowledge_tensor(kset, obs, n_actions) if len(kset) else None
        probs, _, _ = actor(torch.from_numpy(obs), know if actor.uses_knowledge else None)
        action = probs.argmax(-1) if greedy else torch.multinomial(probs, 1, generator=g).squeeze(1)
        obs, reward, term, trunc, _ = envs.step(action.numpy())
        ret += reward
        for i in np.flatnonzero(term | trunc):
            if done_count[i] < quota[i]:
                returns.append(float(ret[i]))
                successes.append(bool(term[i] and reward[i] > 0))
                done_count[i] += 1
            ret[i] = 0.0
    envs.close()
    return np.array(returns), np.array(successes)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m kgrl_min.evaluate", description=__doc__.split("\n\n")[0].strip("`"))
    p.add_argument("run_dir", type=Path, help="a folder written by kgrl_min.train")
    p.add_argument("--env", required=True)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--greedy", action="store_true", help="argmax actions instead of sampling")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    try:
        check_env_id(args.env)
    except UnknownEnvError as exc:
        p.error(str(exc))
    if args.episodes <= 0:
        p.error("--episodes must be positive")
    from .checkpoint import CheckpointError, read_tensors

    try:
        _, meta = read_tensors(args.run_dir)
    except CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if meta.get("family") != "minigrid" or is_fetch(args.env):
        from .sac import evaluate_cli  # the continuous stack

        return evaluate_cli(args, meta)
    from .checkpoint import load_actor
    from .knowledge import minigrid_knowledge

    actor, meta = load_actor(args.run_dir)
    actor.eval()
    # the agent keeps its own knowledge set on the new task: the programs read any MiniGrid view
    kset = minigrid_knowledge(meta["knowledge"], meta["n_actions"])
    try:
        returns, successes = evaluate_actor(actor, kset, args.env, args.episodes, args.seed, args.greedy)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result = {
        "env": args.env, "episodes": int(len(returns)),
        "return_mean": float(returns.mean()), "return_std": float(returns.std()),
        "success_rate": float(successes.mean()),
        "method": meta["method"], "train_env": meta["config"]["env"], "knowledge": meta["knowledge"],
        "seed": args.seed, "greedy": args.greedy,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
