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
# # Proposition 4.3: distribution separation in continuous control
#
# **The idea.** Proposition 4.2 fixed the means and moved the weights. Now fix the weights and the
# variances and move the **means**. The variance of the fused Gaussian mixture contains the term
# $\hat w_1\hat w_2(\mu_1-\mu_2)^2$, so an entropy (or variance) bonus pays the inner policy to
# move *away* from the knowledge policy. That is bad for KGRL, because the knowledge policy was
# supposed to guide exploration.
#
# **Proposition 4.3 (as written).** Let $\pi = \hat w_1\mathcal N(\mu_1,\sigma_1^2) +
# \hat w_2\mathcal N(\mu_2,\sigma_2^2)$. *If $\hat w_1, \hat w_2, \sigma_1^2, \sigma_2^2$ are
# fixed, then maximising the variance of $\pi$ will increase the distance between $\mu_1$ and
# $\mu_2$.*
#
# We check it symbolically and numerically, probe the degenerate cases, and look at the entropy
# instead of the variance, at bounded action spaces, and at $m\ge3$ policies.
#
# Result: **holds under stated conditions**. It needs $\hat w_1\hat w_2 > 0$ (always true for
# softmax weights) and $\mu_1\ne\mu_2$ at the start. The variance has no maximiser, only a supremum,
# so "maximising" means ascending. With three or more policies a particular pair can move
# *closer* for a while, even though the total spread grows.

# %%
import numpy as np
import sympy as sp
import scipy.linalg as sla
import matplotlib.pyplot as plt

rng = np.random.default_rng(20230403)

w, s1, s2 = sp.symbols("w sigma1 sigma2", positive=True)
mu1, mu2, D, D0, t = sp.symbols("mu1 mu2 Delta Delta0 t", real=True)
V = w * s1 ** 2 + (1 - w) * s2 ** 2 + w * (1 - w) * (mu1 - mu2) ** 2   # Prop. 4.2, verified there

# %% [markdown]
# ## 1. The variance as a function of the means
#
# With $\Delta = \mu_1-\mu_2$, $\mathbb V = c + \hat w_1\hat w_2\Delta^2$, where $c$ does not
# depend on the means. The gradient is $\partial_{\mu_1}\mathbb V = 2\hat w_1\hat w_2\Delta =
# -\partial_{\mu_2}\mathbb V$. Gradient ascent with rate 1 therefore gives
# $\dot\Delta = 4\hat w_1\hat w_2\Delta$, so $\Delta(t) = \Delta_0 e^{4\hat w_1\hat w_2 t}$. The
# distance grows exponentially unless $\hat w_1\hat w_2 = 0$ or $\Delta_0 = 0$. SymPy checks each
# of these.

# %%
g1, g2 = sp.diff(V, mu1), sp.diff(V, mu2)
assert sp.simplify(g1 - 2 * w * (1 - w) * (mu1 - mu2)) == 0 and sp.simplify(g1 + g2) == 0
assert sp.simplify(sp.diff(V, mu1, mu2) + 2 * w * (1 - w)) == 0
Delta_t = sp.Function("Delta")
# d Delta / dt = d mu1/dt - d mu2/dt = g1 - g2, written in terms of Delta
rate = sp.simplify((g1 - g2).subs(mu1, mu2 + Delta_t(t)))
assert sp.simplify(rate - 4 * w * (1 - w) * Delta_t(t)) == 0
ode = sp.Eq(Delta_t(t).diff(t), rate)
sol = sp.dsolve(ode, Delta_t(t), ics={Delta_t(0): D0})
assert sp.simplify(sol.rhs - D0 * sp.exp(4 * w * (1 - w) * t)) == 0
print("gradient flow:", sol)
# |Delta| is non-decreasing along the flow: d(Delta^2)/dt = 8 w (1 - w) Delta^2 >= 0
assert sp.simplify(sp.diff(sol.rhs ** 2, t) - 8 * w * (1 - w) * sol.rhs ** 2) == 0
# no maximiser: V / Delta^2 -> w (1 - w) > 0, so V is unbounded in Delta for 0 < w < 1
assert sp.simplify(sp.limit(V.subs(mu1, mu2 + D) / D ** 2, D, sp.oo) - w * (1 - w)) == 0

# %% [markdown]
# **Degenerate cases.**
# * $\hat w_1\hat w_2 = 0$: $\mathbb V$ does not depend on the means, so the claim fails. This
#   cannot happen in KIAN, where $\hat w$ comes from a softmax and is strictly positive.
# * $\Delta = 0$: the gradient vanishes, and plain gradient ascent stays put. It is an
#   *unstable* stationary point (a minimum along $\Delta$, second derivative
#   $2\hat w_1\hat w_2>0$), so any perturbation grows.
# * $\sigma_1^2,\sigma_2^2$ play no role.

# %%
for wv in [sp.Integer(0), sp.Integer(1)]:
    assert sp.diff(V.subs(w, wv), mu1) == 0 and sp.diff(V.subs(w, wv), mu2) == 0
assert g1.subs(mu1, mu2) == 0
assert sp.simplify(sp.diff(V.subs(mu1, mu2 + D), D, 2) - 2 * w * (1 - w)) == 0

# %% [markdown]
# ## 2. Numerical gradient ascent on random problems
#
# Plain gradient ascent on $(\mu_1,\mu_2)$ with finite steps. The gradient is computed two ways:
# from the formula, and by quadrature of the mixture's second moment (differentiating
# $\int a^2\pi$ and $\int a\,\pi$ in $\mu_j$). The distance must grow at every step, and for
# $\hat w_1\hat w_2 = 0$ it must not move.

# %%
GL_X, GL_W = np.polynomial.legendre.leggauss(48)


def quad_nodes(mus, sds, k=14.0):
    br = np.unique(np.concatenate([np.asarray(mus) - k * np.asarray(sds), np.asarray(mus),
                                   np.asarray(mus) + k * np.asarray(sds)]))
    lo, hi = br[:-1], br[1:]
    return ((hi - lo)[:, None] / 2 * GL_X + (hi + lo)[:, None] / 2).ravel(), ((hi - lo)[:, None] / 2 * GL_W).ravel()


def npdf(xx, m, sd):
    return np.exp(-0.5 * ((xx - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


def grad_by_quadrature(wv, m1, m2, sd1, sd2):
    """d Var / d mu_j, with d pdf_j / d mu_j = pdf_j (x - mu_j) / sd_j^2, integrated numerically."""
    xs, qw = quad_nodes([m1, m2], [sd1, sd2])
    p1, p2 = npdf(xs, m1, sd1), npdf(xs, m2, sd2)
    mean = (qw * xs * (wv * p1 + (1 - wv) * p2)).sum()
    out = []
    for wj, pj, mj, sj in [(wv, p1, m1, sd1), (1 - wv, p2, m2, sd2)]:
        dp = wj * pj * (xs - mj) / sj ** 2
        d_second, d_mean = (qw * xs ** 2 * dp).sum(), (qw * xs * dp).sum()
        out.append(d_second - 2 * mean * d_mean)
    return np.array(out)


for trial in range(200):
    wv = rng.uniform(0.01, 0.99) if trial % 10 else float(rng.integers(0, 2))   # 10% degenerate
    sd1, sd2 = np.exp(rng.uniform(-1, 1, 2))
    m = rng.normal(0, 1, 2)
    dist = [abs(m[0] - m[1])]
    for step in range(20):
        g_formula = 2 * wv * (1 - wv) * (m[0] - m[1]) * np.array([1.0, -1.0])
        if step < 2:
            assert np.allclose(grad_by_quadrature(wv, m[0], m[1], sd1, sd2), g_formula, atol=1e-9)
        m = m + 0.05 * g_formula
        dist.append(abs(m[0] - m[1]))
    dist = np.array(dist)
    if 0 < wv < 1:
        assert np.all(np.diff(dist) > 0)
    else:
        assert np.all(dist == dist[0])
print("gradient ascent separates the means on every non-degenerate problem (200 problems)")

# %% [markdown]
# ## 3. Bounded actions: a real maximiser
#
# Real action spaces are bounded (Fetch: $[-1, 1]$). On a box $\mu_j\in[-1,1]$ the variance does
# have a maximum: the two means sit at opposite ends, $\Delta = \pm2$, the largest separation
# possible. A brute-force grid search confirms it on random weights.

# %%
Vnum = sp.lambdify((w, s1, s2, mu1, mu2), V, "numpy")
grid = np.linspace(-1, 1, 201)
M1, M2 = np.meshgrid(grid, grid, indexing="ij")
for trial in range(50):
    wv, sd1, sd2 = rng.uniform(0.01, 0.99), *np.exp(rng.uniform(-1, 1, 2))
    vals = Vnum(wv, sd1, sd2, M1, M2)
    i, j = np.unravel_index(np.argmax(vals), vals.shape)
    assert abs(abs(grid[i] - grid[j]) - 2.0) < 1e-12

# %% [markdown]
# ## 4. The entropy instead of the variance
#
# The objective of maximum-entropy RL is the entropy. For two Gaussians it has no closed form,
# it has the upper bound
# $$H(\pi)\ \le\ h(\hat w) + \hat w_1H(\pi_1)+\hat w_2H(\pi_2),$$
# where $h$ is the binary entropy, and it approaches that bound as $|\Delta|\to\infty$. On a grid of
# $\Delta$ for random weights and variances, we find $H$ non-decreasing in $|\Delta|$ and
# approaching the upper bound. So the entropy bonus also pushes the means apart. This is a
# numerical observation backed by asserts on these instances, not a proof.

# %%
def mixture_entropy_vs_delta(wv, sd1, sd2, deltas):
    out = []
    for dl in deltas:
        xs, qw = quad_nodes([dl, 0.0], [sd1, sd2])
        p = wv * npdf(xs, dl, sd1) + (1 - wv) * npdf(xs, 0.0, sd2)
        out.append(-(qw * np.where(p > 0, p * np.log(np.where(p > 0, p, 1)), 0)).sum())
    return np.array(out)


def h_gauss(sd):
    return 0.5 * np.log(2 * np.pi * np.e * sd ** 2)


for trial in range(60):
    wv = rng.uniform(0.02, 0.98)
    sd1, sd2 = np.exp(rng.uniform(-1.5, 1.5, 2))
    deltas = np.linspace(0, 12 * max(sd1, sd2), 40)
    Hs = mixture_entropy_vs_delta(wv, sd1, sd2, deltas)
    upper = -wv * np.log(wv) - (1 - wv) * np.log(1 - wv) + wv * h_gauss(sd1) + (1 - wv) * h_gauss(sd2)
    assert np.all(np.diff(Hs) >= -1e-10) and np.all(Hs <= upper + 1e-9) and upper - Hs[-1] < 1e-6
print("entropy is non-decreasing in |Delta| and tends to h(w) + sum_j w_j H_j on 60 problems")

# %% [markdown]
# ## 5. Three or more policies
#
# For $m$ components $\mathbb V = \sum_j\hat w_j\sigma_j^2 + \sum_{j<k}\hat w_j\hat w_k(\mu_j-\mu_k)^2$,
# with gradient $\partial_{\mu_j}\mathbb V = 2\hat w_j(\mu_j-\bar\mu)$, where
# $\bar\mu = \sum_k\hat w_k\mu_k$. Each mean runs away from the weighted centre, and the total
# spread $\sum_{j<k}\hat w_j\hat w_k(\mu_j-\mu_k)^2$ grows. But a *given* pair can move closer.
# With $\mu = (0, 1, 10)$ and $\hat w = (0.1, 0.8, 0.1)$,
# $\tfrac{d}{dt}(\mu_2-\mu_1) = -1.28 + 0.36 = -0.92 < 0$. The flow is linear,
# $\dot\mu = A\mu$ with $A = 2\,\mathrm{diag}(\hat w)(I - \mathbf 1\hat w^\top)$, and it drives
# $\mu_2$ right through $\mu_1$ (distance 0 at $t\approx0.8$) before the pair separates for good.

# %%
v = sp.symbols("v1:4", positive=True)
mm = sp.symbols("m1:4", real=True)
ss = sp.symbols("t1:4", positive=True)
V3 = sum(v[j] * ss[j] ** 2 for j in range(3)) + sum(v[j] * v[k] * (mm[j] - mm[k]) ** 2 for j in range(3) for k in range(j + 1, 3))
mbar = sum(v[j] * mm[j] for j in range(3))
for j in range(3):
    assert sp.simplify((sp.diff(V3, mm[j]) - 2 * v[j] * (mm[j] - mbar)).subs(v[2], 1 - v[0] - v[1])) == 0

w3 = np.array([0.1, 0.8, 0.1])
mu0 = np.array([0.0, 1.0, 10.0])
A = 2 * np.diag(w3) @ (np.eye(3) - np.outer(np.ones(3), w3))
rate_21 = (A @ mu0)[1] - (A @ mu0)[0]
print(f"d(mu2 - mu1)/dt at t = 0: {rate_21:.2f}")
assert abs(rate_21 + 0.92) < 1e-12
ts = np.linspace(0, 3, 301)
traj = np.array([sla.expm(A * tt) @ mu0 for tt in ts])
gap21 = np.abs(traj[:, 1] - traj[:, 0])
spread = np.array([sum(w3[j] * w3[k] * (mu[j] - mu[k]) ** 2 for j in range(3) for k in range(j + 1, 3)) for mu in traj])
print(f"|mu2 - mu1|: {gap21[0]:.2f} at t=0, min {gap21.min():.4f} at t={ts[gap21.argmin()]:.2f}, {gap21[-1]:.2f} at t=3")
assert gap21.min() < 0.01 and gap21[-1] > 5 and np.all(np.diff(spread) > 0)

# %% [markdown]
# Random 3- to 5-component problems show how common this is. On each, we look for a pair whose
# distance shrinks at $t=0$.

# %%
shrinking = 0
for trial in range(500):
    m = int(rng.integers(3, 6))
    wv, mus = rng.dirichlet(np.ones(m)), rng.normal(0, 1, m)
    Am = 2 * np.diag(wv) @ (np.eye(m) - np.outer(np.ones(m), wv))
    vel = Am @ mus
    rates = [np.sign(mus[j] - mus[k]) * (vel[j] - vel[k]) for j in range(m) for k in range(j + 1, m)]
    shrinking += min(rates) < 0
    spread_rate = sum(wv[j] * wv[k] * 2 * (mus[j] - mus[k]) * (vel[j] - vel[k]) for j in range(m) for k in range(j + 1, m))
    assert spread_rate > 0
print(f"some pair moves closer at t = 0 in {shrinking}/500 random problems with m = 3..5")
assert shrinking > 50

# %% [markdown]
# ## 6. Picture

# %%
fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
deltas = np.linspace(-6, 6, 241)
for wv, col in [(0.5, "C0"), (0.8, "C1"), (0.95, "C2")]:
    axes[0].plot(deltas, wv * 1.0 + (1 - wv) * 0.25 + wv * (1 - wv) * deltas ** 2, color=col, label=f"w_1 = {wv}")
    axes[1].plot(deltas, mixture_entropy_vs_delta(wv, 1.0, 0.5, deltas), color=col, label=f"w_1 = {wv}")
axes[0].set(xlabel="Delta = mu_1 - mu_2", ylabel="Var[pi]", title="variance: unbounded in |Delta|")
axes[1].set(xlabel="Delta", ylabel="H[pi]", title="entropy (sigma_1 = 1, sigma_2 = 0.5)")
axes[0].legend()
for j, k in [(0, 1), (0, 2), (1, 2)]:
    axes[2].plot(ts, np.abs(traj[:, j] - traj[:, k]), label=f"|mu_{j + 1} - mu_{k + 1}|")
axes[2].set(xlabel="t (gradient flow)", ylabel="distance", yscale="log", ylim=(1e-2, 30),
            title="m = 3, w = (0.1, 0.8, 0.1)")
axes[2].legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Verdict
#
# **Proposition 4.3: holds under stated conditions.**
# * With $\hat w_1\hat w_2>0$ (always true for softmax weights) and $\mu_1\neq\mu_2$, ascent on
#   the variance increases $|\mu_1-\mu_2|$ exponentially: $\Delta(t)=\Delta_0e^{4\hat w_1\hat w_2t}$.
# * If $\hat w_1\hat w_2 = 0$ the means do not matter. If $\mu_1 = \mu_2$ the gradient vanishes
#   (an unstable stationary point).
# * The variance has no maximum over unbounded means. On a bounded action box the maximum puts
#   the means at opposite ends.
# * The entropy behaves the same way: non-decreasing in $|\Delta|$ on all tested instances
#   (numerical, not proved here).
# * For $m\ge3$ the total spread grows, but a given pair can first move closer, even through each
#   other. In the example above, $|\mu_2-\mu_1|$ goes $1 \to 0 \to 7.8$.

# %%
verdicts = {"Prop. 4.3": "holds under stated conditions (w1 w2 > 0, mu1 != mu2 initially)"}
assert shrinking > 50 and gap21.min() < 0.01
print(verdicts)
