"""Env steps per second of our SAC + HER against Stable-Baselines3's, on FetchPush, in one run.

Both sides use the same settings: the net widths and batch size of the chosen preset, lr, gamma
0.95, tau 0.05, a 1e6 buffer, HER (future, 4 goals), one gradient step per env step, one env,
one torch thread, automatic entropy tuning, ``learning_starts`` random steps first. Only the
training stretch *after* the warm-up is timed. To keep a busy machine's load from favouring
either side, the timed stretches alternate (ours, SB3, ours, SB3, ...) and each side's rate is
its total steps over its total time. (SB3's critic also sees the achieved goal, 3 more inputs.)

    nice python benchmarks/fetch_throughput.py --settings tutorial,paper

The last stdout line is one JSON object: per setting ``ours``, ``sb3`` (steps/s), ``ratio``;
``target`` 1.5 and ``met`` (ratio >= target at every setting run).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from kgrl_min.actors.continuous import make_continuous_actor  # noqa: E402
from kgrl_min.configs import preset_config  # noqa: E402
from kgrl_min.knowledge import KnowledgeSet, knowledge_for  # noqa: E402
from kgrl_min.sac import SAC  # noqa: E402

TARGET = 1.5
#: timed steps per stretch and stretches per side, by setting (paper updates take ~0.5 s each)
PLAN = {"tutorial": (150, 3), "paper": (8, 2)}


def make_ours(env_id, preset, method, learning_starts, seed):
    cfg = preset_config(preset, env_id, method, learning_starts=learning_starts, eval_every=0)
    kset = knowledge_for(env_id) if method != "sac" else KnowledgeSet()
    actor = make_continuous_actor(method, 28, 4, kset.names, kset.stds.tolist() if len(kset) else (), hidden=cfg.hidden)
    agent = SAC(env_id, actor, kset, cfg, seed)
    return agent, cfg


def make_sb3(env_id, cfg, learning_starts, seed):
    import gymnasium as gym
    import gymnasium_robotics
    from stable_baselines3 import SAC as SB3SAC
    from stable_baselines3 import HerReplayBuffer

    gym.register_envs(gymnasium_robotics)
    env = gym.make(env_id)
    return SB3SAC(
        "MultiInputPolicy", env, learning_rate=cfg.lr, buffer_size=cfg.buffer_size, learning_starts=learning_starts,
        batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma, train_freq=1, gradient_steps=1,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": cfg.n_sampled_goal, "goal_selection_strategy": "future"},
        policy_kwargs={"net_arch": list(cfg.hidden)}, seed=seed, device="cpu", verbose=0,
    )


def measure(setting, env_id, learning_starts, seed, method="sac"):
    steps, rounds = PLAN[setting]
    ours, cfg = make_ours(env_id, setting, method, learning_starts, seed)
    sb3 = make_sb3(env_id, cfg, learning_starts, seed)
    from stable_baselines3.common.logger import Logger

    sb3.set_logger(Logger(folder=None, output_formats=[]))  # SB3's default logger makes a /tmp folder per run
    # warm-up: the random steps plus a few updates (allocations, first-call costs)
    ours.run(learning_starts + 3)
    sb3.learn(learning_starts + 3)
    t_ours = t_sb3 = 0.0
    n_ours = n_sb3 = 0
    for _ in range(rounds):
        t = time.perf_counter()
        ours.run(steps)
        t_ours += time.perf_counter() - t
        n_ours += steps
        t = time.perf_counter()
        sb3.learn(steps, reset_num_timesteps=False)
        t_sb3 += time.perf_counter() - t
        n_sb3 += steps
    ours.close()
    sb3.get_env().close()
    r_ours, r_sb3 = n_ours / t_ours, n_sb3 / t_sb3
    return {"hidden": list(cfg.hidden), "batch_size": cfg.batch_size, "method": method, "timed_steps": n_ours,
            "ours": round(r_ours, 2), "sb3": round(r_sb3, 2), "ratio": round(r_ours / r_sb3, 2),
            "ms_per_step_ours": round(1000 / r_ours, 1), "ms_per_step_sb3": round(1000 / r_sb3, 1)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--settings", default="tutorial,paper")
    p.add_argument("--env", default="FetchPush-v4")
    p.add_argument("--learning-starts", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--kian", action="store_true", help="also time our KIAN at the tutorial setting (no SB3 peer)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    result = {"env": args.env, "threads": 1, "target": TARGET, "machine": platform.processor() or platform.machine()}
    for setting in [s for s in args.settings.split(",") if s]:
        r = measure(setting, args.env, args.learning_starts, args.seed)
        result[setting] = r
        print(f"{setting}: ours {r['ours']} steps/s, SB3 {r['sb3']} steps/s, ratio {r['ratio']}", file=sys.stderr, flush=True)
    if args.kian:
        agent, _ = make_ours(args.env, "tutorial", "kian", args.learning_starts, args.seed)
        agent.run(args.learning_starts + 3)
        t = time.perf_counter()
        agent.run(150)
        result["kian_tutorial_steps_per_s"] = round(150 / (time.perf_counter() - t), 2)
        agent.close()
    ratios = [result[s]["ratio"] for s in PLAN if s in result]
    result["met"] = bool(ratios) and all(r >= TARGET for r in ratios)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
