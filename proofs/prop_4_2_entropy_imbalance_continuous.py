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
# # Proposition 4.2: entropy imbalance in continuous control
#
# **The idea.** With continuous actions the fused policy of eq. 3 is a Gaussian mixture.
# Its entropy has no closed form, so the paper studies the **variance** instead,
# justified by Shannon's entropy–variance inequality. It claims that a wide inner
# soaks up all the attention.
#
# **Proposition 4.2 (as written).** Let $\pi = \hat w_1\pi_1 + \hat w_2\pi_2$ with
# $\pi_j = \mathcal N(\mu_j,\sigma_j^2)$, $\hat w_j\ge0$, $\hat w_1+\hat w_2 = 1$. *If
# the variance of $\pi$ is maximised, and $\sigma_1^2\gg\sigma_2^2$ and
# $\sigma_1^2\gg(\mu_1-\mu_2)^2$, then $\hat w_1\to1$.* The means and variances are
# fixed; the weights move.
#
# **Shannon's inequality (used to motivate it).** For any density with variance
# $\sigma^2$, $H \le \tfrac12\ln(2p\sigma^2)+\tfrac12 = \tfrac12\ln(2pe\,\sigma^2)$. The
# paper writes $p$ for the number $\pi$.
#
# We check the inequality, every line of the variance computation, and the maximiser,
# and then the question the proposition stands in for: does maximising the **entropy**
# behave the same way? It does, with the same sharp threshold, which we derive.
#
# Result in one line: **holds as stated**. More precisely, $\hat w_1 = 1$ exactly if and
# only if $\sigma_1^2 \ge \sigma_2^2 + (\mu_1-\mu_2)^2$, for the variance *and* for the
# entropy, and for any number of components.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # noqa: F401

import matplotlib.pyplot as plt
import numpy as np
import scipy.optimize as so
import sympy as sp

from kgrl_min import budget
from kgrl_min.plotting import book_style, show
from proofs._evidence import Claims, say

book_style()
rng = np.random.default_rng(budget.seed(20230402))  # KGRL_SEED_OFFSET: other draws
R = sp.Rational
EVIDENCE = Claims()  # every check, by claim (proofs/_evidence.py)
record, verdict = EVIDENCE.record, EVIDENCE.verdict
SHANNON = EVIDENCE.claim("Shannon's bound", paper=True)   # as the paper uses it



x = sp.symbols("x", real=True)
mu, mu1, mu2 = sp.symbols("mu mu1 mu2", real=True)
s, s1, s2 = sp.symbols("sigma sigma1 sigma2", positive=True)
w = sp.symbols("w", nonnegative=True)                 # w = hat w_1, hat w_2 = 1 - w


def normal_pdf(xx, m, sd):
    return sp.exp(-(xx - m) ** 2 / (2 * sd ** 2)) / sp.sqrt(2 * sp.pi * sd ** 2)


# %% [markdown]
# ## 1. Shannon's entropy–variance inequality
#
# *Proof, step by step.* For a density $f$ with variance $\sigma^2$, let
# $g = \mathcal N(\mu_f,\sigma^2)$. (1)
# $-\ln g(x) = \tfrac12\ln(2p\sigma^2) + (x-\mu)^2/(2\sigma^2)$; (2) so
# $-\int f\ln g = \tfrac12\ln(2p\sigma^2) + \tfrac12$: $-\ln g$ is a quadratic
# polynomial in $x$, so its mean under $f$ uses only the mean and the variance of $f$
# (SymPy reads the polynomial's coefficients off $-\ln g$ and takes the mean); (3)
# hence $\tfrac12\ln(2pe\sigma^2) - H(f) = \mathrm{KL}(f\Vert g)$; (4)
# $\mathrm{KL}\ge0$ (Gibbs: $\ln t\le t-1$). **Sharp:** equality for Gaussians. SymPy
# asserts each step and the gaps for a uniform and a Laplace density.

# %%
def bound(var):
    return sp.log(2 * sp.pi * var) / 2 + sp.Rational(1, 2)


gauss = normal_pdf(x, mu, s)
H_gauss = -sp.integrate(gauss * sp.expand_log(sp.log(gauss), force=True),
                        (x, -sp.oo, sp.oo))
record("Shannon's bound", "sharp", "equality for a Gaussian",
       sp.simplify(H_gauss - bound(s ** 2)) == 0)

neg_log_g = sp.expand(-sp.expand_log(sp.log(gauss), force=True))
record("Shannon's bound", "step", "(1) -ln g = ln(2 pi s^2)/2 + (x - mu)^2/(2 s^2)",
       sp.simplify(neg_log_g
                   - (sp.log(2 * sp.pi * s ** 2) / 2 + (x - mu) ** 2 / (2 * s ** 2)))
       == 0)
# (2): -ln g = c2 x^2 + c1 x + c0, so E_f[-ln g] = c2 E x^2 + c1 E x + c0 needs only
# E x = mu and E x^2 = mu^2 + s^2 (the mean and variance of f, those of g)
poly_g = sp.Poly(neg_log_g, x)
c2_, c1_, c0_ = poly_g.all_coeffs()
ce_f = c2_ * (mu ** 2 + s ** 2) + c1_ * mu + c0_                    # -E_f[ln g]
record("Shannon's bound", "step", "(2) -E_f ln g = bound, from f's mean and variance",
       poly_g.degree() == 2 and sp.simplify(ce_f - bound(s ** 2)) == 0)
f_, g_ = sp.symbols("f g", positive=True)
record("Shannon's bound", "step", "(3) bound - H(f) = f ln f - f ln g, pointwise",
       sp.expand(sp.expand_log((-f_ * sp.log(g_)) - (-f_ * sp.log(f_))
                               - f_ * sp.log(f_ / g_), force=True)) == 0)
tg = sp.symbols("t", positive=True)
record("Shannon's bound", "step", "(4) Gibbs: t - 1 - ln t >= 0 (convex, 0 at t = 1)",
       (tg - 1 - sp.log(tg)).subs(tg, 1) == 0
       and sp.diff(tg - 1 - sp.log(tg), tg).subs(tg, 1) == 0
       and sp.diff(tg - 1 - sp.log(tg), tg, 2).is_positive)

half = sp.symbols("c", positive=True)                 # uniform on [-c, c]
gap_uniform = sp.simplify(bound(half ** 2 / 3) - sp.log(2 * half))
record("Shannon's bound", "step", "uniform: gap ln(pi e / 6)/2 > 0",
       sp.simplify(gap_uniform - sp.log(sp.pi * sp.E / 6) / 2) == 0
       and bool(gap_uniform > 0))
lap_b = sp.symbols("b", positive=True)       # Laplace(0, b): H = 1 + ln 2b, var 2b^2
gap_laplace = sp.simplify(bound(2 * lap_b ** 2) - (1 + sp.log(2 * lap_b)))
record("Shannon's bound", "step", "Laplace: gap (ln pi - 1)/2 > 0",
       sp.simplify(gap_laplace - (sp.log(sp.pi) - 1) / 2) == 0
       and bool(gap_laplace > 0))
print(f"gap for a uniform: {float(gap_uniform):.4f} nats, "
      f"for a Laplace: {float(gap_laplace):.4f} nats")

# %% [markdown]
# **Numerical quadrature for mixtures.** Composite Gauss–Legendre on intervals with
# breakpoints at $\mu_j \pm k\sigma_j$ resolves both wide and very narrow components. It
# is vectorised over many weight vectors at once. We validate it on single Gaussians
# (exact entropy known), then check Shannon's bound on random mixtures with 1 to 5
# components, spreads up to $10^3$ and weights down to $10^{-6}$.

# %%
GL_X, GL_W = np.polynomial.legendre.leggauss(32)


def quad_nodes(mus, sds):
    mus, sds = np.atleast_1d(mus).astype(float), np.atleast_1d(sds).astype(float)
    ks = np.array([0, 0.5, 1, 2, 3, 5, 8, 13, 20, 40])
    br = np.unique(np.concatenate([mus[:, None] + sds[:, None] * ks,
                                   mus[:, None] - sds[:, None] * ks]).ravel())
    lo, hi = br[:-1], br[1:]
    nodes = (hi - lo)[:, None] / 2 * GL_X + (hi + lo)[:, None] / 2
    weights = (hi - lo)[:, None] / 2 * GL_W
    return nodes.ravel(), weights.ravel()


def npdf(xx, m, sd):
    return np.exp(-0.5 * ((xx - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


def mixture_entropy(W, mus, sds):
    """Entropies of the mixtures with weight rows W (k, m), components (mus, sds)."""
    xs, qw = quad_nodes(mus, sds)
    comp = npdf(xs[None], np.asarray(mus)[:, None], np.asarray(sds)[:, None])  # (m, nx)
    dens = np.atleast_2d(W) @ comp
    safe = np.where(dens > 0, dens, 1.0)
    return -(qw * np.where(dens > 0, dens * np.log(safe), 0.0)).sum(axis=1)


for sd in [1e-3, 0.7, 50.0]:
    record("quadrature", "numeric", "exact entropy of one Gaussian",
           abs(mixture_entropy([[1.0]], [3.0], [sd])[0]
               - 0.5 * np.log(2 * np.pi * np.e * sd ** 2)) < 1e-10)

worst = -np.inf
for trial in range(200):
    m = int(rng.integers(1, 6))
    mus = rng.normal(0, 3, m) * rng.choice([0.1, 1, 10])
    sds = np.exp(rng.uniform(-3, 3, m))
    W = rng.dirichlet(rng.choice([0.1, 1.0]) * np.ones(m))
    W = np.clip(W, 1e-6, None)
    W /= W.sum()
    var = W @ (sds ** 2 + mus ** 2) - (W @ mus) ** 2
    H = mixture_entropy(W, mus, sds)[0]
    b = 0.5 * np.log(2 * np.pi * np.e * var)
    record("Shannon's bound", "numeric", "random mixtures", H <= b + 1e-9)
    worst = max(worst, H - b)
print(f"Shannon's bound holds on 200 random mixtures; closest H - bound = {worst:.2e}")

# %% [markdown]
# ## 2. The variance of the fused policy, line by line
#
# The proof computes $\mathbb E[a] = \hat w_1\mu_1+\hat w_2\mu_2$ and
# $\mathbb E[a^2] = \hat w_1(\mu_1^2+\sigma_1^2) + \hat w_2(\mu_2^2+\sigma_2^2)$, and
# rewrites $\mathbb V[a]$ in four steps down to
# $$\mathbb V[a] = \hat w_1\sigma_1^2 + \hat w_2\sigma_2^2
# + \hat w_1\hat w_2(\mu_1-\mu_2)^2 .$$
# SymPy integrates the moments and checks every intermediate line, using
# $\hat w_2 = 1-\hat w_1$.

# %%
# moments of one Gaussian, by integration
I0, I1, I2 = (sp.simplify(sp.integrate(x ** k * normal_pdf(x, mu, s),
                                       (x, -sp.oo, sp.oo)))
              for k in range(3))
record("variance formula", "step", "Gaussian moments 1, mu, mu^2 + s^2",
       I0 == 1 and sp.simplify(I1 - mu) == 0
       and sp.simplify(I2 - (mu ** 2 + s ** 2)) == 0)
# the proof's first step: the integral of the mixture splits by linearity
W1, W2 = w, 1 - w


def mixture_moment(Ik):
    return W1 * Ik.subs({mu: mu1, s: s1}) + W2 * Ik.subs({mu: mu2, s: s2})


E1, E2 = mixture_moment(I1), mixture_moment(I2)
record("variance formula", "step", "mixture moments by linearity",
       sp.simplify(mixture_moment(I0) - 1) == 0
       and sp.simplify(E1 - (W1 * mu1 + W2 * mu2)) == 0
       and sp.simplify(E2 - (W1 * (mu1 ** 2 + s1 ** 2) + W2 * (mu2 ** 2 + s2 ** 2)))
       == 0)
lines = [
    W1 * (mu1 ** 2 + s1 ** 2) + W2 * (mu2 ** 2 + s2 ** 2) - (W1 * mu1 + W2 * mu2) ** 2,
    W1 * s1 ** 2 + W2 * s2 ** 2 + W1 * (1 - W1) * mu1 ** 2 + W2 * (1 - W2) * mu2 ** 2
    - 2 * W1 * W2 * mu1 * mu2,
    W1 * s1 ** 2 + W2 * s2 ** 2 + W1 * W2 * (mu1 ** 2 + mu2 ** 2 - 2 * mu1 * mu2),
    W1 * s1 ** 2 + W2 * s2 ** 2 + W1 * W2 * (mu1 - mu2) ** 2,
]
V_mix = E2 - E1 ** 2
for k, line in enumerate(lines):
    record("variance formula", "step", f"line {k + 1} of the proof",
           sp.simplify(sp.expand(V_mix - line)) == 0)
V = lines[-1]
print("Var[a] =", V)

# %% [markdown]
# The same holds for $m$ components:
# $\mathbb V = \sum_j\hat w_j\sigma_j^2 + \sum_{j<k}\hat w_j\hat w_k(\mu_j-\mu_k)^2$.
# SymPy checks $m = 3$, and quadrature checks the formula on random mixtures.

# %%
ws3 = sp.symbols("v1:4", nonnegative=True)
ms3 = sp.symbols("m1:4", real=True)
ss3 = sp.symbols("t1:4", positive=True)
E1_3 = sum(ws3[j] * ms3[j] for j in range(3))
E2_3 = sum(ws3[j] * (ms3[j] ** 2 + ss3[j] ** 2) for j in range(3))
V3 = sum(ws3[j] * ss3[j] ** 2 for j in range(3)) + sum(
    ws3[j] * ws3[k] * (ms3[j] - ms3[k]) ** 2 for j in range(3) for k in range(j + 1, 3))
sub = {ws3[2]: 1 - ws3[0] - ws3[1]}
record("variance formula", "step", "m = 3",
       sp.simplify(sp.expand((E2_3 - E1_3 ** 2 - V3).subs(sub))) == 0)

for trial in range(100):
    m = int(rng.integers(2, 6))
    mus, sds = rng.normal(0, 2, m), np.exp(rng.uniform(-2, 1, m))
    Wv = rng.dirichlet(np.ones(m))
    xs, qw = quad_nodes(mus, sds)
    dens = Wv @ npdf(xs[None], mus[:, None], sds[:, None])
    mean_q = (qw * xs * dens).sum()
    var_q = (qw * (xs - mean_q) ** 2 * dens).sum()
    formula = Wv @ sds ** 2 + sum(Wv[j] * Wv[k] * (mus[j] - mus[k]) ** 2
                                  for j in range(m) for k in range(j + 1, m))
    record("variance formula", "numeric", "quadrature, m = 2..5",
           abs(var_q - formula) < 1e-9 * max(1.0, formula))

# %% [markdown]
# ## 3. The variance-maximising weight
#
# *Proof.* (1) $\mathbb V(w)$ is a quadratic in $w = \hat w_1$ with second derivative
# $-2\Delta^2$ ($\Delta = \mu_1-\mu_2$): concave. (2) Its stationary point is
# $$ w^\dagger = \frac12 + \frac{\sigma_1^2-\sigma_2^2}{2\Delta^2}. $$
# (3) A concave function on $[0,1]$ is maximised at $\mathrm{clip}(w^\dagger, 0, 1)$.
# (4) The slope at $w = 1$ is $\sigma_1^2-\sigma_2^2-\Delta^2$, so
# $$ w^\star = 1 \iff \sigma_1^2 \ge \sigma_2^2 + \Delta^2 , $$
# exactly, not only in a limit. When $\Delta = 0$, $w^\star = 1$ iff
# $\sigma_1\ge\sigma_2$.

# %%
D = sp.symbols("Delta", positive=True)
V_D = V.subs(mu1, mu2 + D)
claim_42 = "Prop. 4.2 (sharp form: w1* = 1 iff s1^2 >= s2^2 + Delta^2)"
record(claim_42, "step", "(1) d2V/dw2 = -2 Delta^2",
       sp.simplify(sp.diff(V_D, w, 2) + 2 * D ** 2) == 0)
w_dagger = sp.solve(sp.Eq(sp.diff(V_D, w), 0), w)
record(claim_42, "step", "(2) stationary point 1/2 + (s1^2 - s2^2)/(2 Delta^2)",
       len(w_dagger) == 1 and sp.simplify(
           w_dagger[0] - (R(1, 2) + (s1 ** 2 - s2 ** 2) / (2 * D ** 2))) == 0)
record(claim_42, "step", "(4) slope at w = 1 is s1^2 - s2^2 - Delta^2",
       sp.simplify(sp.diff(V_D, w).subs(w, 1) - (s1 ** 2 - s2 ** 2 - D ** 2)) == 0)
# where the threshold binds: s1 = 1, Delta = 1/2, s2^2 = 3/4 + delta, delta on both
# sides
for delta in (R(-1, 10), R(-1, 10 ** 6), 0, R(1, 10 ** 6), R(1, 10)):
    at = {s1: 1, D: R(1, 2), s2: sp.sqrt(R(3, 4) + delta)}
    w_st = min(max(w_dagger[0].subs(at), 0), 1)            # (3): clip to [0, 1]
    margin_at = (s1 ** 2 - s2 ** 2 - D ** 2).subs(at)
    record(claim_42, "numeric", f"margin {margin_at}: w* = {w_st} (exact)",
           bool(w_st == 1) == bool(margin_at >= 0))
    if delta in (0, R(1, 10 ** 6)):                # on the threshold, and just past it
        record(claim_42, "sharp", f"delta = {delta}: margin {margin_at}, w* = {w_st}",
               margin_at == -delta and bool(w_st == 1) == (delta == 0))


def w_star_variance(s1v, s2v, dv):
    if dv == 0:
        return 1.0 if s1v >= s2v else 0.0
    return float(np.clip(0.5 + (s1v ** 2 - s2v ** 2) / (2 * dv ** 2), 0, 1))


grid = np.linspace(0, 1, 2001)
for trial in range(300):
    s1v, s2v = np.exp(rng.uniform(-2, 2, 2))
    dv = abs(rng.normal()) * rng.choice([0.1, 1, 5])

    def var_of(wv):
        return wv * s1v ** 2 + (1 - wv) * s2v ** 2 + wv * (1 - wv) * dv ** 2

    w_grid = grid[np.argmax(var_of(grid))]
    record(claim_42, "numeric", "grid maximiser = clip formula",
           abs(w_grid - w_star_variance(s1v, s2v, dv)) <= 5e-4 + 1e-12)

# %% [markdown]
# **The paper's two "$\gg$" conditions.** Read "$\gg$" as "at least $k$ times". Then
# $\sigma_1^2 \ge k\sigma_2^2$ and $\sigma_1^2 \ge k\Delta^2$ imply $\hat w_1^\star = 1$
# **iff $k \ge 2$**: for $k\ge2$,
# $\sigma_2^2+\Delta^2 \le 2\sigma_1^2/k \le \sigma_1^2$; for $k < 2$ the instance
# $\sigma_1^2 = 1$, $\sigma_2^2 = \Delta^2 = 1/k$ has $\sigma_2^2+\Delta^2 = 2/k > 1$
# (exact at $k = 19/10$: $w^\dagger = 19/20$). SymPy asserts the first inequality with
# slacks, $\sigma_1^2 - \sigma_2^2 - \Delta^2 = \sigma_1^2(1-2/k) + \alpha + \beta$ for
# $\sigma_2^2 = \sigma_1^2/k - \alpha$, $\Delta^2 = \sigma_1^2/k - \beta$, and the cell
# checks the worst case $\sigma_2^2 = \Delta^2 = \sigma_1^2/k$ on both sides of the
# boundary $k = 2$, where it binds. And neither condition can be dropped:
# $\sigma_1^2 = 1$, $\sigma_2^2 = 1/100$, $\Delta^2 = 4$ gives $w^\star = 499/800$;
# $\sigma_2 = \sigma_1$, $\Delta^2 = 1/100$ gives $w^\star = 1/2$.

# %%
K_SHARP = 2                                   # the claimed sharp factor
k_, al_, be_ = sp.symbols("k alpha beta", positive=True)
kap_ = sp.symbols("kappa", nonnegative=True)
claim_k = "two '>>' conditions with factor k suffice iff k >= 2"
# s2^2 = s1^2/k - alpha, D^2 = s1^2/k - beta: the margin s1^2 - s2^2 - D^2 of step (4)
margin_k = (s1 ** 2 - s2 ** 2 - D ** 2).subs({s2: sp.sqrt(s1 ** 2 / k_ - al_),
                                              D: sp.sqrt(s1 ** 2 / k_ - be_)})
record(claim_k, "step", "margin = s1^2 (1 - 2/k) + alpha + beta, >= 0 for k >= K_SHARP",
       sp.simplify(margin_k - (s1 ** 2 * (1 - 2 / k_) + al_ + be_)) == 0
       and sp.factor(sp.together(margin_k.subs(k_, K_SHARP + kap_))).is_nonnegative
       is True)


def w_dagger_exact(s1sq, s2sq, dsq):
    """The stationary point of step (2), from SymPy's solution (not retyped)."""
    return w_dagger[0].subs({s1: sp.sqrt(s1sq), s2: sp.sqrt(s2sq), D: sp.sqrt(dsq)})


# the worst case s2^2 = D^2 = s1^2 / k, on both sides of the boundary k = K_SHARP
for kb in (K_SHARP - R(1, 2), K_SHARP - R(1, 10), K_SHARP - R(1, 1000), K_SHARP,
           K_SHARP + R(1, 1000), K_SHARP + 1):
    wd = w_dagger_exact(1, 1 / kb, 1 / kb)
    record(claim_k, "step" if kb >= K_SHARP else "sharp",
           f"k = {kb}: worst case s2^2 = D^2 = 1/k has w_dagger "
           f"{'>= 1 (inside)' if kb >= K_SHARP else '< 1 (outside)'}",
           bool(wd >= 1) == bool(kb >= K_SHARP))
kk = K_SHARP - R(1, 10)
print(f"k = {kk}: w_dagger = {w_dagger_exact(1, 1 / kk, 1 / kk)} < 1")
drop_cases = {"only s1^2 >> s2^2 suffices": (1, R(1, 100), 4),   # (s1^2, s2^2, D^2)
              "only s1^2 >> Delta^2 suffices": (1, 1, R(1, 100))}
k_drop = 100
for name, (a1, a2, a3) in drop_cases.items():
    kept, dropped = (a2, a3) if "s2^2 suffices" in name else (a3, a2)
    wd = w_dagger_exact(a1, a2, a3)
    record(name, "exact", f"s1^2 >= {k_drop} x one, not the other; w* = {wd} < 1",
           a1 >= k_drop * kept and not a1 >= k_drop * dropped and bool(wd < 1))
    EVIDENCE.needs(claim_k, "the other '>>' condition", name)
only_first, only_second = (w_dagger_exact(*v) for v in drop_cases.values())
print(f"only sigma1^2 >> sigma2^2 (Delta^2 = 4): w* = {only_first}")
print(f"only sigma1^2 >> Delta^2 (sigma2 = sigma1): w* = {only_second}")

# %% [markdown]
# ## 4. From variance to entropy
#
# Maximising the variance maximises Shannon's *upper bound* on the entropy, not the
# entropy. **Entropy criterion (any $m$).** $\hat w = e_1$ maximises $H$ over the
# simplex iff $\sigma_1^2\ge\sigma_j^2 + (\mu_1-\mu_j)^2$ for all $j$. *Proof.* (1)
# Along $p_t = \pi_1 + t(\pi_j - \pi_1)$, the integrand $-p_t\ln p_t$ has $t$-derivative
# $-(\pi_j-\pi_1)(\ln p_t + 1)$ and second derivative $-(\pi_j-\pi_1)^2/p_t\le0$: $H$ is
# concave on the simplex. (2) At $t=0$, using $\int(\pi_j-\pi_1) = 0$, the slope is
# $\mathrm{CE}(\pi_j\Vert\pi_1) - H(\pi_1)$. (3) For Gaussians that is
# $(\sigma_j^2 + \Delta_j^2 - \sigma_1^2)/(2\sigma_1^2)$ (SymPy integrates). (4) By
# concavity, $H(\hat w) \le H(e_1) + \sum_j \hat w_j\,\mathrm{slope}_j$ (lemma L of the
# Prop. 4.1 notebook), so $e_1$ is optimal iff every slope is $\le 0$. The variance has
# the same criterion (its slopes are $\sigma_j^2+\Delta_j^2-\sigma_1^2$). **Sharp:** the
# threshold is exact; at equality $e_1$ is still optimal and any larger $\Delta$ moves
# the maximiser inside.

# %%
tt = sp.symbols("t", nonnegative=True)
P1, Pj = sp.symbols("p1 pj", positive=True)
pt = P1 + tt * (Pj - P1)
claim_H = "entropy vertex criterion (any m)"
record(claim_H, "step", "(1) d/dt (-p ln p) = -(pj - p1)(ln p + 1)",
       sp.simplify(sp.diff(-pt * sp.log(pt), tt) + (Pj - P1) * (sp.log(pt) + 1)) == 0)
record(claim_H, "step", "(1) d2/dt2 (-p ln p) = -(pj - p1)^2 / p",
       sp.simplify(sp.diff(-pt * sp.log(pt), tt, 2) + (Pj - P1) ** 2 / pt) == 0)
p1 = normal_pdf(x, mu1, s1)
p2 = normal_pdf(x, mu2, s2)
log_p1 = sp.expand_log(sp.log(p1), force=True)
H1 = -sp.integrate(p1 * log_p1, (x, -sp.oo, sp.oo))
CE21 = -sp.integrate(p2 * log_p1, (x, -sp.oo, sp.oo))
record(claim_H, "step", "(2) the (pj - p1) term integrates to 0",
       sp.simplify(sp.integrate(p2 - p1, (x, -sp.oo, sp.oo))) == 0)
slope_toward_2 = sp.simplify(CE21 - H1)
record(claim_H, "step", "(3) slope = (s2^2 + Delta^2 - s1^2) / (2 s1^2)",
       sp.simplify(slope_toward_2 - (s2 ** 2 + (mu1 - mu2) ** 2 - s1 ** 2)
                   / (2 * s1 ** 2)) == 0)
gr = sp.symbols("g1:4", real=True)                 # the gradient at e_1
wv3 = sp.symbols("u2:4", nonnegative=True)         # w_2, w_3; w_1 = 1 - w_2 - w_3
w_full = [1 - wv3[0] - wv3[1], wv3[0], wv3[1]]
first_order = sum(gj * (wj - (1 if j == 0 else 0)) for j, (gj, wj) in
                  enumerate(zip(gr, w_full)))
record(claim_H, "step", "(4) grad . (w - e_1) = sum_j w_j (g_j - g_1) = sum w slope",
       sp.expand(first_order - sum(wj * (gj - gr[0]) for gj, wj in zip(gr[1:], wv3)))
       == 0)
print("entropy slope from e_1 toward e_2 = (s2^2 + Delta^2 - s1^2)/(2 s1^2): verified")


# %%
def entropy_curve(s1v, s2v, dv, grid):
    return mixture_entropy(np.stack([grid, 1 - grid], axis=1), [dv, 0.0], [s1v, s2v])


grid = np.linspace(0, 1, 401)
n_vertex, n_interior, max_diff = 0, 0, 0.0
# the largest interior difference over these 60 draws: 0.17-0.29 at KGRL_SEED_OFFSET =
# 0..10 (measured), so the draws are checked to show a difference above DIFF_MIN
DIFF_MIN = 0.15
for trial in range(60):
    s1v, s2v = np.exp(rng.uniform(-1.5, 1.5, 2))
    dv = abs(rng.normal()) * rng.choice([0.3, 1, 3])
    Hc = entropy_curve(s1v, s2v, dv, grid)
    record(claim_H, "numeric", "quadrature: concave in w",
           np.all(np.diff(Hc, 2) <= 1e-10))
    margin = s1v ** 2 - s2v ** 2 - dv ** 2
    if abs(margin) < 0.02 * s1v ** 2:
        continue                                      # too close to call on a grid
    wH = grid[np.argmax(Hc)]
    record(claim_H, "numeric", "quadrature: maximiser at 1 iff margin > 0",
           (wH == 1.0) == (margin > 0))
    n_vertex += wH == 1.0
    n_interior += wH < 1.0
    if margin < 0:
        max_diff = max(max_diff, abs(wH - w_star_variance(s1v, s2v, dv)))
print("entropy maximiser is w = 1 exactly when s1^2 >= s2^2 + Delta^2")
print(f"({n_vertex} vertex, {n_interior} interior cases)")
say(f"in the interior, entropy and variance maximisers differ by up to "
    f"{max_diff:.3f} (checked: more than {DIFF_MIN})")
record("entropy and variance maximisers differ inside", "numeric",
       f"both kinds of case occur and the maximisers differ by > {DIFF_MIN}",
       n_vertex > 10 and n_interior > 10 and max_diff > DIFF_MIN)
# where the criterion binds: margin = +-1e-1, 1e-2, 1e-3 (s1 = 1, s2 = 1/2); the
# entropy's slope at w = 1, by a difference quotient of quadratures, has the sign of
# the derived slope (s2^2 + Delta^2 - s1^2)/(2 s1^2) = -margin / 2
for mg in (-0.1, -0.01, -0.001, 0.001, 0.01, 0.1):
    dv = np.sqrt(0.75 - mg)
    h_end = entropy_curve(1.0, 0.5, dv, np.array([1.0 - 1e-4, 1.0]))
    slope_end = (h_end[1] - h_end[0]) / 1e-4            # dH/dw at w = 1
    derived = -float(slope_toward_2.subs({s1: 1, s2: R(1, 2), mu1: dv, mu2: 0}))
    record(claim_H, "numeric", f"margin {mg}: slope at w = 1 matches the derived one",
           np.sign(slope_end) == np.sign(mg) and abs(slope_end - derived) < 1e-4)

# %% [markdown]
# Inside the interior region the two maximisers differ. Example: $\sigma_1=1$,
# $\sigma_2=\tfrac12$, $\Delta = 3$: the variance maximiser is exactly $13/24$; the
# entropy maximiser is the root of $dH/d\hat w_1$ (the same composite Gauss–Legendre
# quadrature, and Brent's root finder), compared with the grid's argmax.

# %%
g_fine = np.linspace(0, 1, 2001)
wH_ex = g_fine[np.argmax(entropy_curve(1.0, 0.5, 3.0, g_fine))]
wV_ex = w_dagger_exact(1, R(1, 4), 9)
xs_ex, qw_ex = quad_nodes([3.0, 0.0], [1.0, 0.5])
q1_ex, q2_ex = npdf(xs_ex, 3.0, 1.0), npdf(xs_ex, 0.0, 0.5)


def dH_dw(wv):                     # -int (pi_1 - pi_2) ln p, pi_1 = N(3, 1)
    p_ex = np.maximum(wv * q1_ex + (1 - wv) * q2_ex, 1e-300)
    return -(qw_ex * (q1_ex - q2_ex) * np.log(p_ex)).sum()


wH_root = so.brentq(dH_dw, 0.05, 0.95, xtol=1e-14)
say(f"variance maximiser {wV_ex} = {float(wV_ex):.4f}, entropy maximiser "
    f"{wH_root:.4f} (root of dH/dw; grid argmax {wH_ex:.4f}, grid step 1/2000)")
record("entropy and variance maximisers differ inside", "numeric",
       "13/24 vs the root of dH/dw, as printed (grid within one step of the root)",
       wV_ex == R(13, 24) and abs(wH_ex - wH_root) <= 1 / 2000
       and abs(dH_dw(wH_root)) < 1e-10 and wH_root - float(wV_ex) > 1e-6)

# %% [markdown]
# Numerical check of the criterion for $m = 3, 4$: both objectives maximised over the
# simplex, against the criterion (near-ties skipped).

# %%
V3_sub = V3.subs(ws3[2], 1 - ws3[0] - ws3[1])
slope_v = -(sp.diff(V3_sub, ws3[0]) - sp.diff(V3_sub, ws3[1])).subs({ws3[0]: 1,
                                                                       ws3[1]: 0})
record(claim_H, "step", "variance slope toward e_2 = s2^2 + Delta^2 - s1^2 (m = 3)",
       sp.simplify(slope_v - (ss3[1] ** 2 + (ms3[0] - ms3[1]) ** 2 - ss3[0] ** 2)) == 0)


def maximise_on_simplex(fun_grad, m, seed):
    cons = [{"type": "eq", "fun": lambda v: v.sum() - 1, "jac": lambda v: np.ones(m)}]
    best = None
    starts = [np.eye(m)[0], np.full(m, 1 / m),
              np.random.default_rng(budget.seed(seed)).dirichlet(np.ones(m))]
    for start in starts:
        r = so.minimize(lambda v: tuple(-t for t in fun_grad(v)), start, jac=True,
                        method="SLSQP", bounds=[(0, 1)] * m, constraints=cons,
                        options={"ftol": 1e-13, "maxiter": 500})
        v = np.clip(r.x, 0, None) / np.clip(r.x, 0, None).sum()
        if best is None or fun_grad(v)[0] > fun_grad(best)[0]:
            best = v
    return best


checked = 0
for trial in range(40):
    m = int(rng.integers(3, 5))
    mus = rng.normal(0, 1, m) * rng.choice([0.3, 1.0])
    sds = np.exp(rng.uniform(-1.5, 1.0, m))
    sds[0] = np.exp(rng.uniform(0, 1.5))              # often the widest
    margin = (sds[0] ** 2 - sds[1:] ** 2 - (mus[0] - mus[1:]) ** 2).min()
    if abs(margin) < 0.05 * sds[0] ** 2:
        continue
    xs, qw = quad_nodes(mus, sds)
    comp = npdf(xs[None], mus[:, None], sds[:, None])

    def ent(v):
        dens = np.clip(v @ comp, 1e-300, None)
        return -(qw * dens * np.log(dens)).sum(), -(comp * (np.log(dens) + 1)) @ qw

    def var(v):
        mbar = v @ mus
        return (v @ (sds ** 2 + mus ** 2) - mbar ** 2,
                sds ** 2 + mus ** 2 - 2 * mbar * mus)

    for obj in (ent, var):
        v = maximise_on_simplex(obj, m, trial)
        at_vertex = obj(np.eye(m)[0])[0] >= obj(v)[0] - 1e-10
        record(claim_H, "numeric", f"m = 3, 4: {obj.__name__} maximiser",
               at_vertex == (margin > 0))
    checked += 1
print(f"m = 3, 4: the vertex criterion matches both maximisers on {checked} problems")

# %% [markdown]
# ## 5. Picture: variance and entropy over $\hat w_1$
#
# $\sigma_1 = 1$, $\sigma_2 = 0.4$, so the threshold is $\Delta^2 = 1 - 0.16 = 0.84$.
# Below it both curves rise all the way to $\hat w_1 = 1$; above it both peak inside, at
# different places.

# %%
fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.4))
g = np.linspace(0, 1, 401)
for dsq, col in [(0.0, "C0"), (0.5, "C1"), (0.84, "C2"), (2.0, "C3"), (6.0, "C4")]:
    Vc = g * 1.0 + (1 - g) * 0.16 + g * (1 - g) * dsq
    Hc = entropy_curve(1.0, 0.4, np.sqrt(dsq), g)
    axes[0].plot(g, Vc, color=col, label=f"Delta^2 = {dsq}")
    axes[0].plot(g[np.argmax(Vc)], Vc.max(), "o", color=col)
    axes[1].plot(g, Hc, color=col)
    axes[1].plot(g[np.argmax(Hc)], Hc.max(), "o", color=col)
axes[0].set(xlabel="w_1", ylabel="Var[pi]", title="variance (dots: maximisers)")
axes[1].set(xlabel="w_1", ylabel="H[pi] (nats)", title="entropy (quadrature)")
axes[0].legend()
show(fig, "Variance and entropy of the two-Gaussian mixture against w_1.\n"
          "Closed form and quadrature, no training run.")

# %% [markdown]
# ## Verdict
#
# Computed from the checks above, word for word (`proofs/_evidence.py`); the cell
# below prints every verdict and checks it against `proofs/README.md`.
#
# * **Shannon's entropy–variance bound** holds as stated (each step asserted), sharp
#   (equality for Gaussians).
# * **Proposition 4.2** holds, in the sharp form
#   $\hat w_1 = 1 \iff \sigma_1^2\ge\sigma_2^2+\Delta^2$ (proved, the threshold checked
#   on both sides). The paper's two "$\gg$" conditions suffice exactly when "$\gg$"
#   means a factor $k\ge2$ (sharp, checked on both sides of $k = 2$), and neither can be
#   dropped (exact): it holds under stated conditions.
# * **The entropy version**, for any number of components, has the same threshold
#   (proved). Inside, the entropy and variance maximisers differ (checked numerically),
#   so the variance is a faithful proxy only for *whether* $\hat w_1$ reaches 1.

# %%
verdicts = EVIDENCE.report("prop_4_2_entropy_imbalance_continuous.py")
