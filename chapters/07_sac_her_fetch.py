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
# relabelled rewards, measure how far the knowledge alone gets, and then run SAC and KIAN on the
# robot-arm task FetchReach, with success rates and KIAN's attention weights.
#
# Libraries: **Gymnasium-Robotics** provides the Fetch tasks (a 7-DoF arm simulated by
# **MuJoCo**, through its official Python bindings) behind the **Gymnasium** API (`reset`,
# `step`, dict observations with `achieved_goal` / `desired_goal`, and the task's own
# `compute_reward`, which HER needs). `kgrl_min.sac` holds SAC + HER, `kgrl_min.fetch_envs`
# the batched Fetch envs, `kgrl_min.knowledge.fetch` the paper's Fetch programs and
# `kgrl_min.actors.continuous` the actors of Chapter 6.

# %%
import time

from kgrl_min.budget import current_budget  # scripts/install.sh installs kgrl_min

T0 = time.perf_counter()
BUDGET = current_budget()

import matplotlib.pyplot as plt
import numpy as np
import torch

from kgrl_min.actors.continuous import make_continuous_actor
from kgrl_min.fetch_envs import FetchBatch, goal_obs
from kgrl_min.knowledge import knowledge_for
from kgrl_min.sac import (
    HerReplayBuffer,
    evaluate_policy,
    first_frames_at,
    knowledge_means,
    preset_config,
    train,
)

from kgrl_min.claims import Claims
from kgrl_min.plotting import book_style, show, width

torch.set_num_threads(1)
book_style()
claims = Claims()
print("budget:", BUDGET)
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
# (Push, Slide, Pick-and-Place, App. B); it is the one that a CPU learns in minutes. Its
# knowledge set has one program, `move_forward_to_the_goal` (half the remaining distance per
# step); the paper's other program, `move_forward_to_the_object`, has no object to move to.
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
envs = FetchBatch(ENV_ID, 4, seed=1)
buf = HerReplayBuffer(
    8 * envs.horizon,
    envs.horizon,
    envs.obs_dim - envs.goal_dim,
    envs.goal_dim,
    envs.act_dim,
    envs.compute_reward,
    n_sampled_goal=4,
    seed=0,
)
rng = np.random.default_rng(0)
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
print(
    f"relabelled {rel.mean():.2f} of the batch (k/(1+k) = 0.80);\nreward 0 in "
    f"{(batch['reward'][~rel] == 0).mean():.3f} of the original transitions and "
    f"{(batch['reward'][rel] == 0).mean():.3f} of the relabelled ones"
)
assert abs(rel.mean() - 0.8) < 0.03
assert (batch["reward"][rel] == 0).mean() > (batch["reward"][~rel] == 0).mean()

# %% [markdown]
# **How far the knowledge alone gets.** Before training anything, the knowledge alone (`bc`:
# each step one program is picked and its mean is the action), evaluated greedily with
# `kgrl_min.sac.evaluate_policy` on fresh episodes.

# %%
bc_episodes = 10 if BUDGET == "smoke" else 50
bc = make_continuous_actor(
    "bc", envs.obs_dim, envs.act_dim, kset.names, kset.stds.tolist()
)
bc_ret, bc_succ = evaluate_policy(bc, kset, ENV_ID, bc_episodes, seed=123)
envs.close()
print(
    f"knowledge alone on {ENV_ID}: success {bc_succ.mean():.2f} over {bc_episodes} "
    f"episodes, mean return {bc_ret.mean():.1f}"
)
assert bc_ret.shape == bc_succ.shape == (bc_episodes,) and set(np.unique(bc_succ)) <= {
    0.0,
    1.0,
}

# %% [markdown]
# On Reach the one program solves the task by itself: Reach is a check that the whole pipeline
# (envs, knowledge, SAC, HER, KIAN) works and that KIAN learns to *use* a good program, not a test
# of the paper's claim that KIAN improves on partial knowledge. That claim is made on Push, Slide and
# Pick-and-Place (the `paper` budget below), where each program covers only a part of the task.
#
# ## The run: SAC against KIAN on FetchReach
#
# Both methods train through `kgrl_min.sac.train` with the same settings: the library's
# `tutorial` preset (three hidden layers of 256, batch 256, learning rate $10^{-3}$, $\gamma=0.95$,
# buffer $10^6$, one gradient step per env step after 1,000 random steps, automatic $\alpha$)
# rather than the paper's App. B settings (3 x 512, batch 2048, learning rate $5\cdot10^{-4}$),
# which make every step several times slower on a CPU. Every 1,000 steps training pauses for a
# greedy evaluation on 10 episodes. The `tutorial` budget trains each method for 8,000 steps;
# the `smoke` budget runs 300 steps with smaller networks (3 x 64, batch 64), only to check the
# plumbing; the `paper` budget is the paper's FetchPush setting (1M steps, 10 seeds), days on a
# CPU. The two methods train side by side in two processes when the machine has two cores.

# %%
PLAN = {
    "smoke": dict(
        env=ENV_ID,
        frames=300,
        seeds=[0],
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
        frames=8_000,
        seeds=[0],
        preset="tutorial",
        overrides=dict(eval_every=1000, eval_episodes=10),
    ),
    "paper": dict(
        env="FetchPush-v4",
        frames=1_000_000,
        seeds=list(range(10)),
        preset="paper",
        overrides=dict(eval_every=10_000, eval_episodes=10),
    ),
}[BUDGET]
METHODS = ["sac", "kian"]
print(f"{PLAN['env']}, {PLAN['frames']:,} steps, seeds {PLAN['seeds']}, "
      f"preset {PLAN['preset']!r}, with")
for k, v in PLAN["overrides"].items():
    print(f"    {k} = {v}")

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor


def run(method, seed):
    """One SAC-family run in its own process: its history, actor and knowledge set."""
    torch.set_num_threads(1)
    cfg = preset_config(PLAN["preset"], PLAN["env"], method, **PLAN["overrides"])
    t = time.perf_counter()
    agent, hist, run_kset = train(
        PLAN["env"], method, PLAN["frames"], seed=seed, cfg=cfg, progress=False
    )
    return hist, agent.actor, run_kset, time.perf_counter() - t


jobs = [(m, s) for m in METHODS for s in PLAN["seeds"]]
workers = max(1, min(os.cpu_count() or 1, len(jobs), 2))
with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as pool:
    done = {job: pool.submit(run, *job) for job in jobs}
    done = {job: f.result() for job, f in done.items()}
histories = {job: r[0] for job, r in done.items()}
actors = {job: r[1] for job, r in done.items()}
walls = {job: r[3] for job, r in done.items()}
run_kset = done[jobs[-1]][2]
for (method, seed), hist in histories.items():
    last = hist[-1]
    print(
        f"{method:5} seed {seed}: {last['frames']} steps in "
        f"{walls[(method, seed)]:.0f} s "
        f"({last['fps']:.0f} steps/s),\n    final greedy success "
        f"{last['eval_success_rate']:.2f}, first >= 0.9 at {first_frames_at(hist)}"
    )

for (method, seed), hist in histories.items():
    assert hist[-1]["frames"] >= PLAN["frames"] and all(
        h["frames"] % 50 == 0 for h in hist
    )
    assert all(0.0 <= h["success_rate"] <= 1.0 for h in hist)
    assert 0.0 <= hist[-1]["eval_success_rate"] <= 1.0 and np.isfinite(
        hist[-1]["critic_loss"]
    )
    if method == "kian":
        w_rows = [h for h in hist if "w_inner" in h]
        assert w_rows and all(
            abs(h["w_inner"] + sum(h[f"w_{n}"] for n in run_kset.names) - 1) < 1e-4
            for h in w_rows
        )

# %% [markdown]
# ### Success rate
#
# Solid: the greedy evaluation success rate (10 fresh episodes every 1,000 steps, mean over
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
ax.legend(loc="upper left", fontsize=9)
show(
    fig,
    f"SAC and KIAN on {PLAN['env']}: greedy evaluation success (dots, "
    f"{PLAN['overrides']['eval_episodes']} episodes each) and training success "
    "(thin), "
    f"{PLAN['frames']:,} env steps, {len(PLAN['seeds'])} seed(s) ({BUDGET} budget).",
)

final = {
    m: np.mean([histories[(m, s)][-1]["eval_success_rate"] for s in PLAN["seeds"]])
    for m in METHODS
}
reach = {
    m: [first_frames_at(histories[(m, s)]) for s in PLAN["seeds"]] for m in METHODS
}
print("final greedy success:", ", ".join(f"{m} {v:.2f}" for m, v in final.items()))
print("first evaluation >= 0.9 at:", reach)
# SAC + HER (tutorial preset) first succeeds on Reach after about 5K steps; the claim
# that
# both methods learn it needs 8K steps of training to be tested.
claims.check(
    "both SAC and KIAN learn FetchReach (final greedy success >= 0.9)",
    lambda: final["kian"] >= 0.9 and final["sac"] >= 0.9,
    have=min(h[-1]["frames"] for h in histories.values())
    if PLAN["env"] == ENV_ID
    else 0,
    need=8_000,
    unit="env steps on FetchReach",
    detail=", ".join(f"{m} {v:.2f}" for m, v in final.items()),
)

# %% [markdown]
# ### What KIAN attends to
#
# Left: the mean weights over the replay batches of each logged stretch of training (the
# `w_inner`, `w_move_forward_to_the_goal` columns of `metrics.csv`), which start after the random
# phase. Right: one episode of the trained KIAN, played with stochastic choices: the weights per
# step, the policy actually chosen (dots) and the gripper's distance to the goal.

# %%
seed0 = PLAN["seeds"][0]
hist = histories[("kian", seed0)]
actor = actors[("kian", seed0)]
names = ["inner", *actor.knowledge_names]
w_rows = [h for h in hist if "w_inner" in h]
f_w = np.array([h["frames"] for h in w_rows])
W_train = np.array([[h[f"w_{n}"] for n in names] for h in w_rows])

envs = FetchBatch(PLAN["env"], 1, seed=2024)
o = envs.reset()
steps = []
with torch.no_grad():
    for t in range(envs.horizon):
        flat = goal_obs(o)
        torch.manual_seed(1000 + t)
        a_t, _, ex = actor(
            torch.from_numpy(flat), knowledge_means(run_kset, flat, envs.act_dim)
        )
        dist = float(np.linalg.norm(o["achieved_goal"][0] - o["desired_goal"][0]))
        steps.append((ex["w_hat"][0].numpy(), int(ex["choice"][0]), dist))
        o, _, _, success = envs.step(a_t.numpy())
envs.close()
W_ep = np.stack([s[0] for s in steps])
chosen = np.array([s[1] for s in steps])
dists = np.array([s[2] for s in steps])
assert W_ep.shape == (envs.horizon, len(names)) and np.allclose(
    W_ep.sum(1), 1, atol=1e-5
)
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
axes[0].set_xlim(0, hist[-1]["frames"])
axes[0].set_xlabel("env steps")
axes[0].set_ylabel("mean weight $\\hat w$ on replay batches")
axes[0].set_ylim(0, 1)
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
    "budget): mean weights on the replay batches during training (top), and the "
    "weights, the chosen policy and the distance to the goal along one episode "
    "(bottom).",
)

# %% [markdown]
# How to read this. The success curves say whether the knowledge made learning faster on this
# task; the weights say how KIAN used it. The entropy bonus pulls KIAN toward its wide inner
# policy while SAC's temperature $\alpha$ is large (the pull that Chapter 6's cell "what (8)
# does not fix" predicts), and the reward pulls it toward the program that solves Reach once
# $\alpha$ has fallen. What this build's run did, generated from its numbers:

# %%
from IPython.display import Markdown, display

kian_hist = histories[("kian", seed0)]
alpha = {h["frames"]: h["alpha"] for h in kian_hist if "alpha" in h}
w_in = dict(zip(f_w.tolist(), W_train[:, 0].tolist()))
flip = next(
    (
        f
        for f, w in w_in.items()
        if f > 0
        and w < 0.5
        and max((v for g, v in w_in.items() if g < f), default=0) > 0.9
    ),
    None,
)
first = {m: first_frames_at(histories[(m, seed0)]) for m in METHODS}
speed = "; ".join(
    f"{LABELS[m]}: first greedy evaluation >= 0.9 at "
    + (f"{first[m]:,} steps" if first[m] else "none")
    for m in METHODS
)
text = (
    f"Seed {seed0}, {PLAN['frames']:,} steps: {speed}. "
    "KIAN's inner weight on the replay batches was "
    f"{W_train[0, 0]:.2f} in the first logged stretch, at most "
    f"{W_train[:, 0].max():.2f} during training and "
    f"{W_train[-1, 0]:.2f} at the end; along the episode played it averaged "
    f"{W_ep[:, 0].mean():.2f}. "
)
if flip is not None and alpha:
    near = min(alpha, key=lambda f: abs(f - flip))
    text += (
        f"The program took the larger share of the weight by {flip:,} "
        f"steps, when $\\alpha$ had fallen to {alpha[near]:.2f}: KIAN learned to "
        "hand Reach to the rule that solves it, after a detour caused by the "
        "entropy bonus."
    )
    if W_train[-1, 0] > 0.5:
        text += (
            " It did not stay there: at the end the inner policy had the weight "
            f"again ({W_train[-1, 0]:.2f}). Our reading: once the inner policy "
            "reaches the goal as well as the program does, the critic no longer "
            "prefers either, and the entropy bonus, however small $\\alpha$ has "
            "become, favours the wider inner Gaussian; on Reach the hand-over is a "
            "phase, not an end state (on Push the programs never get the weight "
            "at all: Chapter 10)."
        )
else:
    text += (
        "In this run the weight did not move from the inner policy to the program "
        "(at this size the detour caused by the entropy bonus is not over)."
    )
display(Markdown(text))

# The two phases, as claims that need the run to be long enough to contain both.
early = W_train[f_w <= PLAN["frames"] // 2, 0]
n_steps = kian_hist[-1]["frames"] if PLAN["env"] == ENV_ID else 0
claims.check(
    "the detour: while alpha is large the inner policy takes the weight (> 0.9)",
    lambda: early.size > 0 and early.max() > 0.9,
    have=n_steps,
    need=8_000,
    unit="env steps on FetchReach",
)
# Once alpha has fallen, the program takes the weight; whether it keeps it to the last
# logged stretch varies from run to run (and from CPU to CPU: the late weights swing
# between the two policies), so the claim is about the hand-over, not the final state.
late = W_train[np.array([alpha.get(f, 1.0) for f in f_w]) < 0.05, 0]
claims.check(
    "after the detour the program takes the weight (inner < 0.5 once alpha < 0.05)",
    lambda: late.size > 0 and late.min() < 0.5,
    have=n_steps,
    need=8_000,
    unit="env steps on FetchReach",
)
display(Markdown(claims.markdown()))

# %% [markdown]
# ## Summary
#
# * SAC with HER learns goal-conditioned Fetch tasks from a sparse reward: relabelling a
#   transition with a goal reached later in its episode turns failures into examples of
#   success.
# * `kgrl_min`'s continuous KIAN trains with the same SAC: $\log\pi$ in the critic target, the
#   actor loss and the temperature loss is the log of (8), and the action is the Gumbel-chosen
#   one, so one loss trains the inner policy, the query and the keys.
# * Reach is a check of the pipeline, not of the paper's claims: those are made on Push, Slide
#   and Pick-and-Place at 1M steps, and the [Results](09_results.md) page compares the stored
#   Fetch runs with the paper's Fig. 3 and Tables 1-2 as they come in.
#
# ## Exercises
#
# 1. Add `kian_naive` (the exact mixture (9)) to `METHODS` and compare its weights with KIAN's.
#    Does the inner policy's mean drift away from the program's suggestion, as Prop. 4.3 predicts?
# 2. Run FetchPush for 80K steps (`PLAN["env"] = "FetchPush-v4"`, hours on a CPU) with
#    `sac`, `kian` and `a2t`. Which of the two programs does KIAN trust, and when? Why can a
#    softmax over unbounded dot products not come back from a weight of $10^{-9}$, and would
#    bounded (cosine) logits, as in the discrete KIAN, change that?
# 3. Replace the knowledge std `e^-1` by 0.05 (`kgrl_min.knowledge.fetch.FetchProgram(std=...)`).
#    Equation (8)'s constant term grows as $\sigma^{-d_a}$: what happens to KIAN's entropy estimate
#    and to the learned $\alpha$?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
