"""The Fetch results of issue 30: the CPU budget of SAC + HER from the ``fetch_cpu``
runs and the Fetch benchmarks' stored JSON (does ``--preset cpu`` learn FetchPush within
300K env steps in at most an hour on one core, and what does each of its levers do?),
and continuous KIAN on FetchReach over 10 seeds (``fetch_reach``).

Data first (:func:`run_row`, :func:`rows`, :func:`target`), then what renders them
(:func:`markdown` for REPORT.md and the README block, :func:`figure`). The target is
judged on each run's 100-episode greedy evaluation at the end of training
(``eval_FetchPush.json``); the periodic 10-episode evaluations of training give the
curve and the first step at 0.8.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..files import read_json
from ..plotting import COLORS
from .experiments import FETCH_CPU_FRAMES, FETCH_CPU_LEVERS
from .runs import load_runs
from .stats import mean_ci_text

EXPERIMENT = "fetch_cpu"
TASK = "FetchPush"
#: issue 30's target: success >= 0.8 within 300K env steps, at most an hour per run
TARGET, WALL_TARGET_S = 0.8, 3600.0
#: the window of periodic evaluations averaged as "late" success (env steps)
LATE = 20_000
BENCHMARKS = "benchmarks"  # results/benchmarks/*.json


def run_row(run: dict) -> dict:
    """One run: its periodic evaluations, first step at TARGET, late mean, the final
    100-episode success, wall time and rate of its training step."""
    m = run["metrics"]
    ok = ~np.isnan(m["eval_success_rate"])
    frames, success = m["frames"][ok], m["eval_success_rate"][ok]
    hit = np.nonzero(success >= TARGET)[0]
    late = success[frames > frames[-1] - LATE] if len(frames) else success
    final = (run["evals"].get(TASK) or {}).get("success_rate")
    train = (run["provenance"] or {}).get("train") or {}
    return {"seed": run["seed"], "frames": frames, "success": success,
            "first_at_target": int(frames[hit[0]]) if len(hit) else None,
            "late": float(late.mean()) if len(late) else math.nan,
            "final": None if final is None else float(final),
            "wall_s": train.get("wall_s"), "steps_per_s": train.get("frames_per_s")}


def rows(root) -> dict[str, list[dict]]:
    """method label -> its runs' rows (seed order), the preset first."""
    out: dict[str, list[dict]] = {}
    for label in FETCH_CPU_LEVERS:
        runs = sorted(load_runs(root, EXPERIMENT, TASK, label), key=lambda r: r["seed"])
        if runs:
            out[label] = [run_row(r) for r in runs]
    return out


def target(root) -> dict:
    """Issue 30's check on the ``sac`` cell (``--preset cpu``): the seeds whose final
    success reaches TARGET, and whose training took at most WALL_TARGET_S."""
    rs = rows(root).get("sac", [])
    judged = [r for r in rs if r["final"] is not None]
    learned = [r["seed"] for r in judged if r["final"] >= TARGET]
    fast = [r["seed"] for r in rs if r["wall_s"] is not None
            and r["wall_s"] <= WALL_TARGET_S]
    return {"seeds": [r["seed"] for r in rs], "judged": [r["seed"] for r in judged],
            "learned": learned, "within_hour": fast,
            "met": len(judged) >= 3 and len(learned) == len(judged)
            and len(fast) == len(rs)}


def _num(x, fmt="{:.2f}") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def _mean_ci(xs) -> str:
    xs = [x for x in xs if x is not None and not math.isnan(x)]
    return mean_ci_text(xs) if xs else "-"


def table(root) -> list[str]:
    lines = ["| cell | what it changes | seeds | final success (100 greedy episodes) "
             "| late success (last 20K steps) | first step at 0.8 (per seed) "
             "| wall per run (h) | env steps/s |", "|---" * 8 + "|"]
    for label, rs in rows(root).items():
        walls = [r["wall_s"] / 3600 for r in rs if r["wall_s"]]
        rates = [r["steps_per_s"] for r in rs if r["steps_per_s"]]
        lines.append(
            f"| {label} | {FETCH_CPU_LEVERS[label]} | "
            f"{', '.join(str(r['seed']) for r in rs)} | "
            f"{_mean_ci([r['final'] for r in rs])} | {_mean_ci([r['late'] for r in rs])}"
            f" | {', '.join(_num(r['first_at_target'], '{:,}') for r in rs)} | "
            f"{_num(max(walls) if walls else None)} | "
            f"{_num(min(rates) if rates else None, '{:.0f}')}"
            f"{'' if len(set(rates)) < 2 else '-' + format(max(rates), '.0f')} |")
    return lines


def target_sentence(root) -> str:
    t = target(root)
    if not t["seeds"]:
        return ("No `fetch_cpu` runs are stored yet: `python -m kgrl_min.sweep run "
                "fetch_cpu --out results --methods sac`.")
    say = (f"`--preset cpu` on FetchPush, {FETCH_CPU_FRAMES:,} env steps: "
           f"{len(t['learned'])} of {len(t['judged'])} evaluated seeds reach a final "
           f"success of {TARGET} ({len(t['seeds'])} trained), "
           f"{len(t['within_hour'])} of {len(t['seeds'])} trained within an hour; ")
    if t["met"]:
        return say + "the target (3 seeds, each >= 0.8, each <= 1 h) is met."
    short = 3 - len(t["judged"])
    return say + ("the target (3 seeds, each >= 0.8, each <= 1 h) is not met"
                  + (f" yet: {short} more seed(s) to run" if short > 0 else "") + ".")


# --- the Fetch benchmarks' stored JSON -----------------------------------------------
def benchmark(root, name: str) -> dict | None:
    return read_json(Path(root) / BENCHMARKS / f"{name}.json")


def flops_table(root) -> list[str]:
    data = benchmark(root, "fetch_flops")
    if not data:
        return []
    prov = data.get("provenance", {})
    lines = [f"One update's arithmetic against this core's matrix rate "
             f"(`benchmarks/fetch_flops.py`, commit {prov.get('commit')}, "
             f"{prov.get('date', '')[:10]}, load {prov.get('load_average', ['?'])[0]:.1f}"
             "):", "",
             "| preset | method | numerics | GFLOP per update | ms per update | GFLOP/s "
             "| products alone (ms) | share of the update in products | of the BLAS "
             "ceiling | BLAS / torch ceiling (GFLOP/s) |", "|---" * 10 + "|"]
    for r in data["rows"]:
        lines.append(
            f"| {r['preset']} | {r['method']} | {r['mode']} | "
            f"{r['flops_per_update'] / 1e9:.2f} | {r['update_ms']:.1f} | "
            f"{r['update_gflops']:.1f} | {r['matmul_replay_ms']:.1f} | "
            f"{r['matmul_share']:.0%} | {r['of_ceiling']:.0%} | "
            f"{r['ceiling_gflops']:.0f} / {r['torch_mm_ceiling_gflops']:.0f} |")
    return lines + [""]


def sb3_lines(root) -> list[str]:
    data = benchmark(root, "fetch_sb3_cpu")
    if not data:
        return []
    sb3, ours = data["sb3"], data["ours"]
    prov = data.get("provenance", {})
    state = "finished" if data.get("finished") else (
        f"stopped at {sb3['frames']:,} of its steps")
    first, late = data["first_at_threshold"], data["last_20k_success"]
    # SB3's rate: the median over its evaluation intervals (env steps / training
    # seconds), which a paused or briefly crowded stretch does not move
    steps = [(f1 - f0) / (t1 - t0) for (f0, _, t0), (f1, _, t1)
             in zip(sb3["curve"], sb3["curve"][1:]) if t1 > t0]
    sb3_rate = float(np.median(steps)) if steps else sb3.get("steps_per_s")
    ratio = (ours["steps_per_s"] / sb3_rate) if ours.get("steps_per_s") and sb3_rate \
        else None
    return [f"Against Stable-Baselines3 {prov.get('stable_baselines3')} at the same "
            f"settings (`benchmarks/fetch_sb3.py`, commit {prov.get('commit')}, "
            f"numerics {prov.get('numerics')}; one run each side, seed 0; SB3 {state}):",
            "", "| | env steps/s | first step at 0.8 | success over its last 20K "
            "steps | steps run |", "|---|---:|---:|---:|---:|",
            f"| ours (`{ours['run']}`) | {_num(ours['steps_per_s'], '{:.1f}')} | "
            f"{_num(first['ours'], '{:,}')} | {_num(late['ours'])} | {ours['frames']:,} |",
            f"| SB3 | {_num(sb3_rate, '{:.1f}')} | "
            f"{_num(first['sb3'], '{:,}')} | {_num(late['sb3'])} | {sb3['frames']:,} |",
            "", f"Ratio of env steps/s, ours / SB3: {_num(ratio)} (ours: the whole "
            "training step's wall time, its periodic evaluations included; SB3: the "
            "median over its evaluation intervals of the time inside `learn`, its "
            "evaluations left out).", ""]


def figure(root, path: Path) -> Path | None:
    """Periodic greedy success against env steps: every run, and each cell's mean."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = rows(root)
    if not data:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, (label, rs) in enumerate(data.items()):
        color = COLORS.get(label, f"C{i}")
        for r in rs:
            ax.plot(r["frames"], r["success"], color=color, alpha=0.25, lw=0.8)
        n = min(len(r["frames"]) for r in rs)
        mean = np.mean([r["success"][:n] for r in rs], axis=0)
        ax.plot(rs[0]["frames"][:n], mean, color=color, lw=2,
                label=f"{label} ({len(rs)} seeds)")
    ax.axhline(TARGET, color="grey", ls="--", lw=0.8)
    ax.set(xlabel="env steps", ylabel="greedy success (10 episodes)", ylim=(-0.02, 1.02),
           title="FetchPush, one core: --preset cpu and its levers")
    ax.legend(fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- FetchReach: does continuous KIAN learn the easiest task on every seed? -------------
REACH, REACH_TARGET = "fetch_reach", 0.9


def reach_rows(root) -> dict[str, list[tuple[int, float]]]:
    """method -> (seed, final 100-episode success) of each evaluated fetch_reach run."""
    out = {}
    for method in ("kian", "sac"):
        rs = sorted(load_runs(root, REACH, "FetchReach", method), key=lambda r: r["seed"])
        got = [(r["seed"], float(r["evals"]["FetchReach"]["success_rate"]))
               for r in rs if (r["evals"].get("FetchReach") or {}).get("success_rate")
               is not None]
        if got:
            out[method] = got
    return out


def reach_lines(root) -> list[str]:
    data = reach_rows(root)
    if not data:
        return []
    seeds = sorted({s for v in data.values() for s, _ in v})
    lines = ["FetchReach-v4 at 10K env steps (the tutorial preset; `fetch_reach`), "
             "success over 100 greedy episodes after training:", "",
             "| method | " + " | ".join(f"seed {s}" for s in seeds) + " | seeds >= "
             f"{REACH_TARGET} |", "|---" * (len(seeds) + 2) + "|"]
    for method, got in data.items():
        by = dict(got)
        lines.append(f"| {method} | " + " | ".join(_num(by.get(s)) for s in seeds)
                     + f" | {sum(v >= REACH_TARGET for _, v in got)} of {len(got)} |")
    kian = data.get("kian", [])
    low = [f"seed {s} ({v:.2f})" for s, v in kian if v < REACH_TARGET]
    if kian:
        lines += ["", f"Continuous KIAN reaches {REACH_TARGET} on {len(kian) - len(low)} "
                  f"of {len(kian)} seeds" + (f"; below it: {', '.join(low)}." if low
                                            else ".")]
    return lines + [""]


def markdown(root) -> list[str]:
    return [target_sentence(root), "", *table(root), "", *flops_table(root),
            *sb3_lines(root), *reach_lines(root)]


def section(root, figdir: Path) -> list[str]:
    """REPORT.md's section."""
    fig = figure(root, figdir / "fetch_cpu_curves.png")
    return ["## A CPU budget for Fetch (`fetch_cpu`, issue 30)", "",
            f"The target: a final success rate of at least {TARGET} (100 greedy "
            "episodes after training) on each of 3 seeds, each trained in at most an "
            "hour on one core.", "", *markdown(root),
            *([f"![fetch_cpu curves]({fig.relative_to(root).as_posix()})", ""]
              if fig else [])]
