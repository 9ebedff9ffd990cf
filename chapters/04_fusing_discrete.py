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
# # 4. Fusing discrete policies
#
# **Overview.** Chapter 3 produced weights $\hat w_{t,e}$. This chapter turns weights and policies
# into one action distribution. The obvious way, a weighted average (eq. 3), has a flaw the paper
# calls **entropy imbalance** (Prop. 4.1): an agent that is rewarded for entropy, as PPO's entropy
# bonus does, is pushed to put its weight on whichever policies are closest to uniform, such as its
# own untrained inner policy, and so to ignore the knowledge wherever the knowledge has an opinion. We show this with numbers on real
# MiniGrid states, then build the paper's fix (eqs. 5-7), show why it removes the push, assemble
# KIAN's complete discrete actor from scratch and check it is `kgrl_min`'s, and end with a short
# training run that compares the two fusions.
#
# Libraries: PyTorch (networks, autograd), `kgrl_min` for the environment, the knowledge set and
# the reference actor, Matplotlib for plots.

# %%
# Importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics).
import kgrl_min  # noqa: F401  (scripts/install.sh installs kgrl_min)

import time

# every seed below goes through seed(): base + KGRL_SEED_OFFSET (default 0)
from kgrl_min.budget import current_budget, seed

T0 = time.perf_counter()
BUDGET = current_budget()

import matplotlib.pyplot as plt
import numpy as np
import torch
from torch import nn

from kgrl_min.actors import fuse_discrete, make_actor
from kgrl_min.claims import Claims, early_and_late, history, paper_verdict
from kgrl_min.actors.kian import INNER
from kgrl_min.envs import make_env
from kgrl_min.knowledge import knowledge_for
from kgrl_min.plotting import book_style, show, width
from kgrl_min.ppo import knowledge_tensor

book_style()

torch.set_num_threads(1)
print("budget:", BUDGET)


def entropy(p):
    return -(p * p.clamp_min(1e-12).log()).sum(-1)


# %% [markdown]
# ## The weighted average, eq. (3)
#
# With $d_a$ discrete actions every policy is a point of the probability simplex
# $\Delta^{d_a}$, and the natural fusion is
#
# $$
# \pi(\cdot \mid \mathbf{s}_t) = \hat w_{in}\, \pi_{in}(\cdot \mid \mathbf{s}_t)
# + \sum_{j=1}^{n} \hat w_{g_j}\, \pi_{g_j}(\cdot \mid \mathbf{s}_t).
# \tag{3}
# $$
#
# An action is then sampled from $\pi$, and PPO's loss uses $\log \pi(a_t \mid \mathbf{s}_t)$ and the
# entropy $H(\pi(\cdot \mid \mathbf{s}_t))$ of this fused distribution.


# %%
def fuse_naive(inner, knowledge, w_hat):
    """Eq. (3). inner (B, A); knowledge (B, K, A); w_hat (B, 1 + K), inner first."""
    return w_hat[:, :1] * inner + (w_hat[:, 1:, None] * knowledge).sum(1)


torch.manual_seed(seed(0))
inner = torch.softmax(torch.randn(4, 7), -1)
knowledge = torch.softmax(3 * torch.randn(4, 3, 7), -1)
w_hat = torch.softmax(torch.randn(4, 4), -1)
fused = fuse_naive(inner, knowledge, w_hat)
torch.testing.assert_close(fused.sum(-1), torch.ones(4))
torch.testing.assert_close(fused, fuse_discrete(inner, knowledge, w_hat, None))
print("eq. (3) == kgrl_min.actors.fuse_discrete(beta=None)")

# %% [markdown]
# ## Entropy imbalance, measured
#
# **Proposition 4.1** (as the paper states it). If $\pi = \sum_j \hat w_j \pi_j$ as in (3), the
# entropy of $\pi$ is maximised, and $\lVert \pi_1 \rVert_\infty \ll \lVert \pi_j \rVert_\infty$ for
# all $j \neq 1$, then $\hat w_1 \to 1$.
#
# The appendix checks this symbolically and finds it **false as stated**, with counterexamples,
# and proves corrected versions; the message that survives is that maximising the entropy favours
# a policy that is close to uniform in absolute terms
# ([Prop. 4.1, entropy imbalance](../proofs/prop_4_1_entropy_imbalance_discrete.md)). That
# weaker form is all the argument below needs.
#
# In KIAN the most uniform policies are the untrained inner policy (a fresh network outputs nearly
# uniform probabilities) and any rule that has *no opinion* in the state (exactly uniform). A rule
# that has an opinion puts all its mass on one to three actions. Let us take real DoorKey states,
# the task's three rules and the inner policy of a freshly built KIAN, and ask: *which weights
# maximise the entropy of the fused policy?* We parameterise the weights by free logits, as the
# attention does, and follow the entropy's gradient, the direction PPO's entropy bonus pushes.

# %%
ENV = "MiniGrid-DoorKey-5x5-v0"
kset = knowledge_for(ENV)
rng = np.random.default_rng(seed(0))
env = make_env(ENV, seed=seed(0))
o, views = env.reset(seed=seed(0))[0], []
while len(views) < 256:
    views.append(o)
    o, _, term, trunc, _ = env.step(int(rng.integers(7)))
    if term or trunc:
        o = env.reset()[0]
obs = torch.from_numpy(np.stack(views))
know = knowledge_tensor(kset, obs.numpy(), 7)
# (B, K): which rules speak
opinion = ~torch.isclose(know, torch.full_like(know, 1 / 7)).all(-1)
states = opinion.any(1)  # states where at least one rule has an opinion
print(
    f"{int(states.sum())} of {len(obs)} states have at least one rule "
    "with an opinion;\n"
    f"per rule: {dict(zip(kset.names, opinion.sum(0).tolist()))}"
)

torch.manual_seed(seed(0))
kian = make_actor("kian", 7, kset.names)
with torch.no_grad():
    _, _, ex = kian(obs, know)
inner = ex["inner_probs"]
print(
    f"entropy (nats): fresh inner policy {entropy(inner).mean():.3f}, "
    "rules with an opinion "
    f"{entropy(know)[opinion].mean():.3f}, uniform {np.log(7):.3f}"
)


def maximise_entropy(fuse, steps, extra=()):
    """Gradient ascent on the mean fused entropy over free weight logits (and any
    extra params).

    Returns a trace of the mean total weight on rules *with an opinion*, per step."""
    # start: equal weights
    logits = torch.zeros(len(obs), 1 + len(kset), requires_grad=True)
    opt = torch.optim.Adam([logits, *extra], lr=0.05)
    trace = []
    for _ in range(steps):
        w_hat = torch.softmax(logits, -1)
        h = entropy(fuse(w_hat))[states].mean()
        opt.zero_grad()
        (-h).backward()
        opt.step()
        trace.append((w_hat[:, 1:] * opinion).sum(1)[states].mean().item())
    return torch.softmax(logits, -1).detach(), trace


STEPS = 300 if BUDGET == "smoke" else 1000
w_naive, trace_naive = maximise_entropy(lambda w: fuse_naive(inner, know, w), STEPS)
print(
    "naive fusion: weight on rules with an opinion "
    f"{trace_naive[0]:.3f} -> {trace_naive[-1]:.3f} "
    f"after {STEPS} ascent steps;\ninner weight now {w_naive[states, 0].mean():.3f}"
)
# Prop. 4.1: the entropy maximiser drops every opinionated rule (a toy optimisation:
# at most 0.02 left at KGRL_SEED_OFFSET 0-5, at 300 and at 1000 steps)
assert trace_naive[-1] < 0.05

# %% [markdown]
# Starting from equal weights, pure entropy ascent takes the weight away from every rule that has
# an opinion and hands it to the most uniform policies: the inner one and the rules that have
# nothing to say. A rule is trusted by the entropy term exactly when it is useless. In training the
# entropy bonus is only one term of the loss, but it pushes this way in every state and at every
# step, from the very start, when the advantages are still noise.
#
# ## The modified fusion, eqs. (5)-(7)
#
# The paper keeps the inner policy as it is, because its uniformity is useful for exploration,
# and instead makes the *external* policies' entropy adjustable:
#
# $$
# \pi(\cdot \mid \mathbf{s}_t) = \hat w_{t,in}\, \pi_{in}(\cdot \mid \mathbf{s}_t)
# + \sum_{j=1}^{n} \hat w_{t,g_j}\, \operatorname{softmax}\big(\beta_{t,g_j}\, \pi_{g_j}(\cdot \mid \mathbf{s}_t)\big),
# \tag{5}
# $$
#
# $$
# w_{t,in} = \frac{\Phi(\mathbf{s}_t) \cdot \mathbf{k}_{in}}{\lVert \Phi(\mathbf{s}_t) \rVert_2 \lVert \mathbf{k}_{in} \rVert_2},
# \qquad
# w_{t,g_j} = \frac{\Phi(\mathbf{s}_t) \cdot \mathbf{k}_{g_j}}{\lVert \Phi(\mathbf{s}_t) \rVert_2 \lVert \mathbf{k}_{g_j} \rVert_2},
# \tag{6}
# $$
#
# $$
# \beta_{t,g_j} = \lVert \Phi(\mathbf{s}_t) \rVert_2\, \lVert \mathbf{k}_{g_j} \rVert_2 .
# \tag{7}
# $$
#
# The idea in one line: the cosine (6) keeps only the *directions* of query and key for the weights,
# and the *lengths* it divides out come back as the inverse temperature $\beta$ (7) of each rule's
# softmax. A short query or key makes $\operatorname{softmax}(\beta \pi_g)$ nearly uniform, a long
# one keeps the rule sharp. How sharp, for a rule that suggests a single action out of $d_a$:
# its largest probability becomes $e^{\beta} / (e^{\beta} + d_a - 1)$.


# %%
def fuse_modified(inner, knowledge, w_hat, beta):
    """Eq. (5). beta (B, K): each rule goes through softmax(beta * pi_g) first."""
    sharpened = torch.softmax(beta[..., None] * knowledge, dim=-1)
    return w_hat[:, :1] * inner + (w_hat[:, 1:, None] * sharpened).sum(1)


beta = torch.rand(4, 3) * 5
torch.testing.assert_close(
    fuse_modified(inner[:4], know[:4], w_hat, beta),
    fuse_discrete(inner[:4], know[:4], w_hat, beta),
)
print("eq. (5) == kgrl_min.actors.fuse_discrete(beta=...)")

one_rule = torch.zeros(1, 7)
one_rule[0, 2] = 1.0  # "forward", and nothing else
betas = torch.linspace(0, 12, 61)
sharp = torch.softmax(betas[:, None] * one_rule, -1)
e_beta = np.exp(betas.numpy())
np.testing.assert_allclose(sharp[:, 2].numpy(), e_beta / (e_beta + 6), rtol=1e-5)
fig, ax = plt.subplots(figsize=(width(0.8), 3))
ax.plot(betas, entropy(sharp), label="entropy of softmax($\\beta\\,\\pi_g$)")
ax.axhline(np.log(7), ls=":", color="k", lw=1, label="$\\log 7$ (uniform)")
ax.set_xlabel("$\\beta$")
ax.set_ylabel("nats")
ax.legend()
ax.set_title("A one-action rule after the softmax of eq. (5)")
show(
    fig,
    "Entropy of a one-action rule after the softmax of eq. (5), as a function of "
    "$\\beta$ (exact computation, no training; the same at every budget).",
)

# %% [markdown]
# Note also what eq. (5) does to a rule with *no opinion*: a uniform $\pi_g$ stays exactly uniform
# for every $\beta$. And it changes what a rule means: the softmax of a one-hot vector is never
# one-hot; at $\beta = 1$ it gives the suggested action only $e / (e + 6) \approx 0.31$ of the mass.
#
# What is $\beta$ in a freshly built KIAN? The keys start as $\mathcal{N}(0, I_8)$ vectors (norm
# about $\sqrt 8 \approx 2.8$), but the query is the output of a freshly initialised layer and is
# short, so $\beta = \lVert \Phi \rVert \lVert \mathbf{k} \rVert$ starts small (the cell below
# prints it; it depends on the seed) and the rules enter the mixture flattened: at $\beta = 1$ a
# one-action rule keeps only 0.31 of its mass on its action. The flatter the rules, the closer
# they are to the inner policy, and the less the entropy bonus has to gain by moving weight. We
# measure the entropy's gradient with respect to the weight logits, in the same states, for both
# fusions.

# %%
with torch.no_grad():
    hidden = kian.inner_hidden(kian.encoder(obs))
    # cosine scores (eq. 6) and betas (eq. 7) of the fresh actor
    w0, _, beta0 = kian.attention(hidden)
mean_beta = dict(zip(kset.names, beta0.mean(0).tolist()))
print(f"fresh KIAN: query norm {kian.query(hidden).norm(dim=1).mean():.3f}")
print("mean beta per rule:", ", ".join(f"{k} {v:.3f}" for k, v in mean_beta.items()))
h_soft = entropy(torch.softmax(beta0[..., None] * know, -1))[opinion].mean()
print(
    f"entropy of rules with an opinion: as given {entropy(know)[opinion].mean():.3f},\n"
    f"after softmax(beta pi_g) {h_soft:.3f}; inner {entropy(inner).mean():.3f}"
)

grads = {}
for name, fuse in (
    ("naive, eq. (3)", lambda lg: fuse_naive(inner, know, torch.softmax(lg, -1))),
    (
        "modified, eq. (5)",
        lambda lg: fuse_modified(inner, know, torch.softmax(lg, -1), beta0),
    ),
):
    lg = w0.clone().requires_grad_(True)
    (g,) = torch.autograd.grad(entropy(fuse(lg))[states].mean(), lg)
    grads[name] = g[states].norm(dim=1).mean().item()
    print(f"{name:18}: mean |dH/d(weight logits)| = {grads[name]:.2e}")
ratio = grads["naive, eq. (3)"] / grads["modified, eq. (5)"]
print(
    f"the entropy term pushes the weights {ratio:.0f} times harder "
    "with the naive fusion"
)
# The push is weaker with the modified fusion at every seed checked (KGRL_SEED_OFFSET
# 0-39: by a factor of 2.6 or more); by how much depends on the initial beta (from 3 to
# 140 there), so only the direction is asserted.
assert ratio > 1

from IPython.display import Markdown, display

b_lo, b_hi = min(mean_beta.values()), max(mean_beta.values())
display(
    Markdown(
        "At the start of training, where the imbalance does its damage, the entropy "
        f"bonus's push on the weights is {ratio:.0f} times weaker with the modified "
        f"fusion in this fresh KIAN, whose mean $\\beta$ per rule lies between "
        f"{b_lo:.2f} and {b_hi:.2f}. By how much depends on the initial $\\beta$, and "
        "so on the seed: the shorter the query and keys, the flatter the rules and the "
        "weaker the push. The price is visible too: flattened rules barely steer the "
        "action at first, so KIAN must *learn* to lengthen its query and keys where a "
        "rule is worth following; that is the reward's job, through $\\beta$."
    )
)

# %% [markdown]
# Does the modified fusion remove the push altogether? No. Run the same pure entropy ascent again,
# now letting $\beta$ move too (it is a function of the query's and keys' lengths, which the learner
# controls): the entropy reaches its maximum, and weight still drains from the opinionated rules,
# only more slowly, because flattening a rule and abandoning it now both raise the entropy.

# %%
log_beta = beta0.clone().log().requires_grad_(True)
w_mod, trace_mod = maximise_entropy(
    lambda w: fuse_modified(inner, know, w, log_beta.exp()), STEPS, extra=(log_beta,)
)
h_mod = (
    entropy(fuse_modified(inner, know, w_mod, log_beta.exp().detach()))[states]
    .mean()
    .item()
)
h_naive = entropy(fuse_naive(inner, know, w_naive))[states].mean().item()
print(
    "modified fusion: weight on rules with an opinion "
    f"{trace_mod[0]:.3f} -> {trace_mod[-1]:.3f}; "
    f"\nentropy {h_mod:.4f} (naive reached {h_naive:.4f}; log 7 = {np.log(7):.4f})"
)

fig, ax = plt.subplots(figsize=(width(0.85), 3.2))
ax.plot(trace_naive, label="eq. (3), naive")
ax.plot(trace_mod, label="eq. (5), modified, $\\beta$ free")
ax.set_xlabel("entropy-ascent step")
ax.set_ylabel("weight on rules with an opinion")
ax.set_ylim(0, None)
ax.legend()
ax.set_title("Where pure entropy maximisation sends the weights")
show(
    fig,
    f"Weight on the rules with an opinion during {STEPS} steps of pure entropy "
    f"ascent, naive fusion (3) against the modified fusion (5) with $\\beta$ free "
    f"({BUDGET} budget; no environment interaction).",
)
# toy optimisations, checked at KGRL_SEED_OFFSET 0-5 at both step counts: the modified
# fusion reaches at least the naive one's entropy, drains more slowly early on, and
# still drains (to a quarter of its start or less)
assert h_mod >= h_naive - 1e-4
i = int(0.1 * STEPS)
assert trace_mod[i] > trace_naive[i]  # slower to drain early on
assert trace_mod[-1] < 0.5 * trace_mod[0]  # but it drains

# %% [markdown]
# So the modification is a matter of degree, which is how the paper puts it ("alleviate"): the
# entropy term can now be satisfied by flattening the rules, and at initialisation it is nearly
# silent about the weights, but left alone with nothing else to optimise it would still drain them.
#
# ## KIAN's discrete actor, assembled
#
# All the pieces, in one module, following App. B.3:
#
# * **encoder**: three 2 x 2 convolutions (3 $\to$ 16, max-pool, 16 $\to$ 32, 32 $\to$ 64) turn the
#   7 x 7 x 3 view into 64 features (the rl-starter-files encoder);
# * **inner actor**: 64 $\to$ 64 tanh $\to$ $d_a$ logits, softmax;
# * **query**: a linear layer from the inner actor's 64 hidden units to $d_k = 8$;
# * **keys**: one $d_k$ vector per policy, by name, inner included;
# * **critic**: 64 $\to$ 64 tanh $\to$ 1 (PPO's value function, not part of the fusion).
#
# The module and parameter names are chosen to match `kgrl_min`'s, so that we can load its
# parameters into ours and compare the outputs.


# %%
class KIANFromScratch(nn.Module):
    def __init__(self, n_actions, names, d_k=8, fusion="modified"):
        super().__init__()
        self.names, self.fusion = list(names), fusion
        self.encoder = nn.Module()
        self.encoder.conv = nn.Sequential(
            nn.Conv2d(3, 16, 2),
            nn.ReLU(),
            nn.MaxPool2d(2),
            nn.Conv2d(16, 32, 2),
            nn.ReLU(),
            nn.Conv2d(32, 64, 2),
            nn.ReLU(),
        )
        self.critic = nn.Sequential(nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 1))
        self.inner_hidden = nn.Sequential(nn.Linear(64, 64), nn.Tanh())
        self.inner_logits = nn.Linear(64, n_actions)
        self.query = nn.Linear(64, d_k)
        self.knowledge_keys = nn.ParameterDict(
            {n: nn.Parameter(torch.randn(d_k)) for n in [INNER, *self.names]}
        )

    def forward(self, obs, knowledge):
        z = self.encoder.conv(obs.permute(0, 3, 1, 2).float()).flatten(1)  # (B, 64)
        h = self.inner_hidden(z)
        inner = torch.softmax(self.inner_logits(h), -1)  # pi_in
        u = self.query(h)  # Phi(s)
        keys = torch.stack([self.knowledge_keys[n] for n in [INNER, *self.names]])
        norms = u.norm(dim=1, keepdim=True) * keys.norm(dim=1)  # ||Phi|| ||k_e||
        w = (u @ keys.T) / norms  # eq. (6)
        w_hat = torch.softmax(w, -1)  # eq. (2)
        if self.fusion == "modified":
            # eqs. (5), (7)
            probs = fuse_modified(inner, knowledge, w_hat, norms[:, 1:])
        else:
            probs = fuse_naive(inner, knowledge, w_hat)  # eq. (3)
        return probs, self.critic(z).squeeze(-1), w_hat


for method, fusion in (("kian", "modified"), ("kian_naive", "naive")):
    torch.manual_seed(seed(3))
    lib = make_actor(method, 7, kset.names)
    ours = KIANFromScratch(7, kset.names, fusion=fusion)
    ours.load_state_dict(lib.state_dict())  # strict: the same parameters, name for name
    p_lib, v_lib, e_lib = lib(obs, know)
    p_ours, v_ours, w_ours = ours(obs, know)
    torch.testing.assert_close(p_ours, p_lib)
    torch.testing.assert_close(v_ours, v_lib)
    torch.testing.assert_close(w_ours, e_lib["w_hat"])
    print(
        f"{method:10} ({fusion} fusion): from scratch == kgrl_min on {len(obs)} states"
    )

# %% [markdown]
# ## A run: naive against modified fusion under PPO
#
# Does the imbalance show up in real training? We train both fusions with `kgrl_min.ppo.train`
# on DoorKey-5x5 (PPO, entropy coefficient 0.01, the paper's settings) and record, per update, the
# mean weight each policy received over the rollout (`kgrl_min` logs it as `w_inner`, `w_<rule>`).
# The full ablation, over seeds and tasks, is the paper's Fig. 5; here it is one seed per fusion,
# so read the curves as an illustration, not a measurement of the effect's size: what one run
# does depends on its seed, and nothing is asserted about it. The claims are checked on the
# paper-scale runs of both fusions stored in `results/`, after the live run.

# %%
from kgrl_min.ppo import train

FRAMES = {"smoke": 2048, "tutorial": 60_000, "paper": 75_000}[BUDGET]
RUN_SEED = seed(0)
runs = {}
for method in ("kian_naive", "kian"):
    t = time.perf_counter()
    _, hist, _ = train(ENV, method, FRAMES, seed=RUN_SEED, progress=False)
    runs[method] = hist
    print(
        f"{method:10}: {hist[-1]['frames']} frames in {time.perf_counter() - t:.0f} s, "
        f"last running mean return {hist[-1]['return_mean']:.3f},\n"
        f"            last inner weight {hist[-1]['w_inner']:.3f}"
    )

# %%
fig, axes = plt.subplots(2, 1, figsize=(width(), 5.2), sharex=True)
for method, hist in runs.items():
    f = [r["frames"] for r in hist]
    axes[0].plot(
        f,
        [r["return_mean"] for r in hist],
        label=method,
        marker="." if len(f) < 10 else None,
    )
    axes[1].plot(
        f,
        [r["w_inner"] for r in hist],
        label=method,
        marker="." if len(f) < 10 else None,
    )
axes[0].set_ylabel("running mean return")
axes[1].set_ylabel("mean inner weight $\\hat w_{in}$ in the rollout")
axes[1].set_xlabel("frames")
for ax in axes:
    ax.legend()
show(
    fig,
    f"Naive (3) against modified (5) fusion under PPO on DoorKey-5x5, seed {RUN_SEED}, "
    f"{FRAMES:,} frames ({BUDGET} budget): running mean return (top; gaps before 16 "
    "episodes had finished) and the mean inner weight in each rollout (bottom).",
)

# what holds for every run, whatever its seed: the logged weights are a distribution
for hist in runs.values():
    assert all(0 < r["w_inner"] < 1 for r in hist)
    cols = [k for k in hist[-1] if k.startswith("w_")]
    assert abs(sum(hist[-1][k] for k in cols) - 1) < 1e-4, cols

N_EARLY = 32  # finished episodes before "early" return is a mean over real episodes


# kgrl_min.claims.early_and_late: the return at the first frame count where every run
# had finished N_EARLY episodes, and the last 3 updates' return and inner weight
at, early, late, w_end = early_and_late({m: [h] for m, h in runs.items()}, N_EARLY)
for m in runs:
    print(
        f"{m:10}: running mean return at {at} frames {early[m]:.3f},\n"
        "            "
        f"last 3 updates {late[m]:.3f}; inner weight, last 3 updates {w_end[m]:.3f}"
    )

# %% [markdown]
# What to look for. The naive fusion passes the rules to the policy as they are, sharp, so from
# the first update it should behave much like the knowledge alone (Chapter 1's BC). The
# modified fusion starts with small $\beta$ (measured earlier in this chapter), so its rules
# enter nearly flat and it should start closer to plain PPO, and catch up only as the query and
# keys grow. What this build's run did, generated from its numbers:

# %%
from IPython.display import Markdown, display

from kgrl_min.ppo import frames_to_threshold



def fmt(x):
    return f"{x:.2f}" if np.isfinite(x) else "none (too few episodes)"


reach = {m: frames_to_threshold(h, 0.9) for m, h in runs.items()}
if at is None:
    start = (
        f"In {FRAMES:,} frames (the {BUDGET} budget) fewer than {N_EARLY} "
        "episodes finished in at least one run, so there is no early return to "
        "compare yet."
    )
else:
    lead = "naive" if early["kian_naive"] > early["kian"] else "modified"
    start = (
        f"At {at:,} frames, the first point where both runs had finished "
        f"{N_EARLY} episodes, the naive fusion's running mean return was "
        f"{early['kian_naive']:.2f} and the modified fusion's "
        f"{early['kian']:.2f}: in this run the {lead} fusion was ahead early."
    )
ends = "; ".join(
    f"{m} first reached 0.9 at {x:,} frames" if x else f"{m} never reached 0.9"
    for m, x in reach.items()
)
display(
    Markdown(
        f"{start} By the end ({runs['kian'][-1]['frames']:,} frames): {ends}; the "
        "mean running return of the last three updates was "
        f"{fmt(late['kian_naive'])} (naive) and {fmt(late['kian'])} (modified). "
        "The inner weight over the last "
        f"three updates was {w_end['kian_naive']:.2f} (naive) and "
        f"{w_end['kian']:.2f} (modified): "
        + (
            "neither drove it toward 1. The imbalance of Prop. 4.1 is real for free "
            "weights, but here the cosine cap of Chapter 3 bounds the inner weight "
            "(at most $e^2/(e^2+3) \\approx 0.71$ with three rules) and the reward "
            "term pulls the other way."
            if max(w_end.values()) < 0.9
            else "the imbalance of Prop. 4.1 shows in this run."
        )
        + " One seed on the smallest DoorKey is not the paper's ablation (Fig. 5: ten "
        "seeds, with the harm growing with task complexity)."
    )
)

# %% [markdown]
# ### The claims, on the stored runs
#
# The sweep runner's `fig5` experiment trains both fusions at the paper's size; its runs are
# stored in `results/` (data, not runs of this build: their seeds are the stored ones, whatever
# `KGRL_SEED_OFFSET` says). The same two measurements as above, now a mean over the stored
# seeds, decide this section's claims; each needs 3 or more stored seeds per fusion.

# %%
from pathlib import Path

from kgrl_min.lab import paper_claims
from kgrl_min.lab.runs import load_runs

RESULTS = Path(kgrl_min.__file__).resolve().parents[1] / "results"
COLS = ("frames", "episodes", "return_mean", "w_inner")
# the stored runs as the histories train returns (kgrl_min.claims.history)
stored = {
    m: [h for r in load_runs(RESULTS, "fig5", task="DoorKey-5x5", method=m)
        if (h := history(r["metrics"], COLS)) is not None]
    for m in ("kian_naive", "kian")
}
n_stored = min(len(hs) for hs in stored.values())
s_at, s_early, s_late, s_wend = early_and_late(stored, N_EARLY)
for m, hs in stored.items():
    print(
        f"stored {m:10}: {len(hs)} seeds; running mean return at {s_at} frames "
        f"{s_early[m]:.3f},\n    last 3 updates {s_late[m]:.3f}, "
        f"inner weight {s_wend[m]:.3f} (means over seeds)"
    )
claims = Claims()
claims.check(
    "sharp rules steer from the start: the naive fusion is ahead early "
    "(stored fig5 runs, mean over seeds)",
    lambda: s_early["kian_naive"] > s_early["kian"],
    have=n_stored if s_at is not None else 0,
    need=3,
    unit="stored seeds per fusion",
    detail=f"at {s_at} frames: naive {s_early['kian_naive']:.3f}, "
    f"modified {s_early['kian']:.3f}",
)
claims.check(
    "both fusions learn DoorKey-5x5 (stored fig5 runs: mean of the last 3 updates "
    "above 0.8, mean over seeds)",
    lambda: min(s_late.values()) > 0.8,
    have=n_stored,
    need=3,
    unit="stored seeds per fusion",
    detail=", ".join(f"{m} {v:.3f}" for m, v in s_late.items()),
)
fig5 = [c for c in paper_claims.claims(RESULTS) if c["id"] == "fig5/DoorKey-5x5"]
said = [f"The paper's Fig. 5 claim on the stored runs: {paper_verdict(c)}"
        for c in fig5]
display(Markdown("\n".join([claims.markdown(), "", *said])))

# %% [markdown]
# ## Summary
#
# * The weighted average (3) lets an entropy bonus buy entropy by shifting weight to the policies
#   closest to uniform: the untrained inner one and rules with no opinion (Prop. 4.1 in its
#   corrected form, shown numerically above).
# * The modified fusion (5)-(7) splits query and key into direction (the cosine weight) and length
#   (the rule's inverse temperature $\beta$); entropy can then be had by flattening rules, not by
#   abandoning them.
# * Our from-scratch actor equals `kgrl_min`'s `kian` and `kian_naive` parameter for parameter and
#   output for output.
#
# ## Exercises
#
# 1. In the entropy-ascent experiment, replace the fresh inner policy by a peaked one
#    (`softmax(5 * randn)`). Which policy does the naive fusion favour now?
# 2. Fix $\beta = 1$ (do not let it move) in the modified ascent. How far does the inner weight go?
# 3. Train `kian` and `kian_naive` on `MiniGrid-DoorKey-8x8-v0` with three seeds each; the paper
#    says the harm of entropy imbalance grows with task complexity. Do you see it?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
