"""Batched env stepping for PPO, seeded, optionally overlapped with acting.

The ``n_envs`` copies are Gymnasium ``SyncVectorEnv`` groups (one group by default) with
"same-step" autoreset, seeded like a single vector env (copy ``i`` starts from ``seed + i``).
With ``pipeline=True`` and two or more groups they live in one worker process: while the
worker steps group A, the main process runs the actor (and the knowledge programs) on group B,
then the other way round. Each group's actions still come from the current policy and its
latest observation, so the rollout is exactly the one the in-process path gives with the same
seed (tests/test_ppo.py): PPO stays on-policy. It pays only when a core is free for the worker;
on the busy 2-core machine of the benchmarks it did not (benchmarks/throughput.py, README).
Observations, rewards and done flags come back through shared memory; the pipe carries only
"step group g" and "done".

The envs of a group are stepped by a plain loop with ``SyncVectorEnv``'s semantics: while
MiniGrid's own observation code dominated, the loop gained nothing (4,114 vs 4,126 frames/s),
but with kgrl_min.minigrid_view it saves about a quarter of the stepping time.
"""

from __future__ import annotations

import multiprocessing as mp

import gymnasium as gym
import numpy as np

from .envs import EpisodeRecorder, make_env_fn


def make_sync(env_id: str, n: int, view_size: int = 7) -> gym.vector.SyncVectorEnv:
    def one():
        return EpisodeRecorder(make_env_fn(env_id, view_size)())

    return gym.vector.SyncVectorEnv(
        [one for _ in range(n)], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP
    )


class _Groups:
    """The envs themselves and the arrays they write into (run in whichever process).

    Each group is stepped by a plain loop that does what ``make_sync``'s SyncVectorEnv does
    (same-step autoreset, copy ``i`` seeded ``seed + i``; tests/test_ppo.py compares them)
    without its per-step info dicts, batching and copies: with MiniGrid's view made cheap
    (kgrl_min.minigrid_view) those were about a quarter of the stepping time.
    """

    def __init__(self, env_id, bounds, arrays, view_size=7):
        self.bounds = bounds
        make = make_env_fn(env_id, view_size)
        self.envs = [EpisodeRecorder(make()) for _ in range(bounds[-1][1])]
        self.obs, self.actions, self.rewards, self.terms, self.truncs = arrays

    def reset(self, seed):
        for i, env in enumerate(self.envs):
            self.obs[i] = env.reset(seed=seed + i)[0]

    def step(self, g):
        a, b = self.bounds[g]
        obs, rewards, terms, truncs = self.obs, self.rewards, self.terms, self.truncs
        for i, action in zip(range(a, b), self.actions[a:b].tolist()):
            env = self.envs[i]
            o, rewards[i], te, tr, _ = env.step(action)
            terms[i], truncs[i] = te, tr
            if te or tr:  # same-step autoreset: the new episode's first obs
                o, _ = env.reset()
            obs[i] = o

    def snapshot(self):
        """Every env's episode so far (see :class:`kgrl_min.envs.EpisodeRecorder`)."""
        return [e.snapshot() for e in self.envs]

    def restore(self, snaps):
        """Replay ``snaps`` into the envs; the observations land in the shared array."""
        for i, (e, snap) in enumerate(zip(self.envs, snaps)):
            self.obs[i] = e.restore(snap)

    def close(self):
        for env in self.envs:
            env.close()


def _shared(ctx, shape, dtype):
    raw = ctx.RawArray("b", int(np.prod(shape)) * np.dtype(dtype).itemsize)
    return raw, np.frombuffer(raw, dtype=dtype).reshape(shape)


def _worker(env_id, bounds, raws, shapes, dtypes, conn, view_size=7):
    arrays = [
        np.frombuffer(r, dtype=d).reshape(s) for r, s, d in zip(raws, shapes, dtypes)
    ]
    groups = _Groups(env_id, bounds, arrays, view_size)
    try:
        while True:
            cmd, arg = conn.recv()
            reply = None
            if cmd == "step":
                groups.step(arg)
            elif cmd == "reset":
                groups.reset(arg)
            elif cmd == "snapshot":
                reply = groups.snapshot()
            elif cmd == "restore":
                try:
                    groups.restore(arg)
                except ValueError as exc:
                    reply = str(exc)
            elif cmd == "close":
                break
            conn.send(reply)
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        groups.close()


class GroupedVectorEnv:
    """``n_envs`` copies of ``env_id`` in ``n_groups`` groups; see the module docstring."""

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        seed: int = 0,
        n_groups: int = 1,
        pipeline: bool = False,
        view_size: int = 7,
    ):
        n_groups = max(1, min(n_groups, n_envs))
        edges = np.linspace(0, n_envs, n_groups + 1).round().astype(int)
        self.bounds = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
        self.slices = [slice(a, b) for a, b in self.bounds]
        probe = make_sync(env_id, 1, view_size)
        self.single_observation_space = probe.single_observation_space
        self.single_action_space = probe.single_action_space
        probe.close()
        self.n_envs, self.seed, self.pipeline = n_envs, seed, pipeline
        shapes = [
            (n_envs, *self.single_observation_space.shape),
            (n_envs,),
            (n_envs,),
            (n_envs,),
            (n_envs,),
        ]
        dtypes = [
            self.single_observation_space.dtype,
            np.int64,
            np.float64,
            np.bool_,
            np.bool_,
        ]
        if pipeline:
            ctx = mp.get_context(
                "fork"
            )  # the worker imports nothing new and uses no torch
            shared = [_shared(ctx, s, d) for s, d in zip(shapes, dtypes)]
            raws, arrays = zip(*shared)
            self._conn, child = ctx.Pipe()
            self._proc = ctx.Process(
                target=_worker,
                args=(env_id, self.bounds, raws, shapes, dtypes, child, view_size),
                daemon=True,
            )
            self._proc.start()
            child.close()
            self._local = None
        else:
            arrays = [np.zeros(s, d) for s, d in zip(shapes, dtypes)]
            self._local = _Groups(env_id, self.bounds, arrays, view_size)
        self.obs, self.actions, self.rewards, self.terms, self.truncs = arrays
        self._closed = False

    def _call(self, cmd, arg):
        if self._local is not None:
            getattr(self._local, cmd)(arg)
        else:
            self._conn.send((cmd, arg))

    def _wait(self):
        if self._local is None:
            return self._conn.recv()
        return None

    def snapshot(self) -> list[dict]:
        """JSON state of every env's current episode, for a resume checkpoint."""
        if self._local is not None:
            return self._local.snapshot()
        self._conn.send(("snapshot", None))
        return self._conn.recv()

    def restore(self, snaps: list[dict]) -> np.ndarray:
        """Bring every env back to a :meth:`snapshot` (replaying its episode); its obs."""
        if len(snaps) != self.n_envs:
            raise ValueError(
                f"the snapshot holds {len(snaps)} envs, this vector env {self.n_envs}"
            )
        if self._local is not None:
            self._local.restore(snaps)
        else:
            self._conn.send(("restore", snaps))
            problem = self._conn.recv()
            if problem:
                raise ValueError(problem)
        return self.obs

    def reset(self) -> np.ndarray:
        self._call("reset", self.seed)
        self._wait()
        return self.obs

    def step_async(self, g: int, actions: np.ndarray) -> None:
        self.actions[self.slices[g]] = actions
        self._call("step", g)

    def step_wait(self, g: int):
        """(obs, rewards, terminated, truncated) of group ``g``; views valid until its next step."""
        self._wait()
        s = self.slices[g]
        return self.obs[s], self.rewards[s], self.terms[s], self.truncs[s]

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._local is not None:
            self._local.close()
            return
        try:
            self._conn.send(("close", None))
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.terminate()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
