"""Fetch environments (gymnasium-robotics 1.4.2, MuJoCo 3.11.0): the robotic tasks of App. B.

Each Fetch env returns a dict observation: ``observation`` ((25,) for Push/Slide/PickAndPlace,
(10,) for Reach), ``achieved_goal`` (3,) and ``desired_goal`` (3,). The actor and the critic see
the goal-conditioned vector ``concat(observation, desired_goal)`` (:func:`goal_obs`); the
achieved goal is kept apart because HER (in :mod:`kgrl_min.her`) needs it to relabel goals.

Layout of ``observation`` (Push/Slide/PickAndPlace): [0:3] gripper position, [3:6] object
position, [6:9] object minus gripper, [9:11] finger joints, then rotations and velocities.
Reach has only the gripper (position [0:3], fingers [3:5], velocities). Actions are Box(-1, 1,
(4,)): xyz moves of the end effector (0.05 m per unit, a target the arm follows with a lag) and a
gripper command that *changes* the finger opening (+1 opens, -1 closes, 0 holds). Reach, Push and
Slide block the gripper (the env ignores ``action[3]``); only PickAndPlace uses it.

Rendering is never needed: leave ``MUJOCO_GL`` unset (or ``egl``); ``osmesa`` fails on import.

Vectorisation: Fetch episodes all last exactly 50 steps and never terminate early, so a batch of
``n`` envs reset together stays in lockstep. :class:`FetchBatch` steps them from a plain Python
list (for 16 MiniGrid envs on 2 cores that gave 7.2K steps/s, against 4.4-4.8K through
Gymnasium's ``SyncVectorEnv``) and returns stacked arrays. SAC makes one gradient step per
env step, so one env is the default; evaluation runs its episodes 10 at a time to batch the
actor's forward passes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .envs import FETCH_IDS, UnknownEnvError, check_env_id, is_fetch

#: the Fetch ids' names before their version (``FetchPush`` of ``FetchPush-v4``): the
#: tasks of App. B, whichever version is registered (the ``Dense`` variants are not)
FETCH_NAMES = tuple(i.partition("-")[0] for i in FETCH_IDS)


def goal_obs(obs: dict) -> np.ndarray:
    """The goal-conditioned observation ``concat(observation, desired_goal)`` as float32.

    Works on one dict (arrays (d,)) or a stacked batch (arrays (B, d)).
    """
    return np.concatenate([obs["observation"], obs["desired_goal"]], axis=-1).astype(
        np.float32
    )


def make_fetch_env(env_id: str, seed: int | None = None) -> gym.Env:
    """One Fetch env (sparse reward -1/0, 50-step episodes); seeds its action space if asked."""
    check_env_id(env_id)  # registers gymnasium-robotics' ids
    if not is_fetch(env_id):
        raise UnknownEnvError(f"{env_id!r} is not a Fetch id")
    if env_id.partition("-")[0] not in FETCH_NAMES:
        raise UnknownEnvError(
            f"{env_id!r} is not a Fetch task id (known: {', '.join(FETCH_IDS)})"
        )
    env = gym.make(env_id)
    if seed is not None:
        env.action_space.seed(seed)
    return env


class FetchBatch:
    """``n`` copies of one Fetch task stepped in lockstep; copy ``i`` is seeded ``seed + i``.

    :meth:`reset` returns the stacked dict observation; :meth:`step` takes actions (n, 4) and
    returns ``(obs, reward (n,), truncated (n,), success (n,))``. Episodes end only by the time
    limit (Fetch never terminates), all copies at the same step; the caller resets.
    """

    def __init__(self, env_id: str, n: int = 1, seed: int = 0):
        self.env_id, self.n, self.seed = env_id, n, seed
        self.envs = [make_fetch_env(env_id, seed + i) for i in range(n)]
        self.horizon = int(self.envs[0].spec.max_episode_steps)
        self.compute_reward = self.envs[0].unwrapped.compute_reward
        space = self.envs[0].observation_space
        self.obs_dim = space["observation"].shape[0] + space["desired_goal"].shape[0]
        self.goal_dim = space["desired_goal"].shape[0]
        self.act_dim = self.envs[0].action_space.shape[0]
        self._episodes = 0

    @staticmethod
    def _stack(dicts):
        return {k: np.stack([d[k] for d in dicts]) for k in dicts[0]}

    def reset(self) -> dict:
        # The first reset fixes each copy's random stream; later ones continue it.
        first = self._episodes == 0
        obs = [
            e.reset(seed=self.seed + i if first else None)[0]
            for i, e in enumerate(self.envs)
        ]
        self._episodes += 1
        return self._stack(obs)

    def step(self, actions: np.ndarray):
        out = [
            e.step(a) for e, a in zip(self.envs, np.asarray(actions, dtype=np.float64))
        ]
        obs = self._stack([o[0] for o in out])
        reward = np.array([o[1] for o in out], np.float32)
        term = np.array([o[2] for o in out])
        trunc = np.array([o[3] for o in out])
        if term.any():  # not a Fetch behaviour; the lockstep HER buffer relies on it
            raise RuntimeError(
                f"{self.env_id} terminated early; kgrl_min assumes fixed-length Fetch episodes"
            )
        success = np.array(
            [float(o[4].get("is_success", 0.0)) for o in out], np.float32
        )
        return obs, reward, trunc, success

    def snapshot(self) -> dict:
        """JSON state between episodes (for resume): how many resets so far and each copy's
        random generator. A Fetch reset rebuilds the simulation from constants
        (``mj_resetData``) and draws only from that generator, so between episodes nothing
        else carries over."""
        return {
            "episodes": self._episodes,
            "rng": [e.unwrapped.np_random.bit_generator.state for e in self.envs],
        }

    def restore(self, snap: dict) -> None:
        """Inverse of :meth:`snapshot`, in freshly made envs with the same seed."""
        if len(snap["rng"]) != self.n:
            raise ValueError(
                f"snapshot of {len(snap['rng'])} envs, this batch has {self.n}"
            )
        self._episodes = int(snap["episodes"])
        if self._episodes == 0:
            return  # never reset: the first reset seeds, as in the original run
        for e, state in zip(self.envs, snap["rng"]):
            e.unwrapped.np_random.bit_generator.state = state

    def close(self) -> None:
        for e in self.envs:
            e.close()
