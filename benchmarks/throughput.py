"""Frames per second on MiniGrid-DoorKey-5x5 with 16 envs, all measured in one run:

* ``env_fps``: the vector env our PPO uses (kgrl_min.vec), random actions: the
  ceiling;
* ``env_stock_fps``: the same with MiniGrid's own ``gen_obs`` (before
  kgrl_min.minigrid_view);
* ``ppo_fps``: our PPO (kgrl_min.ppo, plain actor) training;
* ``kian_fps``: our PPO with the KIAN actor and the task's knowledge set;
* ``sb3_ppo_fps``: Stable-Baselines3 PPO with the same hyper-parameters and the same
  small CNN, on MiniGrid as it ships; ``sb3_ppo_fast_view_fps``: the same SB3 on our
  faster view, so that ``ppo_over_sb3_same_view`` compares the two PPO implementations
  alone;
* ``sweep_*``: one PPO run alone vs one run per core at once (separate processes, one
  torch thread each): ``sweep_scaling`` = total frames/s of the sweep / frames/s of the
  lone run;
* ``breakdown_*``: seconds per 2,048-frame update by term (see :func:`breakdown`).

Usage: ``python benchmarks/throughput.py [--frames 40960] [--repeats 2] [--no-sweep]
[--out results/benchmarks/throughput.json]``. Each number is the best of ``--repeats``
runs (the least disturbed by whatever else the machine is doing; every run's rate is
kept under ``per_repeat``). The last stdout line is one JSON object with the rates,
their ratios, the targets of issue 14 and the load average (other jobs on the machine
lower every rate, the sweep's most); ``--out`` writes it too, with the commit, the CPU
and the command.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from importlib.metadata import version
from pathlib import Path

# this checkout's kgrl_min (the venv's editable install may point at another), imported
# before numpy and torch so that its numeric pins are in force for every rate below
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import kgrl_min  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from provenance import finish, provenance, write  # noqa: E402

# issue 14's targets, the ones the README's table is judged by
from kgrl_min.lab.benchmarks import TARGETS  # noqa: E402

ENV_ID = "MiniGrid-DoorKey-5x5-v0"
N_ENVS, N_STEPS = 16, 128


def env_fps(frames: int, seed: int, stock: bool = False) -> float:
    """Random actions through the vector env our PPO uses (kgrl_min.vec: Gymnasium's
    SyncVectorEnv); ``stock``: the same envs with MiniGrid's own observation code."""
    from kgrl_min import envs as E
    from kgrl_min.vec import GroupedVectorEnv

    rng = np.random.default_rng(seed)
    steps = max(1, frames // N_ENVS)
    actions = rng.integers(0, 7, (steps, N_ENVS))
    fast_view = E.install_fast_view
    if stock:
        E.install_fast_view = lambda env: False
    try:
        envs = GroupedVectorEnv(ENV_ID, N_ENVS, seed)
    finally:
        E.install_fast_view = fast_view
    envs.reset()
    start = time.perf_counter()
    for a in actions:
        envs.step_async(0, a)
        envs.step_wait(0)
    fps = steps * N_ENVS / (time.perf_counter() - start)
    envs.close()
    return fps


def ours_fps(method: str, frames: int, seed: int) -> float:
    from kgrl_min.ppo import train

    start = time.perf_counter()
    _, hist, _ = train(ENV_ID, method, frames, seed, progress=False)
    return hist[-1]["frames"] / (time.perf_counter() - start)


def _sweep_run(frames: int, seed: int) -> tuple:
    torch.set_num_threads(1)
    from kgrl_min.ppo import train

    start = time.time()
    _, hist, _ = train(ENV_ID, "ppo", frames, seed, progress=False)
    return hist[-1]["frames"], start, time.time()


def sweep_fps(frames: int, seed: int, workers: int) -> float:
    """Total frames/s of ``workers`` independent PPO runs at once, one process each (how
    kgrl_min.sweep runs a grid locally), from the first start to the last end."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    os.environ.setdefault("OMP_NUM_THREADS", "1")  # no thread pools fighting for cores
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        pool.submit(int).result()  # one worker up before the clock matters (imports)
        jobs = [pool.submit(_sweep_run, frames, seed + i) for i in range(workers)]
        done = [j.result() for j in jobs]
    wall = max(end for *_, end in done) - min(start for _, start, _ in done)
    return sum(frames for frames, _, _ in done) / wall


def sb3_fps(frames: int, seed: int, fast_view: bool = False) -> float:
    import gymnasium as gym
    from minigrid.wrappers import ImgObsWrapper
    from stable_baselines3 import PPO
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from kgrl_min.nets import MiniGridEncoder

    class Encoder(BaseFeaturesExtractor):
        # the very conv encoder our actors use, so both sides do the same arithmetic
        def __init__(self, space):
            super().__init__(space, features_dim=MiniGridEncoder.out_dim)
            self.net = MiniGridEncoder()

        def forward(self, obs):
            # SB3 has already moved channels first (VecTransposeImage): (B, 3, 7, 7)
            return self.net.conv(obs.float()).flatten(1)

    from kgrl_min.minigrid_view import install

    def make():
        env = ImgObsWrapper(gym.make(ENV_ID))
        if fast_view:
            install(env)
        return env

    venv = DummyVecEnv([make for _ in range(N_ENVS)])
    model = PPO(
        "MlpPolicy", venv, n_steps=N_STEPS, batch_size=256, n_epochs=4,
        learning_rate=1e-3, gamma=0.99, gae_lambda=0.95, clip_range=0.2,
        clip_range_vf=0.2, ent_coef=0.01, vf_coef=0.5, max_grad_norm=0.5,
        normalize_advantage=False, seed=seed, device="cpu", verbose=0,
        policy_kwargs=dict(features_extractor_class=Encoder,
                           net_arch=dict(pi=[64], vf=[64]),
                           activation_fn=torch.nn.Tanh, normalize_images=False,
                           optimizer_kwargs=dict(eps=1e-8)),
    )
    from stable_baselines3.common.logger import Logger

    # SB3's default logger makes a /tmp folder per run
    model.set_logger(Logger(folder=None, output_formats=[]))
    start = time.perf_counter()
    model.learn(total_timesteps=frames)
    fps = model.num_timesteps / (time.perf_counter() - start)
    venv.close()
    return fps


class _Clock:
    """Seconds spent inside wrapped callables, by term (a wrapped call inside another
    wrapped call is charged to the inner term only)."""

    def __init__(self):
        self.s, self._stack = {}, []

    def wrap(self, term, fn):
        def timed(*a, **k):
            t0 = time.perf_counter()
            self._stack.append(0.0)
            try:
                return fn(*a, **k)
            finally:
                dt = time.perf_counter() - t0
                inner = self._stack.pop()
                self.s[term] = self.s.get(term, 0.0) + dt - inner
                if self._stack:
                    self._stack[-1] += dt

        return timed


def breakdown(method: str, frames: int, seed: int) -> dict:
    """Seconds per 2,048-frame update by term, from timers wrapped around our PPO's
    parts (one untimed warm-up update first). ``acting`` is the actor's forward pass,
    sampling and the buffer writes; ``bookkeeping`` is everything not named (episode
    records, GAE, numpy/torch copies, the training loop)."""
    from kgrl_min import envs as E
    from kgrl_min import ppo as P

    torch.manual_seed(seed)
    np.random.seed(seed)
    n_actions = E.n_actions_of(ENV_ID)
    kset = P.knowledge_for(ENV_ID, None, n_actions)
    algo = P.PPO(ENV_ID, P.make_actor(method, n_actions, kset.names), kset,
                 P.PPOConfig(), seed)
    algo.update(*algo.collect())  # warm-up
    clock = _Clock()
    envs, actor, opt = algo.envs, algo.actor, algo.optimizer
    envs.step_async = clock.wrap("env stepping", envs.step_async)
    envs.step_wait = clock.wrap("env stepping", envs.step_wait)
    algo.knowledge = clock.wrap("knowledge programs", algo.knowledge)
    algo.act = clock.wrap("acting", algo.act)
    forward = actor.forward

    def fwd(*a, **k):  # the update's forward passes are those under autograd
        if torch.is_grad_enabled():
            return clock.wrap("learn: forward", forward)(*a, **k)
        return forward(*a, **k)

    actor.forward = fwd
    backward = torch.Tensor.backward
    clip = torch.nn.utils.clip_grad_norm_
    torch.Tensor.backward = clock.wrap("learn: backward", backward)
    torch.nn.utils.clip_grad_norm_ = clock.wrap("learn: optimiser", clip)
    opt.step = clock.wrap("learn: optimiser", opt.step)
    opt.zero_grad = clock.wrap("learn: optimiser", opt.zero_grad)
    update = clock.wrap("learn: loss and minibatches", algo.update)
    n = max(1, frames // (N_ENVS * N_STEPS))
    try:
        start = time.perf_counter()
        for _ in range(n):
            update(*algo.collect())
            algo.episodes.summary()
        total = time.perf_counter() - start
    finally:
        torch.Tensor.backward, torch.nn.utils.clip_grad_norm_ = backward, clip
        algo.close()
    out = {k: v / n for k, v in clock.s.items()}
    out["bookkeeping"] = total / n - sum(out.values())
    out["total"] = total / n
    return {k: round(v, 4) for k, v in out.items()}




def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=40960)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=os.cpu_count(),
                   help="runs at once in the sweep measurement (default: one per core)")
    p.add_argument("--no-sweep", action="store_true", help="skip the sweep measurement")
    p.add_argument("--out", type=Path, default=None, help="write the JSON here too")
    args = p.parse_args(argv)
    started = time.time()
    prov = provenance("throughput.py", {k: v for k, v in vars(args).items()
                                        if k != "out"})
    torch.set_num_threads(1)
    load_before = os.getloadavg()[0]
    f, s = args.frames, args.seed
    runs = {
        "env_fps": lambda: env_fps(f, s),
        "env_stock_fps": lambda: env_fps(f, s, stock=True),
        "ppo_fps": lambda: ours_fps("ppo", f, s),
        "kian_fps": lambda: ours_fps("kian", f, s),
        "sb3_ppo_fps": lambda: sb3_fps(f, s),
        "sb3_ppo_fast_view_fps": lambda: sb3_fps(f, s, fast_view=True),
    }
    per_repeat = {k: [] for k in runs}
    for rep in range(args.repeats):
        # interleaved, so a disturbance hits every contender alike
        for name, fn in runs.items():
            per_repeat[name].append(round(fn(), 1))
            print(f"repeat {rep + 1}: {name} = {per_repeat[name][-1]:,.0f} frames/s",
                  file=sys.stderr, flush=True)
    best = {k: max(v) for k, v in per_repeat.items()}
    ratios = {
        "ppo_over_sb3": best["ppo_fps"] / best["sb3_ppo_fps"],
        "kian_over_ppo": best["kian_fps"] / best["ppo_fps"],
        "ppo_over_env": best["ppo_fps"] / best["env_fps"],
        "ppo_over_sb3_same_view": best["ppo_fps"] / best["sb3_ppo_fast_view_fps"],
        "ppo_over_env_stock": best["ppo_fps"] / best["env_stock_fps"],
    }
    result = {k: round(v, 1) for k, v in best.items()}
    result["sweep_measured"] = not args.no_sweep
    if not args.no_sweep:
        single = sweep_fps(f, s, 1)
        total = sweep_fps(f, s, args.workers)
        ratios["sweep_scaling"] = total / single
        result.update(sweep_single_fps=round(single, 1),
                      sweep_total_fps=round(total, 1), sweep_workers=args.workers)
        print(f"sweep: 1 run {single:,.0f}, {args.workers} runs {total:,.0f} frames/s",
              file=sys.stderr)
    bd = {m: breakdown(m, f, s) for m in ("ppo", "kian")}
    for m, terms in bd.items():
        print(f"{m} per 2,048-frame update: "
              + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in terms.items()),
              file=sys.stderr)
    for k, target in TARGETS.items():
        if k in ratios:
            v = ratios[k]
            print(f"{k}: {v:.2f} (target >= {target}: "
                  f"{'met' if v >= target else 'NOT met'})", file=sys.stderr)
    result.update({k: round(v, 3) for k, v in ratios.items()})
    result.update({f"breakdown_{m}_s": terms for m, terms in bd.items()})
    result.update({
        "per_repeat": per_repeat,
        "targets": TARGETS,
        "met": {k: ratios[k] >= t for k, t in TARGETS.items() if k in ratios},
        "load_avg_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
        "env": ENV_ID, "n_envs": N_ENVS, "n_steps": N_STEPS, "frames": args.frames,
        "repeats": args.repeats, "torch_threads": 1,
        "numerics": kgrl_min.numerics.state()["mode"],
        "versions": {n: version(n) for n in ("torch", "minigrid", "stable_baselines3")},
        "machine": f"{platform.machine()}, {os.cpu_count()} cpus",
        "provenance": finish(prov, started),
    })
    write(args.out, result)


if __name__ == "__main__":
    main()
