"""How many Fetch goals lie on the table when the goal range is scaled (Table 1's "5x", "10x").

The paper tests its Push, Slide and PickAndPlace agents "with different goal ranges" (5x and
10x the training range) without saying what the range is. The env's only goal range is
``target_range`` (goals are drawn uniformly within +-target_range of the start, per axis).
This script scales it, draws goals through the env's own reset, and counts the share that
lands on the table top: an object pushed or slid off the table falls, so a goal off the
table cannot be reached by Push or Slide (PickAndPlace could hold it in the air, but only
within the arm's reach). Prints one JSON object; ``--out FILE`` also writes it, with the
commit and command.

    .venv/bin/python scripts/fetch_goal_ranges.py --goals 2000 --out results/fetch_goal_ranges.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np

from kgrl_min.fetch_envs import make_fetch_env

ENVS = ("FetchPush-v4", "FetchSlide-v4", "FetchPickAndPlace-v4")
SCALES = (1, 5, 10)


def table_box(env) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half-size (x, y) of the table top, from the simulation itself."""
    m, d = env.unwrapped.model, env.unwrapped.data
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table0")
    geom = next(g for g in range(m.ngeom) if m.geom_bodyid[g] == body)
    return d.geom_xpos[geom][:2].copy(), m.geom_size[geom][:2].copy()


def on_table_share(env_id: str, scale: float, goals: int, seed: int = 0):
    """(the share of ``goals`` goals on the table at ``scale`` x, the 1x range in m)."""
    env = make_fetch_env(env_id)
    env.reset(seed=seed)
    centre, half = table_box(env)
    base = float(env.unwrapped.target_range)
    env.unwrapped.target_range = base * scale
    xy = np.array([env.reset()[0]["desired_goal"][:2] for _ in range(goals)])
    env.close()
    return float(np.all(np.abs(xy - centre) <= half, axis=1).mean()), base


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--goals", type=int, default=2000, help="goals drawn per cell")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args(argv)
    if args.goals < 1:
        p.error(f"--goals must be positive, got {args.goals}")
    cells = {e: {s: on_table_share(e, s, args.goals) for s in SCALES} for e in ENVS}
    base = {e: cells[e][1][1] for e in ENVS}
    shares = {e: {f"{s}x": cells[e][s][0] for s in SCALES} for e in ENVS}
    out = {"goals_per_cell": args.goals, "target_range_1x_m": base,
           "share_of_goals_on_the_table": shares}
    print(json.dumps(out))
    if args.out is not None:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True,
                                text=True).stdout.strip()
        out["provenance"] = {"commit": commit,
                             "command": " ".join(["python", *sys.argv])}
        args.out.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
