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
# # 2. PPO from scratch
#
# **Overview.** KIAN is an *actor*: it says how to turn a state and a knowledge set into an action
# distribution. It still needs an RL algorithm to learn with. For MiniGrid the paper uses PPO as
# implemented in `rl-starter-files` (App. B.4), and so does `kgrl_min.ppo`. This chapter derives
# the two pieces of PPO that carry the mathematics, generalised advantage estimation (GAE) and the
# clipped surrogate loss, writes each from its definition, and checks that `kgrl_min.ppo` computes
# *exactly* the same numbers: the same advantages on a real rollout, and the same network after a
# full update. Then we train a plain PPO agent (the paper's "RL" baseline) on DoorKey and draw its
# learning curve.
#
# The equations in this chapter are not the paper's (it cites PPO and does not restate it); they
# are those of Schulman et al., *Proximal Policy Optimization Algorithms* (2017) and
# *High-Dimensional Continuous Control Using Generalized Advantage Estimation* (2016).
#
# Libraries: Gymnasium's `SyncVectorEnv` steps 16 copies of the task in lock-step (through
# `kgrl_min.envs.make_vec_env`); PyTorch computes losses and gradients;
# Matplotlib draws the curve.

# %%
# Importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics).
import kgrl_min  # noqa: F401  (scripts/install.sh installs kgrl_min)

import copy
import textwrap
import time
from pathlib import Path

# every seed below goes through seed(): base + KGRL_SEED_OFFSET (default 0)
from kgrl_min.budget import current_budget, seed

T0 = time.perf_counter()
BUDGET = current_budget()

import matplotlib.pyplot as plt
import numpy as np
import torch

from kgrl_min import ppo as kppo
from kgrl_min.actors import make_actor
from kgrl_min.claims import Claims
from kgrl_min.knowledge import KnowledgeSet
from kgrl_min.plotting import book_style, show, width

book_style()
claims = Claims()

torch.set_num_threads(1)
print("budget:", BUDGET)

# %% [markdown]
# ## The setting: a batch of rollouts
#
# PPO alternates two phases. It **collects** $T$ steps in each of $N$ environment copies with the
# current policy $\pi_{\theta_{old}}$, recording observations $s_t$, actions $a_t$, rewards $r_t$,
# the critic's values $V(s_t)$, the log-probabilities $\log \pi_{\theta_{old}}(a_t \mid s_t)$ and
# whether the episode ended at step $t$, $d_t \in \{0, 1\}$. Then it **updates** the actor and
# critic for a few epochs of minibatch gradient steps on that batch. With the paper's settings
# $T = 128$, $N = 16$: 2048 frames per update.
#
# ## Generalised advantage estimation
#
# The advantage $A(s_t, a_t)$ says how much better $a_t$ was than the policy's average in $s_t$.
# GAE estimates it from the one-step temporal-difference errors
#
# $$
# \delta_t = r_t + \gamma\,(1 - d_t)\,V(s_{t+1}) - V(s_t)
# $$
#
# as their exponentially weighted sum, cut at the end of an episode:
#
# $$
# \hat A_t = \sum_{l=0}^{L_t} (\gamma\lambda)^l\, \delta_{t+l},
# \qquad L_t = \text{the steps until the episode ends or the batch does}.
# $$
#
# Past the last step $T-1$ the critic's value of the next state, $V(s_T)$, stands in for the rest.
# $\lambda = 0$ gives the TD error $\delta_t$ itself (low variance, biased by the critic);
# $\lambda = 1$ gives the discounted return minus $V(s_t)$ (unbiased, high variance). The critic
# is trained toward the *returns* $\hat R_t = \hat A_t + V(s_t)$. Like rl-starter-files, an
# episode cut off by the step limit ("truncated") is treated as ended, with no bootstrap.
#
# First the definition, literally: a double sum, no recursion.


# %%
def gae_by_definition(rewards, values, dones, last_value, gamma, lam):
    """Advantages and returns straight from the definition; inputs (T, N) arrays."""
    T, N = rewards.shape
    next_values = np.concatenate([values[1:], last_value[None]])
    delta = rewards + gamma * (1 - dones) * next_values - values
    adv = np.zeros_like(rewards)
    for n in range(N):
        for t in range(T):
            weight = 1.0
            for l in range(t, T):
                adv[t, n] += weight * delta[l, n]
                if dones[l, n]:
                    # the episode ended at step l: nothing after it belongs to a_t
                    break
                weight *= gamma * lam
    return adv, adv + values


# %% [markdown]
# Its properties first, on a toy rollout where we can do the arithmetic: one environment, reward 1
# only at the last step of a 3-step episode, a critic that says 0 everywhere.

# %%
r = np.array([[0.0], [0.0], [1.0]])
v = np.zeros((3, 1))
d = np.array([[0.0], [0.0], [1.0]])
adv, ret = gae_by_definition(r, v, d, np.zeros(1), gamma=0.9, lam=1.0)
# lambda = 1: discounted returns
np.testing.assert_allclose(ret[:, 0], [0.81, 0.9, 1.0])
adv0, _ = gae_by_definition(r, v, d, np.zeros(1), gamma=0.9, lam=0.0)
np.testing.assert_allclose(adv0[:, 0], [0.0, 0.0, 1.0])  # lambda = 0: the TD errors
print("returns with lambda=1:", ret[:, 0], "  advantages with lambda=0:", adv0[:, 0])

# %% [markdown]
# `kgrl_min.ppo.gae` computes the same thing in one backward pass, using
# $\hat A_t = \delta_t + \gamma\lambda\,(1 - d_t)\,\hat A_{t+1}$, which is the double sum
# rearranged. We check it on random rollouts with episode ends scattered through them.

# %%
rng = np.random.default_rng(seed(0))
for trial in range(20):
    T, N = int(rng.integers(1, 40)), int(rng.integers(1, 6))
    r = rng.normal(size=(T, N))
    v = rng.normal(size=(T, N))
    d = (rng.random((T, N)) < 0.15).astype(float)
    last = rng.normal(size=N)
    gamma, lam = rng.uniform(0.8, 1.0), rng.uniform(0.0, 1.0)
    a_def, r_def = gae_by_definition(r, v, d, last, gamma, lam)
    a_lib, r_lib = kppo.gae(*(torch.tensor(x) for x in (r, v, d, last)), gamma, lam)
    np.testing.assert_allclose(a_lib.numpy(), a_def, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(r_lib.numpy(), r_def, rtol=1e-10, atol=1e-10)
print("kgrl_min.ppo.gae == the definition on 20 random rollouts")

# %% [markdown]
# ## The clipped surrogate objective
#
# Write $\rho_t(\theta) = \pi_\theta(a_t \mid s_t) / \pi_{\theta_{old}}(a_t \mid s_t)$ for how much
# more (or less) likely the new policy makes the action taken. A plain policy gradient step would
# maximise $\mathbb{E}_t[\rho_t(\theta)\,\hat A_t]$; PPO takes several steps on the same batch
# and so must stop the policy from drifting far from the one that collected it. It maximises
#
# $$
# L^{CLIP}(\theta) = \mathbb{E}_t\Big[\min\big(\rho_t(\theta)\,\hat A_t,\;
# \operatorname{clip}(\rho_t(\theta), 1-\epsilon, 1+\epsilon)\,\hat A_t\big)\Big],
# $$
#
# which gives no reward for pushing $\rho_t$ beyond $1 \pm \epsilon$ in the direction the
# advantage favours. rl-starter-files (and so the paper) also clip the critic's change,
#
# $$
# L^{V} = \mathbb{E}_t\Big[\max\big((V_\theta(s_t) - \hat R_t)^2,\;
# (V_{old}(s_t) + \operatorname{clip}(V_\theta(s_t) - V_{old}(s_t), -\epsilon, \epsilon) - \hat R_t)^2\big)\Big],
# $$
#
# and add an entropy bonus $H(\pi_\theta(\cdot \mid s_t))$. The loss minimised is
#
# $$
# \mathcal{L} = -L^{CLIP} + c_V\, L^{V} - c_H\, \mathbb{E}_t\big[H(\pi_\theta(\cdot \mid s_t))\big],
# \qquad \epsilon = 0.2,\; c_V = 0.5,\; c_H = 0.01 .
# $$
#
# For KIAN, $\pi_\theta$ is the *fused* distribution of Chapter 4, so the entropy bonus is that of
# the fused policy; this is where the paper's entropy-imbalance argument bites.


# %%
def ppo_loss(
    probs, values, actions, old_logp, old_values, adv, ret, clip=0.2, c_v=0.5, c_h=0.01
):
    """The PPO loss above for one minibatch; ``probs`` (B, A) is the policy."""
    logp_all = probs.clamp_min(1e-12).log()
    logp = logp_all.gather(1, actions[:, None]).squeeze(1)
    entropy = -(probs * logp_all).sum(-1)
    ratio = (logp - old_logp).exp()
    l_clip = torch.min(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv).mean()
    v_clip = old_values + (values - old_values).clamp(-clip, clip)
    l_v = torch.max((values - ret) ** 2, (v_clip - ret) ** 2).mean()
    return -l_clip + c_v * l_v - c_h * entropy.mean()


# %% [markdown]
# Two checks of what clipping means. At $\theta = \theta_{old}$ the ratio is 1, and the gradient
# of $L^{CLIP}$ is the plain policy gradient $\mathbb{E}_t[\nabla \log \pi_\theta(a_t \mid s_t)\,\hat A_t]$.
# Once an action with a positive advantage has become more than $1 + \epsilon$ times likelier,
# its sample contributes no gradient at all.

# %%
torch.manual_seed(seed(0))
logits = torch.randn(5, 4, requires_grad=True)
actions = torch.tensor([0, 1, 2, 3, 0])
# sample 0 took its least likely action (probability at most 1/4), so that the step
# below makes it more than 1 + eps times likelier whatever the seed
actions[0] = logits[0].argmin()
adv = torch.tensor([1.0, -0.5, 2.0, 0.3, -1.0])
old_logp = torch.log_softmax(logits, -1).gather(1, actions[:, None]).squeeze(1).detach()
zeros = torch.zeros(5)

loss = ppo_loss(
    torch.softmax(logits, -1), zeros, actions, old_logp, zeros, adv, zeros, c_h=0.0
)
(g_ppo,) = torch.autograd.grad(loss, logits)
pg = -(
    torch.log_softmax(logits, -1).gather(1, actions[:, None]).squeeze(1) * adv
).mean()
(g_pg,) = torch.autograd.grad(pg, logits)
torch.testing.assert_close(g_ppo, g_pg)
print("at theta_old, the PPO gradient == the policy gradient")

far = logits.detach().clone()
# sample 0's action (advantage +1) now much likelier than when it was collected: with
# p <= 1/4 before, the ratio e^3 / (1 - p + p e^3) is at least 3.4
far[0, actions[0]] += 3.0
far.requires_grad_(True)
loss = ppo_loss(
    torch.softmax(far, -1), zeros, actions, old_logp, zeros, adv, zeros, c_h=0.0
)
(g,) = torch.autograd.grad(loss, far)
ratio0 = (torch.log_softmax(far, -1)[0, actions[0]] - old_logp[0]).exp().item()
assert ratio0 > 1.2 and torch.all(g[0] == 0), (ratio0, g[0])
print(
    f"ratio {ratio0:.2f} > 1 + eps: that sample's gradient is exactly {g[0].tolist()}"
)

# %% [markdown]
# ## Our derivation against `kgrl_min.ppo`, on a real rollout
#
# `kgrl_min.ppo.PPO` owns the vector env, the actor and the buffers. We let it collect one rollout
# with a fresh plain actor on Empty-Random-5x5 (short episodes, so the rollout holds many episode
# ends), and check two things:
#
# 1. the advantages it computed equal `gae_by_definition` on its own buffers;
# 2. one full update (4 epochs of minibatches of 256, Adam, gradient-norm clipping at 0.5), done
#    by `kgrl_min` and by the loop below written from the equations, produce the same network,
#    when both draw the same minibatch permutations.

# %%
cfg = kppo.PPOConfig()
print(textwrap.fill(repr(cfg), width=88, subsequent_indent="    "))
torch.manual_seed(seed(0))
actor = make_actor("ppo", 7)
algo = kppo.PPO(
    "MiniGrid-Empty-Random-5x5-v0", actor, KnowledgeSet(), cfg, seed=seed(0)
)
adv_lib, ret_lib = algo.collect()
b = algo.buf
with torch.no_grad():
    last_v = actor.value(torch.from_numpy(algo.obs))
adv_def, ret_def = gae_by_definition(
    b.rewards.double().numpy(),
    b.values.double().numpy(),
    b.dones.double().numpy(),
    last_v.double().numpy(),
    cfg.gamma,
    cfg.gae_lambda,
)
np.testing.assert_allclose(adv_lib.numpy(), adv_def, atol=1e-5)
assert b.dones.sum() > 0
print(
    f"rollout: {tuple(b.rewards.shape)} steps x envs, "
    f"{int(b.dones.sum())} episode ends, "
    f"advantages match the definition"
)


# %%
def update_from_scratch(actor, buf, adv, ret, cfg):
    """One PPO update written from the equations above."""
    opt = torch.optim.Adam(actor.parameters(), lr=cfg.lr, eps=cfg.adam_eps)
    n = buf.actions.numel()
    obs, acts = buf.obs.reshape(n, 7, 7, 3), buf.actions.reshape(n)
    old_logp, old_v = buf.logprobs.reshape(n), buf.values.reshape(n)
    adv, ret = adv.reshape(n), ret.reshape(n)
    for _ in range(cfg.epochs):
        order = torch.randperm(n)
        for i in range(0, n, cfg.batch_size):
            mb = order[i : i + cfg.batch_size]
            probs, values, _ = actor(obs[mb], None)
            loss = ppo_loss(
                probs,
                values,
                acts[mb],
                old_logp[mb],
                old_v[mb],
                adv[mb],
                ret[mb],
                cfg.clip,
                cfg.vf_coef,
                cfg.ent_coef,
            )
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(actor.parameters(), cfg.max_grad_norm)
            opt.step()


ours = copy.deepcopy(actor)
before = copy.deepcopy(actor.state_dict())
torch.manual_seed(seed(123))
stats = algo.update(adv_lib, ret_lib)  # kgrl_min
torch.manual_seed(seed(123))
update_from_scratch(ours, b, adv_lib, ret_lib, cfg)  # this chapter
algo.close()

moved = max((actor.state_dict()[k] - before[k]).abs().max().item() for k in before)
gap = max(
    (actor.state_dict()[k] - ours.state_dict()[k]).abs().max().item() for k in before
)
print(
    f"parameters moved by up to {moved:.2e}; "
    f"kgrl_min vs from-scratch differ by at most {gap:.2e}"
)
print(
    "kgrl_min's update statistics:",
    ", ".join(f"{k} {float(v):.4f}" for k, v in stats.items()),
)
assert moved > 1e-3 and gap < 1e-5

# %% [markdown]
# ## A run: plain PPO on DoorKey-5x5
#
# Now the real thing with `kgrl_min.ppo.train`, which repeats collect-and-update and returns one
# row per update. The curve shows the **running mean return**: the mean return of the episodes
# that ended during the update (rl-starter-files' measure, and the paper's). DoorKey-5x5 is the
# paper's 75K-frame task; the tutorial budget runs a little longer, to give a plateau room to
# show. One run is an illustration: what it happens to do depends on its seed (and, without
# `kgrl_min`'s numeric pins, on the CPU). Whether PPO *learns* the task is a claim about many
# seeds, checked below on the paper-scale runs stored in `results/`.

# %%
ENV = "MiniGrid-DoorKey-5x5-v0"
RUN = {
    "smoke": dict(frames=2 * 2048, seeds=[seed(0)]),
    "tutorial": dict(frames=100_000, seeds=[seed(0)]),
    "paper": dict(frames=75_000, seeds=[seed(s) for s in range(10)]),
}[BUDGET]
histories = {}
for s in RUN["seeds"]:
    t = time.perf_counter()
    _, histories[s], _ = kppo.train(ENV, "ppo", RUN["frames"], seed=s, progress=False)
    h = histories[s]
    print(
        f"seed {s}: {h[-1]['frames']} frames in {time.perf_counter() - t:.0f} s "
        f"({h[-1]['fps']:.0f} frames/s), "
        f"last running mean return {h[-1]['return_mean']:.3f}"
    )

# %%
fig, ax = plt.subplots(figsize=(width(0.9), 3.6))
for s, h in histories.items():
    ax.plot(
        [row["frames"] for row in h],
        [row["return_mean"] for row in h],
        marker="." if len(h) < 10 else None,
        label=f"seed {s}" if len(histories) <= 3 else None,
        alpha=0.8,
    )
ax.set_xlabel("frames")
ax.set_ylabel("running mean return")
ax.set_title(f"PPO on {ENV} ({BUDGET} budget)")
ax.set_ylim(-0.02, 1.0)
if len(histories) <= 3:
    ax.legend()
show(
    fig,
    f"Plain PPO on DoorKey-5x5: running mean return per 2,048-frame update, "
    f"{RUN['frames']:,} frames, {len(RUN['seeds'])} seed(s) ({BUDGET} budget). "
    "Gaps: updates before 16 episodes had finished.",
)

# what holds for every run: one row per 2048-frame update, finite losses
for h in histories.values():
    assert [row["frames"] for row in h] == [2048 * (i + 1) for i in range(len(h))]
    assert all(
        np.isfinite([row["policy_loss"], row["value_loss"], row["entropy"]]).all()
        for row in h
    )


def best_late(returns) -> float:
    """The best running mean return over the last 10 updates (NaN: none finite)."""
    late = [r for r in returns[-10:] if np.isfinite(r)]
    return max(late) if late else np.nan


# "PPO learns DoorKey-5x5" is a claim about seeds: it is tested on 3 or more runs of
# 60K frames or more (the stored runs below first pass 0.9 after about 35K-60K frames).
best = [best_late([r["return_mean"] for r in h]) for h in histories.values()]
print("best running mean return over the last 10 updates, per seed:", np.round(best, 3))
CLAIM = "PPO learns DoorKey-5x5 (median over seeds, best of the last 10 updates > 0.8)"
claims.check(
    CLAIM + ": this build's runs",
    # NaN (no finished episode late in a run) counts as a failure of that seed
    lambda: np.median(np.nan_to_num(best, nan=0.0)) > 0.8,
    have=min(h[-1]["frames"] for h in histories.values())
    if len(histories) >= 3
    else 0,
    need=60_000,
    unit="frames per run (with 3+ seeds)",
    detail=f"median {np.median(best):.3f}",
)

# %% [markdown]
# The same claim on the paper-scale runs of the sweep runner's `fig3` experiment, stored in
# `results/` (data, not runs of this build: their seeds are the stored ones, whatever
# `KGRL_SEED_OFFSET` says).

# %%
from kgrl_min.lab import runs as lab_runs, stats as lab_stats

RESULTS = Path(kgrl_min.__file__).resolve().parents[1] / "results"
stored = [
    r
    for r in lab_runs.load_runs(RESULTS, "fig3", task="DoorKey-5x5", method="ppo")
    if "return_mean" in r["metrics"]
]
# NaN-safe: a run with no finite running mean in its last 10 updates counts as 0
stored_best = [
    np.nan_to_num(best_late(list(r["metrics"]["return_mean"])), nan=0.0)
    for r in stored
]
stored_reach = [lab_stats.frames_to(r, 0.9) for r in stored]
print(f"stored fig3 PPO runs on DoorKey-5x5: {len(stored)}")
if stored:
    for line in (
        "source: " + lab_stats.curve_source(stored),
        f"best of the last 10 updates: {np.round(stored_best, 3).tolist()}",
        f"frames to 0.9: {['never' if np.isinf(x) else int(x) for x in stored_reach]}",
    ):
        print(textwrap.fill(line, width=88, initial_indent="    ",
                            subsequent_indent="        "))
claims.check(
    CLAIM + ": the stored fig3 runs",
    lambda: np.median(stored_best) > 0.8,
    have=len(stored),
    need=3,
    unit="stored seeds",
    detail=f"median {np.median(stored_best):.3f} over {len(stored)} seeds"
    if stored
    else "",
)

# %% [markdown]
# How the run went, in numbers from the run itself (and from the stored runs):

# %%
from IPython.display import Markdown, display


def first_at(h, level):
    return next((r["frames"] for r in h if r["return_mean"] >= level), None)


s0 = RUN["seeds"][0]
h0 = histories[s0]
lift, solved = first_at(h0, 0.1), first_at(h0, 0.9)
if solved is not None:
    text = (
        f"With seed {s0} the running mean return first reached 0.1 after "
        f"{lift:,} frames and 0.9 after {solved:,} frames: "
        f"{lift / solved:.0%} of the frames it took to reach 0.9 went by before the "
        "return left the floor. Until random exploration finds the key, the door "
        "*and* the goal in one episode, there is no reward to learn from."
    )
elif lift is not None:
    text = (
        f"With seed {s0} the running mean return first reached 0.1 after "
        f"{lift:,} frames and did not reach 0.9 within {h0[-1]['frames']:,} frames."
    )
else:
    text = (
        f"With seed {s0}, in {h0[-1]['frames']:,} frames ({BUDGET} budget), the "
        "running mean return never reached 0.1: random exploration had not yet found "
        "the key, the door *and* the goal often enough."
        + (" Run the chapter at the `tutorial` budget to see more." if BUDGET == "smoke"
           else "")
    )
reached = [x for x in stored_reach if np.isfinite(x)]
if stored:
    text += (
        f" In the {len(stored)} stored paper-scale runs, {len(reached)} reached 0.9"
        + (
            f", after {int(min(reached)):,} to {int(max(reached)):,} frames "
            f"(median {int(np.median(reached)):,})."
            if reached
            else "."
        )
    )
display(
    Markdown(
        text + " Those first flat frames are what knowledge should save: "
        "Chapter 5 puts KIAN on the same task."
    )
)
display(Markdown(claims.markdown()))

# %% [markdown]
# ## Summary
#
# * GAE is an exponentially weighted sum of TD errors, cut at episode ends;
#   `kgrl_min.ppo.gae`'s backward recursion equals the double sum.
# * PPO's clipped ratio gives the plain policy gradient at the start of an update and no gradient
#   once a sample's ratio has left $[1-\epsilon, 1+\epsilon]$ in its favoured direction.
# * `kgrl_min.ppo.PPO.update` and the loop written here from the equations give the same network.
# * Plain PPO learns DoorKey-5x5 after a flat start: a claim about seeds, checked on the
#   stored paper-scale runs (the table above says with how many); the live run illustrates it.
#
# ## Exercises
#
# 1. Set `gae_lambda` to 0 and to 1 in `PPOConfig` and train again. Which learns faster here?
# 2. rl-starter-files does not normalise advantages; many PPO codes do. Add it to
#    `update_from_scratch` and compare learning curves over three seeds.
# 3. Count, in one update, the share of samples whose ratio ends outside $[0.8, 1.2]$. How does it
#    change with the number of epochs?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
