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
# # 5. Training KIAN on MiniGrid
#
# **Overview.** Everything is in place: PPO (Chapter 2), the attention (Chapter 3) and the fusion
# (Chapter 4). This chapter runs the paper's sample-efficiency experiment (Sec. 5.1, Fig. 3) at the
# chapter's budget: KIAN against plain PPO ("RL"), PPO with a behaviour-cloning term ("RL+BC"),
# KoGuN, A2T, and the knowledge alone (BC), all with the same knowledge set, over several seeds,
# with 95% confidence bands. Then we open up one trained KIAN and plot what it attends to, step by
# step, along an episode.
#
# Libraries: `kgrl_min.ppo.train` runs every method (Gymnasium's `SyncVectorEnv` underneath);
# Python's `concurrent.futures` runs independent seeds on separate cores; SciPy gives the
# t-quantiles for the confidence bands; Matplotlib draws.

# %%
# Importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics).
import kgrl_min  # (scripts/install.sh installs kgrl_min)

import os
import time
from pathlib import Path

# every seed below goes through seed(): base + KGRL_SEED_OFFSET (default 0)
from kgrl_min.budget import current_budget, seed

T0 = time.perf_counter()
BUDGET = current_budget()

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

import matplotlib.pyplot as plt
import numpy as np
import torch
from tqdm import tqdm

from kgrl_min.actors import make_actor
from kgrl_min.envs import make_env
from kgrl_min.evaluation import evaluate_actor
from kgrl_min.knowledge import knowledge_for
from kgrl_min.claims import Claims, finite_mean
from kgrl_min.plotting import book_style, show, width
from kgrl_min.ppo import PPOConfig, frames_to_threshold, knowledge_tensor, train

book_style()
claims = Claims()

torch.set_num_threads(1)
print("budget:", BUDGET)

# %% [markdown]
# ## Key equations
#
# > **KIAN with PPO, discrete actions.** For a state $\mathbf s_t$ with query
# > $\Phi(\mathbf s_t)$ and keys $\mathbf k_{in},\mathbf k_{g_1},\dots,\mathbf k_{g_n}$:
# >
# > $$w_{t,e}=\frac{\Phi(\mathbf s_t)\cdot\mathbf k_e}{\lVert\Phi(\mathbf s_t)\rVert\,\lVert\mathbf k_e\rVert}\ \text{(6)},\qquad \hat{\mathbf w}_t=\operatorname{softmax}(\mathbf w_t)\ \text{(2)},\qquad \beta_{t,g_j}=\lVert\Phi(\mathbf s_t)\rVert\,\lVert\mathbf k_{g_j}\rVert\ \text{(7)},$$
# >
# > $$\pi(\cdot\mid\mathbf s_t)=\hat w_{t,in}\,\pi_{in}(\cdot\mid\mathbf s_t)+\sum_{j=1}^n\hat w_{t,g_j}\operatorname{softmax}\big(\beta_{t,g_j}\pi_{g_j}(\cdot\mid\mathbf s_t)\big)\ \text{(5)},$$
# >
# > and PPO's clipped objective (Chapter 2) with $r_t=\pi(a_t\mid\mathbf s_t)/\pi_{old}(a_t\mid\mathbf s_t)$
# > and the entropy bonus taken on the *fused* $\pi$ of (5).
#
# **Pseudocode** (the paper's Algorithm 1 with PPO as its learner; `kgrl_min.ppo.train`):
#
# ```text
# init encoder, inner actor, critic, query and one key per policy (by name)
# repeat until the frame budget is spent:
#     for 128 steps in 16 envs:                    # rollout
#         knowledge set -> pi_g(.|s) for every rule  (numpy, whole batch)
#         query, keys -> w_hat (2, 6), beta (7);  pi from (5)
#         a ~ pi; keep s, a, log pi(a|s), V(s), r, done
#     advantages and returns by GAE(0.99, 0.95)
#     4 epochs x minibatches of 256:                # update
#         L = -min(r A, clip(r, 0.8, 1.2) A) + 0.5 (V - R)^2 - 0.01 H(pi)
#         Adam step on every parameter: encoder, actor, critic, query, keys
# ```
#
# The same algorithm with SAC for continuous actions is in Chapter 7; both are on the
# [notation page](../notation.md#algorithm-1).
#
# ## The methods
#
# All six get the same knowledge set $\mathcal{G}^{init}$ of the task (Chapter 1) and, apart from
# how they use it, the same networks and PPO settings (App. B.3-B.4):
#
# | method | `kgrl_min` name | how it uses $\mathcal{G}$ |
# |---|---|---|
# | RL | `ppo` | not at all |
# | RL+BC | `ppo_bc` | PPO loss $+\,0.001 \cdot \mathrm{KL}(\pi_{\mathcal{G}} \,\Vert\, \pi)$ toward the rules' uniform mixture $\pi_{\mathcal{G}}$ |
# | KoGuN | `kogun` | the actor reads the rules' outputs next to the state |
# | A2T | `a2t` | an attention network outputs $1 + n$ weights by position; mixture (3) |
# | KIAN | `kian` | keys and query (1)-(2), cosine weights (6), modified fusion (5), (7) |
# | BC | `bc` | follows the rules' uniform mixture; learns nothing |
#
# The paper gives RL+BC's coefficient nowhere; 0.001 is its public code's. KoGuN's fuzzy rules and
# A2T's mixing are replaced, as in the paper, by the same if-else programs and by a mixture of
# distributions (the public code mixes A2T's policies in logit space).
#
# ## The budget
#
# The paper trains DoorKey-5x5 for 75K frames and every method for 10 seeds. This chapter's
# live runs are small (the `tutorial` budget keeps DoorKey-5x5 and cuts frames and seeds so that
# the chapter runs in minutes; `paper` restores both for three of the paper's tasks); the
# paper-scale runs come from the sweep runner's stored `fig3` experiment in `results/`, drawn
# beside the live runs when they are there.

# %%
PLAN = {
    "smoke": dict(tasks={"MiniGrid-DoorKey-5x5-v0": 2048}, seeds=[0], bc_episodes=16),
    "tutorial": dict(
        tasks={"MiniGrid-DoorKey-5x5-v0": 40_960}, seeds=[0, 1, 2], bc_episodes=64
    ),
    "paper": dict(
        tasks={
            "MiniGrid-Empty-Random-5x5-v0": 75_000,
            "MiniGrid-DoorKey-5x5-v0": 75_000,
            "MiniGrid-Unlock-v0": 300_000,
        },
        seeds=list(range(10)),
        bc_episodes=200,
    ),
}[BUDGET]
PLAN["seeds"] = [seed(s) for s in PLAN["seeds"]]  # + KGRL_SEED_OFFSET
METHODS = ["ppo", "ppo_bc", "kogun", "a2t", "kian"]
WORKERS = max(1, min(os.cpu_count() or 1, 2))
print("tasks and frames:", PLAN["tasks"])
print(f"seeds {PLAN['seeds']}, BC episodes {PLAN['bc_episodes']}, {WORKERS} worker(s)")


def run(env_id, method, frames, run_seed):
    """One training run: the per-update history (metrics.csv's rows) and the weights."""
    torch.set_num_threads(1)
    actor, history, _ = train(env_id, method, frames, seed=run_seed, progress=False)
    return history, actor.state_dict()


jobs = [
    (e, m, f, s)
    for e, f in PLAN["tasks"].items()
    for m in METHODS
    for s in PLAN["seeds"]
]
t = time.perf_counter()
histories, weights = {}, {}
with ProcessPoolExecutor(WORKERS, mp_context=mp.get_context("fork")) as pool:
    futures = {job: pool.submit(run, *job) for job in jobs}
    for job in tqdm(jobs, desc="training runs", ncols=80):
        key = job[:2] + (job[3],)
        histories[key], weights[key] = futures[job].result()
total = sum(h[-1]["frames"] for h in histories.values())
print(f"{len(jobs)} runs, {total:,} frames in {time.perf_counter() - t:.0f} s")

# %% [markdown]
# BC learns nothing, so instead of training it we evaluate the knowledge's mixture directly, with
# `kgrl_min.evaluation.evaluate_actor`, and draw its mean return as a flat line.

# %%
bc_result = {}
for env_id in PLAN["tasks"]:
    n = int(make_env(env_id).action_space.n)
    kset = knowledge_for(env_id, n_actions=n)
    returns, _ = evaluate_actor(
        make_actor("bc", n, kset.names),
        kset,
        env_id,
        PLAN["bc_episodes"],
        seed=seed(0),
    )
    bc_result[env_id] = (returns.mean(), returns.std() / np.sqrt(len(returns)))
    print(
        f"BC on {env_id}: mean return {bc_result[env_id][0]:.3f} "
        f"± {bc_result[env_id][1]:.3f} (s.e.)"
    )

# %% [markdown]
# ## Sample efficiency: the learning curves
#
# Each curve is the running mean return (the episodes finished during each 2048-frame update),
# averaged over seeds; the band is a 95% confidence interval of that mean, $\bar x \pm
# t_{0.975,\,m-1}\, s / \sqrt{m}$ over $m$ seeds (with one seed there is no band). An update
# before 16 episodes have finished has no running mean yet and counts as 0, as in REPORT.md's
# curves: the colours, bands and rule are the lab's (`kgrl_min.lab.stats.mean_curve`).
# Where `results/` holds the sweep runner's `fig3` runs of the same task, they are drawn in a
# second panel with the same colours: those are the paper-scale curves (the paper's frames, more
# seeds); the live runs show this build's code at work, at this budget and on these seeds.

# %%
from kgrl_min.lab import paper, paper_claims
from kgrl_min.lab.runs import load_runs
from kgrl_min.lab.stats import curve_source, mean_curve
from kgrl_min.lab.stats import auc as run_auc
from kgrl_min.plotting import COLORS, band

# the paper's row names (kgrl_min.lab.paper.PAPER_NAME), and BC's own
LABELS = {m: paper.PAPER_NAME.get(m, m.upper()) for m in (*METHODS, "bc")}
RESULTS = Path(kgrl_min.__file__).resolve().parents[1] / "results"


def as_run(history):
    """A live run's history in the shape of a stored run (kgrl_min.lab.runs.load_run),
    so that the lab's statistics read both the same way."""
    cols = ("frames", "episodes", "return_mean")
    return {"metrics": {c: np.array([r[c] for r in history], float) for c in cols}}


def live_runs(env_id, method):
    return [as_run(histories[(env_id, method, s)]) for s in PLAN["seeds"]]


def curves(env_id, method):
    hs = [histories[(env_id, method, s)] for s in PLAN["seeds"]]
    frames = np.array([r["frames"] for r in hs[0]])
    ret = np.array([[r["return_mean"] for r in h] for h in hs])  # (seeds, updates)
    return frames, ret


def draw(ax, runs, method, label):
    """Mean over seeds with its 95% t-band (kgrl_min.lab.stats.mean_curve), in
    REPORT.md's colour for ``method``; a marker on runs of a few updates."""
    x, mean, lo, hi = mean_curve(runs)
    band(ax, x, mean, lo, hi, COLORS.get(method), label, alpha=0.15,
         marker="o" if len(x) < 5 else None)


def task_name(env_id):  # results/ names tasks as the paper does: "DoorKey-5x5"
    return env_id.removeprefix("MiniGrid-").removesuffix("-v0")


# stored runs are data: their seeds are the stored ones, whatever KGRL_SEED_OFFSET says
stored = {
    env_id: [
        r
        for r in load_runs(RESULTS, "fig3", task=task_name(env_id))
        if "return_mean" in r["metrics"]
    ]
    for env_id in PLAN["tasks"]
}
for env_id in PLAN["tasks"]:
    short = env_id.removeprefix("MiniGrid-").removesuffix("-v0")
    panels = 2 if stored[env_id] else 1
    fig, axes = plt.subplots(panels, 1, figsize=(width(), 3.6 * panels), squeeze=False)
    ax = axes[0, 0]
    for m in METHODS:
        draw(ax, live_runs(env_id, m), m, LABELS[m])
    ax.axhline(bc_result[env_id][0], color="k", ls="--", lw=1, label="BC (rules only)")
    ax.set_title(
        f"{short}: this build's runs, {len(PLAN['seeds'])} seed(s), {BUDGET} budget"
    )
    caption = (
        f"{short}, running mean return, mean over {len(PLAN['seeds'])} seed(s) "
        f"with a 95% band; this build's live runs at the {BUDGET} budget "
        f"({PLAN['tasks'][env_id]:,} frames)."
    )
    if stored[env_id]:
        ax2 = axes[1, 0]
        for m in sorted({r["method"] for r in stored[env_id]}):
            group = [r for r in stored[env_id] if r["method"] == m]
            draw(ax2, group, m, f"{LABELS.get(m, m)} ({len(group)})")
        ax2.set_title(f"{short}: stored fig3 runs from results/")
        caption += (
            " Bottom: the stored paper-scale runs, source: results/ ("
            + curve_source(stored[env_id])
            + ")."
        )
    else:
        caption += " No stored fig3 runs of this task in results/ yet: live runs only."
    for a in axes[:, 0]:
        a.set_xlabel("frames")
        a.set_ylabel("running mean return")
        a.set_ylim(-0.02, 1.0)
        a.legend(loc="lower right", ncol=2)
    show(fig, caption)

# %% [markdown]
# The same runs as numbers. The **area under the learning curve** (AUC) is the mean running
# return over all updates of a run, an update before 16 finished episodes counting as 0
# (`kgrl_min.lab.stats`' rule): it rewards learning *early*, which is what sample efficiency
# means, and it is what the paper-scale verdicts below are computed from. Beside it, the mean
# return over the last quarter of training, and the first frame count at which a seed's
# running mean reached 0.9 (`kgrl_min.ppo.frames_to_threshold`; "-" where it never did). Each
# is a mean over seeds, with the seeds' spread.

# %%
def mean_sd(values) -> tuple[float, float]:
    """NaN-safe mean and spread (NaN: no finite value)."""
    v = np.asarray(values, float)
    return finite_mean(v), float(np.nanstd(v)) if np.isfinite(v).any() else np.nan


print(f"{'task':20} {'method':8} {'AUC':>14} {'last quarter':>14}  frames to 0.9")
table = {}
for env_id in PLAN["tasks"]:
    for m in METHODS:
        f, r = curves(env_id, m)
        q = max(1, r.shape[1] // 4)
        hs = [histories[(env_id, m, s)] for s in PLAN["seeds"]]
        reach = [frames_to_threshold(h, 0.9) for h in hs]
        table[(env_id, m)] = dict(
            # the lab's AUC: 0 before MIN_EPISODES had finished (kgrl_min.lab.stats)
            auc=mean_sd([run_auc(as_run(h)) for h in hs]),
            last=mean_sd([finite_mean(row[-q:]) for row in r]),
            reach=reach,
        )
        cell = table[(env_id, m)]
        print(
            f"{env_id.removeprefix('MiniGrid-')[:20]:20} {m:8} "
            f"{cell['auc'][0]:6.3f} ± {cell['auc'][1]:.3f} {cell['last'][0]:6.3f} ± "
            f"{cell['last'][1]:.3f}  "
            + " ".join("-" if x is None else f"{x // 1000}K" for x in reach)
        )

for h in histories.values():
    assert all(np.isfinite(r["fps"]) for r in h) and h[-1]["frames"] >= 2048
kian_rows = [histories[(e, "kian", s)] for e in PLAN["tasks"] for s in PLAN["seeds"]]
for h in kian_rows:
    w_cols = [k for k in h[-1] if k.startswith("w_")]
    assert len(w_cols) == 1 + len(knowledge_for(next(iter(PLAN["tasks"])))), w_cols

dk = "MiniGrid-DoorKey-5x5-v0"
kian_auc, ppo_auc = table[(dk, "kian")]["auc"][0], table[(dk, "ppo")]["auc"][0]
# The paper's sample-efficiency claim at this chapter's size, a claim about seeds:
# KIAN's mean AUC over 3+ seeds of 40K frames or more above plain PPO's. PPO leaves its
# flat start after roughly 30K frames, so fewer frames say nothing. Checked at the
# tutorial budget on seeds 0-7 (KGRL_SEED_OFFSET 0-5): KIAN's AUC is above PPO's in each
# of the 8 seeds, and the 3-seed means are 0.21 or more apart at every offset. (The
# last-quarter return is no such measure: at the paper's 75K frames PPO's is the
# higher.)
claims.check(
    "KIAN ahead of plain PPO on DoorKey-5x5 (area under the curve, mean over seeds)",
    lambda: kian_auc > ppo_auc,
    have=min(h[-1]["frames"] for h in histories.values())
    if len(PLAN["seeds"]) >= 3
    else 0,
    need=40_960,
    unit="frames per run (with 3+ seeds)",
    detail=f"KIAN {kian_auc:.3f} vs PPO {ppo_auc:.3f}",
)

# %% [markdown]
# How to read this: which of the paper's rankings this build's runs reproduce, generated from the
# table above. The paper's Fig. 3 ranks KIAN first in sample efficiency on every MiniGrid task;
# the ranking below is by the area under the curve at this chapter's budget, over this build's
# seeds (a ranking of a few seeds is shown, not asserted: only the claim above is).

# %%
from IPython.display import Markdown, display

lines = []
for env_id in PLAN["tasks"]:
    short = env_id.removeprefix("MiniGrid-").removesuffix("-v0")
    score = {m: np.nan_to_num(table[(env_id, m)]["auc"][0], nan=-1) for m in METHODS}
    order = sorted(METHODS, key=lambda m: -score[m])
    ranked = " > ".join(f"{LABELS[m]} ({score[m]:.2f})" for m in order)
    beats_rl = [LABELS[m] for m in METHODS if m != "ppo" and score[m] > score["ppo"]]
    first = order[0] == "kian"
    # the methods that use the rules at full strength, where they lead KIAN
    sharp = [LABELS[m] for m in ("a2t", "kogun") if score[m] > score["kian"]]
    if len(set(score.values())) == 1:  # e.g. no running mean yet anywhere
        lines.append(
            f"* **{short}** ({PLAN['tasks'][env_id]:,} frames, {BUDGET} budget): every "
            f"method has the same area under the curve ({score['kian']:.2f}): no "
            "ranking at this size."
        )
        continue
    lines.append(
        f"* **{short}** ({PLAN['tasks'][env_id]:,} frames, {len(PLAN['seeds'])} "
        f"seed(s), {BUDGET} budget): {ranked}. "
        + (
            f"Ahead of plain RL: {', '.join(beats_rl)}. "
            if beats_rl
            else "No method is ahead of plain RL. "
        )
        + (
            "KIAN is first, as in the paper."
            if first
            else "The paper's ranking (KIAN first) is **not** reproduced in these "
            f"runs: {LABELS[order[0]]} leads."
        )
        + (
            f" {' and '.join(sharp)} use{'s' if len(sharp) == 1 else ''} the rules "
            "at full strength from the first update (A2T's plain mixture (3), "
            "KoGuN's input); KIAN's modified fusion starts with small $\\beta$ "
            "(Chapter 4), so its rules enter nearly flat and it has to learn to "
            "sharpen them."
            if sharp
            else ""
        )
    )
display(Markdown("\n".join(lines)))

# %% [markdown]
# The paper-scale comparison, with ten seeds and rliable's intervals, is on the
# [Results](09_results.md) page.
#
# ## What KIAN attends to along an episode
#
# The weights are state-dependent, so the interesting question is *when* KIAN trusts which policy.
# We load the KIAN trained above on DoorKey-5x5 with the first seed, play a few episodes with it,
# and record the weights $\hat w$ of every policy at every step, along with the task's hidden
# progress: has the agent picked up the key, has it opened the door? Then we do the same with
# the KIAN of every other seed: how one trained agent spreads its attention is one run's
# outcome, so it is shown, and only the comparison across seeds is discussed.

# %%
env_id = "MiniGrid-DoorKey-5x5-v0"
kset = knowledge_for(env_id)
names = ["inner", *kset.names]
PHASE_NAMES = ["before the key", "key, door shut", "door open"]


def trained_kian(run_seed):
    actor = make_actor("kian", 7, kset.names)
    actor.load_state_dict(weights[(env_id, "kian", run_seed)])
    return actor.eval()


def play(actor, ep_seed):
    env = make_env(env_id)
    obs, _ = env.reset(seed=ep_seed)
    g = torch.Generator().manual_seed(ep_seed)
    rows, done, total = [], False, 0.0
    while not done:
        u = env.unwrapped
        door = next(o for o in u.grid.grid if o is not None and o.type == "door")
        has_key = u.carrying is not None and u.carrying.type == "key"
        with torch.no_grad():
            probs, _, ex = actor(
                torch.from_numpy(obs[None]), knowledge_tensor(kset, obs[None], 7)
            )
        a = int(torch.multinomial(probs[0], 1, generator=g))
        rows.append((ex["w_hat"][0].numpy(), has_key, door.is_open, a))
        obs, reward, term, trunc, _ = env.step(a)
        total += reward
        done = term or trunc
    env.close()
    return rows, total, term and reward > 0


def by_phase(played):
    """Mean weight of every policy per phase of the task, over every step played, and
    the number of steps in each phase."""
    W_all = np.stack([r[0] for p in played for r in p[0]])
    phase = np.array([2 if r[2] else (1 if r[1] else 0) for p in played for r in p[0]])
    counts = [int((phase == p).sum()) for p in range(3)]
    means = {
        p: dict(zip(names, W_all[phase == p].mean(0))) for p in range(3) if counts[p]
    }
    return means, counts


# episodes per trained KIAN (the first seed's are drawn, every seed's are averaged)
N_EPISODES = {"smoke": 5, "tutorial": 10, "paper": 20}[BUDGET]
EPISODE_SEEDS = [seed(1000 + i) for i in range(N_EPISODES)]
s0 = PLAN["seeds"][0]
kian = trained_kian(s0)
hist = histories[(env_id, "kian", s0)]
print(
    f"KIAN, seed {s0}: trained {hist[-1]['frames']} frames, "
    f"last running mean return {hist[-1]['return_mean']:.3f}"
)
played = [play(kian, e) for e in EPISODE_SEEDS]
print(
    f"{N_EPISODES} episodes: mean return {np.mean([p[1] for p in played]):.3f}, "
    f"reached the goal in {sum(p[2] for p in played)}"
)
# the episode to draw: the first that reaches the goal (else the first)
episode, ep_return, success = next((p for p in played if p[2]), played[0])
W = np.stack([r[0] for r in episode])  # (steps, 1 + K)
print(
    f"drawn: an episode of {len(episode)} steps, return {ep_return:.3f}, "
    f"reached the goal: {success}"
)
assert W.shape == (len(episode), 1 + len(kset)) and np.allclose(W.sum(1), 1, atol=1e-5)

# %%
steps = np.arange(len(episode))
fig, ax = plt.subplots(figsize=(width(), 3.8))
ax.stackplot(
    steps,
    W.T,
    labels=names,
    colors=["lightgray", "tab:green", "tab:blue", "tab:orange"][: len(names)],
    alpha=0.85,
)
key_at = next((i for i, r in enumerate(episode) if r[1]), None)
door_at = next((i for i, r in enumerate(episode) if r[2]), None)
for at, what in ((key_at, "key picked up"), (door_at, "door open")):
    if at is not None:
        ax.axvline(at, color="k", lw=1.2, ls="--")
        ax.text(at + 0.3, 1.01, what, fontsize=9, va="bottom")
ax.set_xlim(0, max(1, len(episode) - 1))
ax.set_ylim(0, 1)
ax.set_xlabel("step of the episode")
ax.set_ylabel("attention weight $\\hat w$")
ax.legend(loc="lower left", ncol=2, framealpha=0.9)
show(
    fig,
    f"KIAN on DoorKey-5x5 (seed {s0}, "
    f"{hist[-1]['frames']:,} frames, {BUDGET} budget): the attention weight of every "
    "policy at every step of one played episode; dashed lines: the key picked up, "
    "the door open.",
)

# the same, averaged over every step of the episodes played, by phase of the task, for
# the KIAN of every seed (the same episode seeds for each)
MIN_STEPS = 30  # played steps per phase before a phase mean is read
phases = {s0: by_phase(played)}
for s in PLAN["seeds"][1:]:
    phases[s] = by_phase([play(trained_kian(s), e) for e in EPISODE_SEEDS])
for s, (means, counts) in phases.items():
    print(f"KIAN seed {s}:")
    for p, label in enumerate(PHASE_NAMES):
        if counts[p]:
            print(
                f"    {label:15} ({counts[p]:4} steps): mean weights\n        "
                + ", ".join(f"{n} {w:.2f}" for n, w in means[p].items())
            )


# %%
def phase_text():
    readable = {s: m for s, (m, c) in phases.items() if min(c) >= MIN_STEPS}
    if not readable:
        return (
            f"In this build's {N_EPISODES} episodes per seed, no trained KIAN played "
            f"{MIN_STEPS} or more steps in every phase of the task, so the weights "
            "cannot be compared across phases yet."
        )
    goal_up = [s for s, m in readable.items()
               if m[2]["go_to_the_goal"] > max(m[0]["go_to_the_goal"],
                                               m[1]["go_to_the_goal"])]
    door_down = [s for s, m in readable.items()
                 if m[2]["open_the_door"] < m[1]["open_the_door"]]
    parts = [
        f"seed {s}: `go_to_the_goal` {m[1]['go_to_the_goal']:.2f} with the door "
        f"shut, {m[2]['go_to_the_goal']:.2f} once it was open; `open_the_door` "
        f"{m[1]['open_the_door']:.2f} to {m[2]['open_the_door']:.2f}"
        for s, m in readable.items()
    ]
    n = len(readable)
    return (
        f"Over {N_EPISODES} episodes per seed, by phase of the task ({n} of "
        f"{len(phases)} trained KIANs played {MIN_STEPS}+ steps in every phase): "
        + "; ".join(parts)
        + f". Once the door was open the goal rule gained weight in {len(goal_up)} of "
        f"{n} and the door rule lost weight in {len(door_down)} of {n}. "
        + (
            "The trained query switches between rules as the episode unfolds in every "
            "seed, "
            if len(goal_up) == len(door_down) == n
            else "Whether the trained query switches rules with the phase depends on "
            "the run, "
        )
        + "less crisply than in the supervised toy of Chapter 3: from PPO alone, the "
        "attention gets little signal about *which* of two rules that point the same "
        "way deserves the credit."
    )


display(Markdown(phase_text()))
display(Markdown(claims.markdown()))

# %% [markdown]
# ## Summary
#
# * `kgrl_min.ppo.train` runs the paper's six methods with one knowledge set and one PPO; the
#   learning curves above are this build's runs, with 95% bands over seeds, beside the stored
#   paper-scale runs where `results/` has them.
# * The attention weights are a readable trace of the agent's strategy: per state, which rule it
#   follows and how much it relies on its own policy.
# * Where our KIAN falls short of the paper's, Chapter 10 tests why: each difference between
#   the paper's text and its reference code becomes an option, trained beside the default.
#
# Which of the paper's rankings our runs reproduce, and which they do not (generated from this
# build's runs and from the stored `fig3` runs):

# %% tags=["remove-input"]
verdict_lines = []
for env_id in PLAN["tasks"]:
    short = env_id.removeprefix("MiniGrid-").removesuffix("-v0")
    score = {m: np.nan_to_num(table[(env_id, m)]["auc"][0], nan=-1) for m in METHODS}
    order = sorted(METHODS, key=lambda m: -score[m])
    live = (
        f"* Live runs, {short} ({BUDGET} budget, {len(PLAN['seeds'])} seed(s), area "
        "under the curve): "
    )
    if len(PLAN["seeds"]) < 3:
        live += (
            f"{LABELS[order[0]]} leads; too few seeds for a verdict (the claim needs "
            "3 or more)."
        )
    else:
        ahead = score["kian"] > score["ppo"]
        live += (
            f"KIAN ahead of plain RL: **{'reproduced' if ahead else 'not reproduced'}**"
            "; KIAN first among all methods: "
            f"**{'reproduced' if order[0] == 'kian' else 'not reproduced'}**"
            f" ({LABELS[order[0]]} leads)."
        )
    verdict_lines.append(live)
fig3 = [c for c in paper_claims.claims(RESULTS) if c["experiment"] == "fig3"]
for c in fig3:
    verdict_lines.append(f"* Paper scale, {c['claim']} **{c['verdict']}**"
                         + (f" (ours: {c['ours']})" if c["ours"] else "") + ".")
display(Markdown("\n".join(verdict_lines)))

# %% [markdown]
# ## Exercises
#
# 1. Run this chapter with `KGRL_BUDGET=paper` on a machine with time to spare (or edit `PLAN`) and
#    compare with the paper's Fig. 3.
# 2. Add `kian_naive` to `METHODS`: the paper's ablation (Fig. 5). On which tasks does the modified
#    fusion matter?
# 3. Zero-shot transfer (Table 1): train KIAN on DoorKey-5x5, then evaluate it on DoorKey-8x8
#    with `python -m kgrl_min.evaluate RUN_DIR --env MiniGrid-DoorKey-8x8-v0` after saving it with
#    `python -m kgrl_min.train ... --out RUN_DIR`.

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
