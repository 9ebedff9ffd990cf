# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 1. The KGRL problem
#
# **Overview.** This chapter sets the stage. We state the problem the paper solves (Sec. 3), meet
# the MiniGrid worlds it is measured on, read the eight knowledge programs as the plain if-else
# rules they are, check that our readable versions agree with the batched ones in
# `kgrl_min.knowledge.minigrid`, and finally measure how far the knowledge gets *on its own*, the
# paper's "BC" baseline.
#
# Libraries: [Gymnasium](https://gymnasium.farama.org) makes and steps the environments
# (`gymnasium.make`, `gymnasium.vector.SyncVectorEnv`); [MiniGrid](https://minigrid.farama.org)
# supplies the grid worlds and the `ImgObsWrapper` that keeps the agent's view; NumPy runs the
# knowledge programs; Matplotlib draws.

# %%
# Importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics).
import kgrl_min  # noqa: F401  (scripts/install.sh installs kgrl_min)

import textwrap
import time

# every seed below goes through seed(): base + KGRL_SEED_OFFSET (default 0)
from kgrl_min.budget import current_budget, seed

T0 = time.perf_counter()
BUDGET = current_budget()

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import torch
from minigrid.core.constants import (
    IDX_TO_COLOR,
    IDX_TO_OBJECT,
    OBJECT_TO_IDX,
    STATE_TO_IDX,
)

from kgrl_min.claims import Claims
from kgrl_min.envs import MINIGRID_TRAIN_IDS, make_env, make_vec_env
from kgrl_min.knowledge import KnowledgeSet, knowledge_for
from kgrl_min.knowledge.minigrid import PROGRAMS
from kgrl_min.plotting import book_style, show, width

book_style()
claims = Claims()

torch.set_num_threads(1)
print("budget:", BUDGET)

# %% [markdown]
# ## From an MDP to a knowledge-grounded MDP
#
# An ordinary RL problem is a Markov decision process
# $\mathcal{M} = (\mathcal{S}, \mathcal{A}, \mathcal{T}, R, \rho, \gamma)$: states, actions,
# transition probabilities $\mathcal{T}: \mathcal{S}\times\mathcal{A}\times\mathcal{S} \to \mathbb{R}$,
# a reward function, an initial-state distribution and a discount. The paper's *knowledge-grounded*
# MDP adds one element, a set of external knowledge policies:
#
# $$
# \mathcal{M}_k = (\mathcal{S}, \mathcal{A}, \mathcal{T}, R, \rho, \gamma, \mathcal{G}),
# \qquad \mathcal{G} = \{\pi_{g_1}, \dots, \pi_{g_n}\},
# \qquad \pi_{g_j}(\cdot \mid \cdot): \mathcal{S} \to \mathcal{A}.
# $$
#
# The goal is unchanged: a policy $\pi^*(\cdot \mid \cdot; \mathcal{G})$ that maximises the
# expected return $\mathbb{E}_{\mathbf{s}_0 \sim \rho, \mathcal{T}, \pi^*}\big[\sum_{t=0}^{T} \gamma^t R_t\big]$.
# Because $\mathcal{G}$ changes neither the dynamics nor the reward, $\mathcal{M}_k$ and
# $\mathcal{M}$ have the same optimal value function $V^*$ for the same policy class: the knowledge
# can only make the optimum *easier to find*, never change it. Nothing says the knowledge is any
# good: "a knowledge mapping is not necessarily designed for the original MDP", so following it
# blindly may score poorly. We measure exactly that at the end of this chapter.
#
# The paper asks a KGRL agent for five properties (Sec. 3, Definitions 3.1-3.5):
#
# | property | informally | where this book shows it |
# |---|---|---|
# | knowledge-acquirable | it learns an inner policy $\pi_{in}$ of its own, not only $\mathcal{G}$ | Ch. 3-5 |
# | sample-efficient | it needs fewer samples for $\mathcal{M}_k$ than for $\mathcal{M}$ | Ch. 5 |
# | generalizable | a policy trained on one task solves similar ones | Ch. 5 exercises |
# | compositional | it can learn with inner policies of *other* agents added to $\mathcal{G}$ | Ch. 3, 7 |
# | incremental | $\mathcal{G}$ may change during learning and between tasks | Ch. 3, 7 |

# %% [markdown]
# ## A tour of MiniGrid
#
# The discrete experiments use eight MiniGrid tasks (App. B.1). Each is a small grid with walls,
# a green goal square and, depending on the task, keys, doors, balls, boxes or lava. The reward
# is sparse: $1 - 0.9\,(\text{steps} / \text{max steps})$ on reaching the goal (or, in Unlock, on
# opening the door), 0 otherwise, so a quick solution scores close to 1.
#
# `kgrl_min.envs.make_env` is `gymnasium.make` followed by MiniGrid's `ImgObsWrapper`; passing
# `render_mode="rgb_array"` lets us draw the full map. The agent is the red triangle; the lighter
# cells are what it can see.

# %%
TOUR = MINIGRID_TRAIN_IDS if BUDGET != "smoke" else MINIGRID_TRAIN_IDS[:4]
frames = {}
for env_id in TOUR:
    env = make_env(env_id, seed=seed(1), render_mode="rgb_array")
    frames[env_id] = env.render()
    env.close()
    assert frames[env_id].ndim == 3 and frames[env_id].shape[2] == 3

cols = 4
rows = -(-len(frames) // cols)
fig, axes = plt.subplots(rows, cols, figsize=(width(), 2.0 * rows))
for ax, (env_id, frame) in zip(np.ravel(axes), frames.items()):
    ax.imshow(frame)
    ax.set_title(env_id.removeprefix("MiniGrid-").rsplit("-v", 1)[0], fontsize=9)
    ax.axis("off")
for ax in np.ravel(axes)[len(frames) :]:
    ax.axis("off")
show(
    fig,
    f"The paper's MiniGrid tasks, {len(frames)} of them at the {BUDGET} budget: "
    f"the first state of seed {seed(1)}, rendered (no training).",
)

# %% [markdown]
# ### What the agent sees
#
# The agent does not see the map. It sees a 7 x 7 window in front of it, each cell encoded as
# three small integers `(object, colour, state)`. (App. B.1 of the paper speaks of a "5x5 grid";
# the MiniGrid default, and the paper's public code, use 7 x 7, and so do we.) The encoding is
# column first: `view[x, y]`, with the agent at `view[3, 6]`, bottom centre, facing toward
# `y = 0`. The agent itself is not drawn; its cell shows what it carries.
#
# Let us decode one view of DoorKey-5x5 into words.

# %%
env = make_env("MiniGrid-DoorKey-5x5-v0", seed=seed(3))
view, _ = env.reset(seed=seed(3))
assert view.shape == (7, 7, 3) and view.dtype == np.uint8
IDX_TO_STATE = {v: k for k, v in STATE_TO_IDX.items()}


def describe(cell) -> str:
    obj, colour, state = (int(v) for v in cell)
    name = IDX_TO_OBJECT[obj]
    if name in ("unseen", "empty", "wall", "goal", "lava"):
        return name
    return f"{IDX_TO_COLOR[colour]} {name}" + (
        f" ({IDX_TO_STATE[state]})" if name == "door" else ""
    )


print("row y=0 is farthest from the agent; the agent stands at x=3, y=6 (marked A)\n")
for y in range(7):
    print(
        f"y={y} "
        + " ".join(
            ("A" if (x, y) == (3, 6) else describe(view[x, y]))[:11].ljust(11)
            for x in range(7)
        ).rstrip()
    )

# %% [markdown]
# The actions are MiniGrid's `left`, `right` (turn in place), `forward`, `pickup`, `drop`,
# `toggle` (open or close a door, in front) and `done`. The paper lists six (it leaves out `done`,
# which does nothing in these tasks); the action space has seven, except Dynamic-Obstacles, which
# keeps only the first three. Gymnasium reports both.

# %%
n_actions = {
    env_id: int(make_env(env_id).action_space.n) for env_id in MINIGRID_TRAIN_IDS
}
for env_id, n in n_actions.items():
    print(f"{env_id:38} {n} actions")
assert n_actions["MiniGrid-DoorKey-5x5-v0"] == 7
assert n_actions["MiniGrid-Dynamic-Obstacles-16x16-v0"] == 3
ACTIONS = ["left", "right", "forward", "pickup", "drop", "toggle", "done"]

# %% [markdown]
# ## The knowledge: eight if-else programs
#
# App. B.2 gives the knowledge as rules such as *pick up the key: if there is a key in view, move
# to it; if it is in front of the agent, pick it up*. "Move to" compares the object's position with
# the agent's: `right` if the object is to the right ($x > 3$), `left` if to the left, `forward` if
# it is ahead ($y < 6$). When several apply, the program suggests all of them.
#
# A knowledge policy must map a state to a distribution over actions (Sec. 3), so we spread the
# probability evenly over the suggested actions, and a program that sees nothing of interest has
# *no opinion*: it returns the uniform distribution. (The public code returns an all-zero vector
# there, which its later softmax also turns into a uniform one.) The "do not hit" programs say:
# when the object is in front, anything but `forward`; turning never collides in MiniGrid.
#
# Here are the programs written the way the paper states them: one view at a time, plain loops
# and `if`s.

# %%
AGENT, FRONT = (3, 6), (3, 5)
LEFT, RIGHT, FORWARD, PICKUP, TOGGLE = 0, 1, 2, 3, 5


def as_distribution(suggested: set[int], n_actions: int) -> np.ndarray:
    """Uniform over the suggested actions the env has; uniform over all if none
    (no opinion)."""
    suggested = {a for a in suggested if a < n_actions}
    p = np.zeros(n_actions, np.float32)
    if not suggested:
        p[:] = 1.0 / n_actions
    else:
        p[list(suggested)] = 1.0 / len(suggested)
    return p


def nearest_cell(view, is_target):
    """The target cell closest to the agent (Manhattan distance), scanning x then y."""
    best = None
    for x in range(7):
        for y in range(7):
            if (x, y) != AGENT and is_target(view[x, y]):
                d = abs(x - AGENT[0]) + abs(y - AGENT[1])
                if best is None or d < best[0]:
                    best = (d, x, y)
    return None if best is None else best[1:]


def move_to_then(view, is_target, interact, n_actions=7):
    cell = nearest_cell(view, is_target)
    if cell is None:
        return as_distribution(set(), n_actions)  # nothing in view: no opinion
    x, y = cell
    if interact is not None and (x, y) == FRONT:
        return as_distribution({interact}, n_actions)  # in front: interact
    suggested = set()
    if x > AGENT[0]:
        suggested.add(RIGHT)
    if x < AGENT[0]:
        suggested.add(LEFT)
    if y < AGENT[1]:
        suggested.add(FORWARD)
    return as_distribution(suggested, n_actions)


def do_not_hit(view, is_target, n_actions=7):
    if is_target(view[FRONT]):
        return as_distribution(set(range(7)) - {FORWARD}, n_actions)
    return as_distribution(set(), n_actions)


obj = lambda name: lambda c: c[0] == OBJECT_TO_IDX[name]  # noqa: E731
# noqa: E731
door_in_state = lambda *states: (
    lambda c: (
        c[0] == OBJECT_TO_IDX["door"] and c[2] in [STATE_TO_IDX[s] for s in states]
    )
)

READABLE = {
    "pick_up_the_key": lambda v, n: move_to_then(v, obj("key"), PICKUP, n),
    "pick_up_the_ball": lambda v, n: move_to_then(v, obj("ball"), PICKUP, n),
    "open_the_door": lambda v, n: move_to_then(
        v, door_in_state("closed", "locked"), TOGGLE, n
    ),
    "open_the_locked_door": lambda v, n: move_to_then(
        v, door_in_state("locked"), TOGGLE, n
    ),
    "open_the_unlocked_door": lambda v, n: move_to_then(
        v, door_in_state("closed"), TOGGLE, n
    ),
    "go_to_the_goal": lambda v, n: move_to_then(v, obj("goal"), None, n),
    "do_not_hit_walls": lambda v, n: do_not_hit(v, obj("wall"), n),
    "do_not_hit_balls": lambda v, n: do_not_hit(v, obj("ball"), n),
    "do_not_hit_lava": lambda v, n: do_not_hit(v, obj("lava"), n),
}
print(f"{len(READABLE)} programs:")
print(textwrap.fill(", ".join(READABLE), width=88))

# %% [markdown]
# Two choices, both also made by `kgrl_min` and worth knowing:
#
# * **Open the door** targets doors that are closed or locked. The public code also "opens" a
#   door that is already open, which toggles it shut again; a rule called *open the door* should
#   not do that.
# * **do_not_hit_lava** is a ninth program: App. B.2 lists eight, but App. C uses a lava rule for
#   LavaCrossing, and the public code gives that task one.
#
# The library runs the same rules on a whole batch `(B, 7, 7, 3)` at once with NumPy masks, no
# Python loop per state. Agreement is checked on real views: we collect a few thousand with
# random actions in every task, then compare every program on every view.


# %%
def random_views(env_id, n, env_seed):
    env = make_env(env_id, seed=env_seed)
    rng = np.random.default_rng(env_seed)
    obs, _ = env.reset(seed=env_seed)
    out = []
    for _ in range(n):
        out.append(obs)
        obs, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            obs, _ = env.reset()
    env.close()
    return np.stack(out)


n_views = 100 if BUDGET == "smoke" else 1000
views = np.concatenate(
    [random_views(e, n_views, seed(i)) for i, e in enumerate(MINIGRID_TRAIN_IDS)]
)
print("views collected:", views.shape)

checked = 0
for name, readable in READABLE.items():
    for n in (7, 3):  # the full action set, and Dynamic-Obstacles' three actions
        batched = PROGRAMS[name].with_actions(n)(views)
        by_hand = np.stack([readable(v, n) for v in views])
        np.testing.assert_allclose(batched, by_hand, atol=1e-7, err_msg=name)
        checked += len(views)
print(f"readable == kgrl_min on {checked} (program, view) pairs")

# %% [markdown]
# Does the knowledge have opinions often? The share of views in which each program is *not*
# uniform tells us how often it speaks up.

# %%
uniform7 = np.full(7, 1 / 7, np.float32)
speaks = {
    name: float((~np.isclose(PROGRAMS[name](views), uniform7).all(axis=1)).mean())
    for name in PROGRAMS
}
fig, ax = plt.subplots(figsize=(width(), 3))
ax.barh(list(speaks), list(speaks.values()), color="tab:blue")
ax.set_xlabel(f"share of {len(views)} random-play views with an opinion")
ax.set_xlim(0, 1)
ax.invert_yaxis()
show(
    fig,
    f"How often each program has an opinion (is not uniform), on {len(views)} "
    f"views from random play in the eight tasks ({BUDGET} budget).",
)
# No rule has an opinion always (the most talkative, do_not_hit_walls, speaks in under
# half the views at every seed checked).
assert all(s < 1 for s in speaks.values()), speaks
# Every rule speaks sometimes: the rarest ones (lava, balls) speak in a few views per
# thousand, so this needs the tutorial's 8,000 views to be a safe bet (with the smoke
# budget's 800, a seed may see none).
claims.check(
    "every program has an opinion in some of the views",
    lambda: all(s > 0 for s in speaks.values()),
    have=len(views),
    need=8000,
    unit="views",
    detail=f"rarest {min(speaks, key=speaks.get)}: {min(speaks.values()):.4f}",
)

# %% [markdown]
# And here is what DoorKey's knowledge set says about the view we decoded above.
# `kgrl_min.knowledge.knowledge_for(env_id)` returns the set the paper (and its code) gives each
# task, as a `KnowledgeSet`: ordered by name, each output validated (rows on the simplex).

# %%
kset = knowledge_for("MiniGrid-DoorKey-5x5-v0")
assert isinstance(kset, KnowledgeSet)
print(kset)
dists = kset(view[None], 7)  # (K, B, A)
assert dists.shape == (len(kset), 1, 7)
np.testing.assert_allclose(dists.sum(-1), 1.0, atol=1e-6)
fig, axes = plt.subplots(1, len(kset), figsize=(width(), 2.8), sharey=True)
for ax, name, d in zip(axes, kset.names, dists[:, 0]):
    ax.bar(ACTIONS, d, color="tab:green")
    ax.set_title(name, fontsize=9)
    ax.tick_params(axis="x", rotation=60)
axes[0].set_ylabel("probability")
show(
    fig,
    "What DoorKey's three programs suggest in the view decoded above "
    "(one state, no training; the same at every budget).",
)

# %% [markdown]
# ## How far does the knowledge get on its own?
#
# The paper's **BC** baseline "follows only the policies in $\mathcal{G}$". With several policies
# the question is *how* to follow them; `kgrl_min`'s BC actor samples from their uniform mixture,
# $\pi_{BC}(\cdot \mid s) = \frac{1}{n} \sum_j \pi_{g_j}(\cdot \mid s)$: every rule equally trusted,
# everywhere. Let us build that by hand and check it against the library's actor.

# %%
from kgrl_min.actors import make_actor
from kgrl_min.evaluation import evaluate_actor
from kgrl_min.ppo import knowledge_tensor

bc = make_actor("bc", 7, kset.names)
batch = views[:64]
# (B, K, A): the one place NumPy knowledge meets torch
know = knowledge_tensor(kset, batch, 7)
by_hand = kset(batch, 7).mean(axis=0)
probs, _, _ = bc(torch.from_numpy(batch), know)
np.testing.assert_allclose(probs.numpy(), by_hand, atol=1e-6)
print("BC by hand == kgrl_min BC actor on", len(batch), "views")


class UniformRandom(torch.nn.Module):
    """A policy that knows nothing: the floor to compare against."""

    uses_knowledge = False

    def __init__(self, n_actions):
        super().__init__()
        self.n_actions = n_actions

    def forward(self, obs, knowledge=None):
        return torch.full((len(obs), self.n_actions), 1.0 / self.n_actions), None, {}


# %% [markdown]
# `kgrl_min.evaluation.evaluate_actor` plays a fixed number of episodes per vector-env copy
# (so short episodes are not over-counted) and returns per-episode returns and successes (the
# episode ended at the goal with a positive reward).

# %%
EVAL_TASKS = {
    "smoke": ["MiniGrid-Empty-Random-5x5-v0", "MiniGrid-DoorKey-5x5-v0"],
    "tutorial": list(MINIGRID_TRAIN_IDS),
    "paper": list(MINIGRID_TRAIN_IDS),
}[BUDGET]
EPISODES = {"smoke": 16, "tutorial": 64, "paper": 200}[BUDGET]

results = {}
for env_id in EVAL_TASKS:
    n = n_actions[env_id]
    ks = knowledge_for(env_id, n_actions=n)
    row = {}
    for label, actor in (
        ("knowledge only (BC)", make_actor("bc", n, ks.names)),
        ("uniform random", UniformRandom(n)),
    ):
        returns, success = evaluate_actor(actor, ks, env_id, EPISODES, seed=seed(0))
        row[label] = (
            returns.mean(),
            returns.std() / np.sqrt(len(returns)),
            success.mean(),
        )
    results[env_id] = row
    print(env_id)
    for k, (m, s, p) in row.items():
        print(f"    {k:20} return {m:.3f} ± {s:.3f}, success {p:.2f}")

# %%
labels = [e.removeprefix("MiniGrid-").rsplit("-v", 1)[0] for e in results]
x = np.arange(len(results))
fig, ax = plt.subplots(figsize=(width(), 3.5))
for i, who in enumerate(("knowledge only (BC)", "uniform random")):
    m = [results[e][who][0] for e in results]
    s = [results[e][who][1] for e in results]
    ax.bar(x + (i - 0.5) * 0.38, m, 0.38, yerr=s, capsize=3, label=who)
ax.set_xticks(x, labels, rotation=30, ha="right")
ax.set_ylabel(f"mean return over {EPISODES} episodes (± s.e.)")
ax.axhline(0, color="k", lw=0.5)
ax.legend()
show(
    fig,
    f"Mean return of the knowledge alone (BC) and of uniform random actions, "
    f"{EPISODES} episodes per task ({BUDGET} budget), with standard errors.",
)

# The claims of this section, checked on the numbers just measured. The knowledge helps:
# on these tasks BC is ahead of random play by 0.27 or more in mean return at every seed
# checked (KGRL_SEED_OFFSET 0-5), with 16 episodes as with 64.
for env_id, row in results.items():
    if env_id.startswith(("MiniGrid-Empty", "MiniGrid-Unlock", "MiniGrid-DoorKey")):
        assert row["knowledge only (BC)"][0] > row["uniform random"][0], env_id
# ... but following it does not solve DoorKey-5x5 well: BC's mean return there is about
# 0.5, and its standard error over 16 episodes (about 0.1) leaves too much room for one
# evaluation to land near 0.8, so the claim needs the tutorial's 64 episodes.
dk = results["MiniGrid-DoorKey-5x5-v0"]["knowledge only (BC)"]
claims.check(
    "following the knowledge (BC) does not solve DoorKey-5x5: mean return below 0.8",
    lambda: dk[0] < 0.8,
    have=EPISODES,
    need=64,
    unit="episodes",
    detail=f"mean return {dk[0]:.3f} ± {dk[1]:.3f} (s.e.)",
)

# %% [markdown]
# What the numbers say, in words generated from the table just measured (so they always match
# it):

# %%
from IPython.display import Markdown, display

BC, RND = "knowledge only (BC)", "uniform random"


def short(env_id):
    return env_id.removeprefix("MiniGrid-").rsplit("-v", 1)[0]


better = [short(e) for e, r in results.items() if r[BC][0] > r[RND][0]]
hard = [
    f"{short(e)} (success {r[BC][2]:.2f})" for e, r in results.items() if r[BC][2] < 0.5
]
easy = max(results, key=lambda e: results[e][BC][0])
display(
    Markdown(
        f"Following the knowledge beats acting at random in {len(better)} of the "
        f"{len(results)} tasks evaluated ({', '.join(better)}). It scores best on "
        f"{short(easy)}, mean return {results[easy][BC][0]:.2f} with success "
        f"{results[easy][BC][2]:.2f}. On DoorKey-5x5 the mixture of three rules "
        f"reaches a mean return of {dk[0]:.2f} ± {dk[1]:.2f} (s.e.) in "
        f"{EPISODES} episodes: the rules pull in different directions "
        "when the key, the door and the goal are all in view, and none of them knows "
        "what to do when nothing is in view. "
        + (
            f"It succeeds in fewer than half of the episodes on {', '.join(hard)}. "
            if hard
            else ""
        )
        + "The paper reports the same picture: BC is well below the learning methods "
        "everywhere. Our BC is one way of following several rules; the paper does not "
        "say how its BC combines them."
    )
)
display(Markdown(claims.markdown()))

# %% [markdown]
# That is the opening for KIAN: the rules are useful *in some states*. An agent that learns *when*
# to trust which rule, and learns its own policy where none helps, should beat both the rules and
# learning from scratch.
#
# ## Summary
#
# * A KGMDP is an MDP plus a set $\mathcal{G}$ of knowledge policies; it has the same optimum,
#   and the knowledge need not be good.
# * MiniGrid views are 7 x 7 x 3 integer codes, column first, agent at `(3, 6)` facing up.
# * The paper's programs are short if-else rules; our readable versions equal the batched
#   `kgrl_min.knowledge.minigrid` programs on every view we collected.
# * Following the knowledge alone beats random play but does not solve the harder tasks.
#
# ## Exercises
#
# 1. Write `go_to_the_key` (move to a key, never pick it up) with `move_to_then`, and check where
#    it disagrees with `pick_up_the_key`.
# 2. Replace BC's uniform mixture by a *product* of the rules (multiply the distributions and
#    renormalise). Does the knowledge alone then do better on DoorKey-5x5?
# 3. `nearest_cell` breaks ties by scanning x first. Break them toward the cell straight ahead
#    instead, and measure whether BC's return changes.

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
