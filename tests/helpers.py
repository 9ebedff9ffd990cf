"""Shared test material: hand-built MiniGrid views and the smallest CLI training run."""
import json

import numpy as np
from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX, STATE_TO_IDX


def empty_view():
    v = np.zeros((7, 7, 3), np.uint8)
    v[..., 0] = OBJECT_TO_IDX["empty"]
    return v


def place(view, x, y, obj, state=None, color="red"):
    view[x, y] = (OBJECT_TO_IDX[obj], COLOR_TO_IDX[color], STATE_TO_IDX[state] if state else 0)
    return view


def view_with(*objects):
    """``view_with((x, y, obj[, state]), ...)`` -> one (7, 7, 3) view."""
    v = empty_view()
    for o in objects:
        place(v, *o)
    return v


# The smallest KIAN training the CLI accepts: 2 envs x 16 steps, one update (add --env, --out).
TINY_KIAN_RUN = [
    "--method", "kian", "--frames", "32", "--n-envs", "2", "--n-steps", "16",
    "--batch-size", "16", "--epochs", "1", "--no-progress",
]


def fake_run(root, home, task, method, seed, level, evals=()):
    """A finished run folder whose running mean return is ``level`` throughout."""
    d = root / home / task / method / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"frames": 4096, "interrupted": False}))
    rows = ["update,frames,return_mean,episodes"]
    rows += [f"{u},{2048 * u},{level},{32 * u}" for u in (1, 2)]
    (d / "metrics.csv").write_text("\n".join(rows) + "\n")
    for name in evals:
        (d / f"eval_{name}.json").write_text(json.dumps({"return_mean": level}))
