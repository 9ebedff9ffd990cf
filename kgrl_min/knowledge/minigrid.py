"""The paper's MiniGrid knowledge programs (App. B.2), batched over ``(B, 7, 7, 3)`` views.

Each program is an if-else rule on the egocentric view ``image[x, y] = (object, colour, state)``:
the agent stands at ``(3, 6)`` (bottom centre) facing toward ``y = 0``; the cell in front is
``(3, 5)``. The agent is not drawn: its own cell shows what it carries, so programs ignore it.
On a 5x5 view (App. B.2.1; ``--view-size 5``) the same rules read the same geometry
scaled: the agent at ``(2, 4)``, the cell in front ``(2, 3)`` (:func:`geometry`).

"Move to X" follows App. B.2: for the nearest visible X at ``(x, y)``, suggest ``right`` if
``x > 3``, ``left`` if ``x < 3`` and ``forward`` if ``y < 6``; when X is directly in front the
program suggests the interaction instead (``pickup`` for keys and balls, ``toggle`` for doors).

A program maps a state to the probability simplex (Sec. 3), so where it suggests several actions
it spreads the mass uniformly over them, and where it has **no opinion** (its object is not in
view) it returns the **uniform** distribution: after KIAN's ``softmax(beta * pi_g)`` (eq. 5) that
is still uniform, i.e. it pulls toward no action.

``conditions="reference"`` (:data:`REFERENCE_PROGRAMS`, the fidelity study) gives the same
programs with the reference code's conditions (docs/reference_code.md), which differ in
three ways: "move to X" sets the directions toward *every* visible X at once (no nearest
choice), and only the interaction when some X is directly in front; "open the door" also
targets open doors; "do not hit X" always allows left, right and forward and clears the
move that would meet an X beside or in front (so with no X near it still says "move, do not
pick up, drop, toggle or finish"). Rows are normalised as above either way.
"""
from __future__ import annotations

import numpy as np
from minigrid.core.actions import Actions
from minigrid.core.constants import OBJECT_TO_IDX, STATE_TO_IDX

from .base import KnowledgePolicy, KnowledgeSet

N_MINIGRID_ACTIONS = len(Actions)  # 7: left, right, forward, pickup, drop, toggle, done
AGENT_X, AGENT_Y = 3, 6
FRONT = (3, 5)


class Geometry:
    """Where the agent and the cell in front are in an ``n`` x ``n`` view, each cell's
    coordinates, and the cells nearest first."""

    def __init__(self, n: int):
        self.n = n
        self.ax, self.ay = n // 2, n - 1  # bottom centre, facing toward y = 0
        self.front = (self.ax, self.ay - 1)
        # the view is indexed [x, y]
        self.xs, self.ys = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        # Manhattan distance of each view cell from the agent, its own cell excluded
        dist = np.abs(self.xs - self.ax) + np.abs(self.ys - self.ay)
        dist = dist.astype(np.float64)
        dist[self.ax, self.ay] = np.inf
        # view cells (flat x * n + y) nearest first, ties in flat order (as argmin
        # breaks them); the agent's own cell is left out
        self.by_dist = np.argsort(dist.ravel(), kind="stable")[:-1]


#: the views the programs read: MiniGrid's default 7x7 and App. B.2.1's 5x5 (the same
#: sizes as kgrl_min.envs.VIEW_SIZES, which the envs render; a knowledge program reads
#: observations, never an env module, so tests/test_knowledge.py checks the two agree)
VIEW_SIZES = (7, 5)
_GEOMETRY = {n: Geometry(n) for n in VIEW_SIZES}


def geometry(n: int) -> Geometry:
    return _GEOMETRY[n]


def check_views(obs: np.ndarray, name: str) -> np.ndarray:
    """``obs`` as an array if it is a batch of (n, n, 3) views of a supported size."""
    obs = np.asarray(obs)
    if (obs.ndim != 4 or obs.shape[1] != obs.shape[2] or obs.shape[3] != 3
            or obs.shape[1] not in VIEW_SIZES):
        raise ValueError(f"knowledge policy {name!r} expects (B, 7, 7, 3) or "
                         f"(B, 5, 5, 3) views, got {obs.shape}")
    return obs


def to_simplex(scores: np.ndarray, n_actions: int) -> np.ndarray:
    """Multi-hot suggestions ``(B, 7)`` -> simplex rows ``(B, n_actions)``.

    Suggestions outside the env's action set are dropped (Dynamic-Obstacles has only
    left/right/forward); a row with no suggestion left becomes uniform (no opinion).
    """
    s = scores[:, :n_actions].astype(np.float32)
    total = s.sum(axis=1, keepdims=True)
    # in place, fewer numpy calls than np.where (they dominate at 16 rows); same numbers
    out = np.divide(s, total, out=np.full_like(s, 1.0 / n_actions), where=total > 0)
    return out


def nearest(mask: np.ndarray):
    """For a ``(B, n, n)`` target mask: (found ``(B,)``, x ``(B,)``, y ``(B,)``) of the
    nearest target (x = y = 0 where none is found)."""
    g = geometry(mask.shape[1])
    by_dist = mask.reshape(len(mask), -1)[:, g.by_dist]  # the first True is the nearest
    first = by_dist.argmax(axis=1)
    found = by_dist[np.arange(len(mask)), first]
    flat = np.where(found, g.by_dist[first], 0)
    return found, flat // g.n, flat % g.n


def move_to(mask: np.ndarray, interact: int | None) -> np.ndarray:
    """Multi-hot ``(B, 7)`` suggestions of "move to the nearest target, then ``interact``"."""
    g = geometry(mask.shape[1])
    found, x, y = nearest(mask)
    scores = np.zeros((len(mask), N_MINIGRID_ACTIONS), np.float32)
    in_front = found & (x == g.front[0]) & (y == g.front[1])
    approach = found if interact is None else found & ~in_front
    scores[:, Actions.right] = approach & (x > g.ax)
    scores[:, Actions.left] = approach & (x < g.ax)
    scores[:, Actions.forward] = approach & (y < g.ay)
    if interact is not None:
        scores[:, interact] = in_front
    return scores


def move_to_all(mask: np.ndarray, interact: int | None) -> np.ndarray:
    """The reference's "move to": directions toward every visible target at once, or only
    ``interact`` when a target is directly in front."""
    g = geometry(mask.shape[1])
    right = (mask & (g.xs > g.ax)).any(axis=(1, 2))
    left = (mask & (g.xs < g.ax)).any(axis=(1, 2))
    ahead = (mask & (g.ys < g.ay)).any(axis=(1, 2))
    scores = np.zeros((len(mask), N_MINIGRID_ACTIONS), np.float32)
    in_front = mask[:, g.front[0], g.front[1]] if interact is not None else False
    scores[:, Actions.right] = right & ~in_front
    scores[:, Actions.left] = left & ~in_front
    scores[:, Actions.forward] = ahead & ~in_front
    if interact is not None:
        scores[:, interact] = in_front
    return scores


def avoid_beside(mask: np.ndarray) -> np.ndarray:
    """The reference's "do not hit": left, right, forward allowed, minus the one whose
    neighbour cell (beside or in front) holds a target."""
    g = geometry(mask.shape[1])
    scores = np.zeros((len(mask), N_MINIGRID_ACTIONS), np.float32)
    scores[:, Actions.left] = ~mask[:, g.ax - 1, g.ay]
    scores[:, Actions.right] = ~mask[:, g.ax + 1, g.ay]
    scores[:, Actions.forward] = ~mask[:, g.front[0], g.front[1]]
    return scores


RULES = {"move_to": move_to, "move_to_all": move_to_all}


def avoid_front(mask: np.ndarray) -> np.ndarray:
    """Multi-hot ``(B, 7)``: every action but ``forward`` when a target is in front, else none.

    Turning never collides in MiniGrid, so only the cell in front matters.
    """
    front = geometry(mask.shape[1]).front
    blocked = mask[:, front[0], front[1]]
    scores = np.zeros((len(mask), N_MINIGRID_ACTIONS), np.float32)
    scores[blocked] = 1.0
    scores[blocked, Actions.forward] = 0.0
    return scores


class MiniGridProgram(KnowledgePolicy):
    """A MiniGrid if-else program: a target mask on the view and what to do about it."""

    kind = "discrete"

    def __init__(self, name: str, target, rule: str, interact: int | None = None, n_actions: int = N_MINIGRID_ACTIONS):
        self.name = name
        self.target = target  # (B, 7, 7, 3) uint8 view -> (B, 7, 7) bool
        self.rule = rule  # "move_to" or "avoid"
        self.interact = interact
        self.n_actions = n_actions

    def with_actions(self, n_actions: int) -> "MiniGridProgram":
        return MiniGridProgram(self.name, self.target, self.rule, self.interact, n_actions)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = check_views(obs, self.name)
        mask = self.target(obs)
        if self.rule in RULES:
            scores = RULES[self.rule](mask, self.interact)
        else:
            scores = avoid_front(mask) if self.rule == "avoid" else avoid_beside(mask)
        return to_simplex(scores, self.n_actions)


def _is(obj: str, state: str | None = None):
    def target(obs):
        m = obs[..., 0] == OBJECT_TO_IDX[obj]
        return m if state is None else m & (obs[..., 2] == STATE_TO_IDX[state])

    target.__name__ = f"is_{obj}" + (f"_{state}" if state else "")
    return target


def _door_not_open(obs):
    # "Open the door" targets doors that still need opening: toggling an open door
    # closes it.
    return (obs[..., 0] == OBJECT_TO_IDX["door"]) & (obs[..., 2] != STATE_TO_IDX["open"])


pick_up_the_key = MiniGridProgram("pick_up_the_key", _is("key"), "move_to", Actions.pickup)
pick_up_the_ball = MiniGridProgram("pick_up_the_ball", _is("ball"), "move_to", Actions.pickup)
open_the_door = MiniGridProgram("open_the_door", _door_not_open, "move_to", Actions.toggle)
open_the_locked_door = MiniGridProgram("open_the_locked_door", _is("door", "locked"), "move_to", Actions.toggle)
open_the_unlocked_door = MiniGridProgram("open_the_unlocked_door", _is("door", "closed"), "move_to", Actions.toggle)
go_to_the_goal = MiniGridProgram("go_to_the_goal", _is("goal"), "move_to", None)
do_not_hit_walls = MiniGridProgram("do_not_hit_walls", _is("wall"), "avoid")
do_not_hit_balls = MiniGridProgram("do_not_hit_balls", _is("ball"), "avoid")
#: Not among App. B.2's eight, but named in App. C (Setup 1) for LavaCrossing.
do_not_hit_lava = MiniGridProgram("do_not_hit_lava", _is("lava"), "avoid")

PROGRAMS = {
    p.name: p
    for p in (
        pick_up_the_key,
        pick_up_the_ball,
        open_the_door,
        open_the_locked_door,
        open_the_unlocked_door,
        go_to_the_goal,
        do_not_hit_walls,
        do_not_hit_balls,
        do_not_hit_lava,
    )
}


#: The same programs with the reference code's conditions (module docstring); same
#: names.
REFERENCE_PROGRAMS = {
    name: MiniGridProgram(
        name,
        _is("door") if name == "open_the_door" else p.target,
        "move_to_all" if p.rule == "move_to" else "avoid_beside",
        p.interact,
    )
    for name, p in PROGRAMS.items()
}
CONDITIONS = {"paper": PROGRAMS, "reference": REFERENCE_PROGRAMS}


class RandomRule(KnowledgePolicy):
    """A distractor for App. F: a fixed random rule that is confident everywhere.

    Each view gets one action, drawn once and for all by hashing the view with the rule's
    seed, and the row is that action's one-hot. It is a pure function of the view (the
    same view, the same action, in any batch), like the paper's programs, but unlike a
    program for another task it never says "no opinion": it pulls somewhere in every
    state, right or wrong, so it is the harder kind of irrelevant policy."""

    kind = "discrete"
    _PRIME = 1_000_003

    def __init__(self, seed: int, n_actions: int = N_MINIGRID_ACTIONS):
        self.seed, self.n_actions = seed, n_actions
        self.name = f"random_rule_{seed}"
        # weights below 2^31 keep the dot product of 147 bytes exact in int64
        self._w = np.random.default_rng(seed).integers(1, 2**31, 7 * 7 * 3)

    def with_actions(self, n_actions: int) -> "RandomRule":
        return RandomRule(self.seed, n_actions)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = check_views(obs, self.name)
        # a 5x5 view hashes with the first 75 weights: still one fixed action per view
        w = self._w[: obs[0].size]
        h = obs.reshape(len(obs), -1).astype(np.int64) @ w
        action = (h % self._PRIME) % self.n_actions
        out = np.zeros((len(obs), self.n_actions), np.float32)
        out[np.arange(len(obs)), action] = 1.0
        return out


#: App. F's random policies: not the paper's programs, usable under either conditions
DISTRACTORS = {r.name: r for r in (RandomRule(s) for s in range(4))}


class KnowledgeMemo:
    """``kset(obs, n_actions)`` remembered per view, for sets of MiniGrid programs only.

    A MiniGrid program is a pure function of one 7x7 view, row by row, and an agent sees few
    distinct views (DoorKey-5x5: 242 in 40K random frames; DoorKey-8x8 2,253; 93-99% of
    rows seen before), so each row is computed (and validated) once. The arrays are those
    the set returns, bit for bit (tests/test_ppo.py); PPO calls it on every rollout step. Other policies may keep state or look
    at the whole batch: for them this is a plain call.
    """

    def __init__(self, kset: KnowledgeSet, n_actions: int, max_views: int = 50_000):
        self.kset, self.n_actions, self.max_views = kset, n_actions, max_views
        self.on = len(kset) > 0 and all(isinstance(p, MiniGridProgram) for p in kset)
        self.rows: dict[bytes, np.ndarray] = {}

    def __call__(self, obs_np: np.ndarray, n_actions: int | None = None) -> np.ndarray:
        # called as a set is (kgrl_min.actors.knowledge_tensor): for its own n_actions
        # only
        if n_actions is not None and n_actions != self.n_actions:
            raise ValueError(f"this memo holds rows of {self.n_actions} actions, "
                             f"not {n_actions}")
        if not self.on:
            return self.kset(obs_np, self.n_actions)
        keys = [row.tobytes() for row in obs_np]
        rows = [self.rows.get(k) for k in keys]
        miss = [i for i, r in enumerate(rows) if r is None]
        if miss:
            if len(self.rows) + len(miss) > self.max_views:
                self.rows.clear()  # a big maze: start over rather than grow without end
            fresh = self.kset(obs_np[miss], self.n_actions)  # (K, misses, A), validated
            for j, i in enumerate(miss):
                rows[i] = self.rows[keys[i]] = fresh[:, j].copy()
        return np.stack(rows, axis=1)  # (K, B, A), as the set returns it
