"""The README's result blocks, each written from ``results/`` by ``python -m
kgrl_min.sweep report results`` between its two markers (no finding about the stored
runs is typed into the README; tests/test_readme_blocks.py checks that the README holds
exactly what these functions write).

* the fidelity study (:func:`kgrl_min.lab.fidelity.readme_block`, its own markers);
* ``efficiency``: fig3's frames to the return thresholds on the README's tasks;
* ``ppo-doorkey8``: our PPO on DoorKey-8x8 per seed (the row beside torch-ac's);
* ``fetch-cpu``: the CPU budget of SAC + HER on FetchPush, with the Fetch benchmarks'
  stored JSON (:mod:`kgrl_min.lab.fetch`);
* ``numerics-cost``, ``throughput``, ``update-breakdown``: the speed benchmarks' stored
  JSON (:mod:`kgrl_min.lab.benchmarks`).
"""
from __future__ import annotations

import math
from pathlib import Path

from . import benchmarks, fetch, fidelity, hard_tasks
from .report import curve_table
from .runs import by_method, load_runs
from .stats import curve, curve_source, final_return, frames_to

#: the tasks of the README's sample-efficiency block (fig3 runs)
EFFICIENCY_TASKS = ("DoorKey-5x5", "Unlock", "DoorKey-8x8")
THRESHOLD = 0.9


def markers(name: str) -> tuple[str, str]:
    return (f"<!-- {name}: written by `python -m kgrl_min.sweep report results` -->",
            f"<!-- end of {name} -->")


def efficiency(root) -> str:
    """Per task: each method's final return and frames to each of stats.THRESHOLDS
    (median over seeds; seeds reaching), as REPORT.md's fig3 tables."""
    lines = []
    for task in EFFICIENCY_TASKS:
        by_m = by_method(load_runs(root, "fig3", task=task))
        if not by_m:
            continue
        runs = [r for rs in by_m.values() for r in rs]
        lines += [f"{task} (source: results/, {curve_source(runs)}):", "",
                  *curve_table(by_m), ""]
    return "\n".join(lines).strip() or "No fig3 runs stored."


def ppo_doorkey8(root) -> str:
    """Our PPO's DoorKey-8x8 runs: final return (best running mean) per seed, and the
    seeds whose running return reaches THRESHOLD (with the frames)."""
    runs = sorted(load_runs(root, "fig3", "DoorKey-8x8", "ppo"), key=lambda r: r["seed"])
    if not runs:
        return "No fig3 PPO runs on DoorKey-8x8 stored."
    peer = hard_tasks.peer_runs(root, "DoorKey-8x8")
    cells = [f"{final_return(r):.2f} ({curve(r)[1].max():.2f})" for r in runs]
    hits = [(r["seed"], frames_to(r, THRESHOLD)) for r in runs]
    reach = [f"seed {s} at {f / 1e6:.2f}M" for s, f in hits if math.isfinite(f)]
    know = []
    for m in ("ppo_bc", "kogun", "a2t", "kian"):
        rs = load_runs(root, "fig3", "DoorKey-8x8", m)
        if rs:
            f = [frames_to(r, THRESHOLD) for r in rs]
            done = [v for v in f if math.isfinite(v)]
            know.append(f"{m} {len(done)} of {len(f)}"
                        + (f" (last at {max(done) / 1e6:.2f}M)" if done else ""))
    by_peer = {r["seed"]: f"{final_return(r):.2f} ({curve(r)[1].max():.2f})"
               for r in peer}
    peer_hits = [(r["seed"], frames_to(r, THRESHOLD)) for r in peer]
    peer_reach = [f"seed {s} at {f / 1e6:.2f}M" for s, f in peer_hits
                  if math.isfinite(f)]
    return "\n".join([
        "| seed | " + " | ".join(str(r["seed"]) for r in runs) + " |",
        "|---" * (len(runs) + 1) + "|",
        "| ours: return at the end (best running mean) | " + " | ".join(cells) + " |",
        *(["| torch-ac: the same | " + " | ".join(by_peer.get(r["seed"], "")
                                                 for r in runs) + " |"] if peer else []),
        "",
        (f"torch-ac, seeds reaching {THRESHOLD}: {len(peer_reach)} of {len(peer)}"
         + (f" ({', '.join(peer_reach)})" if peer_reach else "")
         + f"; source: results/{hard_tasks.PEER}/ (commit "
         + ", ".join(sorted({r['provenance'].get('commit', '?') for r in peer})) + ")."
         if peer else f"torch-ac: no runs stored under results/{hard_tasks.PEER}/ "
         "(the command above stores them)."),
        "",
        f"Ours, seeds reaching {THRESHOLD}: {len(reach)} of {len(runs)}"
        + (f" ({', '.join(reach)})" if reach else "")
        + (f". With the knowledge programs: {'; '.join(know)}." if know else ".")
        + f" Source: results/ ({curve_source(runs)})."])


def blocks(root) -> dict[str, str]:
    """name -> the block's body (between its markers); the fidelity block has its own
    markers and writer (``kgrl_min.lab.fidelity.update_readme``)."""
    return {"efficiency": efficiency(root), "ppo-doorkey8": ppo_doorkey8(root),
            "fetch-cpu": "\n".join(fetch.markdown(root)).strip(),
            **benchmarks.blocks(root)}


def body(text: str, name: str) -> str | None:
    """The body of block ``name`` in ``text`` (None: no such markers)."""
    begin, end = markers(name)
    if begin not in text or end not in text:
        return None
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n")


def update(readme: Path, root) -> list[str]:
    """Replace every block of ``readme`` that has markers; returns the names done."""
    done = ["fidelity"] if fidelity.update_readme(readme, root) else []
    text = readme.read_text()
    for name, new in blocks(root).items():
        begin, end = markers(name)
        if body(text, name) is None:
            continue
        head, rest = text.split(begin, 1)
        text = head + begin + "\n\n" + new + "\n\n" + end + rest.split(end, 1)[1]
        done.append(name)
    if text != readme.read_text():
        readme.write_text(text)
    return done
