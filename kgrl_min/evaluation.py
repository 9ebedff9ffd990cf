"""Evaluation of a trained agent, for both action spaces: the same agent on fresh
episodes.

* MiniGrid (:func:`evaluate_actor`): ``n_envs`` copies of a vector env; a success is an
  episode that terminates with a positive reward (the goal reached). The default
  protocol gives each copy a fixed quota of episodes, so short (successful) episodes are
  not over-counted; the reference code's first-finished protocol is kept to measure that
  bias.
* Fetch (:func:`evaluate_policy`): batches of lockstep episodes; a success is
  ``info['is_success']`` at the last step. SAC calls it during training, the CLI after.

An agent acts with its own knowledge set on the new task (zero-shot transfer, Tables
1-2).
"""

from __future__ import annotations

import numpy as np
import torch

from .actors import ContinuousActor, knowledge_tensor
from .envs import agent_actions, make_vec_env
from .fetch_envs import FetchBatch, goal_obs
from .knowledge import KnowledgeSet

#: how MiniGrid episodes are counted (see :func:`evaluate_actor`)
PROTOCOLS = ("quota", "first-finished")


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

    ``protocol="quota"``: each of the ``n_envs`` copies plays a fixed quota of episodes,
    so short episodes are not over-counted. ``"first-finished"``: the reference code's
    protocol, the first ``episodes`` episodes to finish in any copy (biased toward short
    episodes, which are the successful ones; kept to measure that bias). ``view_size``,
    ``actions``: the agent's view and action set, as it was trained.
    """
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


@torch.no_grad()
def evaluate_policy(
    actor: ContinuousActor,
    kset: KnowledgeSet,
    env_id: str | FetchBatch,
    episodes: int,
    seed: int = 0,
    greedy: bool = True,
    n_envs: int = 10,
):
    """Returns and successes (``info['is_success']`` at the last step) of ``episodes``
    episodes.

    Episodes run ``n_envs`` at a time in lockstep (all Fetch episodes last 50 steps, so
    taking the first ``episodes`` of them favours none).
    """
    envs = (
        env_id
        if isinstance(env_id, FetchBatch)
        else FetchBatch(env_id, max(1, min(n_envs, episodes)), seed)
    )
    if (envs.obs_dim, envs.act_dim) != (actor.obs_dim, actor.act_dim):
        raise ValueError(
            f"agent is for obs {actor.obs_dim} / actions {actor.act_dim}, "
            f"{envs.env_id} has "
            f"{envs.obs_dim} / {envs.act_dim}: not transferable"
        )
    with_k = actor.uses_knowledge
    returns, successes = [], []
    while len(returns) < episodes:
        obs = envs.reset()
        ret = np.zeros(envs.n)
        for _ in range(envs.horizon):
            flat = goal_obs(obs)
            know = knowledge_tensor(kset, flat, envs.act_dim) if with_k else None
            a, _, _ = actor(torch.from_numpy(flat), know, greedy)
            obs, reward, _, success = envs.step(a.numpy())
            ret += reward
        returns.extend(ret.tolist())
        successes.extend(success.tolist())
    if not isinstance(env_id, FetchBatch):
        envs.close()
    return np.array(returns[:episodes]), np.array(successes[:episodes])
