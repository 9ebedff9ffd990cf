"""Our PPO against the paper's PPO code base on a MiniGrid task: same settings, seeds.

The paper's MiniGrid agents are trained with rl-starter-files on torch-ac. This script
trains

* ``ours``: ``kgrl_min.ppo`` with the plain actor (the sweep's ``ppo``), and
* ``torch_ac``: torch-ac 1.4.0's ``PPOAlgo`` (``pip install -r requirements-peer.txt``)
  with an actor-critic of rl-starter-files' shape (3 convs, 64-unit actor and critic
  heads, unit-norm Linear rows), its settings (16 envs x 128 frames, 4 epochs, batch
  256, lr 1e-3, clip 0.2, entropy 0.01, value 0.5, grad-norm 0.5, Adam eps 1e-8) and its
  seeding (env ``i`` reset with ``seed + 10000 i``), on MiniGrid as it ships,

so that a task PPO does not learn here can be told apart from a bug of ours. It prints
per implementation the return at the budget (mean of the last 5 updates' running means)
and the frames at which the running mean first reaches ``--threshold`` (never: not
within the budget).

Runs go to ``--out/ENV/IMPL/seed_S/metrics.csv`` and are reused when finished (a
``DONE`` file), so a killed benchmark starts again only the runs it had not finished.
The last stdout line is one JSON object. Example (about 35 min per run here at 3M):

    python benchmarks/peer_ppo.py --env MiniGrid-DoorKey-8x8-v0 --frames 3000000
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch
# the sample-efficiency benchmark's CSV reader and threshold rule (this script's folder
# is on sys.path when it runs)
from sample_efficiency import first_reach, read_metrics

ROOT = Path(__file__).resolve().parents[1]
IMPLS = ("ours", "torch_ac")
N_ENVS, N_STEPS = 16, 128


class SerialEnv:
    """torch-ac's ParallelEnv contract (reset on terminated or truncated) in one
    process: a process per env does not help on a 2-core machine, and one process keeps
    the one-torch-thread comparison fair."""

    def __init__(self, envs):
        self.envs = envs

    def reset(self):
        return [e.reset()[0] for e in self.envs]

    def step(self, actions):
        out = []
        for env, a in zip(self.envs, actions):
            obs, reward, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                obs, _ = env.reset()
            out.append((obs, reward, terminated, truncated, info))
        return zip(*out)


def torch_ac_model(n_actions: int):
    import torch.nn as nn
    import torch_ac
    from torch.distributions import Categorical

    def unit_rows(m):
        # rl-starter-files' init: N(0, 1) rows scaled to norm 1, zero bias
        if isinstance(m, nn.Linear):
            m.weight.data.normal_(0, 1)
            m.weight.data /= m.weight.data.pow(2).sum(1, keepdim=True).sqrt()
            m.bias.data.zero_()

    class ActorCritic(nn.Module, torch_ac.ACModel):
        recurrent = False

        def __init__(self):
            super().__init__()
            # a 7x7 view: 2x2 conv -> 6x6, pool -> 3x3, two 2x2 convs -> 1x1 x 64
            self.conv = nn.Sequential(nn.Conv2d(3, 16, 2), nn.ReLU(), nn.MaxPool2d(2),
                                      nn.Conv2d(16, 32, 2), nn.ReLU(),
                                      nn.Conv2d(32, 64, 2), nn.ReLU())
            self.actor = nn.Sequential(nn.Linear(64, 64), nn.Tanh(),
                                       nn.Linear(64, n_actions))
            self.critic = nn.Sequential(nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 1))
            self.apply(unit_rows)

        def forward(self, obs):
            x = self.conv(obs.image.permute(0, 3, 1, 2)).flatten(1)
            return Categorical(logits=self.actor(x)), self.critic(x)[:, 0]

    return ActorCritic()


def train_torch_ac(env_id: str, frames: int, seed: int, path: Path) -> None:
    import gymnasium as gym
    import minigrid  # noqa: F401 - registers the MiniGrid ids
    import torch_ac
    import torch_ac.algos.base as base

    base.ParallelEnv = SerialEnv  # see SerialEnv
    torch.manual_seed(seed)
    np.random.seed(seed)
    envs = [gym.make(env_id) for _ in range(N_ENVS)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + 10000 * i)

    def preprocess(obss, device=None):
        image = np.array([o["image"] for o in obss])
        return torch_ac.DictList({"image": torch.tensor(image, dtype=torch.float)})

    algo = torch_ac.PPOAlgo(
        envs, torch_ac_model(envs[0].action_space.n), "cpu",
        num_frames_per_proc=N_STEPS, discount=0.99, lr=1e-3, gae_lambda=0.95,
        entropy_coef=0.01, value_loss_coef=0.5, max_grad_norm=0.5, recurrence=1,
        adam_eps=1e-8, clip_eps=0.2, epochs=4, batch_size=256,
        preprocess_obss=preprocess)
    done, update, start = 0, 0, time.perf_counter()
    with open(path, "w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(["update", "frames", "fps", "return_mean", "episodes"])
        while done < frames:
            exps, logs = algo.collect_experiences()
            algo.update_parameters(exps)
            done += logs["num_frames"]
            update += 1
            # rl-starter-files' running mean: the last max(finished, 16) episodes
            returns = logs["return_per_episode"]
            out.writerow([update, done, round(done / (time.perf_counter() - start)),
                          f"{np.mean(returns):.6g}", len(returns)])


def train_ours(env_id: str, frames: int, seed: int, path: Path) -> None:
    from kgrl_min.ppo import PPOConfig, train

    train(env_id, "ppo", frames, seed, cfg=PPOConfig(), metrics_path=path,
          progress=False)


def provenance(impl: str, env_id: str, frames: int, seed: int, wall_s: float) -> dict:
    """What made a run: commit, command, machine, versions (stored beside its CSV, so a
    run kept under results/ says where it came from)."""
    from importlib.metadata import version

    from kgrl_min.numerics import cpu_info

    def git(*a):
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True,
                              text=True).stdout.strip()

    return {"impl": impl, "env": env_id, "frames": frames, "seed": seed,
            "wall_s": round(wall_s, 1), "commit": git("rev-parse", "--short", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
            "command": "python benchmarks/peer_ppo.py " + " ".join(sys.argv[1:]),
            "cpu": cpu_info(), "load_average": list(os.getloadavg()),
            "versions": {p: version(p) for p in ("torch", "minigrid", "gymnasium")
                         + (("torch-ac",) if impl == "torch_ac" else ())},
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def run_one(impl: str, env_id: str, frames: int, seed: int, out: Path) -> list[dict]:
    path, done = out / "metrics.csv", out / "DONE"
    if not done.exists():
        out.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        (train_ours if impl == "ours" else train_torch_ac)(env_id, frames, seed, path)
        wall = time.perf_counter() - start
        (out / "provenance.json").write_text(json.dumps(
            provenance(impl, env_id, frames, seed, wall), indent=1) + "\n")
        done.write_text(f"{wall:.1f}\n")
    return read_metrics(path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="MiniGrid-DoorKey-5x5-v0")
    p.add_argument("--frames", type=int, default=75_000)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--impls", nargs="+", choices=IMPLS, default=list(IMPLS))
    p.add_argument("--threshold", type=float, default=0.9)
    p.add_argument("--out", type=Path, default=Path("runs/peer_ppo"))
    args = p.parse_args()
    if "torch_ac" in args.impls:
        try:  # first: its import sets multiprocessing's start method, once per process
            import torch_ac  # noqa: F401
        except ImportError:
            raise SystemExit("torch_ac is not installed: pip install -r "
                             "requirements-peer.txt (or --impls ours)") from None
    torch.set_num_threads(1)  # these nets are ~100x slower with two threads here
    table = {}
    for impl in args.impls:
        finals, reach = [], []
        for seed in args.seeds:
            rows = run_one(impl, args.env, args.frames, seed,
                           args.out / args.env / impl / f"seed_{seed}")
            tail = [r["return_mean"] for r in rows[-5:]
                    if not math.isnan(r["return_mean"])]
            finals.append(round(statistics.fmean(tail), 3) if tail else math.nan)
            frames_at = first_reach(rows, args.threshold)
            reach.append(None if math.isinf(frames_at) else frames_at)
        table[impl] = {"return_at_budget_per_seed": finals,
                       f"frames_to_{args.threshold}_per_seed": reach}
        reached = ["never" if r is None else f"{r:,.0f}" for r in reach]
        print(f"{impl:9s} return at {args.frames:,} frames: {finals}  frames to "
              f"{args.threshold}: {reached}", flush=True)
    print(json.dumps({"env": args.env, "frames": args.frames, "seeds": args.seeds,
                      "threshold": args.threshold, "impls": table}))


if __name__ == "__main__":
    main()
