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
# **The idea.** With continuous actions the fused policy of eq. 3 is a Gaussian mixture. Its
# entropy has no closed form, so the paper studies the **variance** instead, justified by
# Shannon's entropy–variance inequality. It claims that a wide inner policy soaks up all the
# attention.
#
# **Proposition 4.2 (as written).** Let $\pi = \hat w_1\pi_1 + \hat w_2\pi_2$ with
# $\pi_j = \mathcal N(\mu_j,\sigma_j^2)$, $\hat w_j\ge0$, $\hat w_1+\hat w_2 = 1$. *If the variance
# of $\pi$ is maximised, and $\sigma_1^2\gg\sigma_2^2$ and $\sigma_1^2\gg(\mu_1-\mu_2)^2$, then
# $\hat w_1\to1$.* The means and variances are fixed; the weights move.
#
# **Shannon's inequality (used to motivate it).** For any density with variance $\sigma^2$,
# $H \le \tfrac12\ln(2p\sigma^2)+\tfrac12 = \tfrac12\ln(2pe\,\sigma^2)$. The paper writes $p$ for
# the number $\pi$.
#
# We check the inequality, every line of the variance computation, and the maximiser, and then
# the question the proposition stands in for: does maximising the **entropy** behave the same
# way? It does, with the same sharp threshold, which we derive.
#
# Result in one line: **holds as stated**. More precisely, $\hat w_1 = 1$ exactly if and only if
# $\sigma_1^2 \ge \sigma_2^2 + (\mu_1-\mu_2)^2$, for the variance *and* for the entropy, and for
# any number of components.

# %%
import numpy as np
import sympy as sp
import scipy.optimize as so
import matplotlib.pyplot as plt

rng = np.random.default_rng(20230402)

x = sp.symbols("x", real=True)
mu, mu1, mu2 = sp.symbols("mu mu1 mu2", real=True)
s, s1, s2 = sp.symbols("sigma sigma1 sigma2", positive=True)
w = sp.symbols("w", nonnegative=True)                 # w = hat w_1, hat w_2 = 1 - w


def normal_pdf(xx, m, sd):
    return sp.exp(-(xx - m) ** 2 / (2 * sd ** 2)) / sp.sqrt(2 * sp.pi * sd ** 2)


# %% [markdown]
# ## 1. Shannon's entropy–variance inequality
#
# For a density $f$ with variance $\sigma^2$, let $g = \mathcal N(\mu_f,\sigma^2)$. Then
# $-\int f\ln g = \tfrac12\ln(2p\sigma^2) + \tfrac12$ (this uses only the first two moments of
# $f$), so $\tfrac12\ln(2pe\sigma^2) - H(f) = \mathrm{KL}(f\Vert g)\ge0$. Equality holds iff $f$ is
# Gaussian. SymPy checks the Gaussian case and the cross-entropy identity, and the gaps for two
# non-Gaussian densities (uniform, Laplace).

# %%
def bound(var):
    return sp.log(2 * sp.pi * var) / 2 + sp.Rational(1, 2)


gauss = normal_pdf(x, mu, s)
H_gauss = -sp.integrate(gauss * sp.expand_log(sp.log(gauss), force=True), (x, -sp.oo, sp.oo))
assert sp.simplify(H_gauss - bound(s ** 2)) == 0

# cross-entropy of a Gaussian with the same mean and variance: only E[(x-mu)^2] = sigma^2 enters
m2 = sp.symbols("m2", positive=True)                                  # E[(x - mu)^2] of f
ce_expr = sp.log(2 * sp.pi * s ** 2) / 2 + m2 / (2 * s ** 2)         # -E_f[ln g]
assert sp.simplify(ce_expr.subs(m2, s ** 2) - bound(s ** 2)) == 0
assert sp.simplify(-sp.expand_log(sp.log(gauss), force=True)
                   - (sp.log(2 * sp.pi * s ** 2) / 2 + (x - mu) ** 2 / (2 * s ** 2))) == 0

half = sp.symbols("c", positive=True)                                 # uniform on [-c, c]
gap_uniform = sp.simplify(bound(half ** 2 / 3) - sp.log(2 * half))
assert sp.simplify(gap_uniform - sp.log(sp.pi * sp.E / 6) / 2) == 0 and gap_uniform.evalf() > 0
lap_b = sp.symbols("b", positive=True)                                # Laplace(0, b): H = 1 + ln 2b, var 2b^2
gap_laplace = sp.simplify(bound(2 * lap_b ** 2) - (1 + sp.log(2 * lap_b)))
assert sp.simplify(gap_laplace - (sp.log(sp.pi) - 1) / 2) == 0 and gap_laplace.evalf() > 0
print(f"gap for a uniform: {float(gap_uniform):.4f} nats, for a Laplace: {float(gap_laplace):.4f} nats")

# %% [markdown]
# **Numerical quadrature for mixtures.** Composite Gauss–Legendre on intervals with breakpoints
# at $\mu_j \pm k\sigma_j$ resolves both wide and very narrow components. It is vectorised over
# many weight vectors at once. We validate it on single Gaussians (exact entropy known), then
# check Shannon's bound on random mixtures with 1 to 5 components, spreads up to $10^3$ and
# weights down to $10^{-6}$.

# %%
GL_X, GL_W = np.polynomial.legendre.leggauss(32)


def quad_nodes(mus, sds):
    mus, sds = np.atleast_1d(mus).astype(float), np.atleast_1d(sds).astype(float)
    ks = np.array([0, 0.5, 1, 2, 3, 5, 8, 13, 20, 40])
    br = np.unique(np.concatenate([mus[:, None] + sds[:, None] * ks, mus[:, None] - sds[:, None] * ks]).ravel())
    lo, hi = br[:-1], br[1:]
    nodes = (hi - lo)[:, None] / 2 * GL_X + (hi + lo)[:, None] / 2
    weights = (hi - lo)[:, None] / 2 * GL_W
    return nodes.ravel(), weights.ravel()


def npdf(xx, m, sd):
    return np.exp(-0.5 * ((xx - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


def mixture_entropy(W, mus, sds):
    """Entropies of the mixtures with weight rows W (k, m) and common components (mus, sds)."""
    xs, qw = quad_nodes(mus, sds)
    comp = npdf(xs[None], np.asarray(mus)[:, None], np.asarray(sds)[:, None])     # (m, nx)
    dens = np.atleast_2d(W) @ comp
    return -(qw * np.where(dens > 0, dens * np.log(np.where(dens > 0, dens, 1.0)), 0.0)).sum(axis=1)


for sd in [1e-3, 0.7, 50.0]:
    assert abs(mixture_entropy([[1.0]], [3.0], [sd])[0] - (0.5 * np.log(2 * np.pi * np.e * sd ** 2))) < 1e-10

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
    assert H <= b + 1e-9
    worst = max(worst, H - b)
print(f"Shannon's bound holds on 200 random mixtures; closest approach H - bound = {worst:.2e}")

# %% [markdown]
# ## 2. The variance of the fused policy, line by line
#
# The proof computes $\mathbb E[a] = \hat w_1\mu_1+\hat w_2\mu_2$ and
# $\mathbb E[a^2] = \hat w_1(\mu_1^2+\sigma_1^2) + \hat w_2(\mu_2^2+\sigma_2^2)$, and rewrites
# $\mathbb V[a]$ in four steps down to
# $$\mathbb V[a] = \hat w_1\sigma_1^2 + \hat w_2\sigma_2^2 + \hat w_1\hat w_2(\mu_1-\mu_2)^2 .$$
# SymPy integrates the moments and checks every intermediate line, using $\hat w_2 = 1-\hat w_1$.

# %%
# moments of one Gaussian, by integration
I0, I1, I2 = (sp.simplify(sp.integrate(x ** k * normal_pdf(x, mu, s), (x, -sp.oo, sp.oo))) for k in range(3))
assert I0 == 1 and sp.simplify(I1 - mu) == 0 and sp.simplify(I2 - (mu ** 2 + s ** 2)) == 0
# the proof's first step: the integral of the mixture splits by linearity
W1, W2 = w, 1 - w


def mixture_moment(Ik):
    return W1 * Ik.subs({mu: mu1, s: s1}) + W2 * Ik.subs({mu: mu2, s: s2})


assert sp.simplify(mixture_moment(I0) - 1) == 0
E1, E2 = mixture_moment(I1), mixture_moment(I2)
assert sp.simplify(E1 - (W1 * mu1 + W2 * mu2)) == 0
assert sp.simplify(E2 - (W1 * (mu1 ** 2 + s1 ** 2) + W2 * (mu2 ** 2 + s2 ** 2))) == 0
lines = [
    W1 * (mu1 ** 2 + s1 ** 2) + W2 * (mu2 ** 2 + s2 ** 2) - (W1 * mu1 + W2 * mu2) ** 2,
    W1 * s1 ** 2 + W2 * s2 ** 2 + W1 * (1 - W1) * mu1 ** 2 + W2 * (1 - W2) * mu2 ** 2 - 2 * W1 * W2 * mu1 * mu2,
    W1 * s1 ** 2 + W2 * s2 ** 2 + W1 * W2 * (mu1 ** 2 + mu2 ** 2 - 2 * mu1 * mu2),
    W1 * s1 ** 2 + W2 * s2 ** 2 + W1 * W2 * (mu1 - mu2) ** 2,
]
V_mix = E2 - E1 ** 2
for k, line in enumerate(lines):
    assert sp.simplify(sp.expand(V_mix - line)) == 0, k
V = lines[-1]
print("Var[a] =", V)

# %% [markdown]
# The same holds for $m$ components:
# $\mathbb V = \sum_j\hat w_j\sigma_j^2 + \sum_{j<k}\hat w_j\hat w_k(\mu_j-\mu_k)^2$. SymPy checks
# $m = 3$, and quadrature checks the formula on random mixtures.

# %%
ws3 = sp.symbols("v1:4", nonnegative=True)
ms3 = sp.symbols("m1:4", real=True)
ss3 = sp.symbols("t1:4", positive=True)
E1_3 = sum(ws3[j] * ms3[j] for j in range(3))
E2_3 = sum(ws3[j] * (ms3[j] ** 2 + ss3[j] ** 2) for j in range(3))
V3 = sum(ws3[j] * ss3[j] ** 2 for j in range(3)) + sum(
    ws3[j] * ws3[k] * (ms3[j] - ms3[k]) ** 2 for j in range(3) for k in range(j + 1, 3))
sub = {ws3[2]: 1 - ws3[0] - ws3[1]}
assert sp.simplify(sp.expand((E2_3 - E1_3 ** 2 - V3).subs(sub))) == 0

for trial in range(100):
    m = int(rng.integers(2, 6))
    mus, sds = rng.normal(0, 2, m), np.exp(rng.uniform(-2, 1, m))
    Wv = rng.dirichlet(np.ones(m))
    xs, qw = quad_nodes(mus, sds)
    dens = Wv @ npdf(xs[None], mus[:, None], sds[:, None])
    mean_q = (qw * xs * dens).sum()
    var_q = (qw * (xs - mean_q) ** 2 * dens).sum()
    formula = Wv @ sds ** 2 + sum(Wv[j] * Wv[k] * (mus[j] - mus[k]) ** 2 for j in range(m) for k in range(j + 1, m))
    assert abs(var_q - formula) < 1e-9 * max(1.0, formula)

# %% [markdown]
# ## 3. The variance-maximising weight
#
# $\mathbb V(w)$ is a concave quadratic in $w = \hat w_1$ (second derivative $-2\Delta^2$ with
# $\Delta = \mu_1-\mu_2$). Its stationary point is
# $$ w^\dagger = \frac12 + \frac{\sigma_1^2-\sigma_2^2}{2\Delta^2}, $$
# and the maximiser on $[0,1]$ is $w^\star = \mathrm{clip}(w^\dagger, 0, 1)$. So
# $$ w^\star = 1 \iff \sigma_1^2 - \sigma_2^2 \ge \Delta^2 . $$
# This is sharper than the paper. Its two "$\gg$" conditions imply the right-hand side (e.g.
# $\sigma_1^2\ge 2\sigma_2^2$ and $\sigma_1^2 \ge 2\Delta^2$ suffice), and then $\hat w_1 = 1$
# *exactly*, not just in a limit. The threshold needs *both* quantities small together,
# $\sigma_2^2 + \Delta^2\le\sigma_1^2$. When $\Delta = 0$, $w^\star = 1$ iff $\sigma_1\ge\sigma_2$.

# %%
D = sp.symbols("Delta", positive=True)
V_D = V.subs(mu1, mu2 + D)
assert sp.simplify(sp.diff(V_D, w, 2) + 2 * D ** 2) == 0
w_dagger = sp.solve(sp.Eq(sp.diff(V_D, w), 0), w)
assert len(w_dagger) == 1
assert sp.simplify(w_dagger[0] - (sp.Rational(1, 2) + (s1 ** 2 - s2 ** 2) / (2 * D ** 2))) == 0
# the slope at w = 1 is sigma1^2 - sigma2^2 - Delta^2: nonnegative slope at the right end <=> w* = 1
assert sp.simplify(sp.diff(V_D, w).subs(w, 1) - (s1 ** 2 - s2 ** 2 - D ** 2)) == 0


def w_star_variance(s1v, s2v, dv):
    if dv == 0:
        return 1.0 if s1v >= s2v else 0.0
    return float(np.clip(0.5 + (s1v ** 2 - s2v ** 2) / (2 * dv ** 2), 0, 1))


for trial in range(500):
    s1v, s2v = np.exp(rng.uniform(-2, 2, 2))
    dv = abs(rng.normal()) * rng.choice([0.1, 1, 5])
    var_of = lambda wv: wv * s1v ** 2 + (1 - wv) * s2v ** 2 + wv * (1 - wv) * dv ** 2
    res = so.minimize_scalar(lambda wv: -var_of(wv), bounds=(0, 1), method="bounded", options={"xatol": 1e-10})
    grid = np.linspace(0, 1, 2001)
    w_grid = grid[np.argmax(var_of(grid))]
    ws_ = w_star_variance(s1v, s2v, dv)
    assert abs(res.x - ws_) < 1e-4 and abs(w_grid - ws_) <= 5e-4 + 1e-12
    assert var_of(ws_) >= var_of(grid).max() - 1e-12
    assert (ws_ == 1.0) == (s1v ** 2 - s2v ** 2 >= dv ** 2)
print("variance maximiser = clip(1/2 + (s1^2 - s2^2) / (2 Delta^2), 0, 1): verified on 500 instances")

# %% [markdown]
# **The paper's conditions** ("$\gg$" read as a factor of 10), and what goes wrong when either is
# dropped:

# %%
for trial in range(500):
    s1sq = np.exp(rng.uniform(-3, 3))
    s2sq = s1sq / 10 * rng.uniform(0, 1)
    dsq = s1sq / 10 * rng.uniform(0, 1)
    assert w_star_variance(np.sqrt(s1sq), np.sqrt(s2sq), np.sqrt(dsq)) == 1.0
only_first = w_star_variance(1.0, 0.1, 2.0)        # sigma1^2 = 1 >> sigma2^2 = 0.01, but Delta^2 = 4
only_second = w_star_variance(1.0, 1.0, 0.1)       # Delta^2 = 0.01 << 1, but sigma2 = sigma1
print(f"only sigma1^2 >> sigma2^2 (Delta^2 = 4): w* = {only_first:.5f};  "
      f"only sigma1^2 >> Delta^2 (sigma2 = sigma1): w* = {only_second:.5f}")
assert abs(only_first - (0.5 + 0.99 / 8)) < 1e-12 and only_second == 0.5

# %% [markdown]
# ## 4. From variance to entropy
#
# Maximising the variance maximises Shannon's *upper bound* on the entropy, which is not the same
# as maximising the entropy. But because $H(w)$ is concave in $w$ (entropy is concave, and the
# mixture is linear in $w$), $w^\star_H = 1$ iff the slope at $w=1$ is $\ge 0$. That slope is
# $$\frac{dH}{dw}\Big|_{w=1} = H(\pi_1) - \mathrm{CE}(\pi_2\Vert\pi_1)
# = \frac{\sigma_1^2 - \sigma_2^2 - \Delta^2}{2\sigma_1^2},$$
# which changes sign at exactly the same threshold as the variance slope
# $\sigma_1^2-\sigma_2^2-\Delta^2$. SymPy derives the slope (differentiating under the integral),
# and quadrature checks it, the concavity, and the location of the entropy maximiser.

# %%
p1 = normal_pdf(x, mu1, s1)
p2 = normal_pdf(x, mu2, s2)
log_p1 = sp.expand_log(sp.log(p1), force=True)
H1 = -sp.integrate(p1 * log_p1, (x, -sp.oo, sp.oo))
CE21 = -sp.integrate(p2 * log_p1, (x, -sp.oo, sp.oo))
# d/dw H(w p1 + (1-w) p2) = -int (p1 - p2) (ln p + 1); at w = 1, p = p1
slope_H = sp.simplify(H1 - CE21)
assert sp.simplify(slope_H - (s1 ** 2 - s2 ** 2 - (mu1 - mu2) ** 2) / (2 * s1 ** 2)) == 0
print("dH/dw at w = 1:", sp.factor(slope_H))

# %%
def entropy_curve(s1v, s2v, dv, grid):
    return mixture_entropy(np.stack([grid, 1 - grid], axis=1), [dv, 0.0], [s1v, s2v])


grid = np.linspace(0, 1, 401)
n_vertex, n_interior, max_diff = 0, 0, 0.0
for trial in range(100):
    s1v, s2v = np.exp(rng.uniform(-1.5, 1.5, 2))
    dv = abs(rng.normal()) * rng.choice([0.3, 1, 3])
    Hc = entropy_curve(s1v, s2v, dv, grid)
    assert np.all(np.diff(Hc, 2) <= 1e-10)                               # concave in w
    exact_slope = (s1v ** 2 - s2v ** 2 - dv ** 2) / (2 * s1v ** 2)
    # the slope by quadrature of -int (p1 - p2)(ln p1 + 1) ...
    xs, qw = quad_nodes([dv, 0.0], [s1v, s2v])
    q1, q2 = npdf(xs, dv, s1v), npdf(xs, 0.0, s2v)
    log_q1 = -0.5 * ((xs - dv) / s1v) ** 2 - np.log(np.sqrt(2 * np.pi) * s1v)     # no underflow
    assert abs(-(qw * (q1 - q2) * (log_q1 + 1)).sum() - exact_slope) < 1e-9 * max(1, abs(exact_slope))
    # ... and by a finite difference, where the curvature C = int (p1 - p2)^2 / p1 at w = 1 is finite
    if s2v ** 2 < 1.5 * s1v ** 2:
        h = 1e-5
        log_q2 = -0.5 * (xs / s2v) ** 2 - np.log(np.sqrt(2 * np.pi) * s2v)
        curv = (qw * (q1 - 2 * q2 + np.exp(2 * log_q2 - log_q1))).sum()      # (q1 - q2)^2 / q1
        fd = (Hc[-1] - entropy_curve(s1v, s2v, dv, np.array([1 - h]))[0]) / h
        assert abs(fd - exact_slope) <= h * curv + 1e-8, (fd, exact_slope, curv)
    margin = s1v ** 2 - s2v ** 2 - dv ** 2
    if abs(margin) < 0.02 * s1v ** 2:
        continue                                                          # too close to call on a grid
    wH = grid[np.argmax(Hc)]
    assert (wH == 1.0) == (margin > 0)
    n_vertex += wH == 1.0
    n_interior += wH < 1.0
    if margin < 0:
        max_diff = max(max_diff, abs(wH - w_star_variance(s1v, s2v, dv)))
print(f"entropy maximiser is w = 1 exactly when s1^2 >= s2^2 + Delta^2 ({n_vertex} vertex, {n_interior} interior cases)")
print(f"in the interior, entropy and variance maximisers differ by up to {max_diff:.3f}")

# %% [markdown]
# Inside the interior region the two maximisers differ. Example: $\sigma_1=1$, $\sigma_2=0.5$,
# $\Delta = 3$.

# %%
Hc = entropy_curve(1.0, 0.5, 3.0, np.linspace(0, 1, 2001))
wH_ex = np.linspace(0, 1, 2001)[np.argmax(Hc)]
wV_ex = w_star_variance(1.0, 0.5, 3.0)
print(f"variance maximiser {wV_ex:.4f}, entropy maximiser {wH_ex:.4f}")
assert abs(wV_ex - 0.5 - 0.75 / 18) < 1e-12 and wH_ex - wV_ex > 0.1

# %% [markdown]
# ## 5. More than two policies
#
# The same vertex argument works for any $m$. Both $\mathbb V$ and $H$ are concave on the simplex.
# The slope from $e_1$ toward $e_j$ is $\sigma_j^2+\Delta_j^2-\sigma_1^2$ for the variance and
# $-(\sigma_1^2 - \sigma_j^2 - \Delta_j^2)/(2\sigma_1^2)$ for the entropy (the two-component
# computation above, with $\pi_2\to\pi_j$). Hence, for both objectives,
# $$\hat w = e_1 \text{ is optimal} \iff \sigma_1^2\ge\sigma_j^2 + (\mu_1-\mu_j)^2 \ \ \forall j .$$
# SymPy checks the variance slope for $m=3$. We then test the criterion against numerical
# maximisation of both objectives over the simplex on random 3- and 4-component problems.

# %%
V3_sub = V3.subs(ws3[2], 1 - ws3[0] - ws3[1])
slope_toward_2 = -(sp.diff(V3_sub, ws3[0]) - sp.diff(V3_sub, ws3[1])).subs({ws3[0]: 1, ws3[1]: 0})
assert sp.simplify(slope_toward_2 - (ss3[1] ** 2 + (ms3[0] - ms3[1]) ** 2 - ss3[0] ** 2)) == 0


def maximise_on_simplex(fun_grad, m, seed):
    cons = [{"type": "eq", "fun": lambda v: v.sum() - 1, "jac": lambda v: np.ones(m)}]
    best = None
    for start in [np.eye(m)[0], np.full(m, 1 / m), np.random.default_rng(seed).dirichlet(np.ones(m))]:
        r = so.minimize(lambda v: tuple(-t for t in fun_grad(v)), start, jac=True, method="SLSQP",
                        bounds=[(0, 1)] * m, constraints=cons, options={"ftol": 1e-13, "maxiter": 500})
        v = np.clip(r.x, 0, None) / np.clip(r.x, 0, None).sum()
        if best is None or fun_grad(v)[0] > fun_grad(best)[0]:
            best = v
    return best


checked = 0
for trial in range(60):
    m = int(rng.integers(3, 5))
    mus = rng.normal(0, 1, m) * rng.choice([0.3, 1.0])
    sds = np.exp(rng.uniform(-1.5, 1.0, m))
    sds[0] = np.exp(rng.uniform(0, 1.5))                  # make the first one often the widest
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
        return v @ (sds ** 2 + mus ** 2) - mbar ** 2, sds ** 2 + mus ** 2 - 2 * mbar * mus

    for obj in (ent, var):
        v = maximise_on_simplex(obj, m, trial)
        at_vertex = obj(np.eye(m)[0])[0] >= obj(v)[0] - 1e-10
        assert at_vertex == (margin > 0), (obj.__name__, margin, v)
    checked += 1
print(f"m = 3, 4: the vertex criterion matches both maximisers on {checked} problems")

# %% [markdown]
# ## 6. Picture: variance and entropy over $\hat w_1$
#
# $\sigma_1 = 1$, $\sigma_2 = 0.4$, so the threshold is $\Delta^2 = 1 - 0.16 = 0.84$. For
# $\Delta^2$ below it, both curves rise all the way to $\hat w_1 = 1$. Above it, both peak
# inside, at different places.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
g = np.linspace(0, 1, 401)
for dsq, col in [(0.0, "C0"), (0.5, "C1"), (0.84, "C2"), (2.0, "C3"), (6.0, "C4")]:
    dv = np.sqrt(dsq)
    Vc = g * 1.0 + (1 - g) * 0.16 + g * (1 - g) * dsq
    Hc = entropy_curve(1.0, 0.4, dv, g)
    axes[0].plot(g, Vc, color=col, label=f"Delta^2 = {dsq}")
    axes[0].plot(g[np.argmax(Vc)], Vc.max(), "o", color=col)
    axes[1].plot(g, Hc, color=col, label=f"Delta^2 = {dsq}")
    axes[1].plot(g[np.argmax(Hc)], Hc.max(), "o", color=col)
    assert (g[np.argmax(Vc)] == 1.0) == (dsq <= 0.84) and (g[np.argmax(Hc)] == 1.0) == (dsq <= 0.84 + 1e-9)
axes[0].set(xlabel="w_1", ylabel="Var[pi]", title="variance landscape (dots: maximisers)")
axes[1].set(xlabel="w_1", ylabel="H[pi] (nats)", title="entropy landscape (quadrature)")
axes[0].legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Verdict
#
# * **Shannon's entropy–variance bound:** holds (equality for Gaussians; gaps
#   $\tfrac12\ln(pe/6)\approx0.176$ for a uniform and $\tfrac12(\ln p-1)\approx0.072$ for a Laplace;
#   no violation on 200 random mixtures).
# * **Variance formula** $\hat w_1\sigma_1^2+\hat w_2\sigma_2^2+\hat w_1\hat w_2(\mu_1-\mu_2)^2$:
#   every line of the proof verified.
# * **Proposition 4.2: holds as stated**, in a sharper form. The maximiser is
#   $\mathrm{clip}\big(\tfrac12+\tfrac{\sigma_1^2-\sigma_2^2}{2\Delta^2},0,1\big)$, so
#   $\hat w_1 = 1$ exactly iff $\sigma_1^2\ge\sigma_2^2+\Delta^2$. The paper's two "$\gg$"
#   conditions are sufficient, and neither can be dropped ($\sigma_1^2=1$, $\sigma_2^2=0.01$,
#   $\Delta^2 = 4$ gives $\hat w_1^\star = 0.62375$).
# * **The entropy version** (what maximum-entropy RL actually optimises): also holds, with the
#   *same* threshold, for any number of components ($\sigma_1^2\ge\sigma_j^2+\Delta_j^2$ for all
#   $j$). In the interior the entropy and variance maximisers differ (0.542 vs about 0.67 in the
#   example above). So the variance is a faithful proxy only for *whether* $\hat w_1$ reaches 1.

# %%
verdicts = {"Shannon entropy-variance bound": "holds as stated", "Prop. 4.2": "holds as stated"}
assert abs(only_first - 0.62375) < 1e-12 and checked > 30 and n_vertex > 10 and n_interior > 10
print(verdicts)
