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
# **The idea.** Proposition 4.2 fixed the means and moved the weights. Now fix the
# weights and the variances and move the **means**. The variance of the fused Gaussian
# mixture contains the term $\hat w_1\hat w_2(\mu_1-\mu_2)^2$, so an entropy (or
# variance) bonus pays the inner policy to move *away* from the knowledge policy. That
# is bad for KGRL, because the knowledge policy was supposed to guide exploration.
#
# **Proposition 4.3 (as written).** Let
# $\pi = \hat w_1\mathcal N(\mu_1,\sigma_1^2) + \hat w_2\mathcal N(\mu_2,\sigma_2^2)$.
# *If $\hat w_1, \hat w_2, \sigma_1^2, \sigma_2^2$ are fixed, then maximising the
# variance of $\pi$ will increase the distance between $\mu_1$ and $\mu_2$.*
#
# Result: **holds under stated conditions**: it needs $\hat w_1\hat w_2 > 0$ (always
# true for softmax weights) and $\mu_1\ne\mu_2$ at the start (exact counterexamples
# without them). The variance has no maximiser, only a supremum, so "maximising" means
# ascending. The entropy grows with $\lvert\Delta\rvert$ too: proved for equal
# variances, checked numerically otherwise. With three or more policies a pair can move
# *closer*, and even through each other (exact).
#
# Verdicts are computed from the checks (`record`, `proofs/_evidence.py`), to the last
# word: *proved* when each derivation step is asserted, *counterexample exact* when a
# counterexample is certified exactly, "under stated conditions" when a condition is
# shown to be needed; the last cell checks them against `proofs/README.md`.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # noqa: F401

import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg as sla
import sympy as sp

from kgrl_min import budget
from kgrl_min.plotting import book_style, show
from proofs._evidence import Claims

book_style()
rng = np.random.default_rng(budget.seed(20230403))  # KGRL_SEED_OFFSET: other draws
R = sp.Rational
w, s1, s2 = sp.symbols("w sigma1 sigma2", positive=True)
mu1, mu2, D, D0, t = sp.symbols("mu1 mu2 Delta Delta0 t", real=True)
# the variance of the mixture (Prop. 4.2, derived there line by line)
V = w * s1 ** 2 + (1 - w) * s2 ** 2 + w * (1 - w) * (mu1 - mu2) ** 2
EVIDENCE = Claims()  # every check, by claim (proofs/_evidence.py)
record, verdict = EVIDENCE.record, EVIDENCE.verdict


# %% [markdown]
# ## 1. The variance as a function of the means
#
# *Proof.* (1)
# $\partial_{\mu_1}\mathbb V = 2\hat w_1\hat w_2\Delta = -\partial_{\mu_2}\mathbb V$
# with $\Delta = \mu_1-\mu_2$. (2) Gradient ascent with rate 1 gives
# $\dot\Delta = 4\hat w_1\hat w_2\Delta$, so
# $\Delta(t) = \Delta_0 e^{4\hat w_1\hat w_2 t}$ (SymPy solves the ODE). (3)
# $\tfrac{d}{dt}\Delta^2 = 8\hat w_1\hat w_2\Delta^2 > 0$ when $\hat w_1\hat w_2 > 0$
# and $\Delta_0\ne0$. (4) With a finite step $h$,
# $\Delta_{k+1} = (1 + 4h\hat w_1\hat w_2) \Delta_k$: the distance grows at every step.
# (5) $\mathbb V/\Delta^2 \to \hat w_1\hat w_2$, so there is no maximiser. $\square$

# %%
claim = "Prop. 4.3 (w1 w2 > 0, Delta0 != 0)"
g1, g2 = sp.diff(V, mu1), sp.diff(V, mu2)
record(claim, "step", "(1) dV/dmu1 = 2 w w2 Delta = -dV/dmu2",
       sp.simplify(g1 - 2 * w * (1 - w) * (mu1 - mu2)) == 0
       and sp.simplify(g1 + g2) == 0)
Delta_t = sp.Function("Delta")
rate = sp.simplify((g1 - g2).subs(mu1, mu2 + Delta_t(t)))
sol = sp.dsolve(sp.Eq(Delta_t(t).diff(t), rate), Delta_t(t), ics={Delta_t(0): D0})
record(claim, "step", "(2) Delta(t) = Delta0 exp(4 w w2 t)",
       sp.simplify(rate - 4 * w * (1 - w) * Delta_t(t)) == 0
       and sp.simplify(sol.rhs - D0 * sp.exp(4 * w * (1 - w) * t)) == 0)
record(claim, "step", "(3) d(Delta^2)/dt = 8 w w2 Delta^2",
       sp.simplify(sp.diff(sol.rhs ** 2, t) - 8 * w * (1 - w) * sol.rhs ** 2) == 0)
h = sp.symbols("h", positive=True)
m1n, m2n = mu1 + h * g1, mu2 + h * g2
record(claim, "step", "(4) one step: Delta' = (1 + 4 h w w2) Delta",
       sp.expand(m1n - m2n - (1 + 4 * h * w * (1 - w)) * (mu1 - mu2)) == 0)
record(claim, "step", "(5) V / Delta^2 -> w w2: no maximiser",
       sp.simplify(sp.limit(V.subs(mu1, mu2 + D) / D ** 2, D, sp.oo) - w * (1 - w))
       == 0)
print("gradient flow:", sol)

# %% [markdown]
# **The two conditions are needed** (exact counterexamples). With $\hat w_1 = 1$ the
# variance does not depend on the means at all: the gradient is identically zero. With
# $\Delta_0 = 0$ the gradient vanishes and ascent stays put; this is an *unstable*
# stationary point (second derivative $2\hat w_1\hat w_2>0$ along $\Delta$), so any
# perturbation grows. The variances $\sigma_j^2$ play no role. Then the conditions are
# checked where they bind: on a grid of $(\hat w_1, \Delta_0)$ up to and on the
# boundary $\hat w_1\hat w_2\Delta_0 = 0$, the derived flow and one finite step grow
# the distance exactly when both conditions hold, and leave it unchanged otherwise.

# %%
record("Prop. 4.3 without w1 w2 > 0", "exact", "w = 1: dV/dmu1 = dV/dmu2 = 0",
       sp.diff(V.subs(w, 1), mu1) == 0 and sp.diff(V.subs(w, 1), mu2) == 0)
record("Prop. 4.3 without Delta0 != 0", "exact", "Delta = 0: the gradient vanishes",
       sp.simplify(g1.subs(mu1, mu2)) == 0)
record("Delta0 = 0 is an unstable stationary point", "step",
       "d2V/dDelta2 = 2 w w2 > 0",
       sp.simplify(sp.diff(V.subs(mu1, mu2 + D), D, 2) - 2 * w * (1 - w)) == 0)
EVIDENCE.needs(claim, "w1 w2 > 0", "Prop. 4.3 without w1 w2 > 0")
EVIDENCE.needs(claim, "Delta0 != 0", "Prop. 4.3 without Delta0 != 0")
wv_sym = sp.symbols("w_v", real=True)            # w may be 0 or 1 on the boundary
V_any = V.subs(w, wv_sym)
one_step = sp.expand((mu1 + h * sp.diff(V_any, mu1)) - (mu2 + h * sp.diff(V_any, mu2)))
for w_b in (0, R(1, 1000), R(1, 2), R(999, 1000), 1):
    for d_b in (0, R(1, 1000), 1):
        inside = w_b * (1 - w_b) > 0 and d_b != 0          # the two conditions
        grows = sp.diff(sol.rhs ** 2, t).subs({w: w_b, D0: d_b, t: 0}) > 0
        stepped = one_step.subs({wv_sym: w_b, h: R(1, 10), mu1: d_b, mu2: 0})
        record(claim, "numeric", f"w = {w_b}, Delta0 = {d_b}: grows iff inside (exact)",
               bool(grows) == inside and (abs(stepped) > abs(d_b)) == inside)

# %% [markdown]
# ## 2. The gradient by quadrature
#
# The formula of §1 against the derivative of the mixture's moments computed by
# quadrature ($\partial_{\mu_j}\mathcal N_j = \mathcal N_j(x-\mu_j)/\sigma_j^2$), on
# random problems: an independent check of the differentiation.

# %%
GL_X, GL_W = np.polynomial.legendre.leggauss(48)


def quad_nodes(mus, sds, k=14.0):
    mus, sds = np.asarray(mus), np.asarray(sds)
    br = np.unique(np.concatenate([mus - k * sds, mus, mus + k * sds]))
    lo, hi = br[:-1], br[1:]
    return (((hi - lo)[:, None] / 2 * GL_X + (hi + lo)[:, None] / 2).ravel(),
            ((hi - lo)[:, None] / 2 * GL_W).ravel())


def npdf(xx, m, sd):
    return np.exp(-0.5 * ((xx - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


def grad_by_quadrature(wv, m1, m2, sd1, sd2):
    """d Var / d mu_j, with d pdf_j / d mu_j = pdf_j (x - mu_j) / sd_j^2."""
    xs, qw = quad_nodes([m1, m2], [sd1, sd2])
    p1, p2 = npdf(xs, m1, sd1), npdf(xs, m2, sd2)
    mean = (qw * xs * (wv * p1 + (1 - wv) * p2)).sum()
    out = []
    for wj, pj, mj, sj in [(wv, p1, m1, sd1), (1 - wv, p2, m2, sd2)]:
        dp = wj * pj * (xs - mj) / sj ** 2
        out.append((qw * xs ** 2 * dp).sum() - 2 * mean * (qw * xs * dp).sum())
    return np.array(out)


for trial in range(100):
    wv = rng.uniform(0.01, 0.99)
    sd1, sd2 = np.exp(rng.uniform(-1, 1, 2))
    m = rng.normal(0, 1, 2)
    g_formula = 2 * wv * (1 - wv) * (m[0] - m[1]) * np.array([1.0, -1.0])
    record(claim, "numeric", "quadrature gradient = formula",
           np.allclose(grad_by_quadrature(wv, m[0], m[1], sd1, sd2), g_formula,
                       atol=1e-9))

# %% [markdown]
# ## 3. Bounded actions: a real maximiser
#
# Real action spaces are bounded (Fetch: $[-1, 1]$). On the box $\mu_j\in[-1,1]$ the
# variance is convex in $(\mu_1, \mu_2)$ (its Hessian is positive semidefinite), so its
# maximum is at a corner of the box; at the corners it is larger by exactly
# $4\hat w_1\hat w_2$ where $\Delta = \pm2$ than where $\Delta = 0$: the means end at
# opposite ends.

# %%
# V is convex in (mu1, mu2) (its Hessian is PSD), so its maximum over the box is at a
# corner; SymPy evaluates V at the four corners
hess_mu = sp.hessian(V, (mu1, mu2))
record("bounded box: means at opposite ends", "step",
       "Hessian in the means: det 0, trace 4 w w2 (eigenvalues 0 and 4 w w2 >= 0)",
       sp.simplify(hess_mu.det()) == 0
       and sp.simplify(hess_mu.trace() - 4 * w * (1 - w)) == 0)
corners = {(a_, b_): V.subs({mu1: a_, mu2: b_}) for a_ in (-1, 1) for b_ in (-1, 1)}
top = max(corners.values(), key=lambda v_: v_.subs({w: R(1, 3), s1: 1, s2: 1}))
record("bounded box: means at opposite ends", "step",
       "the largest corner values are at (1, -1) and (-1, 1): V + 4 w w2 there",
       sp.simplify(corners[(1, -1)] - corners[(-1, 1)]) == 0
       and sp.simplify(corners[(1, -1)] - corners[(1, 1)] - 4 * w * (1 - w)) == 0
       and sp.simplify(top - corners[(1, -1)]) == 0)

# %% [markdown]
# ## 4. The entropy instead of the variance
#
# **Equal variances: $H$ is non-decreasing in $\lvert\Delta\rvert$.** Write the mixture
# as $X = \Delta B + \sigma Z$, $B\sim\mathrm{Bernoulli}(\hat w_1)$,
# $Z\sim\mathcal N(0,1)$. *Proof.* (1) Scaling: $X = \Delta(B + \sqrt s\,Z)$ with
# $s = \sigma^2/\Delta^2$, so $H(X) = \ln\Delta + h(s)$, $h(s) = H(B + \sqrt s Z)$ (the
# density identity is asserted). (2) Chain rule:
# $\tfrac{dH}{d\Delta} = \tfrac1\Delta - \tfrac{2s}{\Delta}h'(s)$. (3) de Bruijn's
# identity $h'(s) = \tfrac12 J(B + \sqrt sZ)$ ($J$: Fisher information). (4) Fisher
# information does not increase under adding an independent variable:
# $J(B + \sqrt sZ) \le J(\sqrt sZ) = 1/s$ (the last equality is asserted). Hence
# $\tfrac{dH}{d\Delta} = \tfrac1\Delta(1 - sJ) \ge 0$. $\square$ Steps (3) and (4) are
# classical theorems (de Bruijn; the convolution inequality for Fisher information, Stam
# 1959), cited, not re-derived, so the verdict says "proved from cited theorems"; both
# are also checked by quadrature (de Bruijn's identity by a difference quotient of $h$).
# **Unequal variances** are not covered by this argument: there we only check
# numerically (grids of $\Delta$ for random weights and variances).

# %%
xq, Dp, sg, wq, sq = sp.symbols("x Delta sigma w s", positive=True)
mix_X = (wq * sp.exp(-(xq - Dp) ** 2 / (2 * sg ** 2))
         + (1 - wq) * sp.exp(-xq ** 2 / (2 * sg ** 2))) / sp.sqrt(2 * sp.pi * sg ** 2)
sq_val = sg ** 2 / Dp ** 2
mix_Y = (wq * sp.exp(-(xq - 1) ** 2 / (2 * sq))
         + (1 - wq) * sp.exp(-xq ** 2 / (2 * sq))) / sp.sqrt(2 * sp.pi * sq)
claim_H = "entropy non-decreasing in the distance (equal variances)"
record(claim_H, "step", "(1) p_X(x) = p_Y(x / Delta) / Delta",
       sp.simplify(mix_X - mix_Y.subs(sq, sq_val).subs(xq, xq / Dp) / Dp) == 0)
hp = sp.Function("h")
H_of_D = sp.log(Dp) + hp(sg ** 2 / Dp ** 2)
dH = sp.diff(H_of_D, Dp)
s_at = sg ** 2 / Dp ** 2
record(claim_H, "step", "(2) dH/dDelta = 1/Delta - (2 s / Delta) h'(s)",
       sp.simplify(dH - (1 / Dp - 2 * s_at / Dp * sp.Subs(sp.diff(hp(sq), sq), sq, s_at)
                         .doit())) == 0)
zq = sp.symbols("z", real=True)
gauss_s = sp.exp(-zq ** 2 / (2 * sq)) / sp.sqrt(2 * sp.pi * sq)
J_gauss = sp.integrate(sp.diff(gauss_s, zq) ** 2 / gauss_s, (zq, -sp.oo, sp.oo))
record(claim_H, "step", "(4) J(sqrt(s) Z) = 1/s", sp.simplify(J_gauss - 1 / sq) == 0)
XQ, WQ = np.polynomial.legendre.leggauss(200)


def entropy_and_fisher(wv, sv):
    """H and J of B + sqrt(s) Z, B ~ Bernoulli(w), by Gauss-Legendre quadrature."""
    lo, hi = -12 * np.sqrt(sv), 1 + 12 * np.sqrt(sv)
    xs, qw = (hi - lo) / 2 * XQ + (hi + lo) / 2, (hi - lo) / 2 * WQ
    p = wv * npdf(xs, 1, np.sqrt(sv)) + (1 - wv) * npdf(xs, 0, np.sqrt(sv))
    dp = (-wv * (xs - 1) * npdf(xs, 1, np.sqrt(sv))
          - (1 - wv) * xs * npdf(xs, 0, np.sqrt(sv))) / sv
    return -(qw * p * np.log(p)).sum(), (qw * dp ** 2 / p).sum()


de_bruijn, stam = [], []
for wv in (0.1, 0.5, 0.9):
    for sv in (0.01, 0.1, 1.0, 10.0):
        _, J = entropy_and_fisher(wv, sv)
        dh = (entropy_and_fisher(wv, sv * (1 + 1e-4))[0]
              - entropy_and_fisher(wv, sv * (1 - 1e-4))[0]) / (2e-4 * sv)
        de_bruijn.append(abs(dh - J / 2) < 1e-5 * max(1.0, J))
        stam.append(sv * J <= 1 + 1e-9)
record(claim_H, "cited", "(3) de Bruijn: h'(s) = J / 2 (cited; checked at 12 points)",
       all(de_bruijn))
record(claim_H, "cited",
       "(4) Stam: J(B + sqrt(s) Z) <= 1/s (cited; checked at 12 points)",
       all(stam))


def mixture_entropy_vs_delta(wv, sd1, sd2, deltas):
    out = []
    for dl in deltas:
        xs, qw = quad_nodes([dl, 0.0], [sd1, sd2])
        p = wv * npdf(xs, dl, sd1) + (1 - wv) * npdf(xs, 0.0, sd2)
        out.append(-(qw * np.where(p > 0, p * np.log(np.where(p > 0, p, 1)), 0)).sum())
    return np.array(out)


def h_gauss(sd):
    return 0.5 * np.log(2 * np.pi * np.e * sd ** 2)


for trial in range(40):
    wv = rng.uniform(0.02, 0.98)
    sd1, sd2 = np.exp(rng.uniform(-1.5, 1.5, 2))
    if trial % 4 == 0:
        sd2 = sd1
    deltas = np.linspace(0, 12 * max(sd1, sd2), 40)
    Hs = mixture_entropy_vs_delta(wv, sd1, sd2, deltas)
    upper = (-wv * np.log(wv) - (1 - wv) * np.log(1 - wv) + wv * h_gauss(sd1)
             + (1 - wv) * h_gauss(sd2))
    record("entropy non-decreasing in the distance (unequal variances)", "numeric",
           "quadrature on a grid of Delta",
           np.all(np.diff(Hs) >= -1e-10) and np.all(Hs <= upper + 1e-9)
           and upper - Hs[-1] < 1e-6)
print("entropy non-decreasing in |Delta|, tends to h(w) + sum_j w_j H_j (40 problems)")

# %% [markdown]
# ## 5. Three or more policies
#
# For $m$ components $\partial_{\mu_j}\mathbb V = 2\hat w_j(\mu_j-\bar\mu)$, with
# $\bar\mu = \sum_k\hat w_k\mu_k$: each mean runs away from the weighted centre and the
# total spread grows, but a *given* pair can move closer. **Exact counterexample** to
# "every pair separates": $\mu = (0, 1, 10)$,
# $\hat w = (\tfrac1{10}, \tfrac8{10}, \tfrac1{10})$. The flow is linear,
# $\dot\mu = A\mu$ with $A = 2\,\mathrm{diag}(\hat w)(I - \mathbf 1\hat w^\top)$, a
# rational matrix with eigenvalues $0, \tfrac15, \tfrac{12}{25}$, and SymPy solves it
# exactly:
# $$\mu_2(t) - \mu_1(t) = 5e^{t/5} - 4e^{12t/25} .$$
# Its slope at $t=0$ is $-\tfrac{23}{25}$, it vanishes at
# $t^\star = \tfrac{25}{7}\ln\tfrac54 \approx 0.80$ (the means pass through each other),
# and the pair then separates for good.

# %%
v = sp.symbols("v1:4", positive=True)
mm = sp.symbols("m1:4", real=True)
ss = sp.symbols("t1:4", positive=True)
V3 = sum(v[j] * ss[j] ** 2 for j in range(3)) + sum(
    v[j] * v[k] * (mm[j] - mm[k]) ** 2 for j in range(3) for k in range(j + 1, 3))
mbar = sum(v[j] * mm[j] for j in range(3))
claim3 = "m >= 3: every pair separates"
record("m >= 3: gradient 2 w_j (mu_j - mean)", "step", "for j = 1, 2, 3",
       all(sp.simplify((sp.diff(V3, mm[j]) - 2 * v[j] * (mm[j] - mbar))
                       .subs(v[2], 1 - v[0] - v[1])) == 0 for j in range(3)))
w3 = [R(1, 10), R(8, 10), R(1, 10)]
A_sym = 2 * sp.diag(*w3) * (sp.eye(3) - sp.ones(3, 1) * sp.Matrix([w3]))
mu0_sym = sp.Matrix([0, 1, 10])
gap_t = sp.simplify(((A_sym * t).exp() * mu0_sym)[1] - ((A_sym * t).exp() * mu0_sym)[0])
t_star = R(25, 7) * sp.log(R(5, 4))
record(claim3, "exact", "mu2 - mu1 = 5 e^(t/5) - 4 e^(12 t/25)",
       sp.simplify(gap_t - (5 * sp.exp(t / 5) - 4 * sp.exp(12 * t / 25))) == 0)
record(claim3, "exact", "slope -23/25 at t = 0; zero at t* = (25/7) ln(5/4)",
       sp.diff(gap_t, t).subs(t, 0) == R(-23, 25)
       and sp.simplify(gap_t.subs(t, t_star)) == 0)
spread = sum(w3[j] * w3[k] * (((A_sym * t).exp() * mu0_sym)[j]
                              - ((A_sym * t).exp() * mu0_sym)[k]) ** 2
             for j in range(3) for k in range(j + 1, 3))
ts = np.linspace(0, 3, 301)
spread_num = sp.lambdify(t, spread, "numpy")(ts)
gap_num = sp.lambdify(t, gap_t, "numpy")(ts)
print(f"|mu2 - mu1|: 1 at t = 0, 0 at t* = {float(t_star):.3f}, "
      f"{abs(gap_num[-1]):.2f} at t = 3")
record("m >= 3: total spread grows", "numeric", "along the exact trajectory",
       np.all(np.diff(spread_num) > 0))

# %% [markdown]
# Random 3- to 5-component problems show how common this is (more than half of them):
# on each we look for a pair whose distance shrinks at $t=0$, and check that the total
# spread always grows.

# %%
shrinking = 0
for trial in range(500):
    m = int(rng.integers(3, 6))
    wv, mus = rng.dirichlet(np.ones(m)), rng.normal(0, 1, m)
    Am = 2 * np.diag(wv) @ (np.eye(m) - np.outer(np.ones(m), wv))
    vel = Am @ mus
    pairs = [(j, k) for j in range(m) for k in range(j + 1, m)]
    rates = [np.sign(mus[j] - mus[k]) * (vel[j] - vel[k]) for j, k in pairs]
    shrinking += min(rates) < 0
    spread_rate = sum(wv[j] * wv[k] * 2 * (mus[j] - mus[k]) * (vel[j] - vel[k])
                      for j, k in pairs)
    record("m >= 3: total spread grows", "numeric", "random problems", spread_rate > 0)
print(f"some pair moves closer at t = 0 in {shrinking}/500 random problems, m = 3..5")
record(claim3, "numeric", "common: in more than half of the problems", shrinking > 250)

# %% [markdown]
# ## 6. Picture

# %%
traj = np.array([sla.expm(np.array(A_sym, dtype=float) * tt)
                 @ np.array([0.0, 1.0, 10.0]) for tt in ts])
fig, axes = plt.subplots(1, 3, figsize=(7.2, 2.8))
deltas = np.linspace(-6, 6, 121)
for wv, col in [(0.5, "C0"), (0.8, "C1"), (0.95, "C2")]:
    axes[0].plot(deltas, wv * 1.0 + (1 - wv) * 0.25 + wv * (1 - wv) * deltas ** 2,
                 color=col, label=f"w_1 = {wv}")
    axes[1].plot(deltas, mixture_entropy_vs_delta(wv, 1.0, 0.5, deltas), color=col)
axes[0].set(xlabel="Delta", ylabel="Var[pi]", title="variance")
axes[1].set(xlabel="Delta", ylabel="H[pi]", title="entropy")
axes[0].legend()
for j, k in [(0, 1), (0, 2), (1, 2)]:
    axes[2].plot(ts, np.abs(traj[:, j] - traj[:, k]) + 1e-3,
                 label=f"|mu_{j + 1} - mu_{k + 1}|")
axes[2].set(xlabel="t", yscale="log", ylim=(1e-2, 30), title="m = 3 flow")
axes[2].legend()
show(fig, "Variance and entropy against Delta (sigma = 1, 0.5); the m = 3 flow.\n"
          "Closed forms, quadrature and the exact linear flow; no training run.")

# %% [markdown]
# ## Verdict
#
# Computed from the checks above, word for word (`proofs/_evidence.py`); the cell
# below prints every verdict and checks it against `proofs/README.md`.
#
# * **Proposition 4.3 holds under its conditions** $\hat w_1\hat w_2>0$, $\Delta_0\ne0$
#   (proved: $\Delta(t)=\Delta_0e^{4\hat w_1\hat w_2t}$, checked up to the boundary);
#   without either it fails (exact). The variance has no maximum over unbounded means;
#   on a box the means end at opposite ends (proved).
# * **The entropy** is non-decreasing in $\lvert\Delta\rvert$: proved for equal
#   variances (from two cited theorems), checked numerically for unequal ones.
# * **For $m\ge3$** the total spread grows but a given pair can move closer, even
#   through each other (exact: $5e^{t/5} - 4e^{12t/25}$).

# %%
verdicts = EVIDENCE.report("prop_4_3_distribution_separation.py")
