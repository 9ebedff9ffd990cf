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
# # 3. Knowledge keys and the query
#
# **Overview.** KIAN has three parts (Sec. 4.1): an **inner actor** $\pi_{in}(\cdot \mid \cdot; \theta)$,
# the agent's own policy; one **knowledge key** $\mathbf{k}_e \in \mathbb{R}^{d_k}$ per policy
# $e \in \{in, g_1, \dots, g_n\}$, the inner one included; and a **query**
# $\Phi(\cdot; \phi): \mathcal{S} \to \mathbb{R}^{d_k}$. Query and keys meet in an attention
# operation that decides, state by state, how much each policy is trusted. This chapter builds that
# operation from equations (1)-(2), checks it against `kgrl_min`, and then demonstrates the
# properties the paper claims for the key design: policies can be reordered, added, removed and
# frozen without touching anything else. We contrast each with A2T, whose attention network has
# one output per policy *position*. Finally a short run shows the query learning to switch between
# DoorKey's three rules as an episode unfolds.
#
# Libraries: PyTorch for the actor (`torch.nn.ParameterDict` holds the keys by name), NumPy and
# MiniGrid through `kgrl_min` for observations and knowledge, Matplotlib for the plots.

# %%
# Importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics).
import kgrl_min  # noqa: F401  (scripts/install.sh installs kgrl_min)

import copy
import time

# every seed below goes through seed(): base + KGRL_SEED_OFFSET (default 0)
from kgrl_min.budget import current_budget, seed

T0 = time.perf_counter()
BUDGET = current_budget()

import matplotlib.pyplot as plt
import numpy as np
import torch

from kgrl_min.actors import make_actor
from kgrl_min.actors.kian import INNER, cosine_weights
from kgrl_min.envs import make_env
from kgrl_min.knowledge import KnowledgeSet, knowledge_for
from kgrl_min.ppo import knowledge_tensor

torch.set_num_threads(1)
print("budget:", BUDGET)
from kgrl_min.plotting import book_style, show, width

book_style()

# %% [markdown]
# ## The equations
#
# Given a state $\mathbf{s}_t$, the query produces $\mathbf{u}_t = \Phi(\mathbf{s}_t; \phi)$ and
# every policy gets a score from its own key alone:
#
# $$
# w_{t,in} = \Phi(\mathbf{s}_t; \phi) \cdot \mathbf{k}_{in} / c_{t,in}, \qquad
# w_{t,g_j} = \Phi(\mathbf{s}_t; \phi) \cdot \mathbf{k}_{g_j} / c_{t,g_j}, \quad j = 1, \dots, n,
# \tag{1}
# $$
#
# $$
# [\hat w_{t,in}, \hat w_{t,g_1}, \dots, \hat w_{t,g_n}]^\top
# = \operatorname{softmax}([w_{t,in}, w_{t,g_1}, \dots, w_{t,g_n}]^\top).
# \tag{2}
# $$
#
# The normalisers $c$ are left open in (1). For discrete actions the paper takes
# $c_{t,e} = \lVert \Phi(\mathbf{s}_t) \rVert_2 \lVert \mathbf{k}_e \rVert_2$, so $w_{t,e}$ is the
# **cosine similarity** of query and key (eq. 6); for continuous actions it takes $c = 1$, the plain
# dot product (Algorithm 1). Chapter 4 explains why discrete KIAN wants the cosine: the norms it
# divides out come back as the temperature $\beta$ of eq. (7).
#
# In the MiniGrid networks (App. B.3) the inner actor is encoder $\to$ 64 tanh units $\to$ action
# logits, and the query is "an additional output layer projecting 64-dim to $d_k$-dim based on the
# inner actor's first layer outputs", with $d_k = 8$. The keys start as $\mathcal{N}(0, 1)$ vectors
# (PyTorch's `nn.Embedding` default, which the paper names).


# %%
def attention(u, keys, normalise="cosine"):
    """Eqs. (1)-(2). u: (B, d_k) queries; keys: (E, d_k), one row per policy.

    Returns w, w_hat."""
    dots = u @ keys.T  # (B, E): Phi(s) . k_e
    if normalise == "cosine":
        c = u.norm(dim=1, keepdim=True) * keys.norm(dim=1)[None, :]
    elif normalise == "dot":
        c = torch.ones_like(dots)
    else:
        raise ValueError(normalise)
    w = dots / c
    return w, torch.softmax(w, dim=1)


torch.manual_seed(seed(0))
u, keys = torch.randn(5, 8), torch.randn(4, 8)
w, w_hat = attention(u, keys)
assert torch.all(w.abs() <= 1 + 1e-6)  # cosines
torch.testing.assert_close(w_hat.sum(1), torch.ones(5))
w_lib, norms = cosine_weights(u, keys)
torch.testing.assert_close(w, w_lib)
print("attention() == kgrl_min.actors.kian.cosine_weights")
print("weights of state 0:", w_hat[0].numpy().round(3))

# %% [markdown]
# Now the whole path inside `kgrl_min`'s KIAN actor: observations $\to$ encoder $\to$ the inner
# actor's hidden layer $\to$ query $\to$ weights. We take real DoorKey views and the task's
# knowledge set, and recompute the weights with our `attention` from the actor's own query and keys.

# %%
ENV = "MiniGrid-DoorKey-5x5-v0"
kset = knowledge_for(ENV)
env = make_env(ENV, seed=seed(0))
obs_list, o = [], env.reset(seed=seed(0))[0]
rng = np.random.default_rng(seed(0))
for _ in range(64):
    obs_list.append(o)
    o, _, term, trunc, _ = env.step(int(rng.integers(7)))
    if term or trunc:
        o = env.reset()[0]
obs = torch.from_numpy(np.stack(obs_list))
know = knowledge_tensor(kset, obs.numpy(), 7)  # (B, K, A)

torch.manual_seed(seed(1))
kian = make_actor("kian", 7, kset.names)
print("knowledge keys, by name:")
for k, v in kian.knowledge_keys.items():
    print(f"    {k:16} {tuple(v.shape)}")
_, _, extras = kian(obs, know)
hidden = kian.inner_hidden(kian.encoder(obs))
u = kian.query(hidden)
assert u.shape == (64, 8)
keys = torch.stack(
    [kian.knowledge_keys[INNER]] + [kian.knowledge_keys[n] for n in kset.names]
)
w, w_hat = attention(u, keys)
torch.testing.assert_close(extras["w"], w)
torch.testing.assert_close(extras["w_hat"], w_hat)
print("KIAN's weights == eqs. (1)-(2) recomputed by hand, for", len(obs), "states")

# %% [markdown]
# ## Property 1: the knowledge set has no order
#
# A key belongs to a policy, not to a position: `kgrl_min` stores the keys in a
# `ParameterDict` addressed by name. Give the same policies in another order, to the knowledge
# set and to the actor, and load the same parameters: nothing changes, because both sort by
# name (a `KnowledgeSet` always hands its programs over in name order, and the actor aligns its
# keys with the set's names, or refuses a set with other names). A2T's attention network instead
# ends in a linear layer with one output per *position*; feed it the policies in another order
# and it mixes them differently.

# %%
perm = [2, 0, 1]
names_perm = [kset.names[i] for i in perm]
# the same programs, listed in another order
kset_perm = KnowledgeSet([list(kset)[i] for i in perm])
kian_perm = make_actor("kian", 7, names_perm)
kian_perm.load_state_dict(kian.state_dict())  # same keys, found by name
assert kset_perm.names == kset.names == kian_perm.knowledge_names
know_perm = knowledge_tensor(kset_perm, obs.numpy(), 7)
torch.testing.assert_close(know_perm, know)
p1, _, e1 = kian(obs, know)
p2, _, e2 = kian_perm(obs, know_perm)
torch.testing.assert_close(p1, p2)
torch.testing.assert_close(e1["w_hat"], e2["w_hat"])
print(f"KIAN, policies given in the order\n  {names_perm}:")
print(f"  set and actor both use {kset.names};")
print("  same weights, same policy")

torch.manual_seed(seed(2))
a2t = make_actor("a2t", 7, kset.names)
q1, _, _ = a2t(obs, know)
q2, _, _ = a2t(obs, know[:, perm])
gap_a2t = (q1 - q2).abs().max().item()
assert gap_a2t > 1e-3  # any fresh A2T: at least 0.027 at KGRL_SEED_OFFSET 0-5
print(
    "A2T, same network, policies permuted: its action probabilities change by "
    f"up to {gap_a2t:.3f}"
)

# %% [markdown]
# ## Property 2: adding (or removing) a policy leaves the others' scores alone
#
# Each score $w_{t,e}$ in (1) depends only on the query and $\mathbf{k}_e$. Adding a policy adds
# one key and one score; the softmax (2) then renormalises, so every old weight shrinks by the same
# factor and *the ratios between the old weights do not change*. In A2T, the attention network's
# last layer has to grow a row: a new layer, whose outputs for the old policies start from scratch.

# %%
grown = copy.deepcopy(kian)
grown.add_knowledge("do_not_hit_walls")
kset_grown = knowledge_for(ENV, names=[*kset.names, "do_not_hit_walls"])
assert grown.knowledge_names == kset_grown.names  # both sorted by name
know_grown = knowledge_tensor(kset_grown, obs.numpy(), 7)
_, _, e_old = kian(obs, know)
_, _, e_new = grown(obs, know_grown)
old = [INNER, *kset.names]
new = [INNER, *kset_grown.names]
idx = [new.index(n) for n in old]
torch.testing.assert_close(e_new["w"][:, idx], e_old["w"])  # old scores untouched
ratio_old = e_old["w_hat"] / e_old["w_hat"][:, :1]
ratio_new = e_new["w_hat"][:, idx] / e_new["w_hat"][:, :1]
torch.testing.assert_close(ratio_new, ratio_old)
print("added do_not_hit_walls: old scores unchanged, ratios of old weights unchanged")

shrunk = copy.deepcopy(grown)
shrunk.remove_knowledge("do_not_hit_walls")
_, _, e_back = shrunk(obs, know)
torch.testing.assert_close(e_back["w_hat"], e_old["w_hat"])
print("removed it again: exactly the original weights")

a2t_grown = make_actor("a2t", 7, kset_grown.names)
def shapes(m):
    return {
        k: tuple(v.shape)
        for k, v in m.state_dict().items()
        if k.startswith("attention")
    }


for n, m in ((3, a2t), (4, a2t_grown)):
    print(f"A2T attention layers with {n} policies:")
    for k, v in shapes(m).items():
        print(f"    {k:20} {v}")
assert shapes(a2t) != shapes(a2t_grown)

# %% [markdown]
# ## Property 3: a key can be frozen
#
# Reusing a policy learned elsewhere (the paper's *compositional* setting) means keeping its key
# and perhaps not letting it drift. Freezing is a per-key `requires_grad` switch; a gradient step
# on any loss then moves every key but that one.

# %%
frozen = copy.deepcopy(kian)
frozen.freeze_knowledge("go_to_the_goal")
before = {k: v.detach().clone() for k, v in frozen.knowledge_keys.items()}
opt = torch.optim.Adam([p for p in frozen.parameters() if p.requires_grad], lr=1e-2)
probs, _, _ = frozen(obs, know)
loss = -probs[:, 2].log().mean()  # any loss: make "forward" likelier
opt.zero_grad()
loss.backward()
opt.step()
moved = {
    k: (v.detach() - before[k]).abs().max().item()
    for k, v in frozen.knowledge_keys.items()
}
print("largest change of each key:")
for k, m in moved.items():
    print(f"    {k:16} {m:.1e}")
assert moved["go_to_the_goal"] == 0.0 and all(
    m > 0 for k, m in moved.items() if k != "go_to_the_goal"
)

# %% [markdown]
# ## A consequence of the cosine: the inner policy's weight is capped
#
# Cosines lie in $[-1, 1]$, so the largest weight any one policy can get is when its score is 1 and
# all $n$ others are $-1$:
#
# $$
# \hat w_{max} = \frac{e^{1}}{e^{1} + n\,e^{-1}} = \frac{e^2}{e^2 + n},
# $$
#
# 0.71 with DoorKey's three rules. The paper does not discuss it; its public code has the same cap.
# So KIAN with cosine weights never follows its inner policy, nor any single rule, more than about
# 71% of the time here: the rest of the probability is always spread over the other policies. We
# check the bound by letting gradient ascent push the inner weight as high as it will go.

# %%
n = len(kset)
bound = np.e**2 / (np.e**2 + n)
torch.manual_seed(seed(3))
u_free = torch.randn(1, 8, requires_grad=True)
k_free = torch.randn(1 + n, 8, requires_grad=True)
opt = torch.optim.Adam([u_free, k_free], lr=0.05)
for step in range(300 if BUDGET == "smoke" else 1000):
    _, wh = attention(u_free, k_free)
    opt.zero_grad()
    (-wh[0, 0].log()).backward()
    opt.step()
best = attention(u_free, k_free)[1][0, 0].item()
print(f"highest inner weight found {best:.4f}; the bound e^2/(e^2+{n}) = {bound:.4f}")
# a toy optimisation: within 1e-6 of the bound at KGRL_SEED_OFFSET 0-5, at 300 and 1000
# steps; the tolerance asked for is 0.01
assert best <= bound + 1e-6 and best > bound - 0.01

# %% [markdown]
# `kgrl_min`'s KIAN has a `temperature` option that divides the scores before the softmax, off by
# default (the paper's setting); an exercise below asks what it changes.
#
# ## A run: the query learns when to trust which rule
#
# What the query is *for* is easiest to see in a supervised toy. DoorKey has three rules:
# `pick_up_the_key`, `open_the_door`, `go_to_the_goal`. An expert that knows the task's hidden
# state follows the first until it carries the key, the second until the door is open, then the
# third. We record the expert's views and actions, and fit KIAN's fused policy to the expert's
# actions by cross-entropy, with the inner actor's output layer frozen so that *only the
# attention* can do the fitting. The expert spends most of its steps in the last phase, so the
# minibatches draw the three phases equally often. If the query works as advertised, it learns to
# put its weight on the rule of the current phase, from the view alone. We measure the weights in
# the states where that rule has an opinion (where it has none, it is uniform, and trusting it or
# not changes little).

# %%
PHASES = ["pick_up_the_key", "open_the_door", "go_to_the_goal"]


def phase_of(env) -> int:
    u = env.unwrapped
    door = next(o for o in u.grid.grid if o is not None and o.type == "door")
    if door.is_open:
        return 2
    return 1 if (u.carrying is not None and u.carrying.type == "key") else 0


def expert_data(episodes: int, first_seed: int):
    views, phases, actions = [], [], []
    rules = {name: kset[name] for name in PHASES}
    rng = np.random.default_rng(first_seed)
    for ep in range(episodes):
        env = make_env(ENV)
        o, _ = env.reset(seed=first_seed + ep)
        done = False
        while not done:
            ph = phase_of(env)
            dist = rules[PHASES[ph]](o[None])[0]
            a = int(rng.choice(np.flatnonzero(dist == dist.max())))
            views.append(o)
            phases.append(ph)
            actions.append(a)
            o, _, term, trunc, _ = env.step(a)
            done = term or trunc
        env.close()
    return np.stack(views), np.array(phases), torch.tensor(actions)


EPISODES = {"smoke": 30, "tutorial": 200, "paper": 200}[BUDGET]
STEPS = {"smoke": 300, "tutorial": 1500, "paper": 1500}[BUDGET]
views, phases, actions = expert_data(EPISODES, seed(100))
know_all = knowledge_tensor(kset, views, 7)
obs_all = torch.from_numpy(views)
print(
    f"{len(views)} expert steps; share per phase:",
    np.bincount(phases, minlength=3) / len(phases),
)


# (N, K): rule has an opinion
speaks = ~torch.isclose(know_all, torch.full_like(know_all, 1 / 7)).all(-1)
rule_speaks = np.array(
    [bool(speaks[i, kset.names.index(PHASES[p])]) for i, p in enumerate(phases)]
)


def mean_weights(actor):
    """Mean weights per phase, over the states where the phase's rule has an opinion."""
    with torch.no_grad():
        _, _, e = actor(obs_all, know_all)
    return np.stack(
        [
            e["w_hat"][torch.from_numpy((phases == p) & rule_speaks)].mean(0).numpy()
            for p in range(3)
        ]
    )


torch.manual_seed(seed(0))
student = make_actor("kian", 7, kset.names)
for p in student.inner_logits.parameters():
    # the inner policy stays as initialised: only attention can fit
    p.requires_grad_(False)
w_before = mean_weights(student)
opt = torch.optim.Adam([p for p in student.parameters() if p.requires_grad], lr=3e-3)
g = torch.Generator().manual_seed(seed(0))
# each phase equally often
per_phase = torch.from_numpy(1.0 / np.bincount(phases, minlength=3)[phases])
losses = []
for step in range(STEPS):
    mb = torch.multinomial(per_phase, 256, replacement=True, generator=g)
    probs, _, _ = student(obs_all[mb], know_all[mb])
    loss = -probs.gather(1, actions[mb, None]).clamp_min(1e-12).log().mean()
    opt.zero_grad()
    loss.backward()
    opt.step()
    losses.append(loss.item())
w_after = mean_weights(student)
print(
    f"cross-entropy: first 20 steps {np.mean(losses[:20]):.3f}, "
    f"last 20 steps {np.mean(losses[-20:]):.3f}"
)

# %%
labels = [INNER, *kset.names]
fig, axes = plt.subplots(3, 1, figsize=(width(), 6.0), sharex=True, sharey=True)
for p, ax in enumerate(axes):
    xs = np.arange(len(labels))
    ax.bar(xs - 0.2, w_before[p], 0.4, label="before", color="lightgray")
    ax.bar(xs + 0.2, w_after[p], 0.4, label="after", color="tab:purple")
    ax.set_xticks(xs, labels)
    ax.set_title(f"phase: {PHASES[p]}")
    ax.axhline(bound, ls=":", color="k", lw=1)
    ax.set_ylabel("mean weight $\\hat w$")
axes[0].legend(loc="upper left")
show(
    fig,
    f"Attention weights per phase of the expert's episodes, before and after "
    f"fitting the query and keys for {STEPS} steps on {EPISODES} expert episodes "
    f"({BUDGET} budget). Dotted: the cosine cap.",
)

fig, ax = plt.subplots(figsize=(width(0.7), 2.8))
ax.plot(np.convolve(losses, np.ones(20) / 20, mode="valid"))
ax.set_xlabel("gradient step")
ax.set_ylabel("cross-entropy (20-step mean)")
show(
    fig,
    f"Cross-entropy of the student against the expert's actions during fitting "
    f"({BUDGET} budget).",
)

# A toy optimisation, checked at KGRL_SEED_OFFSET 0-5 at both step counts: the
# cross-entropy falls by 0.39 or more (asked: 0.1); the phase's rule leads the other
# rules by 0.25 or more; its weight grows by 0.047 or more.
assert np.mean(losses[-20:]) < np.mean(losses[:20]) - 0.1
for p, rule in enumerate(PHASES):
    ext = w_after[p, 1:]
    assert kset.names[int(ext.argmax())] == rule, (
        rule,
        dict(zip(kset.names, ext.round(3))),
    )
    assert w_after[p, labels.index(rule)] > w_before[p, labels.index(rule)]
print("in every phase the phase's rule has the largest learned weight among the rules")

# %% [markdown]
# The query has learned, from the 7 x 7 view alone, which phase the episode is in, and the weights
# follow: the rule of the phase gets the largest weight. No weight crosses the dotted line, the
# cosine cap, so the other policies always keep some of the probability. In Chapter 5 nobody hands
# KIAN an expert: the same mechanism is driven by the PPO loss alone.
#
# ## Summary
#
# * Eqs. (1)-(2): one score per policy from the query and that policy's key only; softmax over
#   scores. Discrete KIAN uses the cosine of query and key.
# * Keys are stored by name, so reordering the knowledge set changes nothing, adding or removing
#   a policy leaves every other score alone, and any key can be frozen. A2T's position-indexed
#   attention layer has none of these properties.
# * Cosine scores cap any single weight at $e^2/(e^2+n)$.
# * Trained on an expert, the query learns to pick the right rule per phase.
#
# ## Exercises
#
# 1. Build the student with `make_actor("kian", 7, kset.names, temperature=0.25)`. How high can
#    the inner weight go now, and does the fitted student use it?
# 2. Replace the cosine with the plain dot product (`normalise="dot"`) in `attention`. What
#    happens to the cap, and to the scale of the scores early in training?
# 3. Add a fourth, useless rule (`do_not_hit_walls`) to the student after fitting, as in Property 2,
#    and fit for 100 more steps. How much weight does the new rule end up with?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
