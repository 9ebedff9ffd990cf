"""Round the metrics.csv of stored runs made before the numeric pins to 4 significant
digits, and say so in each run's provenance.

Why: ``results/`` is committed and must stay small (50 MB on disk); full-precision
floats in the per-update logs of about 800 runs were half of it. Which runs: only those
whose config.json has no ``numerics`` key. Their bits are not reproducible (they came
from CPU kernels chosen at run time), so ``sweep verify`` judges them by a distribution
test on scores, and 4 digits is far finer than any score's seed-to-seed spread. Runs
made under the pins keep every digit: verify compares their logs as strings.

The full-precision files stay in git history; each rewritten run's provenance gains a
``rewrites`` entry naming the commit that still holds them.

    python scripts/round_prepin_metrics.py results --files-at COMMIT
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from datetime import datetime, timezone
from pathlib import Path

from kgrl_min.files import atomic_write_text
from kgrl_min.lab.runs import write_json

DIGITS = 4
#: integer columns of the trainers' logs are left as written
NOTE = f"metrics.csv floats rounded to {DIGITS} significant digits (size of results/)"


def _round(cell: str) -> str:
    if not any(c in cell for c in ".eE") or cell.lower() in ("nan", "inf", "-inf"):
        return cell
    try:
        return format(float(cell), f".{DIGITS}g")
    except ValueError:  # a text column (e.g. a knowledge set's names)
        return cell


def rounded(text: str) -> str:
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\r\n" if "\r\n" in text else "\n")
    for i, row in enumerate(csv.reader(io.StringIO(text))):
        w.writerow(row if i == 0 else [_round(c) for c in row])
    return out.getvalue()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--files-at", required=True,
                    help="a commit whose results/ holds the full-precision files")
    ap.add_argument("--dry-run", action="store_true")
    a = ap.parse_args(argv)
    saved = n = 0
    for m in sorted(a.root.rglob("metrics.csv")):
        run = m.parent
        try:
            config = json.loads((run / "config.json").read_text())
        except (OSError, ValueError):
            continue  # not a run folder (or a broken one: leave it alone)
        if "numerics" in config:
            continue
        with open(m, newline="") as fh:
            old = fh.read()
        new = rounded(old)
        if new == old:
            continue
        n += 1
        saved += len(old) - len(new)
        if a.dry_run:
            continue
        prov_path = run / "provenance.json"
        prov = json.loads(prov_path.read_text()) if prov_path.exists() else {}
        prov.setdefault("rewrites", []).append(
            {"what": NOTE, "files_at": a.files_at,
             "by": "scripts/round_prepin_metrics.py",
             "at": datetime.now(timezone.utc).isoformat(timespec="seconds")})
        atomic_write_text(m, new)
        write_json(prov_path, prov)
    print(json.dumps({"runs": n, "bytes_saved": saved, "dry_run": a.dry_run}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
