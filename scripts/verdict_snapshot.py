"""Store each claim's verdict as a committed REPORT.md states it, so that the report can
list the claims whose verdict later rules changed (``kgrl_min.lab.report.verdict_changes``).

    python scripts/verdict_snapshot.py REV [--results results]

reads ``results/REPORT.md`` at git revision REV (read-only: ``git show``) and writes
``results/verdict_history.json``: the revision, this command and claim id -> verdict.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from kgrl_min.lab import verdicts as V


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("rev")
    p.add_argument("--results", type=Path, default=Path("results"))
    a = p.parse_args(argv)
    rev = subprocess.run(["git", "rev-parse", a.rev], capture_output=True, text=True,
                         check=True).stdout.strip()
    text = subprocess.run(["git", "show", f"{rev}:{a.results.as_posix()}/REPORT.md"],
                          capture_output=True, text=True, check=True).stdout
    verdicts = V.report_verdicts(text)
    cmd = "python scripts/verdict_snapshot.py " + " ".join(argv or sys.argv[1:])
    out = {"source": f"results/REPORT.md at commit {rev[:7]}", "commit": rev,
           "command": cmd, "verdicts": verdicts}
    (a.results / "verdict_history.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps({"claims": len(verdicts)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
