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
# # 7. SAC, HER and KIAN on the Fetch robot arm
#
# **Overview.** Chapter 6 built KIAN's continuous actor and checked it against the paper's
# theory. This chapter trains it. The paper's learner for continuous control is soft
# actor-critic (SAC) with hindsight experience replay (HER); we build the two, check HER's
# relabelled rewards and SAC's losses against the library, measure how far the knowledge alone
# gets, watch one short live run of KIAN on the robot-arm task FetchReach (success rates and
# attention weights), and then read the stored multi-seed runs on FetchPush to see where the
# weights go.
#
# Libraries: **Gymnasium-Robotics** provides the Fetch tasks (a 7-DoF arm simulated by
# **MuJoCo**, through its official Python bindings) behind the **Gymnasium** API (`reset`,
# `step`, dict observations with `achieved_goal` / `desired_goal`, and the task's own
# `compute_reward`, which HER needs). `kgrl_min.sac` holds SAC, `kgrl_min.her` HER,
# `kgrl_min.fetch_envs` the batched Fetch envs, `kgrl_min.knowledge.fetch` the paper's Fetch
# programs and `kgrl_min.actors.continuous` the actors of Chapter 6.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # scripts/install.sh installs kgrl_min

import time

from kgrl_min.budget import current_budget, seed, seed_offset

T0 = time.perf_counter()
BUDGET = current_budget()

import copy
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import Markdown, display

from kgrl_min.actors import knowledge_tensor
from kgrl_min.actors.continuous import make_continuous_actor
from kgrl_min.claims import Claims
from kgrl_min.configs import preset_config
from kgrl_min.evaluation import evaluate_policy
from kgrl_min.fetch_envs import FetchBatch, goal_obs
from kgrl_min.her import HerReplayBuffer
from kgrl_min.knowledge import knowledge_for
from kgrl_min.lab import experiments, fidelity, findings
from kgrl_min.lab import runs as lab_runs, stats as lab_stats
from kgrl_min.plotting import book_style, show, width
from kgrl_min.sac import SAC, first_frames_at, train

torch.set_num_threads(1)
book_style()
claims = Claims()
RESULTS = Path(kgrl_min.__file__).resolve().parents[1] / "results"
print("budget:", BUDGET, "| seed offset:", seed_offset())
ENV_ID = "FetchReach-v4"
kset = knowledge_for(ENV_ID)

# %% [markdown]
# ## Key equations
#
# > **KIAN with SAC, continuous actions.** Weights from raw dot products ($c=1$ in (1)) and a
# > softmax (2), $\hat w_{t,e}=\operatorname{softmax}_e\big(\Phi(\mathbf s_t)\cdot\mathbf k_e\big)$;
# > one policy chosen by a straight-through Gumbel-softmax, $e\sim\texttt{gumbel\_softmax}(\hat{\mathbf w}_t)$;
# > the action $\mathbf a_t=\tanh(\mathbf u)$, $\mathbf u\sim\mathcal N(\boldsymbol\mu_{t,in},\boldsymbol\sigma^2_{t,in})$
# > if $e=in$, else the program's mean $\boldsymbol\mu_{t,e}$; and SAC's $\log\pi$ taken from (8),
# >
# > $$\pi(\mathbf a_t\mid\mathbf s_t)=\hat w_{in}\,\pi_{in}(\mathbf a_{t,in}\mid\mathbf s_t)+\sum_{j=1}^n\hat w_{g_j}\,\pi_{g_j}(\boldsymbol\mu_{t,g_j}\mid\mathbf s_t).$$
#
# **Pseudocode** (the paper's Algorithm 1 with SAC + HER as its learner; `kgrl_min.sac.train`):
#
# ```text
# init inner actor, query, one key per policy, twin critics and targets, log alpha
# for each env step:
#     programs -> means mu_g(s);  query, keys -> w_hat (1, 2), c = 1
#     e ~ gumbel_softmax(w_hat);  a = tanh-Gaussian sample if e = in, else mu_e
#     step the env; store the transition (HER relabels goals when sampling)
#     after the random warm-up, one gradient step on a batch of 256:
#         log pi(a|s) from (8);  y = r + gamma (min Q'(s', a') - alpha log pi(a'|s'))
#         critics: (Q_i(s, a) - y)^2 / 2;  actor, query, keys: alpha log pi - min Q
#         alpha: -log alpha (log pi + H_target), H_target = -d_a;  Polyak targets
# ```
#
# The same algorithm with PPO for discrete actions is in Chapter 5; both are on the
# [notation page](../notation.md#algorithm-1).
#
# ## SAC with hindsight experience replay
#
# **The task.** FetchReach: move the gripper of a simulated Fetch arm to a random 3-D goal
# within 5 cm. The observation is a dict (`observation`: gripper position, finger state and
# velocities, 10 numbers; `achieved_goal`: the gripper position; `desired_goal`); the actor and
# critic read `concat(observation, desired_goal)`. The action moves the gripper's target by up to
# 5 cm per axis (the fourth number, the gripper command, is ignored in Reach). The reward is
# sparse: $-1$ per step until the gripper is within 5 cm of the goal, $0$ there; an episode lasts
# 50 steps and success is being within 5 cm at the end. Reach is not one of the paper's tasks
# (Push, Slide, Pick-and-Place, App. B); it is the easiest Fetch task, small enough for a CPU.
# Its knowledge set has one program, `move_forward_to_the_goal` (half the remaining distance
# per step); the paper's other program, `move_forward_to_the_object`, has no object to move to.
#
# **SAC** (Haarnoja et al., 2018), as in `kgrl_min.sac`: twin critics $Q_1,Q_2$ with
# Polyak-averaged targets $Q'_i$ ($\tau=0.05$), and for a batch from the replay buffer
#
# $$
# y = r + \gamma\big(\min_i Q'_i(\mathbf s', \mathbf a') - \alpha\log\pi(\mathbf a'\mid\mathbf s')\big),\ \ \mathbf a'\sim\pi(\cdot\mid\mathbf s'),
# \qquad
# L_Q = \tfrac12\sum_i \mathbb E\big(Q_i(\mathbf s,\mathbf a)-y\big)^2,
# $$
#
# $$
# L_\pi = \mathbb E\big[\alpha\log\pi(\mathbf a\mid\mathbf s) - \min_i Q_i(\mathbf s,\mathbf a)\big],\ \ \mathbf a\sim\pi(\cdot\mid\mathbf s),
# \qquad
# L_\alpha = -\log\alpha\,\big(\log\pi(\mathbf a\mid\mathbf s) + \bar{\mathcal H}\big),\ \ \bar{\mathcal H}=-d_a .
# $$
#
# For KIAN, $\log\pi$ in all three is the log of (8), and $\mathbf a$ is the Gumbel-chosen action,
# so $L_\pi$ trains the inner policy, the query and the keys at once. Fetch episodes end only by
# the time limit, so every transition bootstraps.
#
# **HER** (Andrychowicz et al., 2017), "future" strategy with $k=4$: a sampled transition keeps
# its goal with probability $1/(1+k)$; otherwise the goal is replaced by the gripper position
# reached at a *later* step of the same episode, and the reward is recomputed. With random
# actions the real goal is almost never reached, but a relabelled goal often is, so the critic
# sees rewards of $0$ from the first episode. We fill the library's `HerReplayBuffer` with a few
# random episodes and recompute the relabelled rewards ourselves: Fetch's reward is
# $-[\lVert \text{achieved} - \text{goal}\rVert > 0.05]$.

# %%
envs = FetchBatch(ENV_ID, 4, seed=seed(1))
buf = HerReplayBuffer(
    8 * envs.horizon,
    envs.horizon,
    envs.obs_dim - envs.goal_dim,
    envs.goal_dim,
    envs.act_dim,
    envs.compute_reward,
    n_sampled_goal=4,
    seed=seed(0),
)
rng = np.random.default_rng(seed(0))
o = envs.reset()
slots = buf.start_episodes(4)
for t in range(envs.horizon):
    act = rng.uniform(-1, 1, (4, 4)).astype(np.float32)
    buf.store(slots, t, o, act)
    o, *_ = envs.step(act)
buf.finish(slots, o)
batch = buf.sample(4000)
ours = -(
    np.linalg.norm(batch["next_achieved_goal"] - batch["goal"], axis=1) > 0.05
).astype(np.float32)
np.testing.assert_array_equal(ours, batch["reward"])
rel = batch["relabelled"]
hit = {name: (batch["reward"][mask] == 0).mean() for name, mask in
       (("original", ~rel), ("relabelled", rel))}
print(
    f"relabelled {rel.mean():.3f} of the batch (k/(1+k) = 0.80);\nreward 0 in "
    f"{hit['original']:.3f} of the original transitions and "
    f"{hit['relabelled']:.3f} of the relabelled ones"
)
# 4,000 draws: the share's standard error is 0.006, so 0.03 is 5 of them
assert abs(rel.mean() - 0.8) < 0.03
# the point of HER: a goal reached later in the episode is reached far more often than
# the real one (true of random play whatever the seed: the real goal is almost never
# hit)
assert hit["relabelled"] > hit["original"] + 0.05

# %% [markdown]
# ## SAC's three losses, from scratch
#
# `kgrl_min.sac.SAC.update` makes one gradient step of all three losses on a HER batch.
# We give a small agent (KIAN's actor, 2 x 64 networks) two episodes of random play, make
# one update, and recompute its critic loss $L_Q$ and actor loss $L_\pi$ from the
# formulas above: the same batch (the buffer's generator rewound), the same noise for the
# actions (the same torch seed), the twin critics written out as plain matrix products on
# the library's weights. $L_\pi$ uses the critics *after* their step and $\alpha$ before
# its own, the order of the update.


# %%
def q_values(twin, obs, act):
    """(Q_1, Q_2) at (s, a) from a TwinQ's weights, one plain MLP per critic: (2, B)."""
    out = []
    for i in range(2):
        h = torch.cat([obs, act], -1)
        for layer, (w, b) in enumerate(zip(twin.weights, twin.biases)):
            h = h @ w[i] + b[i]
            if layer < len(twin.weights) - 1:
                h = torch.relu(h)
        out.append(h.squeeze(-1))
    return torch.stack(out)


small = preset_config("tutorial", ENV_ID, "kian", hidden=(64, 64), batch_size=128,
                      learning_starts=10**9)  # random play only: no update by itself
probe = FetchBatch(ENV_ID, 1, seed(3))
torch.manual_seed(seed(3))
actor = make_continuous_actor("kian", probe.obs_dim, probe.act_dim, kset.names,
                              kset.stds.tolist(), hidden=small.hidden)
probe.close()
agent = SAC(ENV_ID, actor, kset, small, seed(3))
while agent.buffer.n_transitions < 2 * agent.envs.horizon:
    agent.step()
before = {"actor": copy.deepcopy(agent.actor), "critic": copy.deepcopy(agent.critic),
          "target": copy.deepcopy(agent.critic_target),
          "alpha": float(agent.log_alpha.detach().exp()),
          "rng": copy.deepcopy(agent.buffer.rng.bit_generator.state)}
torch.manual_seed(seed(4))
agent.update()
logged = agent.pop_stats()

agent.buffer.rng.bit_generator.state = before["rng"]  # the same batch again
b = agent.buffer.sample(small.batch_size)
obs, next_obs = torch.from_numpy(b["obs"]), torch.from_numpy(b["next_obs"])
know = knowledge_tensor(kset, b["obs"], agent.act_dim)
next_know = knowledge_tensor(kset, b["next_obs"], agent.act_dim)
alpha, pi = before["alpha"], before["actor"]
torch.manual_seed(seed(4))
with torch.no_grad():
    next_a, next_logp, _ = pi(next_obs, next_know)  # a' ~ pi(.|s')
    y = torch.from_numpy(b["reward"]) + small.gamma * (
        q_values(before["target"], next_obs, next_a).min(0).values - alpha * next_logp
    )
    q = q_values(before["critic"], obs, torch.from_numpy(b["action"]))
    loss_q = 0.5 * ((q - y) ** 2).mean(1).sum()
    a, logp, _ = pi(obs, know)  # a ~ pi(.|s), the Gumbel-chosen action
    loss_pi = (alpha * logp - q_values(agent.critic, obs, a).min(0).values).mean()
agent.close()
print(f"one update on {small.batch_size} transitions:\n"
      f"    L_Q {loss_q:.5f} (library {logged['critic_loss']:.5f}), "
      f"L_pi {loss_pi:.5f} (library {logged['actor_loss']:.5f}),\n"
      f"    -E log pi {-logp.mean():.4f} (library {logged['entropy']:.4f})")
for mine, lib in ((loss_q, "critic_loss"), (loss_pi, "actor_loss"),
                  (-logp.mean(), "entropy")):
    assert abs(float(mine) - logged[lib]) <= 1e-4 * max(1.0, abs(logged[lib])), lib

# %% [markdown]
# **How far the knowledge alone gets.** Before training anything, the knowledge alone (`bc`:
# each step one program is picked and its mean is the action), evaluated greedily with
# `kgrl_min.evaluation.evaluate_policy` on fresh episodes.

# %%
bc_episodes = 10 if BUDGET == "smoke" else 50
bc = make_continuous_actor(
    "bc", envs.obs_dim, envs.act_dim, kset.names, kset.stds.tolist()
)
bc_ret, bc_succ = evaluate_policy(bc, kset, ENV_ID, bc_episodes, seed=seed(123))
envs.close()
print(
    f"knowledge alone on {ENV_ID}: success {bc_succ.mean():.2f} over {bc_episodes} "
    f"episodes, mean return {bc_ret.mean():.1f}"
)
assert bc_ret.shape == bc_succ.shape == (bc_episodes,)
assert set(np.unique(bc_succ)) <= {0.0, 1.0}
# the program halves the distance to the goal every step: on Reach it gets there in
# every episode, whatever the goals drawn (no learning, no sampled actions)
assert bc_succ.mean() >= 0.9, bc_succ.mean()

# %% [markdown]
# On Reach the one program solves the task by itself: Reach is a check that the whole pipeline
# (envs, knowledge, SAC, HER, KIAN) works and a place to watch how KIAN's weights move, not a
# test of the paper's claim that KIAN improves on partial knowledge. That claim is made on Push,
# Slide and Pick-and-Place, where each program covers only a part of the task.
#
# ## A live run: KIAN on FetchReach
#
# KIAN trains through `kgrl_min.sac.train` with the library's `tutorial` preset (three hidden
# layers of 256, batch 256, learning rate $10^{-3}$, $\gamma=0.95$, buffer $10^6$, one gradient
# step per env step after 1,000 random steps, automatic $\alpha$ starting at 1) rather than the
# paper's App. B settings (3 x 512, batch 2048, learning rate $5\cdot10^{-4}$), which make every
# step several times slower on a CPU. Every 500 steps training pauses for a greedy evaluation
# on 10 episodes. The `tutorial` budget trains for 3,000 steps, a couple of minutes on one core
# and the length of the stored FetchPush diagnostics below; the `smoke` budget runs 300 steps
# with smaller networks (3 x 64, batch 64), only to check the plumbing; the `paper` budget is
# the paper's FetchPush setting (SAC and KIAN, 1M steps, 10 seeds), days on a CPU.
#
# This is one run. It is drawn and its numbers are printed, and the text about it is
# generated from them, but what it happened to do is not asserted: another seed, or the same
# seed with another thread count, gives another run (rebuild with `KGRL_SEED_OFFSET=1` to see
# one). The checks below are the ones every run must pass: the frames, the ranges, the weights
# summing to one.

# %%
PLAN = {
    "smoke": dict(
        env=ENV_ID,
        frames=300,
        seeds=[seed(0)],
        methods=["kian"],
        preset="tutorial",
        overrides=dict(
            hidden=(64, 64, 64),
            batch_size=64,
            learning_starts=100,
            eval_every=100,
            eval_episodes=2,
        ),
    ),
    "tutorial": dict(
        env=ENV_ID,
        frames=3_000,
        seeds=[seed(0)],
        methods=["kian"],
        preset="tutorial",
        overrides=dict(eval_every=500, eval_episodes=10),
    ),
    "paper": dict(
        env="FetchPush-v4",
        frames=1_000_000,
        seeds=[seed(s) for s in range(10)],
        methods=["sac", "kian"],
        preset="paper",
        overrides=dict(eval_every=10_000, eval_episodes=10),
    ),
}[BUDGET]
METHODS = PLAN["methods"]
print(f"{PLAN['env']}, {PLAN['frames']:,} steps, methods {METHODS}, seeds "
      f"{PLAN['seeds']}, preset {PLAN['preset']!r}, with")
for k, v in PLAN["overrides"].items():
    print(f"    {k} = {v}")

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor


def run(method, run_seed):
    """One SAC-family run: its history, actor, knowledge set and wall time."""
    torch.set_num_threads(1)
    cfg = preset_config(PLAN["preset"], PLAN["env"], method, **PLAN["overrides"])
    t = time.perf_counter()
    agent, hist, run_kset = train(
        PLAN["env"], method, PLAN["frames"], seed=run_seed, cfg=cfg, progress=False
    )
    return hist, agent.actor, run_kset, time.perf_counter() - t


jobs = [(m, s) for m in METHODS for s in PLAN["seeds"]]
workers = max(1, min(os.cpu_count() or 1, len(jobs), 2))
if workers == 1:  # one job: in this process, one core
    done = {job: run(*job) for job in jobs}
else:
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as pool:
        done = {job: pool.submit(run, *job) for job in jobs}
        done = {job: f.result() for job, f in done.items()}
histories = {job: r[0] for job, r in done.items()}
actors = {job: r[1] for job, r in done.items()}
walls = {job: r[3] for job, r in done.items()}
run_kset = done[jobs[-1]][2]
for (method, s), hist in histories.items():
    last = hist[-1]
    print(
        f"{method:5} seed {s}: {last['frames']} steps in {walls[(method, s)]:.0f} s "
        f"({last['fps']:.0f} steps/s),\n    final greedy success "
        f"{last['eval_success_rate']:.2f}, first >= 0.9 at {first_frames_at(hist)}"
    )

for (method, s), hist in histories.items():
    assert hist[-1]["frames"] >= PLAN["frames"]
    assert all(h["frames"] % 50 == 0 for h in hist)
    assert all(0.0 <= h["success_rate"] <= 1.0 for h in hist)
    assert 0.0 <= hist[-1]["eval_success_rate"] <= 1.0
    assert np.isfinite(hist[-1]["critic_loss"])
    if method == "kian":
        w_rows = [h for h in hist if "w_inner" in h]
        assert w_rows and all(
            abs(h["w_inner"] + sum(h[f"w_{n}"] for n in run_kset.names) - 1) < 1e-4
            for h in w_rows
        )

# %% [markdown]
# ### Success rate
#
# Solid: the greedy evaluation success rate (10 fresh episodes every 500 steps, mean over
# seeds). Thin: the training success rate, a running mean over the last 10 training episodes
# (stochastic actions, random actions for the first 1,000 steps). Dashed: the knowledge alone.

# %%
COLORS = {"sac": "tab:gray", "kian": "tab:red"}
LABELS = {"sac": "SAC (no knowledge)", "kian": "KIAN"}
fig, ax = plt.subplots(figsize=(width(), 3.8))
for method in METHODS:
    hs = [histories[(method, s)] for s in PLAN["seeds"]]
    ev = [
        [
            (h["frames"], h["eval_success_rate"])
            for h in hist
            if "eval_success_rate" in h
        ]
        for hist in hs
    ]
    f_ev = np.array([x for x, _ in ev[0]])
    s_ev = np.array([[y for _, y in e] for e in ev]).mean(0)
    ax.plot(
        f_ev,
        s_ev,
        "o-",
        color=COLORS[method],
        label=f"{LABELS[method]}, greedy evaluation",
    )
    f_tr = np.array([h["frames"] for h in hs[0]])
    s_tr = np.array([[h["success_rate"] for h in hist] for hist in hs]).mean(0)
    ax.plot(
        f_tr,
        s_tr,
        color=COLORS[method],
        lw=0.8,
        alpha=0.6,
        label=f"{LABELS[method]}, training (last 10 episodes)",
    )
if PLAN["env"] == ENV_ID:
    ax.axhline(bc_succ.mean(), color="k", ls="--", lw=1, label="knowledge alone (BC)")
ax.set_xlabel("env steps")
ax.set_ylabel("success rate")
ax.set_ylim(-0.03, 1.03)
ax.set_title(f"{PLAN['env']}, {len(PLAN['seeds'])} seed(s), {BUDGET} budget")
ax.legend(loc="center right", fontsize=9)
show(
    fig,
    f"{' and '.join(LABELS[m] for m in METHODS)} on {PLAN['env']}: greedy "
    f"evaluation success (dots, {PLAN['overrides']['eval_episodes']} episodes each) "
    f"and training success (thin), {PLAN['frames']:,} env steps, seed(s) "
    f"{PLAN['seeds']} ({BUDGET} budget; one live run, not asserted).",
)

# %% [markdown]
# ### What KIAN attends to
#
# Top: the mean weights over the replay batches of each logged stretch of training (the
# `w_inner`, `w_move_forward_to_the_goal` columns of `metrics.csv`), which start after the
# random phase, with SAC's temperature $\alpha$. Bottom: one episode of the trained KIAN,
# played with stochastic choices: the weights per step, the policy actually chosen (dots)
# and the gripper's distance to the goal.

# %%
seed0 = PLAN["seeds"][0]
hist = histories[("kian", seed0)]
actor = actors[("kian", seed0)]
names = ["inner", *actor.knowledge_names]
w_rows = [h for h in hist if "w_inner" in h]
f_w = np.array([h["frames"] for h in w_rows])
W_train = np.array([[h[f"w_{n}"] for n in names] for h in w_rows])
alpha_w = np.array([h["alpha"] for h in w_rows])

envs = FetchBatch(PLAN["env"], 1, seed=seed(2024))
o = envs.reset()
steps = []
with torch.no_grad():
    for t in range(envs.horizon):
        flat = goal_obs(o)
        torch.manual_seed(seed(1000 + t))
        a_t, _, ex = actor(
            torch.from_numpy(flat), knowledge_tensor(run_kset, flat, envs.act_dim)
        )
        dist = float(np.linalg.norm(o["achieved_goal"][0] - o["desired_goal"][0]))
        steps.append((ex["w_hat"][0].numpy(), int(ex["choice"][0]), dist))
        o, _, _, success = envs.step(a_t.numpy())
envs.close()
W_ep = np.stack([s[0] for s in steps])
chosen = np.array([s[1] for s in steps])
dists = np.array([s[2] for s in steps])
assert W_ep.shape == (envs.horizon, len(names))
assert np.allclose(W_ep.sum(1), 1, atol=1e-5)
assert W_train.shape[1] == len(names) and np.allclose(W_train.sum(1), 1, atol=1e-4)
print(
    f"episode: success {bool(success[0])}, final distance "
    f"{np.linalg.norm(o['achieved_goal'][0] - o['desired_goal'][0]):.3f} m;\n"
    f"chose the knowledge in {(chosen > 0).sum()} of {len(chosen)} steps;\n"
    "mean weights "
    + ", ".join(f"{n} {x:.2f}" for n, x in zip(names, W_ep.mean(0)))
)

fig, axes = plt.subplots(2, 1, figsize=(width(), 6.4))
for i, (n, c) in enumerate(zip(names, ["lightgray", "tab:green", "tab:blue"])):
    axes[0].plot(
        f_w,
        W_train[:, i],
        color="k" if n == "inner" else c,
        label=n,
        marker="o" if len(f_w) < 8 else None,
    )
axes[0].plot(f_w, alpha_w, color="tab:orange", ls="--", label="$\\alpha$")
axes[0].set_xlim(0, hist[-1]["frames"])
axes[0].set_xlabel("env steps")
axes[0].set_ylabel("mean weight $\\hat w$ on replay batches")
axes[0].set_ylim(0, 1.02)
axes[0].legend()
axes[0].set_title("KIAN's weights during training")
ts = np.arange(len(steps))
axes[1].stackplot(
    ts,
    W_ep.T,
    labels=names,
    colors=["lightgray", "tab:green", "tab:blue"][: len(names)],
    alpha=0.85,
)
axes[1].scatter(
    ts,
    np.where(chosen == 0, 0.03, 0.97),
    c=np.where(chosen == 0, "k", "tab:green"),
    s=10,
    zorder=3,
    label="chosen: inner (bottom) / knowledge (top)",
)
axes[1].set_ylim(0, 1)
axes[1].set_xlabel("step of the episode")
axes[1].set_ylabel("weight $\\hat w$")
twin = axes[1].twinx()
twin.plot(ts, dists, color="tab:purple", lw=1.5)
twin.axhline(0.05, color="tab:purple", ls=":", lw=1)
twin.set_ylabel("distance to the goal (m)", color="tab:purple")
axes[1].legend(loc="center right")
axes[1].set_title("one episode of the trained KIAN (stochastic choices)")
show(
    fig,
    f"KIAN on {PLAN['env']} ({PLAN['frames']:,} steps, seed {seed0}, {BUDGET} "
    "budget; one live run, not asserted): mean weights on the replay batches and "
    "alpha during training (top), and the weights, the chosen policy and the "
    "distance to the goal along one episode (bottom).",
)

# %% [markdown]
# How to read this. The weights say how KIAN used the program. Chapter 6's cell "what (8)
# does not fix" predicts one pull: while SAC's temperature $\alpha$ is large, the entropy
# term pays KIAN for putting its weight on the wide inner policy, whatever the program is
# worth. The critic pulls too: the inner policy is trained to maximise it and the program is
# not. Only a critic that has learned that the program's actions reach the goal can pull the
# weight back. Greedy evaluation follows the weights, so it succeeds while the program has
# them and fails once the inner policy has them but has not learned yet. What this build's
# run did, generated from its numbers:

# %%
alpha = {h["frames"]: h["alpha"] for h in hist if "alpha" in h}
first = {m: first_frames_at(histories[(m, seed0)]) for m in METHODS}
speed = "; ".join(
    f"{LABELS[m]}: first greedy evaluation >= 0.9 at "
    + (f"{first[m]:,} steps" if first[m] else "none")
    for m in METHODS
)
final_eval = {m: histories[(m, seed0)][-1]["eval_success_rate"] for m in METHODS}
evals = ", ".join(f"{h['frames']:,}: {h['eval_success_rate']:.1f}" for h in hist
                  if "eval_success_rate" in h)
text = (
    f"Seed {seed0}, {PLAN['frames']:,} steps: {speed} (final greedy success "
    + ", ".join(f"{LABELS[m]} {v:.2f}" for m, v in final_eval.items())
    + f"; the knowledge alone {bc_succ.mean():.2f}). KIAN's greedy success at each "
    f"evaluation (steps: success) was {evals}. "
)
if len(W_train):
    top = int(W_train[:, 0].argmax())
    text += (
        "KIAN's inner weight on the replay batches was "
        f"{W_train[0, 0]:.2f} in the first logged stretch (alpha {alpha_w[0]:.2f}), "
        f"at most {W_train[top, 0]:.2f} (at {f_w[top]:,} steps) and "
        f"{W_train[-1, 0]:.2f} at the end, when alpha had fallen to "
        f"{alpha_w[-1]:.3f}; along the episode played it averaged "
        f"{W_ep[:, 0].mean():.2f}, and the program was chosen in "
        f"{(chosen > 0).sum()} of {len(chosen)} steps. "
    )
    if W_train[:, 0].max() > 0.9 and W_train[-1, 0] > 0.5:
        text += (
            "So in this run the weight went to the inner policy and had not come back "
            "by the end."
        )
    elif W_train[:, 0].max() > 0.9:
        text += (
            "So in this run the weight first went to the inner policy and then "
            "moved back to the program."
        )
    else:
        text += "In this run the inner weight never rose above 0.9."
display(Markdown(text))

# %% [markdown]
# ## The stored runs: where the weights go on FetchPush
#
# One short run on Reach shows the mechanism; whether it is the rule needs seeds. The
# `fidelity_fetch` experiment (Chapter 10, suspect 7) trained continuous KIAN on FetchPush,
# a task whose two programs each cover only part of it, with the same `tutorial` preset for
# 3,000 steps, several seeds per variant (counted below): the default, and changes that
# each remove one suspected cause of the pull (a smaller initial $\alpha$, softer weights
# $c=4$, the exact mixture (9), the expected-$Q$ choice gradient, the inner action held
# constant in the choice's $Q$, bounded cosine logits). Below: the weight on the knowledge,
# $1-\hat w_{in}$, read from each run's `metrics.csv`, mean over seeds with the range over
# seeds shaded. These runs are far from the paper's 1M steps: they say where the weights go
# early in training, nothing about final success.

# %%
fetch_exp = experiments.get(fidelity.FETCH_EXPERIMENT)
stored = {m: lab_runs.load_runs(RESULTS, fidelity.FETCH_EXPERIMENT, method=m)
          for m in fetch_exp.methods}
stored = {m: runs for m, runs in stored.items() if runs}
for m, runs in stored.items():
    # "fidelity_fetch runs: METHOD; seeds ...; frames; commit; date", wrapped
    src = lab_stats.curve_source(runs).split("; ", 1)[1]
    print(f"{m}:\n    {src}")
fig, ax = plt.subplots(figsize=(width(), 3.6))
for i, (m, runs) in enumerate(stored.items()):
    n = min(len(r["metrics"]["frames"]) for r in runs)
    f = np.asarray(runs[0]["metrics"]["frames"][:n])
    k = np.array([1.0 - np.asarray(r["metrics"]["w_inner"][:n], float) for r in runs])
    assert np.all((k[np.isfinite(k)] >= -1e-6) & (k[np.isfinite(k)] <= 1 + 1e-6))
    has_w = np.isfinite(k).all(0)  # the random warm-up logs no weights
    default = m == fidelity.DEFAULT
    ax.plot(f[has_w], k[:, has_w].mean(0), color="k" if default else f"C{i}",
            lw=2.2 if default else 1, label=f"{m} ({len(runs)} seeds)")
    if default:
        ax.fill_between(f[has_w], k[:, has_w].min(0), k[:, has_w].max(0),
                        color="k", alpha=0.15)
ax.set_xlabel("env steps")
ax.set_ylabel("weight on the knowledge, $1-\\hat w_{in}$")
ax.set_ylim(-0.02, 1.02)
ax.legend(fontsize=9, ncol=2)
ax.set_title("stored runs: FetchPush, tutorial preset")
show(fig, "Continuous KIAN's weight on the knowledge during training on FetchPush, "
          "mean over seeds (the default's range over seeds shaded), one line per "
          "variant. Source: results/ ("
          f"{lab_stats.curve_source(stored.get('kian', []))}; "
          "the variants' provenance is printed above).")
display(Markdown(fidelity.continuous_table(RESULTS)))
display(Markdown(findings.fetch_reading(fidelity.continuous_rows(RESULTS))))

# %%
base = stored.get(fidelity.DEFAULT, [])
kw = {r["seed"]: fidelity.knowledge_weight(r) for r in base}
kw = {s: w for s, w in kw.items() if w is not None}
late = {s: w[1] for s, w in kw.items()}
claims.check(
    "on FetchPush the default KIAN's weight leaves the knowledge in every stored seed "
    "(knowledge weight < 0.1 over the last quarter of the run)",
    lambda: all(v < 0.1 for v in late.values()),
    have=len(late),
    need=3,
    unit="stored seeds",
    detail=", ".join(f"seed {s}: {v:.3f}" for s, v in sorted(late.items())),
)
# the study's own rule: alive = the knowledge's late weight at least 0.1 above the least
# its logits allow, in every seed (bounded cosine logits cannot go below a floor)
alive = [r.method for r in fidelity.continuous_rows(RESULTS) if r.verdict == "alive"]
if late:
    text = (
        f"In the stored default runs (seeds {lab_stats.seed_text(late)}) the knowledge "
        "had " + ", ".join(f"{kw[s][0]:.2f}" for s in sorted(kw))
        + " of the weight in the first quarter of the logged rows and "
        + ", ".join(f"{late[s]:.3f}" for s in sorted(late))
        + " in the last. "
        + ("No variant keeps it (at least 0.1 above its floor in the last quarter, "
           "in every seed)."
           if not alive else
           "Variants that keep it in every seed: "
           + ", ".join(f"`{m}`" for m in alive) + ".")
        + (" It happens with alpha starting at 0.01 too (`kian_alpha0.01`), where the "
           "entropy term is nearly off, so that term's pull is not the whole story."
           if "kian_alpha0.01" in stored and "kian_alpha0.01" not in alive else "")
        + " Chapter 10 (suspect 7) discusses what each variant rules out."
    )
else:
    text = ("No `fidelity_fetch` runs are stored in this checkout: "
            "`python -m kgrl_min.sweep run fidelity_fetch --out results`.")
display(Markdown(text))
display(Markdown(claims.markdown()))

# %% [markdown]
# ## A budget that learns Push on one core
#
# The paper trains 1M steps with 3x512 networks and batches of 2048: days per run on this
# CPU. The HER work trained Fetch on few CPUs with two levers that cost nothing in
# arithmetic. The first is a running normalisation of everything the networks read: with
# $\mu$ and $\sigma$ the mean and standard deviation of every input seen so far (per
# column; each stored observation with its desired goal and with the goal achieved next,
# since HER relabels with those),
#
# $$z = \operatorname{clip}\Big(\frac{\operatorname{clip}(x, \pm 200) - \mu}
#   {\max(\sigma, 0.01)}, \pm 5\Big),$$
#
# so that no column (a position in metres beside a velocity in centimetres per step)
# dominates the first layer. The programs still read the raw observation. The second is
# fewer gradient steps per env step: 2 after every 5th (0.4), the HER work's 40 per 100.
# `--preset cpu` is the tutorial's networks with both. The normaliser, built from its
# formula, against the layer every Fetch network of `kgrl_min` puts first:

# %%
from kgrl_min.nets import InputNorm  # noqa: E402
from kgrl_min.normalizer import RunningNormalizer  # noqa: E402

rng = np.random.default_rng(seed(0))
cols = rng.normal(0.0, [0.005, 0.3, 40.0], (400, 3))  # three columns, three scales
x = rng.normal(0.0, [0.005, 0.3, 40.0], (8, 3))
mu, sigma = cols.mean(0), np.maximum(cols.std(0), 0.01)
z_ours = np.clip((np.clip(x, -200, 200) - mu) / sigma, -5, 5)
stats_ = RunningNormalizer(3)
stats_.update(cols)
layer = InputNorm(3)
layer.set_stats(stats_)
z_lib = layer(torch.tensor(x, dtype=torch.float32)).numpy()
assert np.allclose(z_ours, z_lib, atol=1e-5)
assert sigma[0] == 0.01  # the floor: a column that barely moves is not blown up
print("normalised columns, std of z over the 8 rows:", z_lib.std(0).round(2))

# %% [markdown]
# The `fetch_cpu` experiment trains `--preset cpu` on FetchPush for 300K env steps, and
# beside it each lever changed alone. Its verdict, table and curves, from `results/`:

# %%
from kgrl_min.lab import fetch as lab_fetch  # noqa: E402

cpu_runs = lab_fetch.rows(RESULTS)
display(Markdown("\n".join(lab_fetch.markdown(RESULTS))))
if cpu_runs:
    fig, ax = plt.subplots(figsize=(width(), 3.6))
    for i, (label, rs) in enumerate(cpu_runs.items()):
        for r in rs:
            ax.plot(r["frames"], r["success"], color=f"C{i}", alpha=0.8, lw=1,
                    label=f"{label}, seed {r['seed']}")
    ax.axhline(lab_fetch.TARGET, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("env steps")
    ax.set_ylabel("greedy success (10 episodes)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=9)
    src = lab_stats.curve_source(
        lab_runs.load_runs(RESULTS, lab_fetch.EXPERIMENT, lab_fetch.TASK))
    show(fig, "FetchPush on one core: the periodic greedy evaluations of every stored "
              f"fetch_cpu run. Source: results/ ({src}).")

# %% [markdown]
# ## Summary
#
# * SAC with HER learns goal-conditioned Fetch tasks from a sparse reward: relabelling a
#   transition with a goal reached later in its episode turns failures into examples of
#   success. The relabelled rewards and SAC's critic and actor losses, recomputed here from
#   their formulas, equal the library's.
# * `kgrl_min`'s continuous KIAN trains with the same SAC: $\log\pi$ in the critic target, the
#   actor loss and the temperature loss is the log of (8), and the action is the Gumbel-chosen
#   one, so one loss trains the inner policy, the query and the keys.
# * One live run shows how the weights move; the stored multi-seed runs say what is typical.
# * Normalised inputs and 0.4 updates per env step (`--preset cpu`) are the budget that
#   the stored `fetch_cpu` runs measure on Push; their verdict above is computed from them.
#   Reach is a check of the pipeline, not of the paper's claims: those are made on Push, Slide
#   and Pick-and-Place at 1M steps, and the [Results](09_results.md) page compares the stored
#   Fetch runs with the paper's Fig. 3 and Tables 1-2 as they come in.
#
# ## Exercises
#
# 1. Set `PLAN["methods"] = ["sac", "kian"]` and `PLAN["frames"] = 8_000` (about ten minutes on
#    two cores): does the knowledge make Reach faster to learn? Rerun with
#    `KGRL_SEED_OFFSET=1` and `2` before you answer.
# 2. Add `kian_naive` (the exact mixture (9)) to the methods and compare its weights with
#    KIAN's. Does the inner policy's mean drift away from the program's suggestion, as
#    Prop. 4.3 predicts?
# 3. Run FetchPush for 80K steps (`PLAN["env"] = "FetchPush-v4"`, hours on a CPU) with
#    `sac`, `kian` and `a2t`. Which of the two programs does KIAN trust, and when? Why can a
#    softmax over unbounded dot products not come back from a weight of $10^{-9}$, and would
#    bounded (cosine) logits, as in the discrete KIAN, change that?
# 4. Replace the knowledge std `e^-1` by 0.05 (`kgrl_min.knowledge.fetch.FetchProgram(std=...)`).
#    Equation (8)'s constant term grows as $\sigma^{-d_a}$: what happens to KIAN's entropy
#    estimate and to the learned $\alpha$?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
