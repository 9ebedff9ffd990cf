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
# # 6. Fusing continuous policies
#
# **Overview.** In MiniGrid a policy is a point of a probability simplex, and fusing policies is
# a weighted average of vectors (Chapter 4). In robot control an action is a vector of real
# numbers, every policy is a Gaussian density, and the same weighted average is a *Gaussian
# mixture*. This chapter follows the theory of the paper's continuous half (Secs. 4.2-4.4):
#
# 1. why an entropy (variance) bonus on a Gaussian mixture puts all the weight on the widest
#    policy (Prop. 4.2) and pushes the means apart (Prop. 4.3), shown as pictures;
# 2. KIAN's fix, the approximate probability (8), next to the exact mixture probability (9), and
#    what the propositions built on it (4.4, 4.5) really say, with numbers;
# 3. how KIAN picks one policy per step with a straight-through Gumbel-softmax;
# 4. KIAN's continuous actor assembled from these pieces and checked equal to `kgrl_min`'s.
#
# Chapter 7 trains this actor with soft actor-critic (SAC) and hindsight experience replay on
# the robot-arm tasks of Gymnasium-Robotics.
#
# Libraries: **PyTorch** builds the networks and takes the gradients;
# `kgrl_min.actors.continuous` holds the continuous actors, `kgrl_min.knowledge.fetch` the
# paper's Fetch programs and `kgrl_min.fetch_envs` the batched Fetch envs (Gymnasium-Robotics
# on **MuJoCo**); NumPy does the quadratures and Matplotlib draws.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # scripts/install.sh installs kgrl_min

import time

from kgrl_min.budget import current_budget, seed, seed_offset

T0 = time.perf_counter()
BUDGET = current_budget()

import math

import matplotlib.pyplot as plt
import numpy as np
import torch
import torch.nn.functional as F

from kgrl_min.actors import knowledge_tensor
from kgrl_min.actors.continuous import (
    KIANActor,
    gaussian_log_prob_at_mean,
    gumbel_choice,
    kian_log_prob,
    make_continuous_actor,
    mixture_log_prob,
)
from kgrl_min.configs import preset_config
from kgrl_min.evaluation import evaluate_policy
from kgrl_min.fetch_envs import FetchBatch, goal_obs
from kgrl_min.her import HerReplayBuffer
from kgrl_min.knowledge import knowledge_for
from kgrl_min.knowledge.fetch import KNOWLEDGE_STD
from kgrl_min.sac import first_frames_at, train

from kgrl_min.plotting import book_style, show, width

torch.set_num_threads(1)
book_style()
print("budget:", BUDGET, "| seed offset:", seed_offset())


def normal_pdf(x, mu, var):
    return np.exp(-((x - mu) ** 2) / (2 * var)) / np.sqrt(2 * np.pi * var)


# %% [markdown]
# ## A weighted sum of Gaussians is a Gaussian mixture
#
# KIAN models the inner policy and every knowledge policy as a Gaussian with a diagonal
# covariance, $\pi_{in}(\cdot\mid\mathbf s_t)=\mathcal N(\boldsymbol\mu_{t,in},\boldsymbol\sigma^2_{t,in})$ and
# $\pi_{g_j}(\cdot\mid\mathbf s_t)=\mathcal N(\boldsymbol\mu_{t,g_j},\boldsymbol\sigma^2_{t,g_j})$. Fusing them with the
# weights of Chapter 3 as in eq. (3) gives a mixture of Gaussians. The paper's propositions study
# its simplest case, one dimension and two components:
#
# $$
# \pi = \hat w_1 \pi_1 + \hat w_2 \pi_2, \qquad \pi_j = \mathcal N(\mu_j, \sigma_j^2),\quad
# \hat w_j \ge 0,\quad \hat w_1 + \hat w_2 = 1.
# \tag{4}
# $$
#
# SAC, the learner of this chapter, maximises reward *plus* $\alpha$ times the policy's entropy.
# The paper argues with the variance instead of the entropy (for a fixed variance the Gaussian has
# the largest entropy, so the two move together). The variance of (4) follows from its first two
# moments, $\mathbb E[a]=\hat w_1\mu_1+\hat w_2\mu_2$ and
# $\mathbb E[a^2]=\hat w_1(\sigma_1^2+\mu_1^2)+\hat w_2(\sigma_2^2+\mu_2^2)$:
#
# $$
# \mathbb V[a] = \hat w_1\sigma_1^2 + \hat w_2\sigma_2^2 + \hat w_1\hat w_2\,\Delta^2,
# \qquad \Delta = \mu_1-\mu_2 .
# $$
#
# The last term is the one that causes trouble: the spread *between* the components counts as
# variance. We code the formula and check it against a numerical integral of the density.


# %%
def mixture_variance(w1, var1, var2, delta2):
    """Variance of w1 N(mu1, var1) + (1 - w1) N(mu2, var2), (mu1 - mu2)^2 = delta2."""
    return w1 * var1 + (1 - w1) * var2 + w1 * (1 - w1) * delta2


X = np.linspace(-25.0, 25.0, 200_001)  # quadrature grid, step 2.5e-4


def mixture_pdf(x, w, mus, vars_):
    return sum(wj * normal_pdf(x, m, v) for wj, m, v in zip(w, mus, vars_))


def moments_by_quadrature(p, x=X):
    mean = np.trapezoid(x * p, x)
    return np.trapezoid(p, x), mean, np.trapezoid((x - mean) ** 2 * p, x)


def entropy_by_quadrature(p, x=X):
    return -np.trapezoid(np.where(p > 0, p * np.log(np.maximum(p, 1e-300)), 0.0), x)


rng = np.random.default_rng(seed(0))
for _ in range(20):
    w1 = rng.uniform()
    mus, vars_ = rng.normal(0, 2, 2), rng.uniform(0.05, 3.0, 2)
    mass, _, var = moments_by_quadrature(mixture_pdf(X, [w1, 1 - w1], mus, vars_))
    assert abs(mass - 1) < 1e-8
    assert abs(var - mixture_variance(w1, *vars_, (mus[0] - mus[1]) ** 2)) < 1e-6
print("variance formula == quadrature on 20 random mixtures")

# %% [markdown]
# ## Entropy imbalance: the widest policy takes all the weight (Prop. 4.2)
#
# **Proposition 4.2** (as the paper states it). If the variance of (4) is maximised over the
# weights, and $\sigma_1^2 \gg \sigma_2^2$ and $\sigma_1^2 \gg (\mu_1-\mu_2)^2$, then
# $\hat w_1 \to 1$.
#
# The variance is a concave quadratic in $\hat w_1$; setting its derivative
# $\sigma_1^2-\sigma_2^2+(1-2\hat w_1)\Delta^2$ to zero and clipping to $[0, 1]$ gives the maximiser
#
# $$
# \hat w_1^\star = \operatorname{clip}\!\Big(\tfrac12 + \frac{\sigma_1^2-\sigma_2^2}{2\Delta^2},\, 0,\, 1\Big),
# $$
#
# so $\hat w_1^\star = 1$ exactly when $\sigma_1^2 \ge \sigma_2^2 + \Delta^2$. The appendix's proof
# notebook finds the proposition **true**, with this sharp form, and shows that neither "$\gg$"
# can be dropped ([Prop. 4.2](../proofs/prop_4_2_entropy_imbalance_continuous.md)). In KGRL
# $\pi_1$ is the inner policy: SAC starts it wide, while a knowledge program is confident and
# narrow. The picture draws the variance and the entropy (by quadrature) of (4) over
# $\hat w_1$ for three cases, with the closed-form maximiser marked.

# %%
CASES = [  # (label, sigma1^2, sigma2^2, Delta^2)
    ("wide inner, narrow knowledge, close means", 4.0, 0.01, 1.0),
    ("the same, means far apart", 1.0, 0.01, 4.0),
    ("equal widths", 0.25, 0.25, 1.0),
]
W1 = np.linspace(0.0, 1.0, 201)


def w1_star(var1, var2, delta2):
    return float(np.clip(0.5 + (var1 - var2) / (2 * delta2), 0.0, 1.0))


fig, axes = plt.subplots(2, 1, figsize=(width(), 6.4), sharex=True)
argmax = {}
for (label, v1, v2, d2), color in zip(CASES, ["tab:red", "tab:blue", "tab:gray"]):
    var_curve = mixture_variance(W1, v1, v2, d2)
    ent_curve = np.array(
        [
            entropy_by_quadrature(
                mixture_pdf(X, [w, 1 - w], [0.0, -math.sqrt(d2)], [v1, v2])
            )
            for w in W1[::5]
        ]
    )
    ws = w1_star(v1, v2, d2)
    argmax[label] = (W1[var_curve.argmax()], W1[::5][ent_curve.argmax()], ws)
    axes[0].plot(
        W1,
        var_curve,
        color=color,
        label=f"{label}: $\\sigma_1^2$={v1}, $\\sigma_2^2$={v2}, $\\Delta^2$={d2}",
    )
    axes[0].plot(ws, mixture_variance(ws, v1, v2, d2), "o", color=color)
    axes[1].plot(W1[::5], ent_curve, color=color)
    axes[1].plot(argmax[label][1], ent_curve.max(), "o", color=color)
axes[0].set_title("variance of the mixture (4); dot: closed-form maximiser")
axes[1].set_title("entropy of the mixture (4) (quadrature); dot: grid maximiser")
axes[1].set_xlabel("weight $\\hat w_1$ of policy 1")
axes[0].legend(loc="best")
show(
    fig,
    "Variance and entropy of the two-Gaussian mixture (4) as functions of the "
    "weight of policy 1, for three settings (exact formula and quadrature, no "
    "training; the same at every budget).",
)

for label, (v_arg, h_arg, ws) in argmax.items():
    print(
        f"{label:42}\n    variance argmax {v_arg:.3f} (closed form {ws:.3f}), "
        f"entropy argmax {h_arg:.3f}"
    )
    assert abs(v_arg - ws) <= 0.005
(_, h_a, ws_a), (_, h_b, ws_b), (_, h_c, ws_c) = argmax.values()
# Prop. 4.2's regime: all weight on the wide policy, for both criteria
assert ws_a == 1.0 and h_a == 1.0
# drop "sigma1^2 >> Delta^2" and the weight stays inside
assert abs(ws_b - 0.62375) < 1e-9 and h_b < 1.0
assert ws_c == 0.5 and abs(h_c - 0.5) <= 0.025  # symmetric case

# %% [markdown]
# In the first case the wide policy takes everything, by either criterion: an agent that is paid
# for entropy stops listening to the narrow knowledge policy. In the second the means are far
# apart compared with the wide policy's width, and the variance is largest with both components
# in play, because the distance between them now adds variance. That is the next proposition.
#
# ## Distribution separation (Prop. 4.3)
#
# **Proposition 4.3.** With $\hat w_1,\hat w_2,\sigma_1^2,\sigma_2^2$ fixed, maximising the
# variance of (4) increases the distance between $\mu_1$ and $\mu_2$.
#
# The gradient of $\mathbb V$ is $\partial\mathbb V/\partial\mu_1 = 2\hat w_1\hat w_2\Delta =
# -\partial\mathbb V/\partial\mu_2$, so gradient ascent with step $\eta$ multiplies $\Delta$ by
# $1+4\eta\hat w_1\hat w_2$ per step: $\Delta_k = \Delta_0(1+4\eta\hat w_1\hat w_2)^k \approx
# \Delta_0 e^{4\hat w_1\hat w_2 \eta k}$. The proof notebook confirms it (it needs $\Delta_0 \ne 0$)
# and adds two caveats: the variance has no maximum, so on a bounded action box the means end at
# opposite ends; and with three or more components a pair can first move *closer*
# ([Prop. 4.3](../proofs/prop_4_3_distribution_separation.md)). Here autograd does the ascent.

# %%
w1, v1, v2, eta, steps = 0.7, 1.0, 0.05, 0.05, 60
# (inner, knowledge)
mu = torch.tensor([0.0, 0.4], dtype=torch.float64, requires_grad=True)
trace_mu, trace_h = [], []
for k in range(steps + 1):
    trace_mu.append(mu.detach().clone().numpy())
    trace_h.append(
        entropy_by_quadrature(mixture_pdf(X, [w1, 1 - w1], trace_mu[-1], [v1, v2]))
    )
    var = mixture_variance(w1, v1, v2, (mu[0] - mu[1]) ** 2)
    (grad,) = torch.autograd.grad(var, mu)
    with torch.no_grad():
        mu += eta * grad
trace_mu = np.array(trace_mu)
delta = trace_mu[:, 1] - trace_mu[:, 0]
geometric = delta[0] * (1 + 4 * eta * w1 * (1 - w1)) ** np.arange(steps + 1)
np.testing.assert_allclose(delta, geometric, rtol=1e-10)
assert np.all(np.diff(trace_h) > 0)  # the entropy rises all the way, too

fig, axes = plt.subplots(2, 1, figsize=(width(), 6.0))
xs = np.linspace(-6, 8, 1401)
for k, shade in zip([0, 20, 40, 60], [0.35, 0.55, 0.75, 1.0]):
    axes[0].plot(
        xs,
        mixture_pdf(xs, [w1, 1 - w1], trace_mu[k], [v1, v2]),
        color=plt.cm.Reds(shade),
        label=f"step {k}",
    )
axes[0].set_title(
    f"the mixture (4) during variance ascent ($\\hat w_1$={w1}, "
    f"$\\sigma_1^2$={v1}, $\\sigma_2^2$={v2})",
)
axes[0].set_xlabel("action $a$")
axes[0].legend()
ts = np.arange(steps + 1)
axes[1].plot(
    ts, delta, "o", ms=3, color="tab:red", label="$\\mu_2-\\mu_1$ (autograd ascent)"
)
axes[1].plot(
    ts,
    delta[0] * np.exp(4 * w1 * (1 - w1) * eta * ts),
    color="k",
    lw=1,
    label="$\\Delta_0\\,e^{4 \\hat w_1 \\hat w_2 \\eta k}$",
)
axes[1].set_xlabel("ascent step $k$")
axes[1].set_yscale("log")
axes[1].legend()
axes[1].set_title("the distance between the means grows geometrically")
show(
    fig,
    "The mixture (4) during gradient ascent on its variance with the weights and "
    "variances fixed (top), and the distance between the means (bottom), which grows "
    "geometrically (exact computation, no training; the same at every budget).",
)
print(
    f"distance {delta[0]:.2f} -> {delta[-1]:.2f} in {steps} steps; "
    f"entropy {trace_h[0]:.3f} -> {trace_h[-1]:.3f} nats"
)

# %% [markdown]
# For KGRL this is the bad news of Sec. 4.3: with the exact mixture, SAC's entropy bonus rewards
# the inner policy for moving *away* from the knowledge, and the Gumbel choice (below) then picks
# between two suggestions that have nothing in common.
#
# ## KIAN's fix: the approximate probability (8)
#
# KIAN does not sample from the mixture as a whole. It first draws *one* policy $e$ with
# probabilities $\hat w$, then an action from it: $\mathbf a_{t,in}\sim\pi_{in}$ when $e=in$
# (reparameterised), and the knowledge policy's *mean* $\boldsymbol\mu_{t,g_j}$ when $e=g_j$
# (Algorithm 1). The probability that enters SAC's entropy terms is not the mixture's density
# at the action, but
#
# $$
# \pi(\mathbf a_t\mid\mathbf s_t) = \hat w_{in}\,\pi_{in}(\mathbf a_{t,in}\mid\mathbf s_t)
# + \sum_{j=1}^n \hat w_{g_j}\,\pi_{g_j}(\boldsymbol\mu_{t,g_j}\mid\mathbf s_t),
# \tag{8}
# $$
#
# where $\mathbf a_{t,in}$ is the inner policy's sample, whichever policy was chosen. The exact
# probability of the action under the mixture would be
#
# $$
# \pi(\mathbf a_t\mid\mathbf s_t) = \hat w_{in}\,\pi_{in}(\mathbf a_t\mid\mathbf s_t)
# + \sum_{j=1}^n \hat w_{g_j}\,\pi_{g_j}(\mathbf a_t\mid\mathbf s_t).
# \tag{9}
# $$
#
# In (8) the knowledge terms $\pi_{g_j}(\boldsymbol\mu_{t,g_j}) = (2\pi\sigma_{g_j}^2)^{-d_a/2}$ are
# constants: **no knowledge mean appears in (8)**. That is the whole point. In `kgrl_min`, (8) is
# `kian_log_prob` and (9) is `mixture_log_prob`, both in log space. We write both directly, as
# probabilities in float64, and compare with the library's versions on random inputs.


# %%
def kian_prob_eq8(w_hat, p_inner_at_sample, knowledge_std, d_a):
    """(8): w_in pi_in(a_in) + sum_j w_gj N(mu_gj; mu_gj, std_j^2 I).

    w_hat (B, 1+K), std (K,)."""
    at_mean = (2 * math.pi * knowledge_std**2) ** (-d_a / 2)
    return w_hat[:, 0] * p_inner_at_sample + (w_hat[:, 1:] * at_mean).sum(1)


def exact_prob_eq9(w_hat, p_components_at_a):
    """(9): sum_e w_e pi_e(a), p_components_at_a (B, 1+K)."""
    return (w_hat * p_components_at_a).sum(1)


g = torch.Generator().manual_seed(seed(1))
B, K, d_a = 256, 2, 4
w_hat = torch.softmax(2 * torch.randn(B, 1 + K, generator=g, dtype=torch.float64), -1)
std_g = torch.rand(K, generator=g, dtype=torch.float64) * 0.9 + 0.1
# log pi_in(a_in), any values
logp_in = torch.randn(B, generator=g, dtype=torch.float64) * 3 - 2
comp = torch.randn(B, 1 + K, generator=g, dtype=torch.float64) * 3 - 2
ours8 = kian_prob_eq8(w_hat, logp_in.exp(), std_g, d_a)
lib8 = kian_log_prob(w_hat.log(), logp_in, gaussian_log_prob_at_mean(std_g, d_a)).exp()
torch.testing.assert_close(ours8, lib8)
torch.testing.assert_close(
    exact_prob_eq9(w_hat, comp.exp()), mixture_log_prob(w_hat.log(), comp).exp()
)
print("(8) == kgrl_min kian_log_prob, (9) == kgrl_min mixture_log_prob")

# %% [markdown]
# ## What Prop. 4.4 and Prop. 4.5 really say
#
# **Proposition 4.4** (as stated) claims that, under three closeness conditions on
# $\mu_{in}$, $\mu_{g_j}$ and $a_{in}$ (all within the half-widths
# $\gamma = 1/(2\pi(\mu\mid\mathbf s))$), the exact probability (9) is approximated by the
# uniform mixture centred at $\mu_{in}$
#
# $$
# \hat w_{t,in}\,\mathcal U(a_t;\mu_{t,in}\pm\gamma_{t,in})
# + \sum_{j=1}^n \hat w_{t,g_j}\,\mathcal U(a_t;\mu_{t,in}\pm\gamma_{t,g_j}),
# \tag{10}
# $$
#
# and that (8) is a lower bound of (10). The proof notebook finds this **false as stated for
# $n \ge 2$** (it holds for $n = 1$), with a counterexample that meets all three conditions
# ([Prop. 4.4](../proofs/prop_4_4_gmm_approximation.md)). We rebuild that counterexample with this
# chapter's functions: $\mu_{in}=0$, $\sigma_{in}=1$, $a_{in}=0$, $g_1=\mathcal N(0.05, 0.1^2)$,
# $g_2=\mathcal N(-1, 1)$, $\hat w=(0.2, 0.4, 0.4)$, and KIAN's action $a_t=\mu_{g_2}=-1$.

# %%
MU = np.array([0.0, 0.05, -1.0])  # inner, g1, g2
SIG = np.array([1.0, 0.1, 1.0])
W = np.array([0.2, 0.4, 0.4])
A_IN, A_T = 0.0, -1.0
gamma = 1 / (2 * normal_pdf(MU, MU, SIG**2))  # = sigma * sqrt(pi / 2)
# the three conditions of Prop. 4.4, for j = 1, 2
assert all(abs(MU[0] - MU[j]) < min(gamma[0], gamma[j]) for j in (1, 2))
assert all(abs(A_IN - MU[0]) < min(gamma[0], gamma[j]) for j in (1, 2))
assert all(abs(A_IN - MU[j]) < gamma[j] for j in (1, 2))


def eq10(a):
    a = np.asarray(a, float)[..., None]
    inside = np.abs(a - MU[0]) < gamma  # every uniform is centred at mu_in
    return (W * inside / (2 * gamma)).sum(-1)


p8 = float(
    kian_prob_eq8(
        torch.tensor(W)[None],
        torch.tensor(normal_pdf(A_IN, MU[0], SIG[0] ** 2)),
        torch.tensor(SIG[1:]),
        1,
    )
)
p9 = float(mixture_pdf(A_T, W, MU, SIG**2))
p10 = float(eq10(A_T))
print(
    f"at a_t = mu_g2 = -1: (8) = {p8:.3f}, (10) = {p10:.3f}, exact (9) = {p9:.3f}; "
    f"(8) / (10) = {p8 / p10:.1f}"
)
assert (round(p8, 3), round(p10, 3), round(p9, 3)) == (1.835, 0.239, 0.208)
assert p8 > 7 * p10  # the claimed lower bound fails by a factor of 7.7

xs = np.linspace(-3.5, 3.5, 2001)
fig, ax = plt.subplots(figsize=(width(), 3.8))
ax.plot(xs, mixture_pdf(xs, W, MU, SIG**2), color="k", label="exact mixture (9)")
ax.plot(
    xs,
    eq10(xs),
    color="tab:blue",
    drawstyle="steps-mid",
    label="uniform mixture (10), centred at $\\mu_{in}$",
)
eq8_curve = (
    W[0] * normal_pdf(xs, MU[0], SIG[0] ** 2)
    + (W[1:] * normal_pdf(MU[1:], MU[1:], SIG[1:] ** 2)).sum()
)
ax.plot(
    xs,
    eq8_curve,
    "--",
    color="tab:red",
    label="(8) as a function of the inner sample $a_{in}$",
)
ax.plot([A_T] * 3, [p9, p10, p8], "o", color="tab:purple")
for val, txt, dy in (
    (p9, "(9)", -9),
    (p10, "(10)", 7),
    (p8, "(8) with $a_{in}=0$", -10),
):
    ax.annotate(
        f"{txt}: {val:.3f}",
        (A_T, val),
        xytext=(-70, dy),
        textcoords="offset points",
        va="center",
    )
ax.set_xlabel("action $a$")
ax.set_ylabel("probability density")
ax.set_title(
    "Prop. 4.4's counterexample: $\\mu_{in}=0$, $g_1=N(0.05, 0.1^2)$, "
    "$g_2=N(-1, 1)$, $\\hat w=(.2, .4, .4)$",
)
ax.legend(loc="upper right")
show(
    fig,
    "Prop. 4.4's counterexample: the exact mixture density (9), the uniform "
    "mixture (10) and KIAN's (8) as a function of the inner sample (exact "
    "computation, no training; the same at every budget).",
)

# %% [markdown]
# The red curve is not a density in $a$ at all: (8) gives the same number whichever policy was
# chosen, and a narrow knowledge policy contributes its full peak height $\hat w_{g_1}\,\pi_{g_1}(\mu_{g_1})$
# even when the action taken is far from $\mu_{g_1}$. So (8) should be read as what it is, a
# surrogate that KIAN plugs into SAC's entropy terms, not an approximation of (9) with a
# guaranteed direction.
#
# **Proposition 4.5** (as stated): with (8) and Prop. 4.4's conditions, maximising the variance
# no longer affects the distance between the means. The proof notebook finds the algebra right
# but the independence true *by construction*: the variance it computes is that of the uniform
# mixture (10), $\tfrac{\pi}{6}(\hat w_1\sigma_1^2+\hat w_2\sigma_2^2)$, whose components are all
# centred at $\mu_1$, so $\mu_2$ has been removed before the computation starts. The variance of
# what KIAN actually samples (the inner sample with probability $\hat w_1$, the knowledge mean
# otherwise) is $\hat w_1\sigma_1^2 + \hat w_1\hat w_2\Delta^2$ and still grows with the distance
# ([Prop. 4.5](../proofs/prop_4_5_variance_independence.md)). What *is* exactly true, and is what
# matters for training, is that KIAN's entropy estimate $-\log\pi$ from (8) does not depend on
# the knowledge means, so SAC's entropy bonus cannot push the inner policy away from the
# knowledge. The next cell shows all four quantities against the distance $\Delta$, by Monte Carlo
# with KIAN's sampling rule in one dimension.

# %%
w1, s1, s2, n_mc = 0.6, 0.5, 0.3, 200_000
gen = torch.Generator().manual_seed(seed(0))
# common random numbers
z = torch.randn(n_mc, generator=gen, dtype=torch.float64)
pick_inner = torch.rand(n_mc, generator=gen, dtype=torch.float64) < w1  # the choice e
deltas = np.linspace(0.0, 3.0, 13)
sampled_var, entropy_est, exact_h = [], [], []
for d in deltas:
    a_in = s1 * z  # mu_1 = 0
    a = torch.where(pick_inner, a_in, torch.full_like(a_in, d))  # mu_2 = d
    sampled_var.append(float(a.var()))
    p_in = torch.from_numpy(normal_pdf(a_in.numpy(), 0.0, s1**2))
    logp8 = kian_prob_eq8(
        torch.tensor([[w1, 1 - w1]], dtype=torch.float64),
        p_in,
        torch.tensor([s2], dtype=torch.float64),
        1,
    ).log()
    entropy_est.append(float(-logp8.mean()))
    exact_h.append(
        entropy_by_quadrature(mixture_pdf(X, [w1, 1 - w1], [0.0, d], [s1**2, s2**2]))
    )
sampled_var, entropy_est = np.array(sampled_var), np.array(entropy_est)
kian_var = w1 * s1**2 + w1 * (1 - w1) * deltas**2
surrogate_var = np.pi / 6 * (w1 * s1**2 + (1 - w1) * s2**2)
# what KIAN samples: grows with Delta (a Monte Carlo check: with 200,000 draws the
# relative standard error of a sample variance is below 0.005, so rtol 0.02 is 4 of
# them)
assert np.allclose(sampled_var, kian_var, rtol=0.02)
# (8)'s entropy estimate: exactly flat
assert np.ptp(entropy_est) == 0.0
# the exact mixture's entropy: grows
assert np.all(np.diff(exact_h) > 0)

fig, axes = plt.subplots(2, 1, figsize=(width(), 6.0))
axes[0].plot(
    deltas,
    sampled_var,
    "o",
    color="tab:red",
    label="variance of KIAN's samples (Monte Carlo)",
)
axes[0].plot(
    deltas,
    kian_var,
    color="tab:red",
    lw=1,
    label="$\\hat w_1\\sigma_1^2+\\hat w_1\\hat w_2\\Delta^2$",
)
axes[0].plot(
    deltas,
    mixture_variance(w1, s1**2, s2**2, deltas**2),
    color="k",
    lw=1,
    label="variance of the exact mixture (4)",
)
axes[0].axhline(
    surrogate_var,
    color="tab:blue",
    ls="--",
    label="Prop. 4.5's surrogate (10): "
    "$\\frac{\\pi}{6}(\\hat w_1\\sigma_1^2+\\hat w_2\\sigma_2^2)$",
)
axes[0].set_title("variance")
axes[0].legend()
axes[1].plot(
    deltas, exact_h, color="k", label="entropy of the exact mixture (quadrature)"
)
axes[1].plot(
    deltas,
    entropy_est,
    "o-",
    color="tab:red",
    label="KIAN's estimate $-\\mathbb{E}\\log\\pi$, eq. (8)",
)
axes[1].set_title("entropy (nats)")
axes[1].legend()
for ax in axes:
    ax.set_xlabel("distance between the means $\\Delta$")
fig.suptitle(f"two policies, $\\hat w_1$={w1}, $\\sigma_1$={s1}, $\\sigma_2$={s2}")
show(
    fig,
    f"Variance (top) and entropy (bottom) of KIAN's approximate probability (8) "
    f"and of the exact mixture (9) for two policies, $\\hat w_1$={w1}, "
    f"$\\sigma_1$={s1}, $\\sigma_2$={s2} (numerical integration, no training; "
    "the same at every budget).",
)

# %% [markdown]
# **What (8) does not fix.** (8) removes the knowledge means from the entropy estimate, but not
# the weights. The proof notebook of Prop. 4.5 adds that $-\mathbb E\log\pi$ from (8) is convex in
# the weights, so, taken alone, it is maximised at a vertex: all weight on the inner policy when
# its entropy is the larger one, $e\,\sigma_{in}^2 > \sigma_g^2$ in one dimension, all weight on
# the knowledge otherwise. So an entropy bonus still pulls the weights toward a wide inner
# policy early in training, when SAC's $\alpha$ is large and $\pi_{in}$ is wide; the reward
# has to pull them back. Here is the estimate over $\hat w_{in}$ in one dimension, for a
# knowledge std of $e^{-1}$ (the library's) and three inner widths.

# %%
s_g = KNOWLEDGE_STD
fig, ax = plt.subplots(figsize=(width(0.9), 3.2))
W_IN = np.linspace(0.0, 1.0, 101)
for s_in, color in zip([1.0, 0.25, 0.1], ["tab:red", "tab:orange", "tab:blue"]):
    # inner samples, mu_in = 0 (the knowledge mean does not matter)
    a_in = s_in * z[:50_000]
    p_in = torch.from_numpy(normal_pdf(a_in.numpy(), 0.0, s_in**2))
    est = np.array(
        [
            float(
                -kian_prob_eq8(
                    torch.tensor([[wi, 1 - wi]], dtype=torch.float64),
                    p_in,
                    torch.tensor([s_g], dtype=torch.float64),
                    1,
                )
                .log()
                .mean()
            )
            for wi in W_IN
        ]
    )
    best = W_IN[est.argmax()]
    # the two ends differ by >= 0.11 nats, the Monte Carlo error is ~0.003
    assert best in (0.0, 1.0) and (best == 1.0) == (math.e * s_in**2 > s_g**2)
    ax.plot(
        W_IN,
        est,
        color=color,
        label=f"$\\sigma_{{in}}$ = {s_in}: maximum at $\\hat w_{{in}}$ = {best:.0f}",
    )
ax.set_xlabel("weight of the inner policy $\\hat w_{in}$")
ax.set_ylabel("$-\\mathbb{E}\\log\\pi$ from (8) (nats)")
ax.set_title(f"KIAN's entropy estimate over the weights, knowledge std {s_g:.3f}")
ax.legend()
show(
    fig,
    f"KIAN's entropy estimate from (8) over the weights, knowledge std "
    f"{s_g:.3f} (exact computation, no training; the same at every budget).",
)

# %% [markdown]
# ## Choosing one policy: the straight-through Gumbel-softmax
#
# To draw $e\sim\hat w$ and still let gradients reach the weights, KIAN uses the Gumbel-softmax
# (Jang et al., 2016). The **Gumbel-max trick**: with $G_e = -\log(-\log U_e)$,
# $U_e\sim\mathcal U(0,1)$ independent, $\arg\max_e(\log\hat w_e + G_e)$ is distributed exactly as
# $\hat w$. The relaxation replaces the argmax by $y=\operatorname{softmax}((\log\hat w + G)/\tau)$,
# and the **straight-through** estimator uses the one-hot $h$ of $\arg\max y$ in the forward
# pass and the gradient of $y$ in the backward pass: $h + y - \operatorname{stopgrad}(y)$.
# `kgrl_min` uses $\tau=1$. The action is $\sum_e h_e\,\mathbf a_e$ over the candidates
# $(\mathbf a_{t,in}, \boldsymbol\mu_{t,g_1},\dots,\boldsymbol\mu_{t,g_n})$, so the critic's gradient
# reaches the weights through $y$.


# %%
def gumbel_st(log_w_hat, generator=None, tau=1.0):
    u = torch.rand(log_w_hat.shape, generator=generator, dtype=log_w_hat.dtype).clamp_(
        1e-10, 1.0
    )
    y = torch.softmax((log_w_hat - torch.log(-torch.log(u))) / tau, dim=-1)
    h = F.one_hot(y.argmax(-1), y.shape[-1]).to(y.dtype)
    return h + y - y.detach()


torch.manual_seed(seed(2))
logits = torch.randn(64, 4, requires_grad=True)
target = torch.randn(64, 4)
outs, grads = [], []
for fn in (gumbel_st, gumbel_choice):
    noise = torch.Generator().manual_seed(seed(3))  # the same draws for both
    out = fn(torch.log_softmax(logits, -1), generator=noise)
    (grad,) = torch.autograd.grad((out * target).sum(), logits)
    outs.append(out.detach())
    grads.append(grad)
torch.testing.assert_close(outs[0], outs[1])
torch.testing.assert_close(grads[0], grads[1])
# the forward value is one-hot
torch.testing.assert_close(outs[0], F.one_hot(outs[0].argmax(-1), 4).float())
assert grads[0].abs().sum() > 0  # ... and a gradient for the weights
print(
    "Gumbel straight-through == kgrl_min.actors.continuous.gumbel_choice\n"
    "  (values and gradients)"
)

# %% [markdown]
# The frequencies of the choices should be the weights. Here are 20,000 draws for three weight
# vectors, with $\pm 2$ standard errors.

# %%
N_DRAWS = 20_000
WEIGHTS = [[0.6, 0.25, 0.1, 0.05], [0.25, 0.25, 0.25, 0.25], [0.97, 0.01, 0.01, 0.01]]
fig, axes = plt.subplots(1, 3, figsize=(width(), 2.9), sharey=True)
gen = torch.Generator().manual_seed(seed(0))
for ax, wv in zip(axes, WEIGHTS):
    wv = torch.tensor(wv)
    choice = gumbel_choice(torch.log(wv).expand(N_DRAWS, -1), generator=gen)
    freq = choice.mean(0)
    se = torch.sqrt(wv * (1 - wv) / N_DRAWS)
    # 4 standard errors: a draw fails one of these 12 checks with probability < 1e-3
    assert torch.all((freq - wv).abs() < 4 * se + 1e-9), (freq, wv)
    idx = np.arange(4)
    ax.bar(idx - 0.2, wv, 0.4, color="lightgray", label="weight $\\hat w_e$")
    ax.bar(idx + 0.2, freq, 0.4, yerr=2 * se, color="tab:red", label="frequency chosen")
    ax.set_xticks(idx, ["in", "$g_1$", "$g_2$", "$g_3$"])
    ax.set_title("$\\hat w$ = (" + ", ".join(f"{x:.2g}" for x in wv.tolist()) + ")")
axes[0].legend()
show(
    fig,
    f"How often the straight-through Gumbel-softmax chooses each policy in "
    f"{N_DRAWS:,} draws, against the weights, with 2 standard errors (sampling, no "
    "training; the same at every budget).",
)

# %% [markdown]
# ## KIAN's continuous actor, assembled
#
# Now the pieces become KIAN's actor for continuous actions (Algorithm 1), on real FetchReach
# observations:
#
# 1. the inner policy $\pi_{in}$, an MLP to a mean and a log-std; the sample $\mathbf u\sim\mathcal N$
#    is squashed by $\tanh$ into the action box $[-1,1]^{4}$, so its log-density gets SAC's
#    correction $-\sum\log(1-\tanh^2 u)$;
# 2. the weights $w_e = \Phi(\mathbf s_t)\cdot\mathbf k_e$ and $\hat w=\operatorname{softmax}(w)$,
#    eqs. (1)-(2). For continuous actions `kgrl_min` follows Algorithm 1 with $c=1$ (raw dot
#    products, a $2\times 64$ query MLP, $d_k=4$); the cosine weights (6) and $\beta$ (7) belong
#    to the discrete fusion (5) of Chapter 4;
# 3. the Gumbel choice, the action, and the log-probability (8), with the knowledge policies'
#    fixed std $e^{-1}\approx 0.368$ (the paper gives none; the reference code uses log-std $-1$).
#
# We rebuild each step on the parameters of a fresh `KIANActor`, with the same random numbers,
# and compare.

# %%
ENV_ID = "FetchReach-v4"
kset = knowledge_for(ENV_ID)
envs = FetchBatch(ENV_ID, 8, seed=seed(0))
print(
    f"{ENV_ID}: goal-conditioned observation {envs.obs_dim} numbers, "
    f"action {envs.act_dim}, {envs.horizon} steps per episode;\n"
    f"knowledge set {kset.names} (std {KNOWLEDGE_STD:.3f})"
)
o = envs.reset()
views = []
for _ in range(6):
    views.append(goal_obs(o))
    o, *_ = envs.step(np.random.default_rng(seed(len(views))).uniform(-1, 1, (8, 4)))
obs_np = np.concatenate(views)
envs.close()
obs = torch.from_numpy(obs_np)
know = knowledge_tensor(kset, obs_np, 4)  # (B, K, 4): the programs' means
print("observations", tuple(obs.shape), "knowledge means", tuple(know.shape))

torch.manual_seed(seed(0))
kian = KIANActor(
    envs.obs_dim, 4, kset.names, [KNOWLEDGE_STD] * len(kset), hidden=(64, 64)
)
torch.manual_seed(seed(5))
a_lib, logp_lib, ex = kian(obs, know)

# the same random numbers, in the library's order: inner noise, then Gumbel noise
torch.manual_seed(seed(5))
mu, log_std = kian.inner_actor(obs)
u = mu + torch.randn_like(mu) * log_std.exp()
a_in = torch.tanh(u)
logp_in = torch.distributions.Normal(mu, log_std.exp()).log_prob(u).sum(
    -1
) - torch.log1p(-(a_in**2)).sum(-1)
w = kian.query(obs) @ kian.keys_matrix().T  # (B, 1 + K): inner key first
w_hat = torch.softmax(w, -1)
choice = gumbel_st(torch.log_softmax(w, -1))
a = (choice[..., None] * torch.cat([a_in[:, None], know], 1)).sum(1)
logp = torch.log(
    kian_prob_eq8(w_hat, logp_in.exp(), torch.tensor([KNOWLEDGE_STD] * len(kset)), 4)
)

torch.testing.assert_close(a, a_lib)
torch.testing.assert_close(w_hat, ex["w_hat"])
torch.testing.assert_close(choice.argmax(-1), ex["choice"])
torch.testing.assert_close(logp, logp_lib, rtol=1e-4, atol=1e-4)
assert a.abs().max() <= 1
print(
    f"assembled actor == kgrl_min KIANActor on {len(obs)} FetchReach states;\n"
    f"chose the knowledge in {int((ex['choice'] > 0).sum())} of them"
)

# %% [markdown]
# And the property Prop. 4.5 is really about, on the library's actor: the gradient of the
# log-probability with respect to the knowledge means is exactly zero with (8) (`fusion="modified"`,
# the method `kian`) and not with the exact mixture (9) (`fusion="naive"`, the ablation
# `kian_naive`). With (9), SAC's entropy term $-\alpha\log\pi$ is a function of how far the action
# is from each mean, which is where the pressure to separate comes from.

# %%
grad_norm = {}
for fusion in ("modified", "naive"):
    torch.manual_seed(seed(0))
    actor = KIANActor(
        envs.obs_dim,
        4,
        kset.names,
        [KNOWLEDGE_STD] * len(kset),
        hidden=(64, 64),
        fusion=fusion,
    )
    k_in = know.clone().requires_grad_(True)
    _, lp, _ = actor(obs, k_in)
    (gk,) = torch.autograd.grad(lp.sum(), k_in, allow_unused=True)
    grad_norm[fusion] = 0.0 if gk is None else float(gk.norm())
print("|d log pi / d knowledge means|:", grad_norm)
assert grad_norm["modified"] == 0.0 and grad_norm["naive"] > 0

# %% [markdown]
# ## Summary
#
# * Fusing Gaussian policies by weights gives a Gaussian mixture, whose variance
#   $\hat w_1\sigma_1^2+\hat w_2\sigma_2^2+\hat w_1\hat w_2\Delta^2$ rewards both a wide policy
#   (Prop. 4.2: all weight on it once $\sigma_1^2\ge\sigma_2^2+\Delta^2$) and distance between the
#   means (Prop. 4.3: $\Delta$ grows geometrically under ascent).
# * KIAN samples one policy by a straight-through Gumbel-softmax and scores the action with (8),
#   in which the knowledge means do not appear. Prop. 4.4's approximation and lower bound are
#   false as stated for two or more knowledge policies; Prop. 4.5 is true only of its uniform
#   stand-in. What holds exactly is that (8)'s entropy estimate ignores the knowledge means, so
#   the entropy bonus gives the inner policy no reason to move away from them.
# * The actor assembled here from these pieces equals `kgrl_min`'s `KIANActor`, output for
#   output; Chapter 7 trains it. The paper's continuous experiments (Fetch in Fig. 3 and
#   Tables 1-2) are compared with our stored runs on the [Results](09_results.md) page, and
#   each proposition's verdict is in the [proof notebooks](../proofs/appendix.md).
#
# ## Exercises
#
# 1. Repeat Prop. 4.4's counterexample with $n=1$ (drop $g_1$). Check the corrected bound of the
#    proof notebook, $e^{-\pi/4} < \pi_{KIAN}/\pi_{exact} < e^{\pi/4}$, on random samples.
# 2. In the Gumbel-choice cell, lower the temperature of the softmax. How do the frequencies of
#    the choices and the variance of the straight-through gradient change?

# %%
print(f"This chapter ran in {time.perf_counter() - T0:.1f} s at budget {BUDGET!r}.")
