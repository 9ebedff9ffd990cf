"""Shared test material: hand-built MiniGrid views and the smallest CLI training run."""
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
