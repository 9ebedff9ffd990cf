"""MiniGrid's egocentric view, computed without building and rotating grids.

Most of a MiniGrid step is ``MiniGridEnv.gen_obs``: it copies the 7x7 patch in front of the
agent into a new ``Grid`` (one ``Wall()`` per cell off the map), rotates it ``agent_dir + 1``
times (a new ``Grid`` each time), runs ``process_vis`` (the occlusion sweep) and encodes what
is visible. :func:`gen_obs` gives the very same observation (tests/test_minigrid_view.py
compares them on every paper task, step by step) from one lookup per view cell: where each
view cell comes from in the world is fixed per direction and precomputed. On DoorKey-5x5
it made env stepping about twice as fast (benchmarks/throughput.py, README).

:func:`install` swaps it into one env; envs that override the observation code keep theirs.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import chain

import numpy as np
from minigrid.core.constants import OBJECT_TO_IDX
from minigrid.core.world_object import Wall
from minigrid.minigrid_env import MiniGridEnv

_OFF_MAP = Wall()  # what ``Grid.slice`` puts in view cells beyond the map's edge
_EMPTY = (OBJECT_TO_IDX["empty"], 0, 0)
_UNSEEN = (OBJECT_TO_IDX["unseen"], 0, 0)


@lru_cache(maxsize=None)
def _sources(n: int) -> tuple:
    """Per agent direction: for view cell k = x * n + y, its (i, j) in the unrotated patch.

    ``Grid.rotate_left`` puts patch cell (i, j) at (j, n - 1 - i); gen_obs rotates d + 1 times.
    """
    x, y = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    i, j = x.copy(), y.copy()  # the coordinates each view cell holds, rotated along
    out = []
    for _ in range(4):
        # after one more rotation, cell (x, y) holds what (n - 1 - y, x) held before
        i, j = i[n - 1 - y, x], j[n - 1 - y, x]
        out.append(list(zip(i.ravel().tolist(), j.ravel().tolist())))
    return tuple(out)


def view_cells(env: MiniGridEnv) -> list:
    """The world objects (or None) the agent's view cells show, before occlusion."""
    n = env.agent_view_size
    top_x, top_y, _, _ = env.get_view_exts(n)
    grid = env.grid
    w, h, cells = grid.width, grid.height, grid.grid
    view = []
    for i, j in _sources(n)[env.agent_dir]:
        x, y = top_x + i, top_y + j
        view.append(cells[y * w + x] if 0 <= x < w and 0 <= y < h else _OFF_MAP)
    return view


def visible(view: list, n: int) -> list:
    """``Grid.process_vis`` on the flat view (k = x * n + y): which cells the agent sees."""
    opaque = [c is not None and not c.see_behind() for c in view]
    vis = [False] * (n * n)
    vis[(n // 2) * n + n - 1] = True  # the agent's own cell
    for j in range(n - 1, -1, -1):
        for i in range(n - 1):  # spread rightward along row j and up to row j - 1
            k = i * n + j
            if vis[k] and not opaque[k]:
                vis[k + n] = True
                if j > 0:
                    vis[k + n - 1] = vis[k - 1] = True
        for i in range(n - 1, 0, -1):  # then leftward
            k = i * n + j
            if vis[k] and not opaque[k]:
                vis[k - n] = True
                if j > 0:
                    vis[k - n - 1] = vis[k - 1] = True
    return vis


def gen_obs(env: MiniGridEnv) -> dict:
    """What ``env.gen_obs()`` returns: the encoded view, the direction, the mission."""
    n = env.agent_view_size
    view = view_cells(env)
    vis = [True] * (n * n) if env.see_through_walls else visible(view, n)
    # the agent sees what it carries in its own cell (after occlusion, as in gen_obs_grid)
    view[(n // 2) * n + n - 1] = env.carrying if env.carrying else None
    codes = [
        (_EMPTY if c is None else c.encode()) if v else _UNSEEN
        for c, v in zip(view, vis)
    ]
    # bytes -> array: about 4x cheaper than np.array on a list of 49 tuples
    image = np.frombuffer(bytearray(chain.from_iterable(codes)), np.uint8)
    image = image.reshape(n, n, 3)
    return {"image": image, "direction": env.agent_dir, "mission": env.mission}


def install(env) -> bool:
    """Make ``env`` (any wrapper of a MiniGridEnv) use :func:`gen_obs`; False where its
    class overrides MiniGrid's observation code (that env is left as it is)."""
    base = env.unwrapped
    cls = type(base)
    if not isinstance(base, MiniGridEnv) or any(
        getattr(cls, m) is not getattr(MiniGridEnv, m)
        for m in ("gen_obs", "gen_obs_grid", "get_view_exts")
    ):
        return False
    base.gen_obs = gen_obs.__get__(base)
    return True
