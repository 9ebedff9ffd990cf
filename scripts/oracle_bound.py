"""The hard tasks' upper bound from the knowledge itself (issue 29 (a)).

An oracle that knows the task's phase (from the env's own state: what the agent
carries, whether the locked door is open; and from its view: what it sees) acts with
the one knowledge program that fits the phase, sampling from that program's row as it
is (a program with no opinion gives the uniform row, so the oracle then moves at
random). No learning: if this cannot solve a task, no weighting of the programs can
beyond what its own inner policy learns.

Phases (the programs of kgrl_min.knowledge.sets.TASK_KNOWLEDGE):

* MultiRoom: a goal in view -> go_to_the_goal; else a closed door in view ->
  open_the_unlocked_door; else -> do_not_hit_walls (explore).
* KeyCorridor: the locked door open -> pick_up_the_ball; else the key held ->
  open_the_locked_door; else a key in view -> pick_up_the_key; else ->
  open_the_unlocked_door (search the side rooms for the key).

The rows with ``drop_step`` add steps that are no program's (a diagnostic, reported
apart): on KeyCorridor, once the locked door is open and the key is still held, drop it
where the cell in front is free, else turn left (MiniGrid picks up only with empty
hands, and drops only onto a free cell).

``python scripts/oracle_bound.py`` runs both tasks, both program conditions and both
view sizes (and the paper's text: 5x5, six actions), 100 episodes each, writes
results/oracle/oracle_bound.json (provenance: commit, command, versions, date) and
prints one summary line.
"""
from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import kgrl_min  # noqa: E402,F401 - first: it pins numpy's loops (kgrl_min.numerics)
import numpy as np  # noqa: E402
from minigrid.core.actions import Actions  # noqa: E402
from minigrid.core.constants import OBJECT_TO_IDX, STATE_TO_IDX  # noqa: E402

from kgrl_min.envs import agent_actions, make_env  # noqa: E402
from kgrl_min.lab.paper import mg  # noqa: E402
from kgrl_min.knowledge import knowledge_for  # noqa: E402

TASKS = ("MultiRoom-N4-S5", "KeyCorridorS3R2")
KEY, DOOR, GOAL = (OBJECT_TO_IDX[o] for o in ("key", "door", "goal"))
CLOSED = STATE_TO_IDX["closed"]


def seen(view: np.ndarray, obj: int, state: int | None = None) -> bool:
    m = view[..., 0] == obj
    if state is not None:
        m &= view[..., 2] == state
    n = view.shape[0]
    m[n // 2, n - 1] = False  # the agent's own cell shows what it carries
    return bool(m.any())


def locked_door(env):
    """The door that was locked when the episode began (KeyCorridor's), or None."""
    for cell in env.unwrapped.grid.grid:
        if cell is not None and cell.type == "door" and cell.is_locked:
            return cell
    return None


def phase(task: str, env, view: np.ndarray, door) -> str:
    """The program the oracle follows now."""
    if task.startswith("MultiRoom"):
        if seen(view, GOAL):
            return "go_to_the_goal"
        if seen(view, DOOR, CLOSED):
            return "open_the_unlocked_door"
        return "do_not_hit_walls"
    carrying = env.unwrapped.carrying
    held = carrying is not None and carrying.type == "key"
    if door is not None and door.is_open:
        return "pick_up_the_ball"
    if held:
        return "open_the_locked_door"
    return "pick_up_the_key" if seen(view, KEY) else "open_the_unlocked_door"


def drop_action(env, door) -> int | None:
    """The --drop steps: with the locked door open and the key still held, drop it if
    the cell in front is free, else turn left (toward a free cell); None otherwise."""
    base = env.unwrapped
    held = base.carrying is not None and base.carrying.type == "key"
    if door is None or not door.is_open or not held:
        return None
    free = base.grid.get(*base.front_pos) is None
    return int(Actions.drop if free else Actions.left)


def run(task: str, episodes: int = 100, seed: int = 0, view_size: int = 7,
        conditions: str = "paper", actions: str = "seven", n_envs: int = 16,
        drop: bool = False) -> dict:
    """Returns and successes of the phase oracle over ``episodes`` seeded episodes
    (episode k starts from ``reset(seed=seed + k)``), ``n_envs`` envs in lockstep."""
    env_id = mg(task)
    envs = [make_env(env_id, view_size=view_size) for _ in range(n_envs)]
    n_actions = agent_actions(int(envs[0].action_space.n), actions)
    kset = knowledge_for(env_id, None, n_actions, conditions)
    index = {name: i for i, name in enumerate(kset.names)}
    rng = np.random.default_rng(seed)
    todo = list(range(episodes))[::-1]
    live = {}  # env slot -> [episode, obs, return, length, door, phase counts]
    results = {}

    def start(i):
        if todo:
            k = todo.pop()
            obs, _ = envs[i].reset(seed=seed + k)
            live[i] = [k, obs, 0.0, 0, locked_door(envs[i]), {}]

    for i in range(n_envs):
        start(i)
    while live:
        slots = sorted(live)
        views = np.stack([live[i][1] for i in slots])
        rows = kset(views, n_actions)  # (K, B, A)
        for b, i in enumerate(slots):
            k, obs, ret, length, door, counts = live[i]
            now = phase(task, envs[i], obs, door)
            extra = drop_action(envs[i], door) if drop else None
            if extra is not None:
                now, action = "drop (no program)", extra
            else:
                action = int(rng.choice(n_actions, p=rows[index[now], b]))
            counts[now] = counts.get(now, 0) + 1
            obs, reward, term, trunc, _ = envs[i].step(action)
            live[i][1:4] = [obs, ret + float(reward), length + 1]
            if term or trunc:
                results[k] = (ret + float(reward), bool(term and reward > 0),
                              length + 1, counts)
                del live[i]
                start(i)
    for env in envs:
        env.close()
    returns = np.array([results[k][0] for k in range(episodes)])
    success = np.array([results[k][1] for k in range(episodes)])
    steps = {}
    for k in range(episodes):
        for name, c in results[k][3].items():
            steps[name] = steps.get(name, 0) + c
    total = sum(steps.values())
    return {"task": task, "env": env_id, "view_size": view_size,
            "conditions": conditions, "actions": actions, "drop_step": drop,
            "episodes": episodes, "seed": seed,
            "success_rate": float(success.mean()), "return_mean": float(returns.mean()),
            "return_std": float(returns.std()),
            "episode_len": float(np.mean([results[k][2] for k in range(episodes)])),
            "share_of_steps": {n: round(c / total, 4)
                               for n, c in sorted(steps.items())}}


def provenance(argv) -> dict:
    from importlib import metadata
    import platform

    def git(*args):
        r = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True,
                           text=True)
        return r.stdout.strip() if r.returncode == 0 else None

    versions = {"python": platform.python_version()}
    for name in ("numpy", "gymnasium", "minigrid"):
        versions[name] = metadata.version(name)
    return {"commit": git("rev-parse", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--", ".",
                              ":(exclude)results")),
            "command": " ".join(["python", "scripts/oracle_bound.py", *argv]),
            "versions": versions,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
                timespec="seconds")}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path,
                   default=ROOT / "results/oracle/oracle_bound.json")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be positive, got {args.episodes}")
    rows = []
    for task in TASKS:
        # both readings of the programs at both views, and App. B.2.1's six actions
        settings = [(c, v, "seven") for c in ("paper", "reference") for v in (7, 5)]
        settings.append(("paper", 5, "six"))
        drops = (False, True) if task.startswith("KeyCorridor") else (False,)
        for drop in drops:  # KeyCorridor: what the steps no program takes change
            for conditions, view_size, actions in settings:
                rows.append(run(task, args.episodes, args.seed, view_size,
                                conditions, actions, drop=drop))
    out = {"what": "phase oracle over the task's knowledge programs (issue 29 (a))",
           "rows": rows, "provenance": provenance(argv)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    head = [r for r in rows if r["conditions"] == "paper" and r["view_size"] == 7
            and not r["drop_step"]]
    print("oracle bound (paper programs, 7x7, 100 ep): " + "; ".join(
        f"{r['task']} success {r['success_rate']:.2f} return {r['return_mean']:.3f}"
        for r in head) + f" -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
