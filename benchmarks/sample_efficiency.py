"""Sample efficiency on MiniGrid (the paper's Fig. 3 question): how many frames each method needs.

For each task and method, trains ``--seeds`` seeds through ``kgrl_min.ppo.train`` and prints
the mean return over the last 5 updates at the budget, and the frames at which the running mean
return first reached ``--threshold`` (median over seeds; seeds that never reach it count as
never, and the median is "never" when half of them or more never reach it).

Runs are written to ``--out/TASK/METHOD/seed_S/metrics.csv`` and reused when present, so an
interrupted sweep resumes where it stopped. The last stdout line is one JSON object with the
table. Paper budgets: DoorKey-5x5 75K, Unlock 300K, DoorKey-8x8 1M frames (App. B.4 lists 3M
for DoorKey-8x8; 1M is this benchmark's budget).

Example: ``python benchmarks/sample_efficiency.py --tasks DoorKey-5x5 --seeds 5``
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
import time
from pathlib import Path

TASKS = {
    "DoorKey-5x5": ("MiniGrid-DoorKey-5x5-v0", 75_000),
    "Unlock": ("MiniGrid-Unlock-v0", 300_000),
    "DoorKey-8x8": ("MiniGrid-DoorKey-8x8-v0", 1_000_000),
}
METHODS = ("kian", "ppo", "a2t", "kogun", "ppo_bc", "bc")
#: variants beyond the paper's rows, selectable with --methods (an ablation of the inner-weight cap)
VARIANTS = {"kian_t0.5": ("kian", {"temperature": 0.5})}


def read_metrics(path: Path):
    with open(path) as fh:
        return [{k: float(v) if v not in ("", "nan") else math.nan for k, v in row.items()} for row in csv.DictReader(fh)]


def run_one(env_id: str, method: str, frames: int, seed: int, out: Path):
    from kgrl_min.ppo import PPOConfig, train

    path = out / "metrics.csv"
    done = out / "DONE"
    if not done.exists():
        out.mkdir(parents=True, exist_ok=True)
        base, actor_kwargs = VARIANTS.get(method, (method, {}))
        cfg = PPOConfig(bc_coef=0.001 if base == "ppo_bc" else 0.0)
        start = time.perf_counter()
        train(env_id, base, frames, seed, cfg=cfg, metrics_path=path, progress=False, actor_kwargs=actor_kwargs)
        done.write_text(f"{time.perf_counter() - start:.1f}\n")
    return read_metrics(path)


def first_reach(rows, threshold, min_episodes=16):
    # a running mean over fewer than n_envs episodes is not counted (kgrl_min.ppo.EpisodeLog)
    for r in rows:
        if r["episodes"] >= min_episodes and r["return_mean"] >= threshold:
            return r["frames"]
    return math.inf


def median_frames(values):
    m = statistics.median(values)
    return None if math.isinf(m) else m


def fmt(frames):
    return "never" if frames is None else f"{frames:,.0f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", default=",".join(TASKS), help=f"comma-separated, from {list(TASKS)}")
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--frames", type=int, default=None, help="override every task's budget")
    p.add_argument("--threshold", type=float, default=0.9)
    p.add_argument("--also", type=lambda t: [float(x) for x in t.split(",")], default=[0.5, 0.8],
                   help="further thresholds whose median frames are reported (early learning)")
    p.add_argument("--out", type=Path, default=Path("runs/sample_efficiency"))
    args = p.parse_args()
    table = {}
    for task in args.tasks.split(","):
        env_id, budget = TASKS[task]
        budget = args.frames or budget
        table[task] = {"env": env_id, "frames": budget, "methods": {}}
        for method in args.methods.split(","):
            finals, reach, all_rows = [], [], []
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                rows = run_one(env_id, method, budget, seed, args.out / task / method / f"seed_{seed}")
                tail = [r["return_mean"] for r in rows[-5:] if not math.isnan(r["return_mean"])]
                finals.append(sum(tail) / len(tail) if tail else math.nan)
                reach.append(first_reach(rows, args.threshold))
                all_rows.append(rows)
            med = median_frames(reach)
            early = {f"frames_to_{th}_median": median_frames([first_reach(r, th) for r in all_rows])
                     for th in args.also}
            row = {
                "return_at_budget": statistics.fmean(finals),
                "return_at_budget_per_seed": [round(f, 3) for f in finals],
                "frames_to_threshold_median": med,
                "frames_to_threshold_per_seed": [None if math.isinf(r) else r for r in reach],
                **early,
            }
            table[task]["methods"][method] = row
            print(f"{task:12s} {method:10s} return@{budget:,}: {row['return_at_budget']:.3f}  "
                  f"frames to {args.threshold}: {'never' if med is None else f'{med:,.0f}'}  "
                  f"(reached by {sum(not math.isinf(r) for r in reach)}/{len(reach)} seeds)  "
                  + "  ".join(f"to {th}: {fmt(row[f'frames_to_{th}_median'])}" for th in args.also), flush=True)
        ms = table[task]["methods"]
        if "kian" in ms and "ppo" in ms and ms["kian"]["frames_to_threshold_median"] and ms["ppo"]["frames_to_threshold_median"]:
            ratio = ms["kian"]["frames_to_threshold_median"] / ms["ppo"]["frames_to_threshold_median"]
            table[task]["kian_over_ppo_frames"] = ratio
            print(f"{task}: KIAN needs {ratio:.2f}x PPO's frames (target <= 0.5: {'met' if ratio <= 0.5 else 'NOT met'})")
    print(json.dumps({"threshold": args.threshold, "seeds": args.seeds, "tasks": table}))


if __name__ == "__main__":
    main()
