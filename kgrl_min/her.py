"""Hindsight experience replay (Andrychowicz et al. 2017) for the Fetch tasks.

"future" strategy with k = 4 relabelled goals per real one: a sampled transition keeps
its goal with probability 1 / (1 + k), otherwise its goal is replaced by an achieved
goal from a later step of the same episode, and its reward is recomputed with the env's
own ``compute_reward(achieved_goal, goal, info)``. Knowledge programs read the goal, so
SAC recomputes their suggestions on the relabelled observations too (the buffer stores
no knowledge). Only finished episodes are sampled (a 50-step delay, nothing more).
Sampling is numpy over the whole batch.
"""

from __future__ import annotations

import numpy as np
import torch

from .checkpoint import generator_state, set_generator_state


class HerReplayBuffer:
    """Whole fixed-length episodes, relabelled at sampling time (future strategy).

    Slot ``e`` holds one episode: observations and achieved goals at steps 0..T
    (``T + 1`` rows), desired goals and actions at steps 0..T-1. Slots are reused in a
    ring.
    """

    def __init__(
        self,
        capacity: int,
        horizon: int,
        obs_dim: int,
        goal_dim: int,
        act_dim: int,
        compute_reward,
        n_sampled_goal: int = 4,
        seed: int = 0,
    ):
        self.T, self.compute_reward = horizon, compute_reward
        self.n_slots = max(1, capacity // horizon)
        n, T = self.n_slots, horizon
        # np.zeros maps untouched pages lazily: a 1e6-step buffer costs only what is
        # written
        self.obs = np.zeros((n, T + 1, obs_dim), np.float32)
        self.ag = np.zeros((n, T + 1, goal_dim), np.float32)
        self.goal = np.zeros((n, T, goal_dim), np.float32)
        self.act = np.zeros((n, T, act_dim), np.float32)
        self.valid = np.zeros(n, bool)
        self.future_p = 1.0 - 1.0 / (1.0 + n_sampled_goal)
        self.rng = np.random.default_rng(seed)
        self._next = 0
        # episodes ever started: slots [0, min(started, n_slots)) hold data
        self._started = 0

    def start_episodes(self, count: int) -> np.ndarray:
        slots = (self._next + np.arange(count)) % self.n_slots
        self._next = int((self._next + count) % self.n_slots)
        self._started += count
        self.valid[slots] = False  # being overwritten: not sampled until finished
        return slots

    def store(self, slots, t: int, obs: dict, action: np.ndarray) -> None:
        """The dict observation at step ``t`` of the episodes in ``slots`` and the
        actions taken."""
        self.obs[slots, t] = obs["observation"]
        self.ag[slots, t] = obs["achieved_goal"]
        self.goal[slots, t] = obs["desired_goal"]
        self.act[slots, t] = action

    def finish(self, slots, final_obs: dict) -> None:
        self.obs[slots, self.T] = final_obs["observation"]
        self.ag[slots, self.T] = final_obs["achieved_goal"]
        self.valid[slots] = True

    @property
    def n_transitions(self) -> int:
        return int(self.valid.sum()) * self.T

    # --- resume: the written part of the buffer, whole (the rule: nothing is dropped)
    # ---
    def resume_state(self) -> tuple[dict, dict]:
        used = min(self._started, self.n_slots)
        t = {
            f"buffer.{k}": torch.from_numpy(getattr(self, k)[:used].copy())
            for k in ("obs", "ag", "goal", "act", "valid")
        }
        return t, {
            "next": self._next,
            "started": self._started,
            "rng": generator_state(self.rng),
        }

    def load_resume_state(self, t: dict, meta: dict) -> None:
        used = min(int(meta["started"]), self.n_slots)
        for k in ("obs", "ag", "goal", "act", "valid"):
            arr = t[f"buffer.{k}"].numpy()
            if arr.shape[1:] != getattr(self, k).shape[1:] or len(arr) != used:
                raise ValueError(
                    f"saved replay buffer {k} has shape {arr.shape}, this "
                    f"buffer {getattr(self, k).shape}"
                )
            getattr(self, k)[:used] = arr
        self._next, self._started = int(meta["next"]), int(meta["started"])
        set_generator_state(self.rng, meta["rng"])

    def sample(self, batch: int) -> dict:
        """``batch`` transitions, goals relabelled with probability ``k / (1 + k)``."""
        slots = np.flatnonzero(self.valid)
        if len(slots) == 0:
            raise RuntimeError("no finished episode in the replay buffer yet")
        rng = self.rng
        ep = slots[rng.integers(len(slots), size=batch)]
        t = rng.integers(self.T, size=batch)
        relabel = rng.random(batch) < self.future_p
        # achieved goals of the steps after t
        future_t = rng.integers(t + 1, self.T + 1)
        goal = np.where(relabel[:, None], self.ag[ep, future_t], self.goal[ep, t])
        next_ag = self.ag[ep, t + 1]
        reward = np.asarray(self.compute_reward(next_ag, goal, {}), np.float32)
        return {
            "obs": np.concatenate([self.obs[ep, t], goal], axis=1),
            "next_obs": np.concatenate([self.obs[ep, t + 1], goal], axis=1),
            "action": self.act[ep, t],
            "reward": reward,
            "goal": goal,
            "next_achieved_goal": next_ag,
            "relabelled": relabel,
            "episode": ep,
            "t": t,
            "future_t": np.where(relabel, future_t, -1),
        }
