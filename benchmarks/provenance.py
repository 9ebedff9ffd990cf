"""Where a benchmark's numbers came from, stored beside them (``--out``).

A rate means little without the code, the CPU and how busy the machine was: the README
renders its benchmark tables from ``results/benchmarks/*.json`` and names these with
them. The benchmark scripts import it as ``from provenance import ...`` (they run as
``python benchmarks/NAME.py``, so this folder is on ``sys.path``).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _git(*args) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]  # 1, 5 and 15 minutes


def provenance(script: str, settings: dict | None = None) -> dict:
    """Commit, command line, CPU, load average and date, taken now: call it before the
    first timing, so that the load recorded is the one the timings started under."""
    sys.path.insert(0, str(ROOT))
    from kgrl_min.numerics import cpu_info

    return {"commit": _git("rev-parse", "--short", "HEAD"),
            "dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
            "command": f"python benchmarks/{script} " + " ".join(sys.argv[1:]),
            "cpu": cpu_info(), "cpus": os.cpu_count(),
            "load_average": _load(),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "settings": settings or {}}


def finish(prov: dict, started: float) -> dict:
    """Add the load at the end and the wall time since ``started`` (time.time())."""
    prov["load_average_end"] = _load()
    prov["wall_s"] = round(time.time() - started, 1)
    return prov


def write(path: Path | None, result: dict) -> None:
    """The JSON to ``path`` (when given) and, as the last stdout line, to stdout."""
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))
