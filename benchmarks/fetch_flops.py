"""How close one SAC + HER update comes to what the arithmetic allows on this CPU.

For each preset (net widths and batch size) and each numeric mode (``KGRL_NUMERICS``:
``portable``, the default pins; ``avx2``; ``fast``) this script, in a fresh process per
mode (the pins act only before torch's first operation):

1. counts the floating-point operations of one gradient step of our SAC on FetchPush
   (critics, actor and alpha, forward and backward) with ``torch.utils.flop_counter``:
   the matrix products, which are nearly all of the arithmetic;
2. times the update itself (median of ``--updates`` updates on a buffer of random
   episodes, after a warm-up);
3. records every matrix product of one update (operator, shapes and strides) and times
   them replayed alone, back to back: what the update would cost if nothing but its
   matrix products ran (no Python, no autograd bookkeeping, no small element-wise ops);
4. times a large square product (1024^3) as the core's matmul ceiling in that mode.

It reports GFLOP/s of the update, of the replayed products and of the ceiling, and two
fractions: ``matmul_share`` (replayed products / update time: how much of an update is
arithmetic at the products' own speed) and ``of_ceiling`` (update GFLOP/s / ceiling).

    python benchmarks/fetch_flops.py [--presets cpu,paper] [--modes portable,avx2]
        [--out results/benchmarks/fetch_flops.json]

The last stdout line is the JSON (also written to ``--out`` with the commit and machine).
Run it on an otherwise idle core: a shared core halves every rate, not the fractions.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from provenance import finish, provenance, write

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, statistics, sys, time
sys.path.insert(0, sys.argv[1])
import kgrl_min  # the numeric pins first
import numpy as np, torch
from kgrl_min.actors import make_continuous_actor
from kgrl_min.configs import preset_config
from kgrl_min.knowledge import KnowledgeSet, knowledge_for
from kgrl_min.numerics import state
from kgrl_min.sac import SAC

preset, method, n_updates = sys.argv[2], sys.argv[3], int(sys.argv[4])
torch.set_num_threads(1)
env = "FetchPush-v4"
# learning_starts beyond reach: step() only fills the buffer (random actions), and the
# updates are called here, one at a time
cfg = preset_config(preset, env, method, learning_starts=10**9, eval_every=0,
                    buffer_size=20_000)
kset = knowledge_for(env) if method != "sac" else KnowledgeSet()
actor = make_continuous_actor(method, 28, 4, kset.names,
                              kset.stds.tolist() if len(kset) else (), hidden=cfg.hidden)
agent = SAC(env, actor, kset, cfg, seed=0)
while agent.buffer.n_transitions < 2 * cfg.batch_size:
    agent.step()

# every product of the Fetch networks goes through kgrl_min.nets' np.matmul: count and
# record them there (shapes and strides, to replay them alone)
import kgrl_min.nets as nets
real_np, calls = nets.np, []

class CountingNumpy:
    def __getattr__(self, name):
        return getattr(real_np, name)
    @staticmethod
    def matmul(a, b):
        calls.append(((a.shape, a.strides), (b.shape, b.strides)))
        return real_np.matmul(a, b)

def flops_of(call):
    (sa, _), (sb, _) = call
    batch = int(real_np.prod(real_np.broadcast_shapes(sa[:-2], sb[:-2]))) if (
        len(sa) > 2 or len(sb) > 2) else 1
    return 2 * batch * sa[-2] * sa[-1] * sb[-1]

for _ in range(3):  # warm-up
    agent.update()
nets.np = CountingNumpy()
agent.update()
nets.np = real_np
flops = sum(map(flops_of, calls))
times = []
for _ in range(n_updates):
    t = time.perf_counter()
    agent.update()
    times.append(time.perf_counter() - t)
update_s = statistics.median(times)

def make(spec):  # an array of that shape and those strides (stride 0 included)
    shape, strides = spec
    items = [st // 4 for st in strides]
    size = 1 + sum((n - 1) * st for n, st in zip(shape, items))
    base = real_np.random.default_rng(0).standard_normal(size).astype(real_np.float32)
    return real_np.lib.stride_tricks.as_strided(base, shape, strides)

replay = [(make(a), make(b)) for a, b in calls]
for a, b in replay:
    real_np.matmul(a, b)
reps = []
for _ in range(max(5, n_updates // 4)):
    t = time.perf_counter()
    for a, b in replay:
        real_np.matmul(a, b)
    reps.append(time.perf_counter() - t)
matmul_s = statistics.median(reps)
def ceiling_of(mm, a, b):  # a large square product: the core's rate in this mode
    mm(a, b)
    ts = []
    for _ in range(5):
        t = time.perf_counter()
        mm(a, b)
        ts.append(time.perf_counter() - t)
    return 2 * 1024**3 / statistics.median(ts)

a = real_np.random.default_rng(1).standard_normal((1024, 1024)).astype(real_np.float32)
ceiling = ceiling_of(real_np.matmul, a, a)  # numpy's BLAS: what the networks use
torch_ceiling = ceiling_of(torch.mm, torch.from_numpy(a), torch.from_numpy(a))
agent.close()
print(json.dumps({
    "preset": preset, "method": method, "hidden": list(cfg.hidden),
    "batch_size": cfg.batch_size, "mode": state()["mode"],
    "flops_per_update": flops, "matmul_ops_per_update": len(calls),
    "update_ms": round(update_s * 1e3, 2), "matmul_replay_ms": round(matmul_s * 1e3, 2),
    "update_gflops": round(flops / update_s / 1e9, 2),
    "matmul_replay_gflops": round(flops / matmul_s / 1e9, 2),
    "ceiling_gflops": round(ceiling / 1e9, 2),
    "torch_mm_ceiling_gflops": round(torch_ceiling / 1e9, 2),
    "matmul_share": round(matmul_s / update_s, 3),
    "of_ceiling": round(flops / update_s / ceiling, 3),
}))
"""


def run_child(preset: str, method: str, mode: str, updates: int) -> dict:
    env = {**os.environ, "KGRL_NUMERICS": mode}
    for var in ("MKL_CBWR", "ONEDNN_MAX_CPU_ISA", "ATEN_CPU_CAPABILITY"):
        env.pop(var, None)  # the mode decides them
    proc = subprocess.run([sys.executable, "-c", CHILD, str(ROOT), preset, method,
                           str(updates)], env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{preset}/{method}/{mode} failed: {proc.stderr.strip()[-600:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--presets", default="cpu,paper")
    p.add_argument("--methods", default="sac,kian")
    p.add_argument("--modes", default="portable,avx2,fast")
    p.add_argument("--updates", type=int, default=40,
                   help="timed updates per cell (the paper preset's take ~0.5 s each)")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    started = time.time()
    prov = provenance("fetch_flops.py", {k: v for k, v in vars(args).items()
                                         if k != "out"})
    rows = []
    for preset in args.presets.split(","):
        for method in args.methods.split(","):
            for mode in args.modes.split(","):
                n = args.updates if preset != "paper" else max(5, args.updates // 8)
                r = run_child(preset, method, mode, n)
                rows.append(r)
                print(f"{preset} {method} {mode}: {r['update_ms']} ms/update, "
                      f"{r['update_gflops']} GFLOP/s ({r['of_ceiling']:.0%} of "
                      f"{r['ceiling_gflops']}), products alone {r['matmul_replay_ms']} "
                      f"ms ({r['matmul_share']:.0%} of the update)", file=sys.stderr,
                      flush=True)
    result = {"benchmark": "fetch_flops", "env": "FetchPush-v4", "threads": 1,
              "rows": rows, "provenance": finish(prov, started)}
    write(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
