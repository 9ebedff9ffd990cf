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
# # Lemma (App. A): a mixture of uniforms is within $p/12$ nats of a Gaussian mixture
#
# **The idea.** To get a cheap action probability for continuous KIAN (eq. 8), the paper
# replaces each Gaussian $\mathcal N(\mu_j,\sigma_j^2)$ by a uniform distribution on
# $[\mu_j-\gamma_j,\mu_j+\gamma_j]$. The uniform has the same height as the Gaussian's
# peak, so $\gamma_j = 1/(2\mathcal N(\mu_j;\mu_j,\sigma_j^2))$. This lemma bounds the
# cost of that replacement. It is the first step of Proposition 4.4.
#
# **Lemma (`prop:kl_divergence_uniform_gaussian`).** For
# $\pi = \sum_j\hat w_j\mathcal N(\mu_j,\sigma_j^2)$ and
# $\hat\pi = \sum_j\hat w_j\,\mathcal U(\mu_j-\gamma_j,\mu_j+\gamma_j)$ with
# $\gamma_j = 1/(2\mathcal N(\mu_j;\mu_j,\sigma_j^2))$,
# $$D_{KL}(\hat\pi\,\Vert\,\pi)\le \frac{p}{12}\approx 0.2618 .$$
# ($p$ is the paper's name for the number $\pi$.)
#
# The proof has two steps: (a) joint convexity,
# $D_{KL}(\sum\hat w_jP_j\Vert\sum\hat w_jQ_j)\le\sum\hat w_jD_{KL}(P_j\Vert Q_j)$,
# which holds because the integrand $(a, b)\mapsto a\ln(a/b)$ is jointly convex (its
# Hessian is asserted positive semidefinite below); and (b) each
# $D_{KL}(\mathcal U_j\Vert\mathcal N_j) = p/12$ exactly. We assert both, then try hard
# to break the bound numerically. Verdicts are computed from the checks (`record`,
# `proofs/_evidence.py`), to the last word, and the last cell checks them against
# `proofs/README.md`.
#
# Result: **holds as stated**, and the bound is tight. Two caveats matter for how Prop.
# 4.4 uses it: the direction of the KL, and the fact that $p/12$ is not small.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # noqa: F401

import matplotlib.pyplot as plt
import numpy as np
import scipy.optimize as so
import sympy as sp
from scipy.special import erfc, logsumexp

from kgrl_min import budget
from kgrl_min.plotting import book_style, show
from proofs._evidence import Claims

book_style()
rng = np.random.default_rng(budget.seed(20230404))  # KGRL_SEED_OFFSET: other draws
EVIDENCE = Claims()  # every check, by claim (proofs/_evidence.py)
record, verdict = EVIDENCE.record, EVIDENCE.verdict
KL_BOUND = np.pi / 12                          # the lemma's constant


LEMMA = EVIDENCE.claim("Lemma: KL(uniform mixture, Gaussian mixture) <= pi/12",
                       paper=True)

x = sp.symbols("x", real=True)
mu = sp.symbols("mu", real=True)
s, g, c = sp.symbols("sigma gamma c", positive=True)
gauss = sp.exp(-(x - mu) ** 2 / (2 * s ** 2)) / sp.sqrt(2 * sp.pi * s ** 2)

# %% [markdown]
# ## 1. The half-width $\gamma$
#
# $\mathcal N(\mu;\mu,\sigma^2) = 1/\sqrt{2p\sigma^2}$, so
# $\gamma = \sqrt{2p\sigma^2}/2 = \sigma\sqrt{p/2}\approx1.2533\,\sigma$.

# %%
gamma_of_sigma = sp.simplify(1 / (2 * gauss.subs(x, mu)))
record(LEMMA, "step", "gamma = sigma sqrt(pi/2)",
       sp.simplify(gamma_of_sigma - s * sp.sqrt(sp.pi / 2)) == 0)
print("gamma =", gamma_of_sigma, "=", sp.N(sp.sqrt(sp.pi / 2), 6), "* sigma")

# %% [markdown]
# ## 2. Step (b): $D_{KL}(\mathcal U\Vert\mathcal N) = p/12$, line by line
#
# The proof evaluates
# $\int_{\mu-\gamma}^{\mu+\gamma}\frac1{2\gamma}\ln\frac{1/(2\gamma)}{\mathcal N(x)}dx$.
# It splits the logarithm, integrates the quadratic term to $\gamma^2/(6\sigma^2)$, and
# substitutes $\gamma$. SymPy checks each line, and also integrates the whole thing in
# one go.

# %%
u_dens = 1 / (2 * g)
log_gauss = sp.expand_log(sp.log(gauss), force=True)
line_split = sp.log(u_dens) - (sp.log(1 / sp.sqrt(2 * sp.pi * s ** 2))
                               - (x - mu) ** 2 / (2 * s ** 2))
record(LEMMA, "step", "(b) split the logarithm",
       sp.simplify(sp.expand_log(sp.log(u_dens) - log_gauss - line_split, force=True))
       == 0)
quad_term = sp.integrate((x - mu) ** 2 / (4 * g * s ** 2), (x, mu - g, mu + g))
record(LEMMA, "step", "(b) the quadratic term integrates to gamma^2 / (6 sigma^2)",
       sp.simplify(quad_term - g ** 2 / (6 * s ** 2)) == 0)
kl_before_subst = (sp.log(1 / (2 * g)) - sp.log(1 / sp.sqrt(2 * sp.pi * s ** 2))
                   + g ** 2 / (6 * s ** 2))
kl_direct = sp.integrate(u_dens * (sp.log(u_dens) - log_gauss), (x, mu - g, mu + g))
record(LEMMA, "step", "(b) the whole integral in one go agrees",
       sp.simplify(sp.expand_log(kl_direct - kl_before_subst, force=True)) == 0)
kl_value = sp.simplify(sp.expand_log(kl_before_subst.subs(g, gamma_of_sigma),
                                     force=True))
record(LEMMA, "sharp", "(b) one component: KL = pi/12 exactly (equality)",
       sp.simplify(kl_value - sp.pi / 12) == 0)
a_, b_ = sp.symbols("a b", positive=True)
persp = a_ * sp.log(a_ / b_)
hess = sp.hessian(persp, (a_, b_))
record(LEMMA, "step", "(a) a ln(a/b) jointly convex: Hessian trace > 0, det = 0",
       sp.simplify(hess.det()) == 0 and sp.simplify(hess.trace()).is_positive)
print("KL(U || N) =", kl_value, "=", float(kl_value))

# %% [markdown]
# **A remark the paper does not make.** For a general half-width $c$,
# $$D_{KL}(\mathcal U(\mu\pm c)\Vert\mathcal N) = \ln\frac{\sqrt{2p\sigma^2}}{2c}
# + \frac{c^2}{6\sigma^2}.$$ This is minimised at $c = \sqrt3\,\sigma$ (the uniform with
# the *same variance*), with value $\tfrac12\ln(pe/6)\approx0.176 < p/12$. The paper's
# peak-matching $\gamma$ is not the KL-optimal choice. It is chosen so that
# $\mathcal U(a;\mu\pm\gamma) = \mathcal N(\mu;\mu,\sigma^2)$, which is what eq. 8
# needs. Since $\gamma < \sqrt3\,\sigma$, the KL falls as $c$ grows through $\gamma$:
# the width binds the bound from below, and any narrower uniform exceeds $p/12$ (the
# cell scans $c = t\gamma$ across $t = 1$ and certifies one narrower width exactly).

# %%
kl_c = kl_before_subst.subs(g, c)
c_opt = sp.solve(sp.Eq(sp.diff(kl_c, c), 0), c)
kl_min = sp.simplify(sp.expand_log(kl_c.subs(c, c_opt[0]), force=True))
record("variance-matched width sqrt(3) sigma gives ln(pi e / 6)/2", "step",
       "stationary at c = sqrt(3) sigma, value ln(pi e/6)/2 < pi/12",
       c_opt == [sp.sqrt(3) * s] and sp.simplify(kl_min - sp.log(sp.pi * sp.E / 6) / 2)
       == 0 and bool(kl_min < sp.pi / 12))
for t_w in (sp.Rational(1, 2), sp.Rational(9, 10), sp.Rational(99, 100), 1,
            sp.Rational(101, 100), sp.Rational(11, 10)):
    kl_t = sp.simplify(sp.expand_log(kl_c.subs(c, t_w * gamma_of_sigma), force=True))
    record(LEMMA, "numeric", f"width t gamma, t = {t_w}: KL <= pi/12 iff t >= 1",
           bool(kl_t <= sp.pi / 12) == bool(t_w >= 1))
NARROW = "the bound with a narrower uniform (half-width 99/100 gamma)"
record(NARROW, "exact", "one component: KL > pi/12, decided by SymPy",
       bool(sp.expand_log(kl_c.subs(c, sp.Rational(99, 100) * gamma_of_sigma),
                          force=True) > sp.pi / 12))

# %% [markdown]
# ## 3. Numerical quadrature, single components
#
# $\hat\pi$ is piecewise constant, so we integrate with Gauss–Legendre on each piece
# between consecutive interval ends, and evaluate $\ln\pi$ with log-sum-exp so that tiny
# weights cannot underflow. First a single component, over nine orders of magnitude of
# $\sigma$:

# %%
GL_X, GL_W = np.polynomial.legendre.leggauss(64)
HALF = np.sqrt(np.pi / 2)


def log_gmm(xs, w, mus, sds):
    comps = (np.log(w)[:, None] - 0.5 * ((xs[None] - mus[:, None]) / sds[:, None]) ** 2
             - np.log(np.sqrt(2 * np.pi) * sds)[:, None])
    return logsumexp(comps, axis=0)


def kl_uniform_mixture_vs_gmm(w, mus, sds, centres=None, halfwidths=None):
    """KL(sum_j w_j U(c_j +- h_j) || sum_j w_j N(mu_j, sd_j^2)), by Gauss-Legendre.
    By default c_j = mu_j and h_j = sd_j sqrt(pi / 2), the lemma's uniforms."""
    w, mus, sds = (np.asarray(a, dtype=float) for a in (w, mus, sds))
    cs = mus if centres is None else np.asarray(centres, dtype=float)
    hs = sds * HALF if halfwidths is None else np.asarray(halfwidths, dtype=float)
    keep = w > 0
    br = np.unique(np.concatenate([cs[keep] - hs[keep], cs[keep] + hs[keep]]))
    lo, hi = br[:-1], br[1:]
    xs = ((hi - lo)[:, None] / 2 * GL_X + (hi + lo)[:, None] / 2).ravel()
    qw = ((hi - lo)[:, None] / 2 * GL_W).ravel()
    in_box = np.abs(xs[None] - cs[keep, None]) <= hs[keep, None]
    q = ((w[keep, None] / (2 * hs[keep, None])) * in_box).sum(axis=0)
    inside = q > 0
    logp = log_gmm(xs[inside], w[keep], mus[keep], sds[keep])
    return float((qw[inside] * q[inside] * (np.log(q[inside]) - logp)).sum())


for sd in [1e-4, 0.01, 1.0, 37.0, 1e5]:
    for m0 in [-1e3, 0.0, 2.5]:
        # rounding of x - mu grows with |mu| / sigma (up to 1e7 here): allow 1e-16 of it
        tol = 1e-13 + 1e-16 * abs(m0) / sd
        record(LEMMA, "numeric", "quadrature: one component gives pi/12",
               abs(kl_uniform_mixture_vs_gmm([1.0], [m0], [sd]) - KL_BOUND) < tol)
print("single component: KL = pi/12 (to rounding) for sigma from 1e-4 to 1e5")

# %% [markdown]
# ## 4. Step (a) and the bound, on random and adversarial mixtures
#
# Random mixtures with 1 to 8 components: weights from flat to extremely uneven (down to
# $10^{-8}$), spreads from identical to $10^4$ apart, coincident means, and a wide range
# of $\sigma$. For each we check joint convexity against the per-component KLs, and the
# bound $p/12$.

# %%
worst = 0.0
for trial in range(250):
    m = int(rng.integers(1, 9))
    w = rng.dirichlet(rng.choice([0.05, 0.5, 5.0]) * np.ones(m))
    if trial % 7 == 0:
        w = np.clip(w, 1e-8, None)
        w /= w.sum()
    sds = (np.exp(rng.uniform(-4, 4, m)) if trial % 3
           else np.full(m, np.exp(rng.uniform(-2, 2))))
    mus = rng.normal(0, 1, m) * rng.choice([0.0, 0.1, 1.0, 10.0, 1e4])
    kl = kl_uniform_mixture_vs_gmm(w, mus, sds)
    per_component = sum(wj * kl_uniform_mixture_vs_gmm([1.0], [mj], [sj])
                        for wj, mj, sj in zip(w, mus, sds) if wj > 0)
    record(LEMMA, "numeric", "random mixtures: convexity and the bound",
           kl <= per_component + 1e-10 and -1e-12 <= kl <= KL_BOUND + 1e-10)
    worst = max(worst, kl)
print(f"{trial + 1} random mixtures: max KL = {worst:.6f} <= pi/12 = {np.pi / 12:.6f}")

# %% [markdown]
# **Adversarial search.** We maximise the KL over all parameters of 2-, 3- and
# 4-component mixtures with Nelder–Mead (weight logits, means, log-sigmas), from 12
# starts: random ones, and ones near the configurations where the bound is approached
# (coincident, and widely separated components). If the bound were wrong, this is where
# it would show. The search must climb to within $10^{-3}$ of $p/12$ (the bound is
# approached: coincident components give it exactly, and so does the limit of
# separation) and never above it. In between, overlap *helps*: the KL dips.

# %%
def negative_kl(theta, m):
    logits, mus, log_sd = theta[:m], theta[m:2 * m], theta[2 * m:]
    w = np.exp(logits - logsumexp(logits))
    return -kl_uniform_mixture_vs_gmm(w, mus, np.exp(np.clip(log_sd, -6, 6)))


best_found = 0.0
for trial in range(12):
    m = 2 + trial % 3
    kind = trial % 4
    means = rng.normal(0, 1, m) * (0.01 if kind == 1 else 30.0 if kind == 2 else 1.0)
    theta0 = np.concatenate([rng.normal(0, 1, m), means, rng.normal(0, 1, m)])
    res = so.minimize(negative_kl, theta0, args=(m,), method="Nelder-Mead",
                      options={"maxiter": 200, "xatol": 1e-6, "fatol": 1e-10})
    best_found = max(best_found, -res.fun)
    record(LEMMA, "numeric", "adversarial search never exceeds pi/12",
           -res.fun <= KL_BOUND + 1e-10)
print(f"adversarial search: largest KL found {best_found:.6f} (pi/12 = {KL_BOUND:.6f})")
record(LEMMA, "numeric", "the search approaches pi/12 (within 1e-3)",
       best_found >= KL_BOUND - 1e-3)

seps = np.array([0, 0.5, 1, 2, 3, 5, 10])
kl_sep = np.array([kl_uniform_mixture_vs_gmm([0.5, 0.5], [0.0, d], [1.0, 1.0])
                   for d in seps])
print("two equal components, KL vs separation", seps.tolist(), ":")
print(np.round(kl_sep, 4))
record(LEMMA, "numeric", "equality when coincident and when far apart, a dip between",
       abs(kl_sep[0] - KL_BOUND) < 1e-12 and abs(kl_sep[-1] - KL_BOUND) < 1e-12
       and kl_sep[1:-1].max() < KL_BOUND - 1e-4 and abs(kl_sep[2] - 0.145) < 5e-4)

# %% [markdown]
# ## 5. Two caveats for how Proposition 4.4 uses the lemma
#
# **Direction.** The bound is on $D_{KL}(\hat\pi\Vert\pi)$. The other direction is
# infinite: $\hat\pi$ has bounded support, and each Gaussian puts
# $P(\lvert Z\rvert>\sqrt{p/2}) = \mathrm{erfc}(\sqrt p/2)\approx21\%$ of its mass
# outside its uniform's interval (exact integral below).
#
# **Size.** $p/12\approx0.26$ nats is not small. Pinsker gives a total-variation
# distance of at most $\sqrt{p/24}\approx0.36$. For one component the actual value is
# exactly the Gaussian mass outside the interval, 0.21, because the peak-height uniform
# lies above the Gaussian everywhere on its interval. The lemma is a *bounded*-error
# statement, not a small-error one.

# %%
z = sp.symbols("z", real=True)
outside = 2 * sp.integrate(sp.exp(-z ** 2 / 2) / sp.sqrt(2 * sp.pi),
                           (z, sp.sqrt(sp.pi / 2), sp.oo))
record("reverse KL is infinite (21% of the mass outside)", "step",
       "outside mass = erfc(sqrt(pi)/2) > 0.2",
       sp.simplify((outside - sp.erfc(sp.sqrt(sp.pi) / 2)).rewrite(sp.erf)) == 0
       and bool(outside > sp.Rational(1, 5)))
print(f"Gaussian mass outside [mu - gamma, mu + gamma]: {float(outside):.4f}")
# total variation for one component: (1/2) int |U - N|, by quadrature on and off it
HALF_W = np.sqrt(np.pi / 2)
xs_in = HALF_W * GL_X
xs_out = HALF_W + (40 - HALF_W) / 2 * (GL_X + 1)


def npdf0(xx):
    return np.exp(-xx ** 2 / 2) / np.sqrt(2 * np.pi)


tv = 0.5 * ((HALF_W * GL_W * np.abs(1 / (2 * HALF_W) - npdf0(xs_in))).sum()
            + 2 * ((40 - HALF_W) / 2 * GL_W * npdf0(xs_out)).sum())
print(f"TV(U, N) = {tv:.4f} <= Pinsker sqrt(pi/24) = {np.sqrt(np.pi / 24):.4f}")
record("reverse KL is infinite (21% of the mass outside)", "numeric",
       "TV = outside mass, below Pinsker's bound",
       tv <= np.sqrt(np.pi / 24) and abs(tv - float(outside)) < 1e-12)

# %% [markdown]
# ## 6. Picture

# %%
fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.2))
xx = np.linspace(-4, 4, 801)
axes[0].plot(xx, npdf0(xx), label="N(0, 1)")
axes[0].plot(xx, (np.abs(xx) <= HALF_W) / (2 * HALF_W), label="peak-matched uniform")
axes[0].plot(xx, (np.abs(xx) <= np.sqrt(3)) / (2 * np.sqrt(3)), "--",
             label="width sqrt(3) (KL-optimal)")
axes[0].set(title="peak-matched uniform", xlabel="a")
axes[0].legend()
dd = np.linspace(0, 8, 41)
for wv, col in [(0.5, "C0"), (0.9, "C1")]:
    axes[1].plot(dd, [kl_uniform_mixture_vs_gmm([wv, 1 - wv], [0, d], [1.0, 0.5])
                      for d in dd], color=col, label=f"w_1 = {wv}")
axes[1].axhline(np.pi / 12, color="gray", ls="--", label="pi/12")
axes[1].set(title="KL, sigma = (1, 0.5)", xlabel="distance between means",
            ylabel="nats")
axes[1].legend()
show(fig, "A Gaussian and its peak-matched uniform; the lemma's KL vs separation.\n"
          "Closed forms and quadrature, no training run.")

# %% [markdown]
# ## Verdict
#
# Computed from the checks above, word for word (`proofs/_evidence.py`); the cell below
# prints every verdict and checks it against `proofs/README.md`. **The KL lemma holds as
# stated (proved):** each component
# contributes exactly $p/12$ and joint convexity gives the mixture bound. The bound is
# sharp: equality for one component (or coincident ones), approached as components
# separate; no random or adversarial mixture exceeds it. Caveats: only
# $D_{KL}(\hat\pi\Vert\pi)$ is bounded (the reverse KL is infinite); $p/12$ is a
# constant, not a small number; the variance-matched width $\sqrt3\sigma$ would give
# $\tfrac12\ln(pe/6)\approx0.176$, and any uniform narrower than $\gamma$ exceeds
# $p/12$ (exact).

# %%
verdicts = EVIDENCE.report("lemma_kl_uniform_gaussian.py")
