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
import os
import time

from kgrl_min.budget import current_budget  # scripts/install.sh installs kgrl_min

T0 = time.perf_counter()
BUDGET = current_budget()

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

import matplotlib.pyplot as plt
import numpy as np
import torch
from scipy import stats
from tqdm import tqdm

from kgrl_min.actors import make_actor
from kgrl_min.envs import make_env
from kgrl_min.evaluate import evaluate_actor
from kgrl_min.knowledge import knowledge_for
from kgrl_min.ppo import PPOConfig, frames_to_threshold, knowledge_tensor, train

torch.set_num_threads(1)
print("budget:", BUDGET)

# %% [markdown]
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
# The paper trains DoorKey-5x5 for 75K frames and every method for 10 seeds. The `tutorial`
# budget keeps DoorKey-5x5 and cuts frames and seeds so that the chapter runs in minutes; `paper`
# restores both for three of the paper's tasks.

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
METHODS = ["ppo", "ppo_bc", "kogun", "a2t", "kian"]
WORKERS = max(1, min(os.cpu_count() or 1, 4))
print(PLAN, f"{WORKERS} worker process(es)")


def run(env_id, method, frames, seed):
    """One training run: the per-update history (the rows of metrics.csv) and the trained weights."""
    torch.set_num_threads(1)
    actor, history, _ = train(env_id, method, frames, seed=seed, progress=False)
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
    for job in tqdm(jobs, desc="training runs"):
        histories[job[:2] + (job[3],)], weights[job[:2] + (job[3],)] = futures[
            job
        ].result()
print(
    f"{len(jobs)} runs, {sum(h[-1]['frames'] for h in histories.values())} frames in {time.perf_counter() - t:.0f} s"
)

# %% [markdown]
# BC learns nothing, so instead of training it we evaluate the knowledge's mixture directly, with
# `kgrl_min.evaluate.evaluate_actor`, and draw its mean return as a flat line.

# %%
bc_result = {}
for env_id in PLAN["tasks"]:
    n = int(make_env(env_id).action_space.n)
    kset = knowledge_for(env_id, n_actions=n)
    returns, _ = evaluate_actor(
        make_actor("bc", n, kset.names), kset, env_id, PLAN["bc_episodes"], seed=0
    )
    bc_result[env_id] = (returns.mean(), returns.std() / np.sqrt(len(returns)))
    print(
        f"BC on {env_id}: mean return {bc_result[env_id][0]:.3f} ± {bc_result[env_id][1]:.3f} (s.e.)"
    )

# %% [markdown]
# ## Sample efficiency: the learning curves
#
# Each curve is the running mean return (the episodes finished during each 2048-frame update),
# averaged over seeds; the band is a 95% confidence interval of that mean, $\bar x \pm
# t_{0.975,\,m-1}\, s / \sqrt{m}$ over $m$ seeds (with one seed there is no band).

# %%
COLORS = {
    "ppo": "tab:gray",
    "ppo_bc": "tab:brown",
    "kogun": "tab:orange",
    "a2t": "tab:blue",
    "kian": "tab:red",
}
LABELS = {
    "ppo": "RL (PPO)",
    "ppo_bc": "RL+BC",
    "kogun": "KoGuN",
    "a2t": "A2T",
    "kian": "KIAN",
}


def curves(env_id, method):
    hs = [histories[(env_id, method, s)] for s in PLAN["seeds"]]
    frames = np.array([r["frames"] for r in hs[0]])
    ret = np.array([[r["return_mean"] for r in h] for h in hs])  # (seeds, updates)
    # an update with no finished episode counts as 0
    return frames, np.nan_to_num(ret, nan=0.0)


fig, axes = plt.subplots(
    1, len(PLAN["tasks"]), figsize=(6.5 * len(PLAN["tasks"]), 4), squeeze=False
)
summary = {}
for ax, env_id in zip(axes[0], PLAN["tasks"]):
    for m in METHODS:
        f, r = curves(env_id, m)
        mean = r.mean(0)
        ax.plot(
            f,
            mean,
            color=COLORS[m],
            label=LABELS[m],
            marker="o" if len(f) < 5 else None,
        )
        if len(r) > 1:
            half = stats.t.ppf(0.975, len(r) - 1) * r.std(0, ddof=1) / np.sqrt(len(r))
            ax.fill_between(f, mean - half, mean + half, color=COLORS[m], alpha=0.15)
        summary[(env_id, m)] = r
    bm, bs = bc_result[env_id]
    ax.axhline(bm, color="k", ls="--", lw=1, label="BC (knowledge only)")
    ax.set_title(
        f"{env_id.removeprefix('MiniGrid-').removesuffix('-v0')}, {len(PLAN['seeds'])} seed(s)"
    )
    ax.set_xlabel("frames")
    ax.set_ylabel("running mean return")
    ax.set_ylim(-0.02, 1.0)
    ax.legend(fontsize=8, loc="lower right")
fig.tight_layout()
plt.show()

# %% [markdown]
# The same runs as numbers: the mean return over the last quarter of training (mean over seeds,
# with the seeds' spread), and the first frame count at which a seed's running mean reached 0.9
# (`kgrl_min.ppo.frames_to_threshold`; "-" where it never did).

# %%
print(f"{'task':22} {'method':9} {'last-quarter return':>22}  frames to 0.9 per seed")
table = {}
for env_id in PLAN["tasks"]:
    for m in METHODS:
        r = summary[(env_id, m)]
        q = max(1, r.shape[1] // 4)
        last = r[:, -q:].mean(1)
        reach = [
            frames_to_threshold(histories[(env_id, m, s)], 0.9) for s in PLAN["seeds"]
        ]
        table[(env_id, m)] = (last.mean(), last.std(), reach)
        print(
            f"{env_id.removeprefix('MiniGrid-')[:22]:22} {m:9} {last.mean():10.3f} ± {last.std():.3f} (sd)   "
            + " ".join("-" if x is None else f"{x // 1000}K" for x in reach)
        )

for h in histories.values():
    assert all(np.isfinite(r["fps"]) for r in h) and h[-1]["frames"] >= 2048
kian_rows = [histories[(e, "kian", s)] for e in PLAN["tasks"] for s in PLAN["seeds"]]
for h in kian_rows:
    w_cols = [k for k in h[-1] if k.startswith("w_")]
    assert len(w_cols) == 1 + len(knowledge_for(next(iter(PLAN["tasks"])))), w_cols
if BUDGET != "smoke":
    dk = "MiniGrid-DoorKey-5x5-v0"
    kian_last, ppo_last = table[(dk, "kian")][0], table[(dk, "ppo")][0]
    print(f"DoorKey-5x5, last quarter: KIAN {kian_last:.3f} vs PPO {ppo_last:.3f}")
    assert kian_last > ppo_last  # the sample-efficiency claim, at this budget

# %% [markdown]
# How to read this, with the numbers above as the source of truth. In the runs made while writing
# this chapter (tutorial budget: DoorKey-5x5, 40K frames, 3 seeds) every method that uses the
# knowledge beat plain PPO, whose seeds mostly had not yet left the flat start. A2T started
# highest: its plain mixture (eq. 3) passes the rules on sharp, so it begins near the knowledge
# alone, like the naive fusion of Chapter 4, and it was first to 0.9 on every seed. KoGuN reached
# 0.9 at about 36K frames. KIAN rose steadily from the first updates but had not reached 0.9 by
# 40K frames (last-quarter return about 0.83). So at this budget we reproduce the paper's
# qualitative claim that knowledge makes learning more sample-efficient than RL, but *not* its
# ranking, in which KIAN leads on DoorKey-5x5 (Fig. 3: 75K frames, 10 seeds). One reason is
# visible in Chapter 4: KIAN's modified fusion starts with $\beta < 1$, so its rules enter nearly
# flat, and it has to learn to sharpen them. The `paper` budget, or more seeds, is the honest test.
#
# ## What KIAN attends to along an episode
#
# The weights are state-dependent, so the interesting question is *when* KIAN trusts which policy.
# We load the KIAN trained above on DoorKey-5x5 with the first seed, play one episode with it, and
# record the weights $\hat w$ of every policy at every step, along with the task's hidden progress:
# has the agent picked up the key, has it opened the door?

# %%
env_id = "MiniGrid-DoorKey-5x5-v0"
kset = knowledge_for(env_id)
kian = make_actor("kian", 7, kset.names)
kian.load_state_dict(weights[(env_id, "kian", PLAN["seeds"][0])])
kian.eval()
hist = histories[(env_id, "kian", PLAN["seeds"][0])]
print(
    f"KIAN, seed {PLAN['seeds'][0]}: trained {hist[-1]['frames']} frames, last running mean return {hist[-1]['return_mean']:.3f}"
)


def play(actor, seed):
    env = make_env(env_id)
    obs, _ = env.reset(seed=seed)
    g = torch.Generator().manual_seed(seed)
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


N_EPISODES = 5 if BUDGET == "smoke" else 20
played = [play(kian, seed) for seed in range(1000, 1000 + N_EPISODES)]
print(
    f"{N_EPISODES} episodes: mean return {np.mean([p[1] for p in played]):.3f}, "
    f"reached the goal in {sum(p[2] for p in played)}"
)
# the episode to draw: the first that reaches the goal (else the first)
episode, ep_return, success = next((p for p in played if p[2]), played[0])
W = np.stack([r[0] for r in episode])  # (steps, 1 + K)
names = ["inner", *kset.names]
print(
    f"drawn: an episode of {len(episode)} steps, return {ep_return:.3f}, reached the goal: {success}"
)
assert W.shape == (len(episode), 1 + len(kset)) and np.allclose(W.sum(1), 1, atol=1e-5)

# %%
steps = np.arange(len(episode))
fig, ax = plt.subplots(figsize=(9, 3.6))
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
        ax.text(at + 0.3, 1.01, what, fontsize=8, va="bottom")
ax.set_xlim(0, max(1, len(episode) - 1))
ax.set_ylim(0, 1)
ax.set_xlabel("step of the episode")
ax.set_ylabel("attention weight $\\hat w$")
ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
ax.set_title(
    f"KIAN on DoorKey-5x5 after {hist[-1]['frames']} frames: who is trusted, step by step",
    fontsize=10,
)
fig.tight_layout()
plt.show()

# the same, averaged over every step of all the episodes played, by phase of the task
W_all = np.stack([r[0] for p in played for r in p[0]])
phase = np.array([2 if r[2] else (1 if r[1] else 0) for p in played for r in p[0]])
phase_means = {}
for p, label in enumerate(["before the key", "key, door shut", "door open"]):
    if (phase == p).any():
        phase_means[p] = dict(zip(names, W_all[phase == p].mean(0)))
        print(
            f"{label:15} ({int((phase == p).sum()):4} steps): mean weights "
            + ", ".join(f"{n} {w:.2f}" for n, w in phase_means[p].items())
        )
if BUDGET != "smoke":
    assert set(phase_means) == {0, 1, 2}
    # once the door is open, the goal rule gains weight and the door rule loses it
    assert phase_means[2]["go_to_the_goal"] > max(
        phase_means[0]["go_to_the_goal"], phase_means[1]["go_to_the_goal"]
    )
    assert phase_means[2]["open_the_door"] < phase_means[1]["open_the_door"]

# %% [markdown]
# In the run made while writing this chapter (tutorial budget, seed 0, 20 episodes), the weights
# followed the task's structure only in part. `open_the_door` was the most trusted rule from the
# start of an episode until the door was open, *including* before the key was picked up, where
# `pick_up_the_key` never led; once the door was open, `go_to_the_goal` gained weight (about 0.24,
# from about 0.15) and `open_the_door` lost it (to about 0.23, from 0.40). The inner policy kept a
# large share throughout. So the trained query does switch between rules as the episode unfolds,
# but less crisply than in the supervised toy of Chapter 3; with 40K frames of PPO the attention
# has had little signal about *which* of two rules that point the same way deserves the credit.
# The asserts above check the two changes at the door, at the tutorial budget.
#
# ## Summary
#
# * `kgrl_min.ppo.train` runs the paper's six methods with one knowledge set and one PPO; the
#   learning curves above are this chapter's own runs, with 95% bands over seeds.
# * The attention weights are a readable trace of the agent's strategy: per state, which rule it
#   follows and how much it relies on its own policy.
#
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
