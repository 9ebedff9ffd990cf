"""The README's speed tables, rendered from the benchmarks' stored JSON.

``benchmarks/numerics_cost.py`` and ``benchmarks/throughput.py`` write
``results/benchmarks/{numerics_cost,throughput}.json`` (``--out``) with their
provenance: commit, command, CPU, load average. This module turns those files into three
README blocks: what the portable numeric pins cost (:func:`numerics_cost`), the
throughput against the env and Stable-Baselines3 with issue 14's targets
(:func:`throughput`), and where an update's time goes (:func:`update_breakdown`). No
number is typed here but the targets; a target is judged on the stored rates, so "met"
cannot drift from the data.
"""
from __future__ import annotations

import statistics
from pathlib import Path

from ..files import read_json

BENCHMARKS = "benchmarks"  # results/benchmarks/*.json

#: issue 14's targets: ratio -> the least it should be
TARGETS = {"ppo_over_env": 0.6, "kian_over_ppo": 0.9, "ppo_over_sb3": 1.4,
           "sweep_scaling": 1.8}
#: each ratio of throughput.json as (numerator, denominator) rates: recomputed from the
#: rates, the one thing measured, rather than read from the rounded stored ratios
RATIOS = {"ppo_over_env": ("ppo_fps", "env_fps"),
          "ppo_over_env_stock": ("ppo_fps", "env_stock_fps"),
          "kian_over_ppo": ("kian_fps", "ppo_fps"),
          "ppo_over_sb3": ("ppo_fps", "sb3_ppo_fps"),
          "ppo_over_sb3_same_view": ("ppo_fps", "sb3_ppo_fast_view_fps"),
          "sweep_scaling": ("sweep_total_fps", "sweep_single_fps")}

#: the numerics table's rows: label, part of numerics_cost.json, key there
NUMERICS_ROWS = (
    ("PPO training, DoorKey-5x5", "training", "ppo"),
    ("KIAN training, DoorKey-5x5", "training", "kian"),
    ("a PPO update alone, batch 256", "micro", "ppo_update_256"),
    ("SAC + HER training, FetchReach, tutorial preset", "training", "sac"),
    ("a SAC critic update alone, 3 x 256, batch 256", "micro", "sac_critic_update_256"),
)
#: the breakdown's terms (throughput.py's timer names) and what each covers
TERMS = {"env stepping": "env stepping",
         "knowledge programs": "knowledge programs",
         "acting": "acting (forward, sampling, buffer writes)",
         "learn: forward": "learn: forward",
         "learn: backward": "learn: backward",
         "learn: optimiser": "learn: optimiser (zero_grad, clip, Adam)",
         "learn: loss and minibatches": "learn: loss and minibatch gathering",
         "bookkeeping": "bookkeeping (episode records, GAE, copies)",
         "total": "total"}


def load(root, name: str) -> dict | None:
    return read_json(Path(root) / BENCHMARKS / f"{name}.json")


def source(prov: dict) -> str:
    """Where a JSON's numbers came from, in one clause: command, commit, date, CPU,
    cores and the load average the timings started under."""
    cpu = prov.get("cpu") or {}
    isa = " (AVX-512)" if cpu.get("avx512f") else ""
    load1 = (prov.get("load_average") or [float("nan")])[0]
    return (f"`{prov.get('command', '?')}`, commit {prov.get('commit', '?')}"
            f"{' with uncommitted changes' if prov.get('dirty') else ''}, "
            f"{str(prov.get('date', '?'))[:10]}, {cpu.get('model', '?')}{isa}, "
            f"{prov.get('cpus', '?')} cores, load average {load1:.1f} at the start")


# --- what the portable pins cost -----------------------------------------------------
def numerics_rows(data: dict) -> list[tuple[str, float | None, float | None]]:
    """(label, portable, avx2): speed relative to ``fast``, for each row measured."""
    out = []
    for label, part, key in NUMERICS_ROWS:
        got = data.get(part) or {}
        ratios = (got.get("ratio_to_fast") if part == "training"
                  else got.get("fast_over_setting")) or {}
        if key not in ratios:
            continue
        reps = got.get("repeats")
        if part == "training":
            n = (got.get("frames") or {}).get(key)
            unit = "env steps" if key == "sac" else "frames"
            how = f"median of {reps} interleaved runs, {n:,} {unit} each"
        else:
            how = f"`--micro`, best of {reps} interleaved processes"
        out.append((f"{label} ({how})", ratios[key].get("portable"),
                    ratios[key].get("avx2")))
    return out


def spread(data: dict) -> float | None:
    """The largest gap between two training runs of one method and setting, as a
    fraction of their median: how far a shared machine moves the same measurement."""
    gaps = [(max(v) - min(v)) / statistics.median(v)
            for by_setting in ((data.get("training") or {}).get("fps") or {}).values()
            for v in by_setting.values() if len(v) > 1]
    return max(gaps) if gaps else None


def numerics_cost(root) -> str:
    data = load(root, "numerics_cost")
    if not data:
        return ("No `results/benchmarks/numerics_cost.json` stored: "
                "`python benchmarks/numerics_cost.py --methods ppo,kian,sac "
                "--with-micro --out results/benchmarks/numerics_cost.json`.")
    rows = numerics_rows(data)
    gap = spread(data)
    noise = ("" if gap is None else f"; two runs of the same training differed by up "
             f"to {gap:.0%} of their median")
    lines = [f"Speed relative to `fast` ({source(data.get('provenance', {}))}{noise}):",
             "", "| | portable | avx2 |", "|---|---:|---:|"]
    lines += [f"| {label} | {_num(p)} | {_num(a)} |" for label, p, a in rows]
    judged = [(label.split(" (")[0], p) for label, p, _ in rows if p is not None]
    # slower as the table shows it (two decimals), so that a 1.00 is never "slower"
    slower = [(label, p) for label, p in judged if round(p, 2) < 1]
    if judged:
        most = min(slower, key=lambda r: r[1]) if slower else None
        lines += ["", f"Portable is slower than `fast` in {len(slower)} of "
                  f"{len(judged)} rows" + (f", most in {most[0]} (at {most[1]:.2f} of "
                                           "its speed)" if most else "") + "."]
    return "\n".join(lines)


# --- throughput against the env and SB3 ---------------------------------------------
def ratios(data: dict) -> dict[str, float]:
    """Each ratio of RATIOS whose two rates are stored (best of the repeats)."""
    return {k: data[a] / data[b] for k, (a, b) in RATIOS.items()
            if data.get(a) and data.get(b)}


def verdicts(data: dict) -> dict[str, bool | None]:
    """Target -> met (True / False), or None where the JSON does not measure it."""
    r = ratios(data)
    return {k: (r[k] >= t if k in r else None) for k, t in TARGETS.items()}


def _verdict(met: bool | None) -> str:
    return {True: "met", False: "not met", None: "not measured in this JSON"}[met]


def _num(x, fmt="{:.2f}") -> str:
    return "-" if x is None else fmt.format(x)


def kian_per_repeat(data: dict) -> list[float]:
    """KIAN / PPO in each interleaved repeat (the run-to-run spread of the ratio)."""
    rep = data.get("per_repeat") or {}
    return [k / p for k, p in zip(rep.get("kian_fps", []), rep.get("ppo_fps", [])) if p]


def throughput(root) -> str:
    data = load(root, "throughput")
    if not data:
        return ("No `results/benchmarks/throughput.json` stored: `python "
                "benchmarks/throughput.py --out results/benchmarks/throughput.json`.")
    r, met = ratios(data), verdicts(data)
    t, fps = TARGETS, "{:,.0f}"
    sb3 = (data.get("versions") or {}).get("stable_baselines3", "")
    per_rep = ", ".join(f"{x:.2f}" for x in kian_per_repeat(data))
    if data.get("sweep_single_fps"):
        sweep = (f"| sweep: 1 run / {data['sweep_workers']} runs at once (total) | "
                 f"{fps.format(data['sweep_single_fps'])} / "
                 f"{fps.format(data['sweep_total_fps'])} | "
                 f"{r['sweep_scaling']:.2f} x | >= {t['sweep_scaling']} x | "
                 f"{_verdict(met['sweep_scaling'])} |")
    else:
        sweep = (f"| sweep: 1 run / one run per core at once (total) | - | | "
                 f">= {t['sweep_scaling']} x | {_verdict(None)} (`--no-sweep`) |")
    return "\n".join([
        f"**Throughput** ({source(data.get('provenance', {}))}; {data['env']}, "
        f"{data['n_envs']} envs x {data['n_steps']} frames, the paper's PPO settings, "
        f"numerics {data.get('numerics', '?')}, best of {data['repeats']} interleaved "
        "runs):", "",
        "| | frames/s | ratio | target (issue 14) | |", "|---|---:|---:|---|---|",
        f"| env only (random actions, our vector env) | {fps.format(data['env_fps'])} "
        "| | | |",
        "| env only, MiniGrid's own `gen_obs` (as before) | "
        f"{fps.format(data['env_stock_fps'])} | | | |",
        f"| our PPO | {fps.format(data['ppo_fps'])} | {r['ppo_over_env']:.2f} x env "
        f"({r['ppo_over_env_stock']:.2f} x the stock env) | >= {t['ppo_over_env']} x "
        f"env | {_verdict(met['ppo_over_env'])} |",
        f"| our KIAN-PPO | {fps.format(data['kian_fps'])} | {r['kian_over_ppo']:.2f} x "
        f"PPO | >= {t['kian_over_ppo']} x PPO | {_verdict(met['kian_over_ppo'])}"
        + (f" (per repeat: {per_rep})" if per_rep else "") + " |",
        f"| SB3 {sb3} PPO, same settings and CNN | {fps.format(data['sb3_ppo_fps'])} | "
        f"PPO = {r['ppo_over_sb3']:.2f} x SB3 | >= {t['ppo_over_sb3']} x SB3 | "
        f"{_verdict(met['ppo_over_sb3'])} |",
        f"| SB3 on our faster view | {fps.format(data['sb3_ppo_fast_view_fps'])} | "
        f"PPO = {r['ppo_over_sb3_same_view']:.2f} x SB3 | | |",
        sweep])


# --- where an update's time goes ----------------------------------------------------
def learn_s(terms: dict) -> float:
    return sum(v for k, v in terms.items() if k.startswith("learn:"))


def update_breakdown(root) -> str:
    data = load(root, "throughput")
    if not data:
        return "No `results/benchmarks/throughput.json` stored."
    ppo, kian = data["breakdown_ppo_s"], data["breakdown_kian_s"]
    frames = data["n_envs"] * data["n_steps"]
    n = max(1, data.get("frames", frames) // frames)  # throughput.breakdown's updates
    lines = [f"Seconds per {frames:,}-frame update by term (`breakdown_*` in "
             "`results/benchmarks/throughput.json`, from timers around each part: the "
             f"mean over {n} updates of one run of each, after the table's runs):", "",
             "| term | PPO | KIAN |", "|---|---:|---:|"]
    for key, label in TERMS.items():
        if key in ppo or key in kian:
            lines.append(f"| {label} | {_num(ppo.get(key) or None, '{:.3f}')} | "
                         f"{_num(kian.get(key) or None, '{:.3f}')} |")
    # the 0.6 x env target as a time budget: at that rate an update may take
    # frames / (0.6 * env_fps) in all, of which the env alone needs frames / env_fps
    env_alone = frames / data["env_fps"]
    budget = frames / (TARGETS["ppo_over_env"] * data["env_fps"])
    rest = ppo["acting"] + learn_s(ppo)
    lines += ["", f"Learning takes {learn_s(ppo):.2f} s of PPO's {ppo['total']:.2f} s "
              f"per update, acting {ppo['acting']:.2f} s, env stepping "
              f"{ppo['env stepping']:.2f} s. The env alone needs {env_alone:.2f} s per "
              f"{frames:,} frames, so {TARGETS['ppo_over_env']} x env "
              f"({budget:.2f} s per update) leaves {budget - env_alone:.2f} s for "
              f"acting and learning, which take {rest:.2f} s here. KIAN minus PPO: "
              f"acting {kian['acting'] - ppo['acting']:+.2f} s, learning "
              f"{learn_s(kian) - learn_s(ppo):+.2f} s, total "
              f"{kian['total'] - ppo['total']:+.2f} s per update; KIAN's knowledge "
              f"programs take {kian.get('knowledge programs', 0.0):.3f} s of its "
              "update."]
    return "\n".join(lines)


def blocks(root) -> dict[str, str]:
    """README block name -> its body."""
    return {"numerics-cost": numerics_cost(root), "throughput": throughput(root),
            "update-breakdown": update_breakdown(root)}
