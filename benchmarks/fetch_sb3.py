"""Our SAC + HER at ``--preset cpu`` against Stable-Baselines3's at the same settings.

One run each side on FetchPush-v4, one torch thread, the portable numeric pins on both
(``import kgrl_min`` first: the constraint our runs live under). Ours is a stored run of
the ``fetch_cpu`` experiment (``--ours``, its ``metrics.csv``); SB3's is trained here with
what ``--preset cpu`` sets: 3 x 256 nets, batch 256, lr 1e-3, gamma 0.95, tau 0.05, a 1e6
buffer, HER (future, 4 goals), 1,000 random steps first, 2 gradient steps after every 5th
env step (``train_freq=5, gradient_steps=2``), observations and goals normalised by
running statistics (``VecNormalize``: clip 5, and SB3's own epsilon 1e-8 where ours floors
the standard deviation at 0.01). Every ``--eval-every`` steps both are judged the same way:
``--eval-episodes`` greedy episodes, success as ``info['is_success']`` at the last step.

Reported: both learning curves (env steps, success rate, wall seconds), each side's env
steps per second over the whole run, their ratio (ours / SB3), the first step each side's
evaluation reached 0.8, and the success over the last 20K steps.

    python benchmarks/fetch_sb3.py --ours results/fetch_cpu/FetchPush/sac/seed_0 \\
        --frames 300000 --out results/benchmarks/fetch_sb3_cpu.json

The JSON is rewritten after every evaluation, so a stopped run leaves its curve so far
(``"finished": false``). The last stdout line is the JSON.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import kgrl_min  # noqa: E402,F401  (the numeric pins, before torch runs)
import numpy as np  # noqa: E402
import torch  # noqa: E402
from kgrl_min.lab.runs import has_metrics, open_metrics  # noqa: E402

ENV = "FetchPush-v4"
TARGET = 0.8


def ours_curve(run: Path) -> dict:
    """The stored run's evaluation curve and its rate (from its metrics.csv)."""
    with open_metrics(run) as fh:  # a stored run's log is gzipped
        rows = list(csv.DictReader(fh))
    curve = [[int(float(r["frames"])), float(r["eval_success_rate"])]
             for r in rows if r.get("eval_success_rate")]
    prov = json.loads((run / "provenance.json").read_text()) if (
        run / "provenance.json").exists() else {}
    return {"run": str(run), "curve": curve, "frames": curve[-1][0] if curve else 0,
            "steps_per_s": float(rows[-1]["fps"]) if rows else None,
            "provenance": {k: prov.get(k) for k in ("commit", "command", "machine")}}


def evaluate(model, venv, episodes: int, seed: int) -> float:
    import gymnasium as gym

    env = gym.make(ENV)
    wins = 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        info = {}
        for _ in range(env.spec.max_episode_steps):
            norm = venv.normalize_obs({k: v[None] for k, v in obs.items()})
            action, _ = model.predict(norm, deterministic=True)
            obs, _, _, _, info = env.step(action[0])
        wins += bool(info.get("is_success", 0.0))
    env.close()
    return wins / episodes


def first_at(curve, threshold):
    return next((f for f, s in curve if s >= threshold), None)


def tail_mean(curve, last: int):
    if not curve:
        return None
    end = curve[-1][0]
    xs = [s for f, s in curve if f > end - last]
    return round(float(np.mean(xs)), 3)


def provenance() -> dict:
    from kgrl_min.numerics import state

    def git(*a):
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True,
                              text=True).stdout.strip()

    import stable_baselines3

    return {"commit": git("rev-parse", "--short", "HEAD"),
            "command": "python benchmarks/fetch_sb3.py " + " ".join(sys.argv[1:]),
            "numerics": state()["mode"], "cpu": state()["cpu"],
            "stable_baselines3": stable_baselines3.__version__,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ours", type=Path, required=True, help="a fetch_cpu run folder")
    p.add_argument("--frames", type=int, default=300_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-every", type=int, default=2000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if not has_metrics(args.ours):
        p.error(f"--ours: {args.ours} has no metrics.csv")
    import gymnasium as gym
    import gymnasium_robotics
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)
    gym.register_envs(gymnasium_robotics)
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV)]), norm_obs=True,
                        norm_reward=False, clip_obs=5.0)
    model = SAC("MultiInputPolicy", venv, learning_rate=1e-3, buffer_size=1_000_000,
                learning_starts=1000, batch_size=256, tau=0.05, gamma=0.95,
                train_freq=5, gradient_steps=2, replay_buffer_class=HerReplayBuffer,
                replay_buffer_kwargs={"n_sampled_goal": 4,
                                      "goal_selection_strategy": "future"},
                policy_kwargs={"net_arch": [256, 256, 256]}, seed=args.seed,
                device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    result = {"benchmark": "fetch_sb3", "env": ENV, "settings": "--preset cpu",
              "threshold": TARGET, "provenance": provenance(), "finished": False}
    curve, train_s = [], 0.0
    while model.num_timesteps < args.frames:
        t = time.perf_counter()
        model.learn(args.eval_every, reset_num_timesteps=False)
        train_s += time.perf_counter() - t
        success = evaluate(model, venv, args.eval_episodes, 10_000 + len(curve))
        curve.append([int(model.num_timesteps), success, round(train_s, 1)])
        ours = ours_curve(args.ours)
        sb3 = {"curve": curve, "frames": int(model.num_timesteps),
               "steps_per_s": round(model.num_timesteps / train_s, 2)}
        result.update({
            "finished": model.num_timesteps >= args.frames, "sb3": sb3, "ours": ours,
            "ratio_steps_per_s": (round(ours["steps_per_s"] / sb3["steps_per_s"], 2)
                                  if ours["steps_per_s"] else None),
            "first_at_threshold": {"ours": first_at(ours["curve"], TARGET),
                                   "sb3": first_at([c[:2] for c in curve], TARGET)},
            "last_20k_success": {"ours": tail_mean(ours["curve"], 20_000),
                                 "sb3": tail_mean([c[:2] for c in curve], 20_000)},
        })
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(result, indent=1) + "\n")
        os.replace(tmp, args.out)
        print(f"{model.num_timesteps}: SB3 success {success:.2f}, "
              f"{sb3['steps_per_s']} steps/s", file=sys.stderr, flush=True)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
