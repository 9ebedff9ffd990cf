"""Build the book at several seed offsets: the check that no chapter claim rests on the runs
one machine happened to make.

    python scripts/book_seed_offsets.py [--offsets 0,1,2] [--budget tutorial] [--jobs 2]

For each offset it runs ``scripts/build_book.py`` with ``KGRL_SEED_OFFSET`` set (every seed a
chapter or proof uses moves by that much, ``kgrl_min.budget.seed``), keeps that build's log
in ``build/offsets/<k>.log`` (the book itself is the last offset's, in ``build/book``), and
prints one line per offset (pass/fail, wall time) and a JSON summary as the last line. Exit
status 0 only if every offset passed.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--offsets", default="0,1,2")
    p.add_argument("--budget", default="tutorial")
    p.add_argument("--jobs", type=int, default=2)
    args = p.parse_args(argv)
    try:
        offsets = [int(x) for x in args.offsets.split(",") if x.strip()]
    except ValueError:
        p.error(f"--offsets {args.offsets!r}: expected integers, e.g. 0,1,2")
    results = []
    for k in offsets:
        env = {**os.environ, "KGRL_SEED_OFFSET": str(k)}
        start = time.perf_counter()
        r = subprocess.run([sys.executable, str(ROOT / "scripts" / "build_book.py"),
                            "--budget", args.budget, "--jobs", str(args.jobs)],
                           cwd=ROOT, env=env, capture_output=True, text=True)
        wall = round(time.perf_counter() - start, 1)
        log = ROOT / "build" / "offsets" / f"{k}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(r.stdout + r.stderr)
        ok = r.returncode == 0
        results.append({"offset": k, "passed": ok, "wall_s": wall, "log": str(log)})
        print(f"offset {k}: {'passed' if ok else 'FAILED'} in {wall:.0f} s ({log})",
              flush=True)
    print(json.dumps({"budget": args.budget, "results": results}))
    return 0 if all(r["passed"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
