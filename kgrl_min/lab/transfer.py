"""Seeds that fail (issue 29): what separates an Empty-Random-5x5 agent that transfers to
Empty-16x16 from one that does not, and can the training env alone predict it?

On the 5x5 room the goal is nearly always in view, and where it is not (it is behind
the agent) the best move is to turn. On the 16x16 room the goal is out of view for most
of an episode, and an agent that only turns spins in place: it must walk. So the
candidate explanation is what the agent does **where the goal is not in view and the
cell in front is free**: its probability of ``forward`` there. :func:`probe` measures
it by playing the agent in its *training* env (never the test env), with its knowledge.
The 5x5 room never shows more than three free cells ahead or beside the agent, so the
big room's views are ones the network never saw: :func:`open_views` builds such views
by hand (open floor, a wall three to five cells ahead, a wall at one side), and the probe
also measures ``forward`` there, from the trained weights alone. :func:`prediction`
asks whether either predicts the stored Empty-16x16 return: a rank correlation over
every agent, and a threshold fitted on the first half of the seeds and scored on the
held-out second half.

The agents are experiment ``transfer_seeds`` (seeds no other run uses, weights kept).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import experiments as E
from . import paper as P
from .runs import load_runs
from .stats import final_return, seed_text

EXPERIMENT = "transfer_seeds"
TASK, TEST = "Empty-Random-5x5", "Empty-16x16"
#: a seed "transfers" when its zero-shot return on TEST reaches this (the goal reached
#: within about half the step limit on average)
TRANSFERS = 0.5
GOAL = 8  # minigrid's OBJECT_TO_IDX["goal"]
EMPTY = 1  # ... "empty"
#: a view's cells as (object, colour, state): minigrid's encoding of empty floor, a
#: grey wall, and a cell hidden behind a wall
FLOOR, WALL, UNSEEN = (EMPTY, 0, 0), (2, 5, 0), (0, 0, 0)
FORWARD = 2  # minigrid's Actions.forward
PROBE_SEED = 50_000  # the probe's episodes: neither training's nor evaluation's


def runs(root) -> list[dict]:
    """Every stored ``transfer_seeds`` run (each method's, seed order)."""
    return [r for m in E.get(EXPERIMENT).methods
            for r in sorted(load_runs(root, EXPERIMENT, TASK, m),
                            key=lambda r: r["seed"])]


def agents(root) -> list[dict]:
    """Every stored ``transfer_seeds`` run with weights: method, seed, weights path, the
    TEST return and the training run's final return."""
    out = []
    for run in runs(root):
        ev = run["evals"].get(TEST)
        path = Path(run["dir"]) / "model.safetensors"
        if ev is not None and path.exists():
            out.append({"method": run["method"], "seed": run["seed"], "path": path,
                        "test_return": float(ev["return_mean"]),
                        "train_return": final_return(run)})
    return sorted(out, key=lambda a: (a["method"], a["seed"]))


def open_views(size: int = 7) -> np.ndarray:
    """Views of open floor that the 5x5 room never shows, ``(V, size, size, 3)``: no
    goal, the agent at the bottom centre, and either nothing in sight or a wall behind
    3, 4 or 5 free cells ahead (hiding what is behind it; the 5x5 room shows at most
    2), each with no wall at the sides or one 1-3 cells to the left or the right."""
    ax, ay = size // 2, size - 1  # the agent's cell
    views = []
    for side, dist in [(None, 0), *((s, d) for s in ("left", "right") for d in (1, 2, 3))]:
        for ahead in (None, 3, 4, 5):  # free cells before a wall ahead
            v = np.empty((size, size, 3), np.uint8)  # indexed [x, y]
            v[...] = FLOOR
            if side == "left":
                v[: ax - dist + 1] = WALL
            elif side == "right":
                v[ax + dist:] = WALL
            if ahead is not None and ay - ahead - 1 >= 0:
                v[:, ay - ahead - 1] = WALL
                v[:, : ay - ahead - 1] = UNSEEN
            views.append(v)
    return np.stack(views)


def probe(path, steps: int = 300, n_envs: int = 16) -> dict:
    """Play the agent at ``path`` on its training env for ``steps`` locksteps of
    ``n_envs`` envs (sampling its fused policy, as the evaluation does) and measure, over
    the views without the goal whose front cell is free: P(forward) of the fused policy
    and of the inner policy alone, the inner weight, and how often such views occur;
    and P(forward) of both on :func:`open_views` (``p_forward_open``, ``..._inner``)."""
    import torch

    from ..checkpoint import load_actor
    from ..envs import make_vec_env
    from ..knowledge import knowledge_for
    from ..knowledge.minigrid import FRONT
    from .paper import mg

    agent, _ = load_actor(path)
    env_id = mg(TASK)
    envs = make_vec_env(env_id, n_envs, seed=PROBE_SEED)
    n_actions = int(envs.single_action_space.n)
    programs = knowledge_for(env_id, n_actions=n_actions)
    gen = torch.Generator().manual_seed(PROBE_SEED)
    obs, _ = envs.reset(seed=PROBE_SEED)
    fused, inner, w_in, blind = [], [], [], []
    with torch.no_grad():
        for _ in range(steps):
            rows = torch.from_numpy(programs(obs, n_actions)).transpose(0, 1)
            probs, _, ex = agent(torch.from_numpy(obs), rows)
            # goal not in view, front cell free: where the 5x5 and 16x16 rooms differ
            sees_goal = (obs[..., 0] == GOAL).any(axis=(1, 2))
            free = obs[:, FRONT[0], FRONT[1], 0] == EMPTY
            pick = ~sees_goal & free
            blind.append(pick)
            fused.append(probs[pick, FORWARD].numpy())
            inner.append(ex["inner_probs"][pick, FORWARD].numpy())
            w_in.append(ex["w_hat"][pick, 0].numpy())
            action = torch.multinomial(probs, 1, generator=gen).squeeze(1).numpy()
            obs, *_ = envs.step(action)
        # the hand-built open-floor views: what the weights do where the room is big
        views = open_views(obs.shape[1])
        rows = torch.from_numpy(programs(views, n_actions)).transpose(0, 1)
        open_probs, _, open_ex = agent(torch.from_numpy(views), rows)
    envs.close()
    fused, inner, w_in = (np.concatenate(x) for x in (fused, inner, w_in))
    return {"p_forward_open": float(open_probs[:, FORWARD].mean()),
            "p_forward_open_inner": float(open_ex["inner_probs"][:, FORWARD].mean()),
            "views": int(len(fused)), "share": float(np.concatenate(blind).mean()),
            "p_forward": float(fused.mean()) if len(fused) else math.nan,
            "p_forward_inner": float(inner.mean()) if len(inner) else math.nan,
            "w_in": float(w_in.mean()) if len(w_in) else math.nan}


def spearman(x, y) -> float:
    """Spearman's rank correlation (average ranks for ties)."""
    return spearman_p(x, y)[0]


def spearman_p(x, y) -> tuple[float, float]:
    """Spearman's rank correlation and scipy's two-sided p-value for no correlation;
    (nan, nan) where one side is constant (no ranks to correlate)."""
    from scipy.stats import spearmanr

    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan, math.nan
    res = spearmanr(x, y)
    return float(res.statistic), float(res.pvalue)


def _rho(v: float) -> str:
    return "undefined (one value for all)" if math.isnan(v) else f"{v:+.2f}"


def fit_threshold(x, y) -> tuple[float, float]:
    """The cut on ``x`` (predict "transfers" when x >= cut) that classifies the most of
    ``y`` (bools) right; (cut, accuracy). Ties go to the smaller cut."""
    x, y = np.asarray(x, float), np.asarray(y, bool)
    cuts = np.unique(np.concatenate([x, [np.inf]]))
    acc = [float(((x >= c) == y).mean()) for c in cuts]
    best = int(np.argmax(acc))
    return float(cuts[best]), acc[best]


#: a probe *orders* the agents when its rank correlation with the return on the held-out
#: seeds alone (nothing fitted there) is positive at this two-sided level
ORDER_LEVEL = 0.05


def prediction(rows: list[dict], key: str = "p_forward") -> dict:
    """How well ``key`` predicts transfer: Spearman over every agent, within each
    method, and on the held-out upper half of the seeds alone (no fit needed); and a
    threshold fitted on the lower half (both methods) scored on the upper half."""
    x = np.array([r[key] for r in rows])
    ret = np.array([r["test_return"] for r in rows])
    seeds = sorted({r["seed"] for r in rows})
    fit_seeds = set(seeds[: len(seeds) // 2])
    fit = np.array([r["seed"] in fit_seeds for r in rows])
    cut, fit_acc = fit_threshold(x[fit], ret[fit] >= TRANSFERS)
    held = ~fit
    held_acc = float(((x[held] >= cut) == (ret[held] >= TRANSFERS)).mean()) \
        if held.any() else math.nan
    base = float(max((ret[held] >= TRANSFERS).mean(), (ret[held] < TRANSFERS).mean())) \
        if held.any() else math.nan
    held_rho, held_p = spearman_p(x[held], ret[held])
    methods = sorted({r["method"] for r in rows})
    by_method = {m: spearman(x[[r["method"] == m for r in rows]],
                             ret[[r["method"] == m for r in rows]]) for m in methods}
    return {"key": key, "n": len(rows), "spearman": spearman(x, ret), "cut": cut,
            "held_spearman": held_rho, "held_p": held_p, "by_method": by_method,
            "fit_seeds": sorted(fit_seeds), "fit_accuracy": fit_acc,
            "held_seeds": [s for s in seeds if s not in fit_seeds],
            "held_accuracy": held_acc, "held_majority": base}


def orders(pred: dict) -> bool:
    """The probe ranks held-out agents by their return (see ``ORDER_LEVEL``)."""
    return pred["held_spearman"] > 0 and pred["held_p"] < ORDER_LEVEL


def classifies(pred: dict) -> bool:
    """The cut fitted on the lower seeds beats the majority guess on the upper ones."""
    return pred["held_accuracy"] > pred["held_majority"]


def _probe_text(pred: dict) -> str:
    within = ", ".join(f"{m} {_rho(v)}" for m, v in pred["by_method"].items())
    return (f"the rank correlation of $p_{{fwd}}$ with the return is "
            f"{_rho(pred['spearman'])} over all {pred['n']} agents ({within} within "
            f"each method) and {_rho(pred['held_spearman'])} on the held-out seeds "
            f"{seed_text(pred['held_seeds'])} alone (p = {pred['held_p']:.2f}); a cut at "
            f"{pred['cut']:.2f}, fitted on seeds {seed_text(pred['fit_seeds'])} "
            f"({pred['fit_accuracy']:.0%} right there), classifies "
            f"{pred['held_accuracy']:.0%} of the held-out agents right, against "
            f"{pred['held_majority']:.0%} for always guessing the larger class")


def reading(rows: list[dict]) -> str:
    """What the probed agents say, in sentences with their numbers (chapter 10); a note
    when too few are stored to fit on some seeds and test on others."""
    if len(rows) < 4 or len({r["seed"] for r in rows}) < 2:
        return (f"Fewer than four `{EXPERIMENT}` agents are stored: `python -m "
                f"kgrl_min.sweep run {EXPERIMENT} --out results`.")
    room, wide = prediction(rows), prediction(rows, "p_forward_open")
    trained = prediction(rows, "train_return")
    p_mean, p_std = P.TABLE1[(TASK, TEST)]["KIAN"]
    hits = sum(r["test_return"] >= TRANSFERS for r in rows)

    def says(pred):
        if orders(pred) and classifies(pred):
            return "it predicts transfer on held-out seeds, by rank and by a cut"
        if orders(pred):
            return ("it orders held-out agents by their return, but one cut fitted on "
                    "other seeds does not sort them better than the majority guess")
        if classifies(pred):
            return ("its cut beats the majority guess on held-out seeds, but it does not "
                    f"order them (at the {ORDER_LEVEL} level)")
        return "it does not predict transfer on held-out seeds"

    return (
        f"The paper reports {p_mean:.2f} +- {p_std:.2f} for KIAN on this cell (10 "
        f"seeds). Of {room['n']} agents here, {hits} transfer (an Empty-16x16 return "
        f"of at least {TRANSFERS}). **On the training room**, {_probe_text(room)}: "
        f"{says(room)}. **On the open-floor views**, {_probe_text(wide)}: {says(wide)}."
        + f" The training run's own final return orders them at "
          f"{_rho(trained['held_spearman'])} on the held-out seeds (p = "
          f"{trained['held_p']:.2f})."
        + (" What the agent does in the room it trained in says little; how its "
           "network extrapolates to open floor it never saw there, a property of the "
           "seed's weights that the training return does not show, goes with transfer."
           if orders(wide) and not orders(room) and not orders(trained) else ""))
