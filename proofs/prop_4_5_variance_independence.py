# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Proposition 4.5: the maximised variance does not depend on the distance between means
#
# **The idea.** Proposition 4.3 showed that an entropy (variance) bonus on the exact Gaussian
# mixture pushes the inner policy's mean away from the knowledge policy's mean. KIAN's fix is the
# probability of eq. 8. Proposition 4.5 argues that with it the separation pressure is gone.
#
# **Proposition 4.5 (as written).** Let $\pi=\hat w_1\mathcal N(\mu_1,\sigma_1^2)+\hat w_2\mathcal N(\mu_2,\sigma_2^2)$.
# *If $\pi(a\mid s)$ is approximated as in eq. 8, and the three inequalities of Prop. 4.4 hold,
# then maximising the variance of $\pi$ will not affect the distance between $\mu_1$ and $\mu_2$.*
#
# **The proof** replaces $\pi$ by the recentred uniform mixture of Prop. 4.4,
# $\hat\pi = \hat w_1\,\mathcal U(\mu_1\pm\gamma_1) + \hat w_2\,\mathcal U(\mu_1\pm\gamma_2)$
# with $\gamma_j = \sigma_j\sqrt{p/2}$. It computes
# $\mathbb V_{\hat\pi} = \hat w_1\gamma_1^2/3+\hat w_2\gamma_2^2/3 = \tfrac p6(\hat w_1\sigma_1^2+\hat w_2\sigma_2^2)$,
# which contains no $\mu$ at all.
#
# We check the algebra, then ask which distribution this is the variance *of*, and what the
# entropy term KIAN actually optimises does.
#
# Result: **holds as stated**. The computation is right, and the independence is true *by
# construction*: both uniforms are centred at $\mu_1$, so $\mu_2$ has been removed. The variance
# of the distribution KIAN actually samples from still grows with $(\mu_1-\mu_2)^2$. The
# substantive, correct statement is a different one, which we prove and check: **KIAN's entropy
# estimate $-\mathbb E\log\pi^{\rm KIAN}$ is exactly independent of $\mu_1$ and $\mu_2$**, with or
# without the three inequalities.

# %%
import numpy as np
import sympy as sp
import matplotlib.pyplot as plt

rng = np.random.default_rng(20230406)
x = sp.symbols("x", real=True)
mu1, mu2, D, eps_ = sp.symbols("mu1 mu2 Delta epsilon", real=True)
s1, s2, g1, g2, c = sp.symbols("sigma1 sigma2 gamma1 gamma2 c", positive=True)
w = sp.symbols("w", positive=True)              # hat w_1; hat w_2 = 1 - w

# %% [markdown]
# ## 1. The proof's algebra
#
# A uniform on $[\mu-c,\mu+c]$ has mean $\mu$ and variance $(2c)^2/12 = c^2/3$. The mixture's
# moments follow by linearity. Then substitute $\gamma_j^2 = p\sigma_j^2/2$.

# %%
def uniform_moment(k, centre, half):
    return sp.integrate(x ** k / (2 * half), (x, centre - half, centre + half))


assert sp.simplify(uniform_moment(0, mu1, c) - 1) == 0
assert sp.simplify(uniform_moment(1, mu1, c) - mu1) == 0
assert sp.simplify(uniform_moment(2, mu1, c) - mu1 ** 2 - c ** 2 / 3) == 0      # variance c^2 / 3 = (2c)^2 / 12
E1 = w * uniform_moment(1, mu1, g1) + (1 - w) * uniform_moment(1, mu1, g2)
E2 = w * uniform_moment(2, mu1, g1) + (1 - w) * uniform_moment(2, mu1, g2)
assert sp.simplify(E1 - mu1) == 0
assert sp.simplify(E2 - (mu1 ** 2 + w * g1 ** 2 / 3 + (1 - w) * g2 ** 2 / 3)) == 0
V_hat = sp.simplify(E2 - E1 ** 2)
assert sp.simplify(V_hat - (w * g1 ** 2 / 3 + (1 - w) * g2 ** 2 / 3)) == 0
V_hat_sigma = V_hat.subs({g1: s1 * sp.sqrt(sp.pi / 2), g2: s2 * sp.sqrt(sp.pi / 2)})
assert sp.simplify(V_hat_sigma - sp.pi / 6 * (w * s1 ** 2 + (1 - w) * s2 ** 2)) == 0
assert sp.diff(V_hat_sigma, mu1) == 0 and sp.diff(V_hat_sigma, mu2) == 0
print("Var(pi_hat) =", sp.factor(V_hat_sigma))

# %% [markdown]
# The same holds for $m$ components (all centred at $\mu_1$):
# $\mathbb V = \tfrac p6\sum_j\hat w_j\sigma_j^2$. A numerical check on random mixtures, by
# quadrature of the piecewise-constant density, and the fact the proof never uses: the three
# inequalities play no role in this computation.

# %%
for trial in range(200):
    m = int(rng.integers(2, 6))
    wv, sds, centre = rng.dirichlet(np.ones(m)), np.exp(rng.uniform(-2, 2, m)), rng.normal() * 10
    hs = sds * np.sqrt(np.pi / 2)
    br = np.unique(np.concatenate([centre - hs, centre + hs]))
    xs_mid = (br[:-1] + br[1:]) / 2
    dens = (wv[:, None] * (np.abs(xs_mid[None] - centre) < hs[:, None]) / (2 * hs[:, None])).sum(0)
    # exact integrals of x and x^2 over each piece of constant density
    m1 = (dens * (br[1:] ** 2 - br[:-1] ** 2) / 2).sum()
    m2 = (dens * (br[1:] ** 3 - br[:-1] ** 3) / 3).sum()
    assert abs(m1 - centre) < 1e-9 * (1 + abs(centre))
    assert abs((m2 - m1 ** 2) - np.pi / 6 * (wv @ sds ** 2)) < 1e-8 * (1 + m2)

# %% [markdown]
# ## 2. Whose variance is it?
#
# $\hat\pi$ is the recentred uniform mixture of Prop. 4.4. That notebook showed that it agrees
# with the full-height sum only *at the sampled actions*; as a density it is not the mixture (KL up
# to 0.94 nats) and not what KIAN samples. Two distributions that matter:
#
# * **the exact fused policy** (eq. 3): $\mathbb V = \hat w_1\sigma_1^2+\hat w_2\sigma_2^2+\hat w_1\hat w_2\Delta^2$
#   (Prop. 4.2);
# * **KIAN's actual action distribution**: with probability $\hat w_1$, $a\sim\mathcal N(\mu_1,\sigma_1^2)$;
#   with probability $\hat w_2$, $a=\mu_2$ exactly. So $\mathbb V = \hat w_1\sigma_1^2+\hat w_1\hat w_2\Delta^2$.
#
# Both grow with $\Delta^2$. If "the variance of $\pi$" means the variance of the actions, the
# separation pressure is still there. SymPy derives the second formula, and Monte Carlo confirms it.

# %%
E1_kian = w * mu1 + (1 - w) * mu2
E2_kian = w * (mu1 ** 2 + s1 ** 2) + (1 - w) * mu2 ** 2
V_kian_sampling = sp.simplify(E2_kian - E1_kian ** 2)
assert sp.simplify(V_kian_sampling - (w * s1 ** 2 + w * (1 - w) * (mu1 - mu2) ** 2)) == 0
assert sp.simplify(sp.diff(V_kian_sampling, mu1) - 2 * w * (1 - w) * (mu1 - mu2)) == 0

mc = np.random.default_rng(11)
for trial in range(20):
    wv, sd1, m1v, m2v = rng.uniform(0.1, 0.9), np.exp(rng.normal()), rng.normal(), rng.normal() * 3
    n = 400_000
    pick_inner = mc.uniform(size=n) < wv
    acts = np.where(pick_inner, m1v + sd1 * mc.normal(size=n), m2v)
    formula = wv * sd1 ** 2 + wv * (1 - wv) * (m1v - m2v) ** 2
    assert abs(acts.var() - formula) < 0.02 * formula + 1e-3
print("KIAN's sampled actions: Var = w1 s1^2 + w1 w2 (mu1 - mu2)^2 (symbolic and Monte Carlo)")

# %% [markdown]
# ## 3. What KIAN's entropy term actually does
#
# In maximum-entropy RL (SAC), the entropy enters as $-\mathbb E[\log\pi(a_t\mid s)]$ over the
# sampled actions, with KIAN's $\pi^{\rm KIAN}$ of eq. 8:
# $$\pi^{\rm KIAN} = \hat w_1\mathcal N(a_{in};\mu_1,\sigma_1^2) + \hat w_2\mathcal N(\mu_2;\mu_2,\sigma_2^2),\qquad a_{in} = \mu_1+\sigma_1\varepsilon .$$
# The second term is the constant $\hat w_2/\sqrt{2p\sigma_2^2}$. With the reparameterisation the
# first is $\hat w_1\varphi(\varepsilon)/\sigma_1$. **Neither involves $\mu_1$ or $\mu_2$.** The
# entropy estimate, and hence its gradient with respect to the means, is exactly independent of
# the distance between them. This holds for every $\varepsilon$, not only in expectation, and
# without the three inequalities. This is the correct form of the proposition's message. By
# contrast, the exact mixture density (eq. 9, KIAN's "naive" ablation) at the sampled action does
# depend on $\Delta$.

# %%
def normal_sym(v, m, sd):
    return sp.exp(-(v - m) ** 2 / (2 * sd ** 2)) / sp.sqrt(2 * sp.pi * sd ** 2)


a_in = mu1 + s1 * eps_
log_kian = sp.log(w * normal_sym(a_in, mu1, s1) + (1 - w) * normal_sym(mu2, mu2, s2))
log_kian = sp.simplify(log_kian)
assert sp.diff(log_kian, mu1) == 0 and sp.diff(log_kian, mu2) == 0
print("log pi_KIAN(a_in) =", log_kian)
log_naive_inner = sp.log(w * normal_sym(a_in, mu1, s1) + (1 - w) * normal_sym(a_in, mu2, s2))
assert sp.simplify(sp.diff(log_naive_inner, mu2)) != 0

# %% [markdown]
# Numerically, with common random numbers (the same $\varepsilon$ for every $\Delta$), the eq. 8
# estimate is *identical* across $\Delta$. The eq. 9 estimate is not: on every instance tested it
# is non-decreasing in $|\Delta|$, so the naive fusion keeps the separating force of Prop. 4.3.
# That is an observation on these instances, not a theorem: its expectation is not an entropy,
# because KIAN's action distribution has an atom at $\mu_2$.

# %%
GH_X, GH_W = np.polynomial.hermite_e.hermegauss(80)
GH_W = GH_W / GH_W.sum()


def npdf(v, m, sd):
    return np.exp(-0.5 * ((v - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


def entropy_estimates(wv, sd1, sd2, m1v, m2v, eps_samples):
    """-E log pi(a) over KIAN's sampling, with eq. 8 and with the exact mixture (eq. 9)."""
    a_inner = m1v + sd1 * eps_samples
    kian = -np.log(wv * npdf(a_inner, m1v, sd1) + (1 - wv) * npdf(m2v, m2v, sd2)).mean()
    naive_inner = -np.log(wv * npdf(a_inner, m1v, sd1) + (1 - wv) * npdf(a_inner, m2v, sd2)).mean()
    naive_at_mu2 = -np.log(wv * npdf(m2v, m1v, sd1) + (1 - wv) * npdf(m2v, m2v, sd2))
    # eq. 8 gives the same value whichever policy was picked; the exact density does not
    return kian, wv * naive_inner + (1 - wv) * naive_at_mu2


crn = np.random.default_rng(3).normal(size=5_000)
non_monotone = 0
for trial in range(60):
    wv, sd1, sd2 = rng.uniform(0.02, 0.98), *np.exp(rng.uniform(-1.5, 1.5, 2))
    deltas = np.linspace(0, 10 * max(sd1, sd2), 60)
    est = np.array([entropy_estimates(wv, sd1, sd2, d0, 0.0, crn) for d0 in deltas])
    assert np.all(np.abs(est[:, 0] - est[0, 0]) < 1e-12)          # eq. 8: exactly flat in Delta
    assert est[-1, 1] > est[0, 1] + 1e-6                            # eq. 9: larger when far apart
    non_monotone += np.any(np.diff(est[:, 1]) < -1e-9)
    gh = (-GH_W * np.log(wv * npdf(GH_X, 0, 1) / sd1 + (1 - wv) * npdf(0, 0, sd2))).sum()
    assert abs(gh - est[0, 0]) < 0.05                              # Monte Carlo vs quadrature
print(f"eq. 8 estimate flat in Delta on 60 problems; eq. 9 estimate decreasing somewhere on {non_monotone}")
assert non_monotone == 0

# %% [markdown]
# ## 4. A remark beyond the paper: the weights
#
# Prop. 4.5 is about the means. What about the weights, where Prop. 4.2 found the imbalance? With
# eq. 8 the entropy estimate is
# $f(\hat w_1) = -\mathbb E_\varepsilon\log\big(\hat w_1\varphi(\varepsilon)/\sigma_1 + (1-\hat w_1)/\sqrt{2p\sigma_2^2}\big)$.
# That is $-\log$ of a function affine in $\hat w_1$, averaged, so it is **convex** in the weights.
# Its maximum over the simplex is therefore at a vertex: all weight on the inner policy if
# $\tfrac12\ln(2pe\sigma_1^2) > \tfrac12\ln(2p\sigma_2^2)$, i.e. $e\sigma_1^2>\sigma_2^2$, and all
# weight on the knowledge policy otherwise. The surrogate variance $\tfrac p6(\hat w_1\sigma_1^2+\hat w_2\sigma_2^2)$
# is linear in $\hat w$, also maximised at a vertex. So for continuous KIAN the entropy term,
# taken alone, still prefers an all-or-nothing attention. In training the $Q$-term competes with
# it, so this says nothing about KIAN's results, only about what eq. 8 fixes (separation) and what
# it does not (imbalance over the weights).

# %%
eps_sym = sp.symbols("e", real=True)
A = sp.exp(-eps_sym ** 2 / 2) / sp.sqrt(2 * sp.pi) / s1
B = 1 / sp.sqrt(2 * sp.pi * s2 ** 2)
integrand = -sp.log(w * A + (1 - w) * B)
assert sp.simplify(sp.diff(integrand, w, 2) - (A - B) ** 2 / (w * A + (1 - w) * B) ** 2) == 0   # >= 0: convex
assert sp.simplify(sp.diff(V_hat_sigma, w) - sp.pi / 6 * (s1 ** 2 - s2 ** 2)) == 0            # linear

ws = np.linspace(0, 1, 201)
for trial in range(100):
    sd1, sd2 = np.exp(rng.uniform(-1.5, 1.5, 2))
    f = np.array([(-GH_W * np.log(wv * npdf(GH_X, 0, 1) / sd1 + (1 - wv) * npdf(0, 0, sd2))).sum() for wv in ws])
    assert np.all(np.diff(f, 2) >= -1e-9)                                   # convex in w
    best = ws[np.argmax(f)]
    assert best in (0.0, 1.0) and (best == 1.0) == (np.e * sd1 ** 2 > sd2 ** 2)
    assert abs(f[-1] - 0.5 * np.log(2 * np.pi * np.e * sd1 ** 2)) < 1e-6 and abs(f[0] - 0.5 * np.log(2 * np.pi * sd2 ** 2)) < 1e-12
print("eq. 8 entropy estimate: convex in the weights, maximised at a vertex (100 problems)")

# %% [markdown]
# ## 5. The library
#
# `kgrl_min.actors.continuous.KIANActor` implements eq. 8 (`fusion="modified"`) and the exact
# mixture at the action taken (`fusion="naive"`). We check that (i) the library's `kian_log_prob`
# and `mixture_log_prob` agree with the formulas above, and (ii) the actor's log-probability has
# **zero gradient with respect to the knowledge means** under eq. 8, for any sampled policy, and a
# nonzero one under the naive fusion.

# %%
import os
import sys
from pathlib import Path

for root in [Path.cwd(), *Path.cwd().parents, *(Path(p) for p in os.environ.get("KGRL_ROOT", "").split(os.pathsep) if p)]:
    if (root / "kgrl_min" / "actors" / "continuous.py").exists():
        sys.path.insert(0, str(root))
        break
import torch  # noqa: E402
from kgrl_min.actors.continuous import KIANActor, kian_log_prob, gaussian_log_prob, gaussian_log_prob_at_mean, mixture_log_prob  # noqa: E402

torch.set_num_threads(1)   # small tensors: one thread is faster on a shared 2-core machine
torch.manual_seed(0)
for trial in range(30):
    wv, sd1, sd2, m1v, m2v = rng.uniform(0.05, 0.95), *np.exp(rng.uniform(-1, 1, 2)), *rng.normal(0, 1, 2)
    e = rng.normal()
    a_inner = m1v + sd1 * e
    log_w = torch.log(torch.tensor([[wv, 1 - wv]], dtype=torch.float64))
    lp_in = gaussian_log_prob(torch.tensor([[a_inner]], dtype=torch.float64), torch.tensor([[m1v]], dtype=torch.float64),
                              torch.tensor([[np.log(sd1)]], dtype=torch.float64))
    lp_ext = gaussian_log_prob_at_mean(torch.tensor([sd2], dtype=torch.float64), 1)
    lib9 = kian_log_prob(log_w, lp_in, lp_ext).item()
    assert abs(lib9 - np.log(wv * npdf(a_inner, m1v, sd1) + (1 - wv) * npdf(m2v, m2v, sd2))) < 1e-12
    comp = torch.tensor([[np.log(npdf(a_inner, m1v, sd1)), np.log(npdf(a_inner, m2v, sd2))]], dtype=torch.float64)
    assert abs(mixture_log_prob(log_w, comp).item() - np.log(wv * npdf(a_inner, m1v, sd1) + (1 - wv) * npdf(a_inner, m2v, sd2))) < 1e-12

grads = {}
for fusion in ("modified", "naive"):
    torch.manual_seed(1)
    actor = KIANActor(obs_dim=5, act_dim=2, knowledge_names=["g1", "g2"], knowledge_stds=[0.3, 0.5], hidden=(32, 32), fusion=fusion)
    obs = torch.randn(256, 5)
    know = (torch.rand(256, 2, 2) * 1.6 - 0.8).requires_grad_(True)
    _, logp, extras = actor(obs, know)
    logp.sum().backward()
    # know.grad is None when log pi does not depend on the knowledge means at all
    grads[fusion] = 0.0 if know.grad is None else know.grad.abs().max().item()
    assert torch.isfinite(logp).all()
    if fusion == "modified":
        assert len(set(extras["choice"].tolist())) == 3      # all three policies were picked somewhere
print("max |d log pi / d knowledge means|:", {k: f"{v:.3g}" for k, v in grads.items()})
assert grads["modified"] == 0.0 and grads["naive"] > 1e-3

# %% [markdown]
# ## 6. Picture

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
deltas = np.linspace(-5, 5, 201)
wv, sd1, sd2 = 0.6, 1.0, 0.4
axes[0].plot(deltas, np.full_like(deltas, np.pi / 6 * (wv * sd1 ** 2 + (1 - wv) * sd2 ** 2)), label="surrogate pi_hat (Prop. 4.5)")
axes[0].plot(deltas, wv * sd1 ** 2 + (1 - wv) * sd2 ** 2 + wv * (1 - wv) * deltas ** 2, label="exact mixture (eq. 3)")
axes[0].plot(deltas, wv * sd1 ** 2 + wv * (1 - wv) * deltas ** 2, "--", label="KIAN's sampled actions")
axes[0].set(xlabel="Delta = mu_1 - mu_2", ylabel="variance", title="w_1 = 0.6, sigma = (1, 0.4)")
axes[0].legend(fontsize=8)
est = np.array([entropy_estimates(wv, sd1, sd2, d0, 0.0, crn) for d0 in deltas])
axes[1].plot(deltas, est[:, 0], label="-E log pi, eq. 8 (KIAN)")
axes[1].plot(deltas, est[:, 1], label="-E log pi, eq. 9 (naive)")
axes[1].set(xlabel="Delta", ylabel="entropy estimate (nats)", title="what the entropy bonus sees")
axes[1].legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Verdict
#
# **Proposition 4.5: holds as stated.** $\mathbb V_{\hat\pi} = \tfrac p6(\hat w_1\sigma_1^2+\hat w_2\sigma_2^2)$
# is verified line by line and for $m$ components. It contains no mean, by construction (both
# uniforms are centred at $\mu_1$), and the three inequalities are not needed.
#
# Caveats:
# * the variance of what KIAN *samples* is $\hat w_1\sigma_1^2+\hat w_1\hat w_2\Delta^2$, and that
#   of the exact mixture is $\dots+\hat w_1\hat w_2\Delta^2$: both still grow with the distance.
# * The correct statement behind the proposition, proved and checked above (also on the library's
#   `KIANActor`, zero gradient with respect to the knowledge means), is this: **KIAN's entropy
#   estimate $-\log\pi^{\rm KIAN}$ does not depend on $\mu_1$ or $\mu_2$ at all**, for every
#   sample, so the entropy bonus exerts no separating force.
# * Beyond the paper: that estimate is convex in the weights, so taken alone it pushes the
#   attention to a vertex (inner policy iff $e\sigma_1^2>\sigma_2^2$).

# %%
verdicts = {"Prop. 4.5": "holds as stated (for the surrogate pi_hat; by construction)"}
assert grads["modified"] == 0.0
print(verdicts)
