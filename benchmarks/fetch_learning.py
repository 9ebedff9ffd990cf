"""Learning runs on Fetch through the CLI: KIAN against SAC (and any other Fetch method).

Each (method, seed) is one ``python -m kgrl_min.train`` run followed by a 100-episode greedy
``python -m kgrl_min.evaluate``. Runs go one after another, or ``--jobs`` at a time as separate
processes (each uses one torch thread; more jobs than cores share them). Reported per run: the
final evaluation's success rate, the mean of the last ``--tail`` periodic 10-episode greedy
evaluations of training, the first env step at which one reached ``--threshold``, the training
steps/s; per method the means and whether every seed met the threshold. For scale,
``idle_success`` is the success rate of zero actions (episodes whose goal is drawn within 5 cm
of where the object already lies).

``--report-only`` reports the runs already in ``--out`` without training; a run stopped before
its end without a saved model is reported from its curve alone. A run stopped with Ctrl-C or
``kill`` saves its agent first (``kgrl_min.train`` exits 130) and is evaluated like a finished
one, marked ``"finished": false``.

    # the issue's FetchReach check (success >= 0.9 within 10K steps), tutorial settings
    nice python benchmarks/fetch_learning.py --env FetchReach-v4 --methods kian,sac --seeds 0,1 --frames 10000
    # FetchPush at a CPU budget (hours on 2 cores), and the paper-scale run (days on a CPU)
    nice python benchmarks/fetch_learning.py --env FetchPush-v4 --methods kian,sac --seeds 0,1 --frames 80000 --jobs 4
    nice python benchmarks/fetch_learning.py --env FetchPush-v4 --methods kian,sac,sac_bc,kogun,a2t,kian_naive,bc \\
        --seeds 0,1,2 --frames 1000000 --preset paper

The last stdout line is one JSON object.
"""
from __future__ import annotations

import argparse
import csv
import json
import shlex
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from kgrl_min.checkpoint import MODEL_FILE  # noqa: E402


def first_at(rows, key, threshold):
    for r in rows:
        if r.get(key) not in (None, "") and float(r[key]) >= threshold:
            return int(r["frames"])
    return None


def last_json(text: str) -> dict:
    return json.loads(text.strip().splitlines()[-1])


def eval_tail(rows, last: int):
    """Mean of the last ``last`` periodic greedy evaluations of training (None if there are none)."""
    vals = [float(r["eval_success_rate"]) for r in rows if r.get("eval_success_rate") not in (None, "")]
    return round(sum(vals[-last:]) / len(vals[-last:]), 3) if vals else None


def report(args, method, seed, out: Path, wall=None) -> dict:
    """One run's numbers from its folder; the 100-episode evaluation needs the saved model."""
    rows = list(csv.DictReader(open(out / "metrics.csv"))) if (out / "metrics.csv").exists() else []
    if not rows:
        return {"method": method, "seed": seed, "error": f"no metrics in {out}"}
    r = {"method": method, "seed": seed, "frames": int(rows[-1]["frames"]), "wall_s": wall,
         "steps_per_s": round(float(rows[-1]["fps"]), 1), "final_success": None, "final_return": None,
         f"eval_success_last{args.tail}": eval_tail(rows, args.tail),
         "first_eval_success_at": first_at(rows, "eval_success_rate", args.threshold),
         "train_success_last10": float(rows[-1]["success_rate"]), "out": str(out)}
    if not (out / MODEL_FILE).exists():  # stopped before the end: the curve is all there is
        r["finished"] = False
        return r
    ev = subprocess.run([sys.executable, "-m", "kgrl_min.evaluate", str(out), "--env", args.env, "--episodes",
                         str(args.episodes), "--seed", str(1000 + seed), "--greedy"], cwd=ROOT, capture_output=True, text=True)
    if ev.returncode != 0:
        return {**r, "error": ev.stderr[-2000:]}
    res = last_json(ev.stdout)
    done = json.loads((out / "config.json").read_text())
    return {**r, "finished": not done.get("interrupted", False), "final_success": res["success_rate"],
            "final_return": round(res["return_mean"], 2)}


def run_one(args, method, seed) -> dict:
    out = Path(args.out) / f"{args.env}_{method}_s{seed}"
    if args.report_only:
        return report(args, method, seed, out)
    cmd = [sys.executable, "-m", "kgrl_min.train", "--env", args.env, "--method", method, "--frames", str(args.frames),
           "--seed", str(seed), "--out", str(out), "--preset", args.preset, "--no-progress",
           "--sac-eval-every", str(args.eval_every), *shlex.split(args.train_args)]
    if (out / "resume.safetensors").exists():  # an interrupted run: continue it
        cmd = [sys.executable, "-m", "kgrl_min.train", "--resume", str(out), "--no-progress"]
    elif out.exists():  # rerunning the benchmark: replace the earlier run
        cmd.append("--overwrite")
    t = time.perf_counter()
    tr = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = round(time.perf_counter() - t, 1)
    if tr.returncode not in (0, 130):  # 130: stopped early (Ctrl-C / kill) with the agent saved
        return {"method": method, "seed": seed, "error": tr.stderr[-2000:]}
    return report(args, method, seed, out, wall)


def idle_success(env_id: str, episodes: int, seed: int) -> float:
    """Success rate of doing nothing (zero actions), on the episodes ``kgrl_min.evaluate --seed``
    would play: the reference line for Push/Slide, where the goal is sometimes drawn next to the object."""
    import torch

    from kgrl_min.actors.continuous import ContinuousActor
    from kgrl_min.fetch_envs import FetchBatch
    from kgrl_min.knowledge import KnowledgeSet
    from kgrl_min.evaluation import evaluate_policy

    class Idle(ContinuousActor):
        uses_knowledge, learns = False, False

        def forward(self, obs, knowledge=None, greedy=False):
            return torch.zeros(len(obs), self.act_dim), torch.zeros(len(obs)), {}

    envs = FetchBatch(env_id, min(10, episodes), seed)  # the batch evaluate_policy would make
    _, successes = evaluate_policy(Idle(envs.obs_dim, envs.act_dim), KnowledgeSet(), envs, episodes)
    envs.close()
    return round(float(successes.mean()), 3)


def mean(values):
    values = [v for v in values if v is not None]
    return round(sum(values) / len(values), 3) if values else None


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="FetchReach-v4")
    p.add_argument("--methods", default="kian,sac")
    p.add_argument("--seeds", default="0,1")
    p.add_argument("--frames", type=int, default=10_000)
    p.add_argument("--preset", default="tutorial")
    p.add_argument("--eval-every", type=int, default=1000)
    p.add_argument("--episodes", type=int, default=100, help="final greedy evaluation episodes")
    p.add_argument("--threshold", type=float, default=0.9)
    p.add_argument("--out", default=str(ROOT / "runs" / "fetch_learning"))
    p.add_argument("--jobs", type=int, default=1, help="runs side by side (subprocesses, one thread each)")
    p.add_argument("--tail", type=int, default=5, help="also report the mean of the last TAIL periodic evaluations")
    p.add_argument("--train-args", default="", help="more kgrl_min.train options, e.g. '--sac-init-alpha 0.01'")
    p.add_argument("--report-only", action="store_true",
                   help="train nothing: report the runs already in --out (stopped ones from their curves)")
    args = p.parse_args(argv)
    grid = [(m, int(s)) for m in args.methods.split(",") if m for s in args.seeds.split(",") if s]

    def job(ms):
        r = run_one(args, *ms)
        print(json.dumps(r), file=sys.stderr, flush=True)
        return r

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        runs = list(pool.map(job, grid))  # keeps the grid's order
    summary = {}
    for method in dict.fromkeys(r["method"] for r in runs):
        ok = [r for r in runs if r["method"] == method and "error" not in r]
        if ok:
            finals = [r["final_success"] for r in ok]
            summary[method] = {"final_success_mean": mean(finals),
                               f"eval_success_last{args.tail}_mean": mean(r[f"eval_success_last{args.tail}"] for r in ok),
                               "all_seeds_met": all(f is not None and f >= args.threshold for f in finals),
                               "seeds": len(ok), "finished": sum(bool(r.get("finished")) for r in ok)}
    idle = idle_success(args.env, args.episodes, 1000)
    print(json.dumps({"env": args.env, "frames": args.frames, "preset": args.preset, "train_args": args.train_args,
                      "threshold": args.threshold, "idle_success": idle, "summary": summary, "runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
