"""What the portable numeric pins cost: training speed pinned vs not, interleaved.

The pins (``kgrl_min.numerics``) cap MKL, oneDNN, ATen and numpy at their AVX2 kernels,
so a seed gives the same bits on every x86-64 CPU. On a CPU with AVX-512 that can cost
speed. This script trains the same short runs through the command line under each
setting, in alternation (A B A B ...) so that a slow spell of the machine hits both, and
reports the median frames/s of each run's updates (``metrics.csv``'s ``fps``; the first
update, which warms up, is left out) and the ratio pinned / unpinned.

    python benchmarks/numerics_cost.py [--frames 32768] [--repeats 2]
        [--methods ppo,kian,sac] [--sac-frames 2048] [--with-micro]
        [--out results/benchmarks/numerics_cost.json]

Settings: ``fast`` (``KGRL_NUMERICS=fast``: each library's own choice), ``avx2`` (MKL's
AVX2 path: the same bits within one CPU vendor), ``portable`` (the default pins: the
same bits on every x86-64 CPU with AVX2). SAC trains FetchReach at the tutorial preset
for ``--sac-frames`` env steps (its updates are far slower than PPO's). ``--micro``
times gradient steps of the nets alone instead (steadier on a busy machine);
``--with-micro`` does both, into one JSON. ``--also VAR=VALUE`` adds a portable run with
one pin changed (e.g. ``--also MKL_CBWR=AVX2,STRICT``), as the pins were chosen. The
last stdout line is the JSON (also written to ``--out``, with the commit, the CPU, the
command and the load average at the start).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from provenance import finish, provenance, write

ROOT = Path(__file__).resolve().parent.parent
ENVS = {"ppo": "MiniGrid-DoorKey-5x5-v0", "kian": "MiniGrid-DoorKey-5x5-v0",
        "sac": "FetchReach-v4"}


def run_fps(method: str, frames: int, env_over: dict, out: Path) -> float:
    env = {k: v for k, v in os.environ.items()
           if k not in env_over or env_over[k] is not None}
    env.update({k: v for k, v in env_over.items() if v is not None})
    env["PYTHONPATH"] = str(ROOT)
    argv = [sys.executable, "-m", "kgrl_min.train", "--env", ENVS[method],
            "--method", method, "--frames", str(frames), "--seed", "0",
            "--out", str(out), "--no-progress"]
    if method == "sac":
        argv += ["--preset", "tutorial", "--sac-eval-every", "0",
                 "--sac-eval-episodes", "1"]
    r = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{method} failed: {r.stderr.strip()[-400:]}")
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    if "updates" in rows[0]:  # SAC: the episodes that trained (after the warm-up)
        rows = [r for r in rows if float(r["updates"] or 0) > 0]
    fps = [float(r["fps"]) for r in rows[1:] if r.get("fps")]
    if not fps:
        raise SystemExit(f"{method}: --frames {frames} gives no timed update; raise it")
    return statistics.median(fps)


MICRO = r"""
import sys, time, json
sys.path.insert(0, sys.argv[1])
import kgrl_min, torch
from torch import nn
torch.set_num_threads(1)
torch.manual_seed(0)
from kgrl_min.nets import MiniGridEncoder, mlp_head
enc, pi, v = MiniGridEncoder(), mlp_head(64, 7), mlp_head(64, 1)
ppo = nn.ModuleList([enc, pi, v]); opt_p = torch.optim.Adam(ppo.parameters(), 1e-3)
obs = torch.randint(0, 10, (256, 7, 7, 3), dtype=torch.uint8)
sac = nn.Sequential(nn.Linear(31, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(),
                    nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 1))
opt_s = torch.optim.Adam(sac.parameters(), 5e-4); x = torch.randn(256, 31)
def ppo_step():
    z = enc(obs); loss = torch.log_softmax(pi(z), -1).mean() + v(z).pow(2).mean()
    opt_p.zero_grad(); loss.backward(); opt_p.step()
def sac_step():
    loss = sac(x).pow(2).mean(); opt_s.zero_grad(); loss.backward(); opt_s.step()
out = {}
for name, f in (("ppo_update_256", ppo_step), ("sac_critic_update_256", sac_step)):
    for _ in range(20): f()
    best = float("inf")
    for _ in range(7):
        t = time.perf_counter()
        for _ in range(30): f()
        best = min(best, (time.perf_counter() - t) / 30)
    out[name] = best * 1e3
print(json.dumps(out))
"""


def micro(settings: dict, repeats: int) -> dict:
    """Milliseconds per gradient step of PPO's nets and a SAC critic (best of 7 x 30
    steps, one process per setting, interleaved ``repeats`` times; the least of
    them)."""
    ms: dict[str, dict[str, float]] = {}
    for _ in range(repeats):
        for name, over in settings.items():
            env = {**os.environ, **over}
            r = subprocess.run([sys.executable, "-c", MICRO, str(ROOT)], env=env,
                               capture_output=True, text=True, check=True)
            for k, v in json.loads(r.stdout.strip().splitlines()[-1]).items():
                best = ms.setdefault(k, {})
                best[name] = min(v, best.get(name, float("inf")))
    ms = {k: {n: round(v, 3) for n, v in d.items()} for k, d in ms.items()}
    # speed relative to fast, as the training ratios: fast's time / the setting's
    return {"repeats": repeats, "ms_per_step": ms, "fast_over_setting": {
        k: {n: round(d["fast"] / v, 3) for n, v in d.items()} for k, d in ms.items()}}


def training(settings: dict, methods: list[str], frames: int, sac_frames: int,
             repeats: int) -> dict:
    """Median frames/s of each run's updates, per method and setting, interleaved."""
    fps: dict[str, dict[str, list[float]]] = {}
    with tempfile.TemporaryDirectory(prefix="kgrl-numcost-") as tmp:
        for rep in range(repeats):
            for method in methods:
                n = sac_frames if method == "sac" else frames
                for i, (name, over) in enumerate(settings.items()):
                    out = Path(tmp) / f"{method}-{rep}-{i}"
                    f = run_fps(method, n, over, out)
                    fps.setdefault(method, {}).setdefault(name, []).append(round(f, 1))
                    print(f"repeat {rep}: {method:5s} {name:34s} {f:8.0f} frames/s",
                          file=sys.stderr, flush=True)
    ratio = {m: {n: round(statistics.median(v) / statistics.median(d["fast"]), 3)
                 for n, v in d.items()} for m, d in fps.items()}
    return {"frames": {m: sac_frames if m == "sac" else frames for m in methods},
            "repeats": repeats, "fps": fps, "ratio_to_fast": ratio}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=32768, help="PPO and KIAN runs")
    p.add_argument("--sac-frames", type=int, default=2048,
                   help="env steps of a SAC run (FetchReach, tutorial preset)")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--methods", default="ppo,kian", help="of ppo, kian, sac")
    p.add_argument("--also", action="append", default=[], metavar="VAR=VALUE")
    p.add_argument("--micro", action="store_true",
                   help="only time the nets' gradient steps alone (no envs): steadier")
    p.add_argument("--with-micro", action="store_true",
                   help="the training runs, then the --micro timings, in one JSON")
    p.add_argument("--out", type=Path, default=None, help="write the JSON here too")
    args = p.parse_args(argv)
    started = time.time()
    prov = provenance("numerics_cost.py", {k: v for k, v in vars(args).items()
                                           if k != "out"})
    settings = {m: {"KGRL_NUMERICS": m} for m in ("fast", "avx2", "portable")}
    for item in args.also:
        var, _, value = item.partition("=")
        settings[f"portable {item}"] = {"KGRL_NUMERICS": "portable", var: value}
    result: dict = {"benchmark": "numerics_cost", "cpu": prov["cpu"]["model"]}
    if not args.micro:
        result["training"] = training(settings, args.methods.split(","), args.frames,
                                      args.sac_frames, args.repeats)
    if args.micro or args.with_micro:
        result["micro"] = micro(settings, args.repeats)
    result["provenance"] = finish(prov, started)
    write(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
