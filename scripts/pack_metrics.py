"""Store the metrics.csv of every finished run under a results folder gzipped
(``metrics.csv.gz``, the same bytes inside; ``kgrl_min.lab.runs.pack_metrics``).

The sweep packs each run as it finishes; this packs the runs stored before it did, or
copied in from a checkout of an older commit. Only finished runs (``status.json``
says done): a running or interrupted run's trainer may still append to its log.

    python scripts/pack_metrics.py results
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from kgrl_min.lab.runs import METRICS, pack_metrics, run_state


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    a = ap.parse_args(argv)
    if not a.root.is_dir():
        ap.error(f"{a.root}: no such folder")
    before = after = n = 0
    for plain in sorted(a.root.rglob(METRICS)):
        run = plain.parent
        if run.name.startswith("_") or run_state(run) != "done":
            continue
        before += plain.stat().st_size
        pack_metrics(run)
        after += (run / (METRICS + ".gz")).stat().st_size
        n += 1
    print(json.dumps({"packed": n, "bytes_before": before, "bytes_after": after}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
