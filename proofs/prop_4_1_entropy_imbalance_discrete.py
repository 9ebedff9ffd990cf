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
# # Proposition 4.1: entropy imbalance with discrete actions
#
# **The idea.** KIAN mixes an inner policy $\pi_{in}$ and knowledge policies $\pi_{g_j}$
# with attention weights (eq. 3 of the paper). With an entropy bonus the agent is pushed
# toward a fused policy of maximal entropy. The paper argues that this drags *all* the
# attention onto whichever policy looks most uniform, which it calls *entropy
# imbalance*, and it measures "looks most uniform" by the infinity norm
# $\lVert\pi\rVert_\infty = \max_i \pi_i$.
#
# In short: the infinity-norm version is **false as stated**. A correct version exists,
# but it has to measure how close $\pi_1$ is to uniform in absolute terms, and it needs
# the other policies to stay away from uniform *as a group*.
#
# **Proposition 4.1 (as written).** Let $\pi = \sum_{j=1}^m \hat w_j \pi_j$ with
# $\pi_j \in \Delta^{d}$, $\hat w \in \Delta^m$. *If the entropy of $\pi$ is maximised
# and $\lVert\pi_1\rVert_\infty \ll \lVert\pi_j\rVert_\infty$ for all $j \ge 2$, then
# $\hat w_1 \to 1$.* The policies are fixed and only the weights move, so the statement
# is about the maximisers of $H(\sum_j \hat w_j \pi_j)$, $H(p) = -\sum_i p_i \ln p_i$.
#
# **Proposition A.1 (appendix).** If $\pi_1$ is uniform and $\pi_2$ is not, then
# $\lVert\pi_1\rVert_\infty = 1/d < \lVert\pi_2\rVert_\infty$. The main text paraphrases
# it as "more uniform means a smaller infinity norm"; we check the paraphrase too.
#
# **How to read this notebook.** Every claim's verdict is computed, to the last word,
# from the checks made on it (the `record` calls, `proofs/_evidence.py`): *proved* when
# each step of a derivation is an asserted SymPy identity or inequality, *counterexample
# exact* when a counterexample is certified in exact (rational, or rigorous interval)
# arithmetic, *checked numerically* otherwise; "sharp" when an admissible instance
# attains the constant, "within a factor" from a certified lower bound on the best
# constant, "as stated" for the paper's own statements. Floating point is used for the
# searches and the pictures only. The last cell checks every verdict against the table
# of `proofs/README.md`.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # noqa: F401

from fractions import Fraction as Q

import matplotlib.pyplot as plt
import mpmath
import numpy as np
import scipy.optimize as so
from scipy.special import kl_div
import sympy as sp
from sympy.polys.matrices import DomainMatrix

from kgrl_min import budget
from kgrl_min.plotting import book_style, show
from proofs._evidence import Claims, say

book_style()
# seeded: every run is the same (KGRL_SEED_OFFSET shifts every seed: other draws)
rng = np.random.default_rng(budget.seed(20230401))
iv = mpmath.iv
iv.prec = 120                          # interval arithmetic: rigorous enclosures
EVIDENCE = Claims()  # every check, by claim (proofs/_evidence.py)
record, verdict, claim = EVIDENCE.record, EVIDENCE.verdict, EVIDENCE.claim
for paper_claim in ("Prop. A.1", "paraphrase of A.1", "Prop. 4.1", "proof step (i)",
                    "proof step (iii)", "proof step (iv)", "proof step (v)"):
    claim(paper_claim, paper=True)       # the paper's own statements and proof steps


def entropy(p):
    """Shannon entropy in nats, with 0 ln 0 = 0."""
    p = np.asarray(p, dtype=float)
    nz = p > 0
    return float(-(p[nz] * np.log(p[nz])).sum())


def cross_entropies(P, p):
    """CE(pi_j || p) = -sum_i pi_j[i] ln p[i] for each row pi_j of P."""
    P = np.atleast_2d(np.asarray(P, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        logp = np.log(np.asarray(p, dtype=float))
        return -np.where(P > 0, P * logp, 0.0).sum(axis=1)


# %% [markdown]
# **Exact arithmetic.** Policies and weights below are rationals (`Fraction`). Two
# tools:
#
# * `exp_ce(row, p, L)`
#   $= e^{L\cdot \mathrm{CE}(\text{row}\Vert p)} = \prod_i p_i^{-L\,\text{row}_i}$, a
#   rational number when $L\cdot\text{row}$ is integral. Two cross-entropies are *equal*
#   iff these rationals are equal: an exact test.
# * `ce_iv`, `h_iv`: cross-entropy and entropy as `mpmath.iv` intervals, which contain
#   the true value with certainty. A strict inequality is proved when the intervals
#   separate.

# %%
def exp_ce(row, p, L):
    out = Q(1)
    for r, pi in zip(row, p):
        if r:
            e = L * r
            assert e.denominator == 1, "L * row must be integral"
            out *= pi ** (-int(e))
    return out


def to_iv(q):
    q = Q(q)
    return iv.mpf(q.numerator) / iv.mpf(q.denominator)


def ce_iv(row, p):
    return -sum(to_iv(r) * iv.log(to_iv(pi)) for r, pi in zip(row, p) if r)


def h_iv(p):
    return ce_iv(p, p)


def mix(P, w):
    return [sum(wj * row[i] for wj, row in zip(w, P)) for i in range(len(P[0]))]


def rational_simplex(v):
    """A float vector as an exact point of the simplex (the floats are rationals)."""
    q = [Q(float(x)) for x in np.clip(v, 0, None)]
    s = sum(q)
    return [x / s for x in q]


# %% [markdown]
# ## 1. Proposition A.1: the infinity norm of a simplex
#
# *Proof.* With $M = \max_i \pi_i$ and $\sum_i \pi_i = 1$,
# $dM - 1 = \sum_i (M - \pi_i)$ (SymPy asserts the identity). Each term is
# $\ge 0$ by the definition of $M$ as the largest entry, so the sum is zero iff every
# $\pi_i = M = 1/d$. So $\lVert\pi\rVert_\infty \ge 1/d$, with equality iff $\pi = u$;
# for a non-uniform $\pi_2$ some term is positive and the inequality is strict.

# %%
d_sym = 5
pis = sp.symbols(f"pi1:{d_sym + 1}", nonnegative=True)
M = sp.symbols("M", nonnegative=True)
lhs = d_sym * M - 1
terms = [M - pi_i for pi_i in pis]
record("Prop. A.1", "step", "dM - 1 = sum_i (M - pi_i) when sum pi = 1",
       sp.expand((lhs - sum(terms)).subs(pis[-1], 1 - sum(pis[:-1]))) == 0)
# numerically, near-uniform simplices are the hardest case: the norm is still > 1/d
for d in [2, 7, 200]:
    for scale in [1e-3, 1e-9]:
        delta = rng.normal(size=(100, d)) * scale / d
        near = 1.0 / d + delta - delta.mean(axis=1, keepdims=True)
        record("Prop. A.1", "numeric", "near-uniform draws",
               np.all(near.max(axis=1) > 1.0 / d))

# %% [markdown]
# **The paraphrase "more uniform means smaller infinity norm" is false** when "more
# uniform" means higher entropy. Exact counterexample, $d = 4$:
# $p_a = (\tfrac12,\tfrac12,0,0)$,
# $p_b = (\tfrac35,\tfrac2{15},\tfrac2{15},\tfrac2{15})$. Then $H(p_b) > H(p_a)$ and
# $\lVert p_b\rVert_\infty > \lVert p_a\rVert_\infty$. The entropy comparison is exact:
# $e^{15H(p_b)} = (5/3)^9(15/2)^6 > 2^{15} = e^{15H(p_a)}$.

# %%
pa = [Q(1, 2), Q(1, 2), Q(0), Q(0)]
pb = [Q(3, 5)] + [Q(2, 15)] * 3
e15_a, e15_b = exp_ce(pa, pa, 15 * 2), exp_ce(pb, pb, 15)
record("paraphrase of A.1", "exact", "e^(30 H(pb)) > e^(30 H(pa))",
       e15_b ** 2 > e15_a and max(pb) > max(pa))
print(f"H(pa) = {entropy(pa):.4f}, H(pb) = {entropy(pb):.4f}; "
      f"norms {float(max(pa))} < {float(max(pb))}")

# %% [markdown]
# What *is* true is a one-way link $(\ast)$:
# $-\ln \lVert\pi\rVert_\infty \le H(\pi) \le \ln d$. *Proof.*
# $H(\pi) + \ln M = \sum_i \pi_i \ln(M/\pi_i)$ and every term is $\ge 0$; and
# $\ln d - H(\pi) = \mathrm{KL}(\pi\Vert u) \ge 0$. SymPy asserts both identities.

# %%
d3 = 3
p3 = sp.symbols("p1:4", positive=True)
M3 = sp.symbols("M3", positive=True)
sub3 = {p3[-1]: 1 - p3[0] - p3[1]}
H3 = -sum(q * sp.log(q) for q in p3)
star_lower = sum(q * sp.log(M3 / q) for q in p3) - (H3 + sp.log(M3))
record("(*)", "step", "H + ln M = sum_i pi_i ln(M / pi_i)",
       sp.simplify(sp.expand_log(star_lower.subs(sub3), force=True)) == 0)
kl_u = sum(q * sp.log(q * d3) for q in p3)
record("(*)", "step", "ln d - H = KL(pi || u)",
       sp.simplify(sp.expand_log((sp.log(d3) - H3 - kl_u).subs(sub3), force=True)) == 0)
t_ = sp.symbols("t", positive=True)
# Gibbs: KL >= 0 because ln t <= t - 1: the gap t - 1 - ln t is convex, 0 at t = 1
gibbs = t_ - 1 - sp.log(t_)
record("(*)", "step", "t - 1 - ln t: zero slope and value at t = 1, convex",
       sp.diff(gibbs, t_).subs(t_, 1) == 0 and gibbs.subs(t_, 1) == 0
       and sp.diff(gibbs, t_, 2).is_positive)

# %% [markdown]
# ## 2. The optimisation problem, derived with SymPy
#
# Let $p(\hat w) = \sum_j \hat w_j \pi_j$. Then
# $\partial H/\partial \hat w_j = \mathrm{CE}(\pi_j\Vert p) - 1$ (using
# $\sum_i\pi_{j,i}=1$), $\sum_j \hat w_j\, \mathrm{CE}(\pi_j \Vert p) = H(p)$, and along
# a segment $d^2 H/dw^2 = -\sum_i (\pi_{1,i}-\pi_{2,i})^2/p_i \le 0$: $H$ is concave in
# the weights.
#
# **Certificate (lemma L).** By concavity, for any feasible $\hat w'$,
# $$H(p(\hat w')) \le H(p) + \sum_j (\hat w'_j - \hat w_j)(\mathrm{CE}_j - 1)
# = \sum_j \hat w'_j \mathrm{CE}_j .$$
# Hence $\mathrm{gap}(\hat w) = \max_j \mathrm{CE}(\pi_j\Vert p) - H(p)$ bounds
# $H^\star - H(p)$: a point with gap exactly 0 is a maximiser. More generally, over any
# polytope $F$ of weights,
# $\max_F H \le \max_{\hat w'\in F}\sum_j \hat w'_j \mathrm{CE}_j(p)$, a linear program.
# SymPy asserts each identity for $m = 2$, $d = 3$.

# %%
w1, w2, w = sp.symbols("w1 w2 w", positive=True)
a = sp.symbols("a1:4", positive=True)   # pi_1
b = sp.symbols("b1:4", positive=True)   # pi_2
sum_one = {a[2]: 1 - a[0] - a[1], b[2]: 1 - b[0] - b[1]}
p_free = [w1 * a[i] + w2 * b[i] for i in range(3)]
H_free = -sum(pi * sp.log(pi) for pi in p_free)
CE_a = -sum(a[i] * sp.log(p_free[i]) for i in range(3))
CE_b = -sum(b[i] * sp.log(p_free[i]) for i in range(3))
record("lemma L", "step", "dH/dw_1 = CE(pi_1 || p) - 1",
       sp.simplify((sp.diff(H_free, w1) - (CE_a - 1)).subs(sum_one)) == 0)
record("lemma L", "step", "sum_j w_j CE_j = H",
       sp.simplify(sp.expand_log(w1 * CE_a + w2 * CE_b - H_free, force=True)) == 0)
p_line = [w * a[i] + (1 - w) * b[i] for i in range(3)]
H_line = -sum(pi * sp.log(pi) for pi in p_line)
second = sp.diff(H_line, w, 2) + sum((a[i] - b[i]) ** 2 / p_line[i] for i in range(3))
record("lemma L", "step", "d2H/dw2 = -sum (a - b)^2 / p", sp.simplify(second) == 0)
# the linearisation: H + sum_j (w'_j - w_j)(CE_j - 1) = sum_j w'_j CE_j on the simplex
v1, v2 = sp.symbols("v1 v2", nonnegative=True)           # w'
lin = H_free + (v1 - w1) * (CE_a - 1) + (v2 - w2) * (CE_b - 1) - (v1 * CE_a + v2 * CE_b)
lin = sp.expand_log(lin.subs({w2: 1 - w1, v2: 1 - v1}), force=True)
record("lemma L", "step", "linearisation = sum_j w'_j CE_j",
       sp.simplify(lin.subs(w2, 1 - w1)) == 0)
# the directional derivative from e_1 toward e_2: CE(pi_2 || pi_1) - H(pi_1)
slope_toward_2 = -sp.diff(H_line, w).subs(w, 1)
claimed = -sum(b[i] * sp.log(a[i]) for i in range(3)) + sum(
    a[i] * sp.log(a[i]) for i in range(3))
record("(T1)", "step", "slope from e_1 toward e_2 = CE(pi_2||pi_1) - H(pi_1)",
       sp.simplify((slope_toward_2 - claimed).subs(sum_one)) == 0)

# %% [markdown]
# ## 3. A numerical solver, checked against the certificate
#
# SLSQP from a few starts plus every vertex, then Newton polishing on the active face.
# The floating-point gap of lemma L is used to steer the search only; every
# counterexample below is then certified in exact or interval arithmetic.

# %%
def certificate_gap(P, wv):
    p = wv @ P
    return float(cross_entropies(P, p).max() - entropy(p))


def polish(P, wv, iters=30):
    """Newton steps on the face where wv > 0, kept while they shrink the gap."""
    for _ in range(iters):
        S = np.flatnonzero(wv > 1e-12)
        p = wv @ P
        if len(S) < 2 or p.min() <= 0:
            break
        g = P[S] @ (-np.log(p)) - 1.0
        Hs = -(P[S] / p) @ P[S].T
        kkt = np.block([[Hs, -np.ones((len(S), 1))],
                        [np.ones((1, len(S))), np.zeros((1, 1))]])
        step = np.linalg.lstsq(kkt, np.concatenate([-g, [0.0]]), rcond=None)[0][:-1]
        gap0, t = certificate_gap(P, wv), 1.0
        while t > 1e-6:
            trial_w = wv.copy()
            trial_w[S] += t * step
            if trial_w.min() >= 0 and certificate_gap(P, trial_w) < gap0:
                break
            t /= 2
        else:
            break
        if np.abs(trial_w - wv).max() < 1e-15:
            break
        wv = trial_w / trial_w.sum()
    return wv


def max_entropy_weights(P, starts=3, seed=0, lower=None):
    """argmax_w H(w @ P) over the simplex (optionally with w_1 >= lower).

    Returns (w, H, gap); gap is lemma L's bound (floating point)."""
    P = np.asarray(P, dtype=float)
    m = len(P)
    local = np.random.default_rng(budget.seed(seed))

    def neg_h(wv):
        p = np.clip(wv @ P, 1e-300, None)
        lp = np.log(p)
        return float((p * lp).sum()), P @ (lp + 1.0)

    cons = [{"type": "eq", "fun": lambda wv: wv.sum() - 1.0,
             "jac": lambda wv: np.ones(m)}]
    bounds = [(0.0, 1.0)] * m
    if lower is not None:
        bounds[0] = (lower, 1.0)
    candidates = [] if lower is not None else list(np.eye(m))
    for s in range(starts):
        w0 = np.full(m, 1.0 / m) if s == 0 else local.dirichlet(np.ones(m))
        if lower is not None:
            w0 = np.concatenate([[lower], (1 - lower) * w0[1:] / w0[1:].sum()])
        res = so.minimize(neg_h, w0, jac=True, method="SLSQP", bounds=bounds,
                          constraints=cons, options={"ftol": 1e-15, "maxiter": 2000})
        wv = np.clip(res.x, 0.0, None)
        candidates.append(wv / wv.sum())
    best = max(candidates, key=lambda wv: entropy(wv @ P))
    if lower is None:
        best = polish(P, best)
    h = entropy(best @ P)
    return best, h, float(cross_entropies(P, best @ P).max() - h)


solver_gaps = []
for trial in range(40):
    d, m = rng.integers(3, 40), rng.integers(2, 7)
    P = rng.dirichlet(rng.choice([0.2, 1.0, 5.0]) * np.ones(d), size=m)
    wv, h, gap = max_entropy_weights(P, seed=trial)
    solver_gaps.append(gap)
record("solver", "numeric", "gap < 1e-7 on 40 random problems",
       -1e-12 <= min(solver_gaps) and max(solver_gaps) < 1e-7)

# %% [markdown]
# ## 4. The paper's proof, step by step
#
# The proof goes: (i) at the maximum, $\pi$ is uniform; (ii) write
# $\pi_j = 1/d + \varepsilon_j$ with $\sum_i\varepsilon_{j,i} = 0$; (iii) "without loss
# of generality" index 1 is the argmax of $\varepsilon_1$ and the argmin of every
# $\varepsilon_j$, $j \ge 2$; (iv) the first coordinate gives
# $\hat w_1 \varepsilon_{1,1} = -\sum_{j\ge2}\hat w_j\varepsilon_{j,1}$; (v) the
# infinity-norm assumption gives $\varepsilon_{1,1} \ll -\varepsilon_{j,1}$; hence (vi)
# $\hat w_1 \to 1$.
#
# **Step (i) fails in general.** The fused policy can only reach the convex hull of the
# $\pi_j$; unless that hull contains $u$, the maximum is below $\ln d$. An exact
# instance: $\pi_1 = (\tfrac25,\tfrac7{20},\tfrac14)$,
# $\pi_2 = (\tfrac7{10},\tfrac15,\tfrac1{10})$ have first entries $> \tfrac13$, so every
# mixture does, and no mixture is uniform.

# %%
P_ex = [[Q(2, 5), Q(7, 20), Q(1, 4)], [Q(7, 10), Q(1, 5), Q(1, 10)]]
record("proof step (i)", "exact", "the first entry of every mixture is > 1/3",
       all(row[0] > Q(1, 3) for row in P_ex) and all(sum(r) == 1 for r in P_ex))
n_uniform = 0
for trial in range(100):
    d, m = rng.integers(3, 30), rng.integers(2, 6)
    P = rng.dirichlet(np.ones(d), size=m)
    wv, h, gap = max_entropy_weights(P, starts=1, seed=trial)
    n_uniform += h > np.log(d) - 1e-6
print(f"step (i): the maximiser is uniform in {n_uniform}/100 random problems")
# a count over random draws: 0-6 of 100 at KGRL_SEED_OFFSET = 0..20, so "rarely" is
# checked as at most 15 of 100, a margin no draw of 100 comes near
record("proof step (i)", "numeric", "rarely uniform (at most 15 of 100)",
       n_uniform <= 15)

# %% [markdown]
# **Step (iv) is an identity.** If $\sum_j \hat w_j\pi_j = u$ then, coordinate by
# coordinate, $\sum_j \hat w_j \varepsilon_{j,i} = \sum_j\hat w_j\pi_{j,i} - 1/d = 0$.
# **Step (iii) is not "without loss of generality":** one permutation can put the argmax
# of $\pi_1$ first, but not also make it the argmin of every other $\pi_j$. Exact
# instance: $\pi_1 = (\tfrac12,\tfrac14,\tfrac14)$, $\pi_2 = (\tfrac12,\tfrac12,0)$: the
# argmax of $\pi_1$ (index 1) is not the argmin of $\pi_2$ (index 3).
#
# **Step (v) does not follow.** At $i^\star = \arg\max_i\pi_{1,i}$,
# $-\varepsilon_{j,i^\star} = 1/d - \pi_{j,i^\star} \le 1/d$ involves the entry of
# $\pi_j$ at $i^\star$, not its largest entry. Counterexample B below has
# $\varepsilon_{1,i^\star} = 9/100$ and $-\varepsilon_{j,i^\star} = 1/100$ while every
# $\lVert\pi_j\rVert_\infty = 1$. Step (vi) is fine given its premises.

# %%
ws4 = sp.symbols("w1:4", nonnegative=True)
pi4 = sp.symbols("q1:4", nonnegative=True)       # the i-th entries of pi_1..pi_3
d7 = sp.Rational(1, 7)                            # 1/d, here d = 7
on_simplex = {ws4[2]: 1 - ws4[0] - ws4[1]}
sum_eps = sum(wv_ * (q - d7) for wv_, q in zip(ws4, pi4))
record("proof step (iv)", "step", "sum_j w_j eps_ji = sum_j w_j pi_ji - 1/d",
       sp.expand((sum_eps - (sum(wv_ * q for wv_, q in zip(ws4, pi4)) - d7))
                 .subs(on_simplex)) == 0)
p1_iii, p2_iii = [Q(1, 2), Q(1, 4), Q(1, 4)], [Q(1, 2), Q(1, 2), Q(0)]
record("proof step (iii)", "exact", "argmax pi_1 != argmin pi_2",
       p1_iii.index(max(p1_iii)) != p2_iii.index(min(p2_iii)))

# %% [markdown]
# ## 5. Counterexamples to Proposition 4.1
#
# ### A. Two policies: the more "uniform" policy gets a third of the weight, or less
#
# $\pi_1$ is uniform on $K$ actions. $\pi_2$ puts $1/2$ on one other action and spreads
# $1/2$ over $N$ further actions ($d = K+1+N$, disjoint supports). The ratio of infinity
# norms is $2/K$. With disjoint supports
# $H(w\pi_1 + (1-w)\pi_2) = h(w) + wH(\pi_1) + (1-w)H(\pi_2)$ ($h$: binary entropy), and
# the maximiser is $w^\star = K/(K + 2\sqrt N)$. SymPy derives it; for $K = 20$,
# $N = 400$ the maximiser is $w^\star = 1/3$ while the ratio is $1/10$. Exact
# certificate: at $w = 1/3$,
# $\mathrm{CE}(\pi_1\Vert p) = \mathrm{CE}(\pi_2\Vert p) = \ln 60$ (compared as
# rationals $e^{800\,\mathrm{CE}}$), so the gap of lemma L is exactly 0; and $H$ is
# strictly concave on the segment, so $1/3$ is the only maximiser.

# %%
K, N = sp.symbols("K N", positive=True)
# (count, probability) of the three blocks of actions
p_blocks = [(K, w / K), (1, (1 - w) / 2), (N, (1 - w) / (2 * N))]
H_blocks = -sum(mult * prob * sp.log(prob) for mult, prob in p_blocks)
dH_blocks = sp.simplify(sp.expand_log(sp.diff(H_blocks, w), force=True))
sol = sp.solve(sp.Eq(dH_blocks, 0), w)
w_star_expr = sol[0]
record("Prop. 4.1", "exact", "A: closed form w* = K / (K + 2 sqrt N)",
       len(sol) == 1 and sp.simplify(w_star_expr - K / (K + 2 * sp.sqrt(N))) == 0)
record("Prop. 4.1", "exact", "A: strictly concave, d2H/dw2 = -1/w - 1/(1-w)",
       sp.simplify(sp.diff(H_blocks, w, 2) + 1 / w + 1 / (1 - w)) == 0)


def counterexample_a(Kv, Nv):
    """Counterexample A as exact rationals."""
    d = Kv + 1 + Nv
    p1 = [Q(1, Kv)] * Kv + [Q(0)] * (1 + Nv)
    p2 = [Q(0)] * Kv + [Q(1, 2)] + [Q(1, 2 * Nv)] * Nv
    return [p1, p2], d


P_a, d_a = counterexample_a(20, 400)
w_a = Q(1, 3)
p_a = mix(P_a, [w_a, 1 - w_a])
L_a = 800
ce_a = [exp_ce(row, p_a, L_a) for row in P_a]
ratio_a = max(P_a[0]) / max(P_a[1])
record("Prop. 4.1", "exact", "A: CE_1 = CE_2 at w = 1/3 (gap exactly 0)",
       ce_a[0] == ce_a[1] == Q(60) ** L_a)
record("Prop. 4.1", "exact", "A: ratio of infinity norms = 1/10, w* = 1/3",
       ratio_a == Q(1, 10) and w_star_expr.subs({K: 20, N: 400}) == sp.Rational(1, 3))
record("Prop. 4.1", "exact", "A with N = K^4: w* = 1/(1 + 2K)",
       sp.simplify(w_star_expr.subs(N, K ** 4) - 1 / (1 + 2 * K)) == 0)
wv, h, gap = max_entropy_weights(np.array(P_a, dtype=float))
print(f"A: K = 20, N = 400: ratio {float(ratio_a)}, w1* = 1/3 exactly "
      f"(solver {wv[0]:.6f})")
record("solver", "numeric", "solver finds A's maximiser", abs(wv[0] - 1 / 3) < 1e-6)

# %% [markdown]
# With $N = K^2$ the maximiser stays at $1/3$ however small the ratio $2/K$ gets. With
# $N = K^4$, $w^\star = 1/(1+2K) \to 0$: the policy with the much smaller infinity norm
# gets almost **no** weight. A policy can have a large infinity norm and large entropy.
#
# ### B. Uniform reachable, many policies: $\hat w_1 = 0.1$
#
# $d = 100$. $\pi_1$ is uniform on the first 10 actions, and $\pi_2,\dots,\pi_{91}$ are
# the one-hot policies on the other 90. Every ratio of norms is $1/10$. The weights
# $\hat w_1 = 1/10$, $\hat w_j = 1/100$ give exactly $u$, whose entropy $\ln d$ is the
# maximum over the whole simplex; the $91\times100$ policy matrix has exact rank 91, so
# these weights are the only maximiser.

# %%
d_b, k_b = 100, 10
P_b = [[Q(1, k_b)] * k_b + [Q(0)] * (d_b - k_b)]
for j in range(d_b - k_b):
    P_b.append([Q(int(i == k_b + j)) for i in range(d_b)])
w_b = [Q(1, 10)] + [Q(1, 100)] * (d_b - k_b)
rank_b = DomainMatrix([[sp.QQ(x.numerator, x.denominator) for x in r] for r in P_b],
                      (len(P_b), d_b), sp.QQ).rank()
record("Prop. 4.1", "exact", "B: w @ P = u exactly, rank 91 (unique maximiser)",
       sum(w_b) == 1 and mix(P_b, w_b) == [Q(1, d_b)] * d_b and rank_b == len(P_b))
ratios_b = {max(P_b[0]) / max(row) for row in P_b[1:]}
record("Prop. 4.1", "exact", "B: every ratio of norms is 1/10", ratios_b == {Q(1, 10)})
i_star = 0
eps_1, eps_j = P_b[0][i_star] - Q(1, d_b), Q(1, d_b) - P_b[1][i_star]
print(f"B: m = 91, ratios 1/10, w1* = 1/10; step (v): eps_1,i* = {eps_1}, "
      f"-eps_j,i* = {eps_j}")
record("proof step (v)", "exact", "B: eps_1,i* = 9/100 > -eps_j,i* = 1/100",
       eps_1 == Q(9, 100) and eps_j == Q(1, 100))

# %% [markdown]
# ### C. $\pi_1$ exactly uniform, and still $\hat w_1 = 0$ is a maximiser
#
# $\pi_1 = u$ in $d = 5$ and $\pi_{j+1} = e_j$. Any $\hat w = (t, \tfrac{1-t}5, \dots)$
# gives $p = u$ exactly, so the maximisers form a segment and $t = 0$ ignores $\pi_1$.

# %%
d_c = 5
P_c = [[Q(1, d_c)] * d_c] + [[Q(int(i == j)) for i in range(d_c)] for j in range(d_c)]
seg_ok = all(mix(P_c, [t] + [(1 - t) / d_c] * d_c) == [Q(1, d_c)] * d_c
             for t in (Q(0), Q(1, 2), Q(1)))
record("Prop. 4.1", "exact", "C: w = (t, (1-t)/5, ...) gives u, t = 0, 1/2, 1", seg_ok)

# %% [markdown]
# ### An active random search, certified
#
# Random problems with $\lVert\pi_1\rVert_\infty \le 0.25\,\lVert\pi_j\rVert_\infty$ for
# *every* $j$ ($\pi_1$ near uniform on a random subset, the $\pi_j$ peaked). For each
# problem, taken as exact rationals, we certify with interval arithmetic:
#
# * **$e_1$ is not a maximiser** (criterion (T1) below: some
#   $\mathrm{CE}(\pi_j\Vert\pi_1) > H(\pi_1)$);
# * where the solver's $\hat w_1^\star$ is below $0.9$: **every maximiser has
#   $\hat w_1 < c$** with $c = \hat w_1^\star + 0.01$. Lemma L on the polytope
#   $F_c = \{\hat w_1 \ge c\}$ at the solver's maximiser $y$ over $F_c$ gives
#   $\max_{F_c} H \le \max_{F_c}\sum_j \hat w_j \mathrm{CE}_j(y)$, which is certified to
#   be below $H$ at the (rationalised) unconstrained maximiser.

# %%
def certify_not_vertex(Pq):
    """Some CE(pi_j || pi_1) > H(pi_1), certified (infinite off pi_1's support)."""
    h1 = h_iv(Pq[0])
    for row in Pq[1:]:
        if any(r and not p for r, p in zip(row, Pq[0])):
            return True
        if (ce_iv(row, Pq[0]) - h1).a > 0:
            return True
    return False


def certify_w1_below(P, Pq, c, w_best, seed):
    # lemma L holds at any y of the simplex; y near the maximiser over F_c is tight
    y, _, _ = max_entropy_weights(P, starts=2, seed=seed, lower=float(c))
    yq = rational_simplex(0.999999 * y + 1e-6 / len(y))   # full support: finite CEs
    ce = [ce_iv(row, mix(Pq, yq)) for row in Pq]
    best_other = max(ce[1:], key=lambda x: x.b)
    upper = max((ce[0] * to_iv(c) + best_other * to_iv(1 - c)).b, ce[0].b)
    lower = h_iv(mix(Pq, rational_simplex(w_best))).a
    return upper < lower


found, certified_below = [], 0
while len(found) < 40:
    d, m = int(rng.integers(20, 80)), int(rng.integers(2, 5))
    support = rng.choice(d, size=int(rng.integers(d // 4, d)), replace=False)
    p1 = np.zeros(d)
    p1[support] = rng.dirichlet(100 * np.ones(len(support)))
    P = np.vstack([p1, rng.dirichlet(0.1 * np.ones(d), size=m - 1)])
    Pq = [rational_simplex(row) for row in P]
    if max(max(Pq[0]) / max(row) for row in Pq[1:]) > Q(1, 4):
        continue
    wv, h, gap = max_entropy_weights(P, starts=1, seed=len(found))
    record("Prop. 4.1", "exact", "random search: e_1 is not a maximiser",
           certify_not_vertex(Pq))
    if wv[0] < 0.9:
        c = Q(round(wv[0] + 0.01, 3)).limit_denominator(1000)
        record("Prop. 4.1", "exact", "random search: every maximiser has w1 < c",
               certify_w1_below(P, Pq, c, wv, len(found)))
        certified_below += 1
    found.append(wv[0])
w1_found = np.array(found)
print("random search, 40 problems with every ratio <= 1/4: e_1 is never optimal")
print(f"(certified); w1* < 0.9 in {certified_below} of them (certified); "
      f"smallest w1* = {w1_found.min():.3f}")
# over random draws: 22-31 of the 40 below 0.9, the smallest w1* 0.45-0.65, at
# KGRL_SEED_OFFSET = 0..20; checked with margins that no draw of 40 comes near
record("Prop. 4.1", "numeric",
       "many random problems have w1* < 0.9, some far below (as printed)",
       certified_below >= 15 and w1_found.min() < 0.8)

# %% [markdown]
# ## 6. What is true instead
#
# **(T1) Exact vertex criterion.** All attention on $\pi_1$ maximises the entropy iff
# $\mathrm{CE}(\pi_j\Vert\pi_1) \le H(\pi_1)$ for all $j$. *Proof.* By lemma L with
# $\hat w = e_1$ the gap is $\max_j \mathrm{CE}(\pi_j\Vert\pi_1) - H(\pi_1)$, which is
# $\le 0$ under the criterion; conversely the slope from $e_1$ toward $e_j$ is
# $\mathrm{CE}(\pi_j\Vert\pi_1) - H(\pi_1)$ (both asserted in §2), so a positive one
# means $e_1$ is not optimal. We check the criterion against the solver, skipping
# near-ties.

# %%
agree = 0
for trial in range(100):
    d, m = int(rng.integers(3, 25)), int(rng.integers(2, 6))
    t = rng.uniform(0, 0.6)
    p1 = (1 - t) / d + t * rng.dirichlet(np.ones(d))
    P = np.vstack([p1, rng.dirichlet(rng.choice([0.3, 1.0, 3.0]) * np.ones(d),
                                     size=m - 1)])
    margin = (cross_entropies(P[1:], P[0]) - entropy(P[0])).max()
    if abs(margin) < 1e-3:
        continue
    wv, h, gap = max_entropy_weights(P, starts=2, seed=trial)
    agree += (entropy(P[0]) >= h - 1e-9) == (margin <= 0)
    record("(T1)", "numeric", "criterion agrees with the solver",
           (entropy(P[0]) >= h - 1e-9) == (margin <= 0))
print(f"(T1) vertex criterion agrees with the solver on {agree} problems")

# %% [markdown]
# **(T2) If the uniform distribution is reachable**, then
# $$\hat w_1 \ge 1 - \sum_{j\ge2} \frac{1}{d\,\lVert\pi_j\rVert_\infty} \ge
# 1 - \sum_{j\ge2}\frac{\lVert\pi_1\rVert_\infty}{\lVert\pi_j\rVert_\infty}.$$
# *Proof.* (1) $\ln d - H(p) = \mathrm{KL}(p\Vert u) \ge 0$ with equality iff $p = u$
# (asserted in §1): every maximiser has $p = u$. (2) Entrywise
# $\hat w_j\pi_{j,i} \le \sum_k\hat w_k\pi_{k,i} = u_i = 1/d$, one non-negative term of
# a sum being at most the sum (this holds by construction); at the argmax of $\pi_j$,
# $\hat w_j M_j \le 1/d$, i.e. $\hat w_j \le 1/(dM_j)$ with
# $M_j = \lVert\pi_j\rVert_\infty$ (asserted). (3)
# $\hat w_1 = 1 - \sum_{j\ge2}\hat w_j$. (4) $dM_1 = 1 + \eta$ with $\eta \ge 0$
# (A.1), so $M_1/M_j - 1/(dM_j) = \eta/(dM_j) \ge 0$ (asserted). **Sharpness:** the
# constant 1 in front of the sum cannot be lowered: B attains the first bound exactly
# ($1 - 90/100 = 1/10 = \hat w_1^\star$), and C attains both ($\pi_1 = u$: bound $0$,
# maximiser $t = 0$). **The hypothesis is needed:** counterexample A has no mixture
# equal to $u$ (its coordinates $1$ and $K+1$ ask for two different weights), and its
# maximiser $\hat w_1^\star = 1/3$ is below the bound.

# %%
T2_CONST = 1


def t2_bound(Pq):
    d = len(Pq[0])
    return 1 - T2_CONST * sum(1 / (d * max(row)) for row in Pq[1:])


wj_, Mj, dd = sp.symbols("w_j M_j d", positive=True)
record("(T2)", "step", "(2) (1/d - w_j M_j) / M_j = 1/(d M_j) - w_j: same sign",
       sp.simplify((1 / dd - wj_ * Mj) / Mj - (1 / (dd * Mj) - wj_)) == 0)
eta2 = sp.symbols("eta", nonnegative=True)
gap_t2 = (((1 + eta2) / dd) / Mj - 1 / (dd * Mj))          # M_1 = (1 + eta) / d
record("(T2)", "step", "(4) M_1/M_j - 1/(d M_j) = eta / (d M_j) >= 0",
       sp.simplify(gap_t2 - eta2 / (dd * Mj)) == 0
       and sp.simplify(gap_t2).is_nonnegative is True)
record("(T2)", "numeric", "B: w_j = 1/(d M_j) for every j >= 2 (step (2), equality)",
       all(wj * d_b * max(row) == 1 for wj, row in zip(w_b[1:], P_b[1:])))
# without the hypothesis: counterexample A (u is not a mixture of its two policies)
claim_t2_free = "(T2) without u reachable"
peak = P_a[1].index(max(P_a[1]))                # action K + 1, pi_2's largest entry
w_for_first = Q(1, d_a) / P_a[0][0]               # from coordinate 1: w pi_1,1 = 1/d
w_for_peak = 1 - Q(1, d_a) / P_a[1][peak]         # from (1 - w) pi_2,peak = 1/d
record(claim_t2_free, "exact", "A: coordinates 1 and K + 1 ask for different w_1",
       P_a[1][0] == 0 and P_a[0][peak] == 0 and w_for_first != w_for_peak)
record(claim_t2_free, "exact", "A: w1* = 1/3 is below the (T2) bound",
       w_a < t2_bound(P_a))
EVIDENCE.needs("(T2)", "u reachable", claim_t2_free)
record("(T2)", "sharp", "B attains the bound: w1* = 1/10",
       t2_bound(P_b) == w_b[0] == Q(1, 10))
record("(T2)", "sharp", "C attains both forms: bound 0 at t = 0",
       t2_bound(P_c) == 0 and 1 - sum(max(P_c[0]) / max(r) for r in P_c[1:]) == 0)


def reachable_problem(d, m, gen):
    """Random pi_2..pi_m and weights, pi_1 chosen so that the mixture is uniform."""
    while True:
        others = gen.dirichlet(0.5 * np.ones(d), size=m - 1)
        w_rest = gen.dirichlet(np.ones(m - 1)) * gen.uniform(0.05, 0.9)
        w_rest *= min(1.0, 0.999 / (d * (w_rest @ others).max()))
        w_first = 1.0 - w_rest.sum()
        first = (1.0 / d - w_rest @ others) / w_first
        if first.min() >= 0:
            return np.vstack([first, others])


for trial in range(100):
    d, m = int(rng.integers(3, 30)), int(rng.integers(2, 7))
    P = reachable_problem(d, m, rng)
    wv, h, gap = max_entropy_weights(P, starts=1, seed=trial)
    norms = P.max(axis=1)
    record("(T2)", "numeric", "bound holds at the solver's maximiser",
           h > np.log(d) - 1e-7 and
           wv[0] >= 1 - T2_CONST * (1.0 / (d * norms[1:])).sum() - 1e-6)

# %% [markdown]
# **(T3) The general, quantitative version.** Let
# $\eta = d\lVert\pi_1\rVert_\infty - 1 \ge 0$ and
# $\rho = \min_{q\in\mathrm{conv}\{\pi_2,\dots,\pi_m\}}\lVert q - u\rVert_1$. Every
# maximiser satisfies
# $$ (1-\hat w_1)\,\rho \;\le\; \sqrt{2\ln(1+\eta)} + 2\eta .$$
# *Proof, step by step.* Each step is asserted below, symbolically, and then checked
# link by link at the solver's maximiser of random problems.
#
# 1. $H(p) \ge H(\pi_1)$, because $p$ maximises $H$ and $\pi_1 = p(e_1)$ is feasible
#    (this holds by the definition of a maximiser), and
#    $H(\pi_1) \ge -\ln\lVert\pi_1\rVert_\infty = \ln d - \ln(1+\eta)$ by $(\ast)$.
# 2. $\mathrm{KL}(p\Vert u) = \ln d - H(p) \le \ln(1+\eta)$.
# 3. Pinsker, $\lVert p - u\rVert_1 \le \sqrt{2\,\mathrm{KL}(p\Vert u)}$. With
#    $A = \{p > u\}$, $\lVert p-u\rVert_1 = 2(p(A)-u(A))$; the log-sum inequality
#    (convexity of $t\ln t$) gives
#    $\mathrm{KL}(p\Vert u) \ge \mathrm{kl}(p(A)\Vert u(A))$;
#    and the two-point Pinsker $\mathrm{kl}(x\Vert y) \ge 2(x-y)^2$ holds because
#    $g(x, y) = \mathrm{kl}(x\Vert y) - 2(x-y)^2$ vanishes at $y = x$ and
#    $\partial_y g = (y-x)\,(1-2y)^2/(y(1-y))$, whose second factor is $\ge 0$ on
#    $0<y<1$: $g$ falls toward $y = x$ and rises after it, so $g \ge 0$.
# 4. $\lVert\pi_1-u\rVert_1 \le 2\eta$: since $\sum_i(\pi_{1,i}-1/d) = 0$ and
#    $\lvert z\rvert = 2z_+ - z$,
#    $\lVert\pi_1-u\rVert_1 = 2\sum_i(\pi_{1,i}-1/d)_+$; each
#    positive part is at most $M - 1/d$ ($M = \lVert\pi_1\rVert_\infty$), and at most
#    $d-1$ entries exceed the mean $1/d$; so the norm is at most
#    $2(d-1)(M-1/d) = 2\eta(d-1)/d \le 2\eta$.
# 5. With $q = \sum_{j\ge2}\hat w_j\pi_j/(1-\hat w_1)$, a point of the hull,
#    $p - u = \hat w_1(\pi_1-u) + (1-\hat w_1)(q-u)$, so by the triangle inequality
#    ($\lvert a+b\rvert \le \lvert a\rvert+\lvert b\rvert$ entrywise)
#    $(1-\hat w_1)\rho \le (1-\hat w_1)\lVert q-u\rVert_1
#    \le \lVert p-u\rVert_1 + \hat w_1\lVert\pi_1-u\rVert_1$, and steps 2-4 bound the
#    right-hand side. $\square$

# %%
def t3_rhs(eta, sqrt=np.sqrt, log1p=np.log1p):
    """The right-hand side of (T3); sqrt and log1p can be interval versions."""
    return sqrt(2 * log1p(eta)) + 2 * eta


def t3_rhs_iv(eta):
    """(T3)'s right-hand side as an interval, for an exact (rational) eta."""
    return t3_rhs(to_iv(eta), sqrt=iv.sqrt, log1p=lambda z: iv.log(1 + z))


x_, y_, z_ = sp.symbols("x y z", positive=True)
kl2 = x_ * sp.log(x_ / y_) + (1 - x_) * sp.log((1 - x_) / (1 - y_))
g_pinsker = kl2 - 2 * (x_ - y_) ** 2
record("(T3)", "step", "(3) Pinsker: g(x, x) = 0",
       sp.simplify(g_pinsker.subs(y_, x_)) == 0)
sign_factor = (1 - 2 * y_) ** 2 / (y_ * (1 - y_))
record("(T3)", "step", "(3) Pinsker: dg/dy = (y - x) (1 - 2y)^2 / (y (1 - y))",
       sp.simplify(sp.diff(g_pinsker, y_) - (y_ - x_) * sign_factor) == 0)
# every y in (0, 1) is 1 / (1 + z) for a z > 0: the factor is >= 0 there
record("(T3)", "step", "(3) Pinsker: (1 - 2y)^2 / (y (1 - y)) >= 0 on 0 < y < 1",
       sp.factor(sign_factor.subs(y_, 1 / (1 + z_))).is_nonnegative is True)
record("(T3)", "step", "(3) log-sum: t ln t is convex",
       sp.diff(t_ * sp.log(t_), t_, 2).is_positive)
eta_, dd2, M_ = sp.symbols("eta d M", positive=True)
record("(T3)", "step", "(1) -ln M = ln d - ln(1 + eta) with eta = d M - 1",
       sp.simplify(sp.expand_log(-sp.log(M_) - (sp.log(dd2) - sp.log(1 + dd2 * M_ - 1)),
                                 force=True)) == 0)
z_pos, z_neg = sp.Symbol("zp", positive=True), sp.Symbol("zn", negative=True)
record("(T3)", "step", "(4) |z| = 2 max(z, 0) - z, for z > 0, z < 0 and z = 0",
       all(sp.Abs(zv) - (2 * sp.Max(zv, 0) - zv) == 0 for zv in (z_pos, z_neg, 0)))
record("(T3)", "step", "(4) 2 (d - 1)(M - 1/d) = 2 eta (d - 1)/d <= 2 eta",
       sp.simplify(2 * (dd2 - 1) * (M_ - 1 / dd2)
                   - 2 * (dd2 * M_ - 1) * (dd2 - 1) / dd2) == 0
       and (2 * eta_ - 2 * eta_ * (dd2 - 1) / dd2).simplify().is_positive)
# the right-hand side every check below uses is the chain's: Pinsker's sqrt(2 KL) at
# step (2)'s bound ln(1 + eta), plus step (4)'s bound, the sup over d of 2 eta (d-1)/d
step4_sup = sp.limit(2 * eta_ * (dd2 - 1) / dd2, dd2, sp.oo)
record("(T3)", "step", "the rhs is sqrt(2 ln(1 + eta)) + sup_d 2 eta (d - 1)/d",
       sp.simplify(t3_rhs(eta_, sqrt=sp.sqrt, log1p=lambda z: sp.log(1 + z))
                   - (sp.sqrt(2 * sp.log(1 + eta_)) + step4_sup)) == 0)
q_, p1s, us = sp.symbols("q pi1 u", real=True)
record("(T3)", "step", "(5) p - u = w1 (pi1 - u) + (1 - w1)(q - u)",
       sp.expand(w1 * p1s + (1 - w1) * q_ - us
                 - (w1 * (p1s - us) + (1 - w1) * (q_ - us))) == 0)
# the triangle inequality: (|a| + |b|)^2 - (a + b)^2 = 2 (|a||b| - a b), and
# |a||b| - a b >= 0 in each of the four sign cases
ra, rb = sp.symbols("a b", real=True)
signs = [sp.Symbol(f"s{i}", positive=(i % 2 == 0), negative=(i % 2 == 1))
         for i in range(2)]
record("(T3)", "step", "(5) triangle: (|a|+|b|)^2 - (a+b)^2 = 2(|a||b| - ab) >= 0",
       sp.expand((sp.Abs(ra) + sp.Abs(rb)) ** 2 - (ra + rb) ** 2
                 - 2 * (sp.Abs(ra) * sp.Abs(rb) - ra * rb)) == 0
       and all((sp.Abs(sa) * sp.Abs(sb) - sa * sb).is_nonnegative
               for sa in signs for sb in signs))


def hull_l1_distance_to_uniform(Qm):
    """min over the convex hull of the rows of Qm of ||q - u||_1 (a linear program)."""
    k, d = Qm.shape
    c = np.concatenate([np.zeros(k), np.ones(d)])
    A_ub = np.block([[Qm.T, -np.eye(d)], [-Qm.T, -np.eye(d)]])
    b_ub = np.concatenate([np.full(d, 1.0 / d), np.full(d, -1.0 / d)])
    A_eq = np.concatenate([np.ones(k), np.zeros(d)])[None]
    res = so.linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0],
                     bounds=[(0, None)] * (k + d))
    return res.fun


def t3_links(P, wv):
    """Each link of the proof's chain at the weights wv, as (left, right) pairs."""
    d, tol = P.shape[1], 1e-9
    p, u = wv @ P, np.full(P.shape[1], 1.0 / P.shape[1])
    M, eta = P[0].max(), d * P[0].max() - 1
    kl = np.log(d) - entropy(p)
    q = wv[1:] @ P[1:] / wv[1:].sum()
    rho = hull_l1_distance_to_uniform(P[1:])
    lhs = (1 - wv[0]) * rho
    return {"(1) H(p) >= H(pi_1) >= -ln M": (-np.log(M) - tol <= entropy(P[0])
                                              <= entropy(p) + tol),
            "(2) KL(p || u) <= ln(1 + eta)": kl <= np.log1p(eta) + tol,
            # KL as a sum of terms p ln(p/u) - p + u >= 0: near u, ln d - H(p)
            # cancels to rounding noise (even below 0, whose sqrt is nan)
            "(3) ||p - u||_1 <= sqrt(2 KL)": (np.abs(p - u).sum()
                                             <= np.sqrt(2 * kl_div(p, u).sum()) + tol),
            "(4) ||pi_1 - u||_1 <= 2 eta (d-1)/d": (np.abs(P[0] - u).sum()
                                                    <= 2 * eta * (d - 1) / d + tol),
            "(5) rho <= ||q - u||_1 and the triangle": (
                rho <= np.abs(q - u).sum() + tol and (1 - wv[0]) * np.abs(q - u).sum()
                <= np.abs(p - u).sum() + wv[0] * np.abs(P[0] - u).sum() + tol),
            "(T3)": lhs <= t3_rhs(eta) + tol}, lhs / t3_rhs(eta)


largest = 0.0
for trial in range(80):
    d, m = int(rng.integers(3, 20)), int(rng.integers(2, 6))
    t = 10 ** rng.uniform(-4, -0.3)
    p1 = (1 - t) / d + t * rng.dirichlet(np.ones(d))
    P = np.vstack([p1, rng.dirichlet(rng.choice([0.2, 1.0]) * np.ones(d), size=m - 1)])
    wv, h, gap = max_entropy_weights(P, starts=1, seed=trial)
    if wv[0] > 1 - 1e-9:
        continue                                  # q undefined; (T3) reads 0 <= rhs
    links, ratio = t3_links(P, wv)
    for what, ok in links.items():
        record("(T3)", "numeric", f"at the solver's maximiser: {what}", ok)
    largest = max(largest, ratio)
print(f"(T3): every link holds on the random problems; largest lhs / rhs = "
      f"{largest:.3f}")

# %% [markdown]
# **How sharp is (T3)?** Write $c^\star$ for the smallest constant with
# $(1-\hat w_1)\rho \le c^\star(\sqrt{2\ln(1+\eta)}+2\eta)$ for every problem and every
# maximiser; the proof gives $c^\star \le 1$. A lower bound on $c^\star$ is any
# certified ratio $(1-\hat w_1)\rho/\text{rhs}$.
#
# *Two policies are enough.* Take a problem with $m \ge 3$ and a maximiser with
# $\hat w_1 < 1$, and let $q$ be the mixture of the others as in step 5. The pair
# $(\pi_1, q)$ has the same maximum (its segment lies in the hull and contains $p$), so
# $\hat w_1$ is a maximiser of the pair too, and its $\rho$ is $\lVert q - u\rVert_1$,
# at least the $\rho$ of the $m$-policy problem. So the pair's ratio is at least as
# large: $c^\star$ is a supremum over pairs $(\pi_1, \pi_2)$, for which
# $\rho = \lVert\pi_2 - u\rVert_1$ and, when $\pi_1\ne\pi_2$, $H$ is strictly concave on
# the segment, so the maximiser is unique: $\hat w_1 = 0$ exactly when the slope
# $\mathrm{CE}(\pi_1\Vert\pi_2) - H(\pi_2)$ at $\hat w = e_2$ is $\le 0$ ((T1) at the
# vertex $e_2$).
#
# *First family: $\pi_1 = \pi_2$ = uniform on $k$ of $d$ actions.* $H(p)$ does not
# depend on $\hat w$, so $\hat w_1 = 0$ is a maximiser, $\rho = 2(1-k/d)$ and
# $\eta = d/k - 1$:
# $$\frac{(1-\hat w_1)\rho}{\text{rhs}} = \frac{2(1-1/x)}{\sqrt{2\ln x}+2(x-1)},\quad
# x = d/k .$$ The cell below takes the best $x$ over all $k < d \le 40$, certified
# (exact rationals for $\rho$ and $\eta$, interval arithmetic for the square root and
# the logarithm), and prints it.

# %%
def tie_ratio_iv(d, k):
    x = Q(d, k)
    return to_iv(2 * (1 - 1 / x)) / t3_rhs_iv(x - 1)


best_dk = max(((d, k) for d in range(2, 41) for k in range(1, d)),
              key=lambda dk: tie_ratio_iv(*dk).a)
tie_iv = tie_ratio_iv(*best_dk)
print(f"(T3), first family: best x = d/k = {Q(*best_dk)} (d = {best_dk[0]}, "
      f"k = {best_dk[1]}), ratio in [{float(tie_iv.a):.5f}, {float(tie_iv.b):.5f}]")
record("(T3)", "factor", "pi_1 = pi_2: a certified ratio (a lower bound on c*)",
       0 < tie_iv.a and tie_iv.b <= 1, value=float(tie_iv.a))

# %% [markdown]
# *A search beyond $\pi_1 = \pi_2$*, over pairs for every $d = 3, \dots, 8$, in two
# stages. (a) Random pairs (Dirichlet draws of four concentrations), with the exact
# maximiser of each pair (bisection on the slope of $H$ along the segment). (b) A
# structured refinement, suggested by the best pairs of (a), whose maximiser is the
# vertex $\hat w_1 = 0$: then the ratio is $\lVert\pi_2-u\rVert_1/\text{rhs}(\eta)$
# under the one constraint $\mathrm{CE}(\pi_1\Vert\pi_2) \le H(\pi_2)$. For $\pi_1$
# uniform on $k$ actions ($\eta = d/k - 1$) this is a maximisation over $\pi_2$, which
# we solve with SLSQP for $\pi_2$ constant on three blocks (two inside $\pi_1$'s
# support, one outside), for every $k$ and block size. Finally a Nelder-Mead search
# over *both* policies, with the exact maximiser, started near the best pair of
# $d = 8$, checks that no nearby pair, of any shape, does better.

# %%
def pair_ratios(P1, P2, iters=60):
    """(ratio, w1*) of the pairs (P1[i], P2[i]): the exact maximiser by bisection."""
    d = P1.shape[1]

    def slope(wv):                                 # dH/dw along the segment
        p = wv[:, None] * P1 + (1 - wv[:, None]) * P2
        return -((P1 - P2) * np.log(p)).sum(axis=1)

    lo, hi = np.zeros(len(P1)), np.ones(len(P1))
    for _ in range(iters):
        mid = (lo + hi) / 2
        up = slope(mid) > 0
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
    wv = np.where(slope(np.zeros(len(P1))) <= 0, 0.0,
                  np.where(slope(np.ones(len(P1))) >= 0, 1.0, (lo + hi) / 2))
    rho = np.abs(P2 - 1 / d).sum(axis=1)
    return (1 - wv) * rho / t3_rhs(d * P1.max(axis=1) - 1), wv


def dirichlet_rows(n, d, gen):
    conc = gen.choice([0.3, 1.0, 3.0, 30.0], size=(n, 1))
    g = np.clip(gen.gamma(conc, size=(n, d)), 1e-12, None)
    return g / g.sum(axis=1, keepdims=True)


def block_search(d, k, n_a):
    """max ||pi_2 - u||_1 / rhs with pi_1 uniform on k actions and w1* = 0; pi_2 is
    A on n_a of pi_1's actions, B on the other k - n_a, C on the d - k others."""
    n = np.array([n_a, k - n_a, d - k], dtype=float)

    def entries(z):
        return z / (n @ z)

    def margin(z):                                 # H(pi_2) - CE(pi_1 || pi_2)
        v = entries(z)
        return -(n * v * np.log(v)).sum() + (n[:2] * np.log(v[:2])).sum() / k

    best = (0.0, None)
    for c0 in (0.1, 0.5):
        res = so.minimize(lambda z: -(n @ np.abs(entries(z) - 1 / d)),
                          np.array([1.3, 0.8, c0]), method="SLSQP",
                          bounds=[(1e-6, 5)] * 3,
                          constraints=[{"type": "ineq", "fun": margin}],
                          options={"ftol": 1e-15, "maxiter": 300})
        if margin(res.x) >= -1e-13 and -res.fun > best[0]:
            best = (-res.fun, entries(res.x))
    return best[0] / t3_rhs(d / k - 1), np.repeat(best[1], n.astype(int))


search = {}
for d in range(3, 9):
    r_rand, w_rand = pair_ratios(dirichlet_rows(2000, d, rng),
                                 dirichlet_rows(2000, d, rng))
    r_block, b_block, k_block = max(
        ((*block_search(d, k, n_a), k) for k in range(2, d) for n_a in range(1, k)),
        key=lambda t: t[0])
    search[d] = (r_rand.max(), w_rand[np.argmax(r_rand)], r_block, k_block, b_block)
    say(f"d = {d}: random pairs {r_rand.max():.4f} (w1* = "
        f"{w_rand[np.argmax(r_rand)]:.2f}); refined {r_block:.5f}, with pi_1 uniform "
        f"on k = {k_block} actions and w1* = 0")


def general_ratio(theta, d):
    """(1 - w1*) rho / rhs for any pair, theta = both policies (clipped, normalised)."""
    P = np.clip(theta.reshape(2, d), 0, None)
    if P.sum(axis=1).min() <= 0:
        return 0.0
    P = P / P.sum(axis=1, keepdims=True)
    return float(pair_ratios(P[:1], P[1:], iters=45)[0][0])


k8, b8 = search[8][3], search[8][4]
theta8 = np.concatenate([np.r_[np.full(k8, 1 / k8), np.zeros(8 - k8)], b8])
polished = so.minimize(lambda th: -general_ratio(th, 8),
                       theta8 + 1e-3 * rng.normal(size=16), method="Nelder-Mead",
                       options={"maxiter": 2000, "xatol": 1e-10, "fatol": 1e-13})
print(f"d = 8, Nelder-Mead over both policies near the best pair: {-polished.fun:.5f}")
best_d = max(search, key=lambda dv: search[dv][2])
record("(T3)", "numeric", "the refinement beats the random pairs, for every d",
       all(s[2] > s[0] for s in search.values()))
record("(T3)", "numeric", "the best refined pair has pi_1 uniform on d - 1 actions",
       all(s[3] == dv - 1 for dv, s in search.items() if dv > 3))
record("(T3)", "numeric", "no pair near the best one of d = 8 does better",
       -polished.fun <= search[8][2] + 1e-9)

# %% [markdown]
# The search's best pair is at the largest $d$, and the ratio grows with $d$ (printed
# above). Its $d = 8$ instance, rounded to rationals and moved a little toward
# $\pi_1$ so that the vertex condition holds strictly (the condition is concave in
# $\pi_2$, so moving toward $\pi_1$, where it holds with equality, keeps it), is stored
# below as exact rationals, so the certificate does not depend on the search: interval
# arithmetic certifies $\mathrm{CE}(\pi_1\Vert\pi_2) < H(\pi_2)$, hence
# $\hat w_1 = 0$ is the only maximiser, and the ratio is then $\rho/\text{rhs}$ with
# $\rho$ and $\eta$ exact rationals.

# %%
def certify_vertex_pair(P1, P2):
    """Certified lower end of the ratio of a pair whose maximiser is w1 = 0 (None if
    the vertex condition CE(pi_1 || pi_2) < H(pi_2) is not certified)."""
    d = len(P1)
    exact = sum(P1) == 1 == sum(P2) and min(P1 + P2) >= 0 and P1 != P2
    slope_at_e2 = ce_iv(P1, P2) - h_iv(P2)
    if not (exact and slope_at_e2.b < 0):
        return None
    rho, eta = sum(abs(x - Q(1, d)) for x in P2), d * max(P1) - 1
    return (to_iv(rho) / t3_rhs_iv(eta)).a


P_T3 = [[Q(1, 7)] * 7 + [Q(0)],
        [Q(156637124, 10 ** 9)] * 5 + [Q(97225030, 10 ** 9)] * 2
        + [Q(22364320, 10 ** 9)]]
cert_8 = certify_vertex_pair(*P_T3)
record("(T3)", "factor", "stored d = 8 pair: w1* = 0 certified, ratio certified",
       cert_8 is not None and cert_8 > tie_iv.b,
       value=float(cert_8) if cert_8 is not None else 1.0)
print(f"(T3), stored d = 8 pair: ratio certified > {float(cert_8):.6f}; the search "
      f"found {search[8][2]:.6f}")
record("(T3)", "numeric", "the search reproduces the stored pair (within 1e-4)",
       abs(search[8][2] - float(cert_8)) < 1e-4 and best_d == 8)

# %% [markdown]
# *The limit $d\to\infty$.* The best pairs have $\pi_1$ uniform on $d - 1$ actions and
# $\pi_2$ close to uniform except on the action $\pi_1$ misses. A family of that shape
# can be followed to any $d$: $d = 2n+1$, $\pi_1$ uniform on the first $2n$ actions
# ($\eta = 1/(2n)$), and $\pi_2$ equal to $(1+\tau\pm s)/d$ on $n$ of them each and
# $c/d$ on the last, with $\tau = (1-c)/(2n)$ (so that $\pi_2$ sums to 1) and
# $s = \sigma/\sqrt d$. SymPy takes the limits $n\to\infty$ of
# $d\,(H(\pi_2) - \mathrm{CE}(\pi_1\Vert\pi_2))$ and of the ratio: the first is
# $-c\ln c - \sigma^2$, the second $\sigma/\sqrt2$. So whenever $\sigma^2 < -c\ln c$ the
# vertex condition holds for every large $n$, and the ratios tend to $\sigma/\sqrt2$.
# As $-c\ln c$ is largest at $c = 1/e$, where it is $1/e$,
# $$c^\star \ge \sup_{\sigma^2 < 1/e}\frac{\sigma}{\sqrt2} = \frac1{\sqrt{2e}} .$$
# A member of the family at a large $d$, certified like the $d = 8$ pair (with the
# block sums of its entropy in interval arithmetic), shows the approach.

# %%
hh, sig_, cc_ = sp.symbols("h sigma c", positive=True)
n_h = 1 / hh ** 2                                  # n -> oo as h -> 0+
d_h = 2 * n_h + 1
tau_h, s_h = (1 - cc_) / (2 * n_h), sig_ / sp.sqrt(d_h)
up_h, down_h = 1 + tau_h + s_h, 1 + tau_h - s_h    # d times pi_2's entries, c the last
lp_h, lm_h = sp.log(up_h), sp.log(down_h)
# d H(pi_2) = d ln d - [n (1+tau+s) ln(1+tau+s) + n (1+tau-s) ln(1+tau-s) + c ln c]
# d CE(pi_1 || pi_2) = d ln d - (d/2) [ln(1+tau+s) + ln(1+tau-s)]
d_margin = (d_h / 2 * (lp_h + lm_h) - n_h * (1 + tau_h + s_h) * lp_h
            - n_h * (1 + tau_h - s_h) * lm_h - cc_ * sp.log(cc_))
rho_h, eta_h = (2 * n_h * s_h + 1 - cc_) / d_h, 1 / (2 * n_h)
lim_margin = sp.limit(d_margin, hh, 0)
lim_ratio = sp.limit(rho_h / t3_rhs(eta_h, sqrt=sp.sqrt, log1p=lambda z: sp.log(1 + z)),
                     hh, 0)
c_best = sp.solve(sp.diff(-cc_ * sp.log(cc_), cc_), cc_)
c_star_low = lim_ratio.subs(sig_, sp.sqrt(-cc_ * sp.log(cc_))).subs(cc_, c_best[0])
say(f"limits: d (H - CE) -> {lim_margin}, ratio -> {lim_ratio}; "
    f"sup = {sp.simplify(c_star_low)} = {float(c_star_low):.5f}")
record("(T3)", "factor", "limit family: c* >= 1/sqrt(2e)",
       sp.simplify(n_h * (up_h + down_h) + cc_ - d_h) == 0          # pi_2 sums to 1
       and sp.simplify(lim_margin - (-cc_ * sp.log(cc_) - sig_ ** 2)) == 0
       and sp.simplify(lim_ratio - sig_ / sp.sqrt(2)) == 0
       and c_best == [sp.exp(-1)]
       and sp.diff(-cc_ * sp.log(cc_), cc_, 2).is_negative
       and sp.simplify(c_star_low - 1 / sp.sqrt(2 * sp.E)) == 0,
       value=float(c_star_low))


def limit_family(n, c, s):
    """(d, blocks): pi_2 as (multiplicity, entry) blocks; pi_1 uniform on 2n actions."""
    d, tau = 2 * n + 1, (1 - c) / (2 * n)
    return d, [(n, (1 + tau + s) / d), (n, (1 + tau - s) / d), (1, c / d)]


n_big, c_big, s_big = 500_000, Q(3679, 10 ** 4), Q(606, 10 ** 6)
d_big, blocks = limit_family(n_big, c_big, s_big)
h_big = -sum(mult * to_iv(v) * iv.log(to_iv(v)) for mult, v in blocks)
ce_big = -(iv.log(to_iv(blocks[0][1])) + iv.log(to_iv(blocks[1][1]))) / 2
rho_big = sum(mult * abs(v - Q(1, d_big)) for mult, v in blocks)
eta_big = Q(d_big, 2 * n_big) - 1
cert_big = (to_iv(rho_big) / t3_rhs_iv(eta_big)).a
print(f"(T3), family member d = {d_big}: ratio certified > {float(cert_big):.5f}")
# the symbolic family at this n, c and s, against the certified d (H - CE)
d_margin_at = d_margin.subs({hh: 1 / sp.sqrt(n_big), cc_: c_big,
                             sig_: s_big * sp.sqrt(d_big)})
record("(T3)", "factor", "family member at d = 2n + 1, n = 500000: certified",
       sum(mult * v for mult, v in blocks) == 1 and (ce_big - h_big).b < 0
       and cert_big > cert_8
       and abs(float(d_margin_at) - float((h_big - ce_big).mid) * d_big) < 1e-9,
       value=float(cert_big))
record("(T3)", "numeric", "no pair of the search (random or refined) exceeds the limit",
       max(max(sv[0], sv[2]) for sv in search.values()) < float(c_star_low)
       and largest < float(c_star_low) and cert_big < float(c_star_low))
kl_big = iv.log(d_big) - h_big
pinsker_loss = iv.sqrt(2 * kl_big) / to_iv(rho_big)
step2_loss = iv.sqrt(iv.log(1 + to_iv(eta_big)) / kl_big)
say(f"the proof's slack there: Pinsker's step (3) loses {float(pinsker_loss.a):.3f}, "
    f"step (2) loses {float(step2_loss.a):.3f}; 1/ratio = {1 / float(cert_big):.3f}")

# %% [markdown]
# **What is known of $c^\star$.** The lower end is the limit above, $1/\sqrt{2e}$ (the
# verdict turns it into the factor by which the constant 1 could at most be
# improved); no instance of the search, random or refined, exceeds it, and the
# certified instances approach it from below as $d$ grows. The upper end is the proof's
# $c^\star \le 1$, not improved here. At the large-$d$ family member the proof's chain
# loses its slack in two places, printed above: Pinsker's inequality (a single action
# far from uniform costs KL but little $L_1$ distance), and step (2) (the maximiser's
# entropy is above $H(\pi_1)$). A better constant would have to tighten one of those
# two steps for instances of this shape.

# %% [markdown]
# So $\hat w_1\to1$ when $\pi_1\to u$ **in absolute terms** ($\eta\to0$) and the others'
# hull stays away from $u$ ($\rho>0$). Counterexample A breaks the first condition and C
# the second ($\rho = 0$).
#
# ### Picture: the maximising weight against the distance of $\pi_1$ from uniform
#
# Left: $\pi_1(t) = (1-t)\,u + t\,q$ against one or two fixed random knowledge policies
# ($d = 8$); dotted: the (T3) lower bounds. Right: counterexample A, where the paper
# predicts $\hat w_1 \to 1$ as the ratio of norms goes to 0.

# %%
fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.4))
ts = np.linspace(0, 1, 21)
for c_idx, m in enumerate([2, 2, 3]):
    local = np.random.default_rng(budget.seed(100 + c_idx))
    dd_, q = 8, local.dirichlet(np.ones(8))
    others = local.dirichlet(0.5 * np.ones(dd_), size=m - 1)
    w_curve, bound_curve = [], []
    for t in ts:
        P = np.vstack([(1 - t) / dd_ + t * q, others])
        wv, h, gap = max_entropy_weights(P, starts=1)
        rhs, rho = t3_rhs(dd_ * P[0].max() - 1), hull_l1_distance_to_uniform(P[1:])
        w_curve.append(wv[0])
        bound_curve.append(max(0.0, 1 - rhs / rho))
    axes[0].plot(ts, w_curve, color=f"C{c_idx}", label=f"m = {m}, draw {c_idx}")
    axes[0].plot(ts, bound_curve, ":", color=f"C{c_idx}")
axes[0].set(xlabel="t  (pi_1 = (1-t) u + t q)", ylabel="maximising w_1",
            ylim=(-0.02, 1.02), title="w_1* and the (T3) bound (dotted)")
axes[0].legend()
Ks = np.array([4, 8, 16, 32, 64, 128])
for power in (2, 4):
    wstar = [float(w_star_expr.subs({K: int(k), N: int(k) ** power})) for k in Ks]
    axes[1].plot(2.0 / Ks, wstar, "o-", label=f"N = K^{power}")
axes[1].set_xscale("log")
axes[1].axhline(1.0, color="gray", ls="--", label="paper: w_1 -> 1")
axes[1].set(xlabel="||pi_1||_inf / ||pi_2||_inf", ylabel="maximising w_1",
            ylim=(-0.02, 1.05), title="Counterexample A (m = 2)")
axes[1].invert_xaxis()
axes[1].legend()
show(fig, "Maximising weight: solver (left), closed form of counterexample A "
          "(right).\nExact computation, no training run.")

# %% [markdown]
# ## 7. The remedy of Sec. 4.4 (eq. 5) and the library
#
# KIAN replaces each $\pi_{g_j}$ by $\mathrm{softmax}(\beta_{g_j}\pi_{g_j})$. For
# $p(\beta)=\mathrm{softmax}(\beta x)$,
# $\frac{dH}{d\beta} = -\beta\,\mathrm{Var}_{p}(x)$: $H$ decreases in $\beta\ge0$ and
# equals $\ln d$ at $\beta = 0$ (SymPy, $d = 3$).
#
# **Does it remove the imbalance?** The paper says it "reduces the bias towards the
# internal policy". Take the maximising weights themselves, not only $dH/d\beta$. Exact
# instance: $d = 4$, inner policy
# $\pi_{in} = (\tfrac25,\tfrac3{10},\tfrac15,\tfrac1{10})$, one program that always
# picks action 1 ($\pi_g = e_1$), fused as
# $q_\beta = \mathrm{softmax}(\beta e_1) = (e^\beta,1,1,1)/(e^\beta+3)$. By (T1) applied
# to each vertex, certified with intervals at $\beta = 1/4$, $1$, $2$:
#
# * small $\beta$: **all** weight on the knowledge policy ($\hat w_{in} = 0$ optimal);
# * middle $\beta$: an interior maximiser (both vertex criteria fail);
# * large $\beta$: **all** weight on the inner policy again.
#
# The reason at small $\beta$:
# $$\mathrm{CE}(\pi_{in}\Vert q_\beta) - H(q_\beta)
# = -\beta(\pi_{in,1} - 1/d) + O(\beta^2)$$
# (SymPy series), negative whenever the inner policy favours the program's action. So
# $\beta$ can shift the attention, but the maximiser is still all-or-nothing outside a
# band of $\beta$: the imbalance is moved, not removed.

# %%
beta = sp.symbols("beta", positive=True)
x = sp.symbols("x1:4", real=True)
Z = sum(sp.exp(beta * xi) for xi in x)
probs = [sp.exp(beta * xi) / Z for xi in x]
H_beta = -sum(pk_ * (beta * xi - sp.log(Z)) for pk_, xi in zip(probs, x))
mean_x = sum(pk_ * xi for pk_, xi in zip(probs, x))
var_x = sum(pk_ * xi ** 2 for pk_, xi in zip(probs, x)) - mean_x ** 2
record("dH/dbeta", "step", "dH/dbeta = -beta Var_p(x)",
       sp.simplify(sp.diff(H_beta, beta) + beta * var_x) == 0)
record("dH/dbeta", "step", "ln softmax = beta x - ln Z",
       all(sp.simplify(sp.expand_log(sp.log(pk_), force=True)
                       - (beta * xi - sp.log(Z))) == 0 for pk_, xi in zip(probs, x)))

pi_in = [Q(2, 5), Q(3, 10), Q(1, 5), Q(1, 10)]


def q_beta_iv(bv):
    e = iv.exp(to_iv(bv))
    return [e / (e + 3)] + [1 / (e + 3)] * 3


def ce_iv_iv(row, p):                   # row exact, p given as intervals
    return -sum(to_iv(r) * iv.log(pi) for r, pi in zip(row, p) if r)


def vertex_status(bv):
    qb = q_beta_iv(bv)
    h_in = h_iv(pi_in)
    h_q = -sum(pi * iv.log(pi) for pi in qb)
    ce_q_in = -sum(pi * iv.log(to_iv(r)) for pi, r in zip(qb, pi_in))
    ce_in_q = ce_iv_iv(pi_in, qb)
    # e_in optimal iff CE(q || pi_in) <= H(pi_in); e_g iff CE(pi_in || q) <= H(q)
    inner_opt = (ce_q_in - h_in).b < 0
    inner_not = (ce_q_in - h_in).a > 0
    know_opt = (ce_in_q - h_q).b < 0
    know_not = (ce_in_q - h_q).a > 0
    return inner_opt, inner_not, know_opt, know_not


st_small, st_mid, st_large = (vertex_status(b_) for b_ in (Q(1, 4), Q(1), Q(2)))
record("beta-softmax removes the imbalance", "exact",
       "beta = 1/4: all weight on the knowledge policy is optimal",
       st_small[2] and st_small[1])
record("beta-softmax removes the imbalance", "exact",
       "beta = 2: all weight on the inner policy is optimal",
       st_large[0] and st_large[3])
record("beta-softmax shifts the attention", "step",
       "beta = 1: interior maximiser (both vertex criteria fail)",
       st_mid[1] and st_mid[3])
xs_ = sp.symbols("y1:5", real=True)
pin_s = sp.symbols("r1:5", positive=True)
Zs = sum(sp.exp(beta * xi) for xi in xs_)
qs = [sp.exp(beta * xi) / Zs for xi in xs_]
gap_ser = (-sum(r * sp.log(qq) for r, qq in zip(pin_s, qs))
           + sum(qq * sp.log(qq) for qq in qs))
gap_ser = gap_ser.subs({xs_[0]: 1, xs_[1]: 0, xs_[2]: 0, xs_[3]: 0})
gap_ser = gap_ser.subs(pin_s[3], 1 - pin_s[0] - pin_s[1] - pin_s[2])
lin_coef = sp.simplify(sp.diff(gap_ser, beta).subs(beta, 0))
record("beta-softmax shifts the attention", "step",
       "d/dbeta [CE(pi_in || q) - H(q)] at 0 = -(pi_in,1 - 1/4)",
       sp.simplify(lin_coef + (pin_s[0] - sp.Rational(1, 4))) == 0
       and sp.simplify(gap_ser.subs(beta, 0)) == 0)
bgrid = np.linspace(0.05, 8, 60)
w_beta = []
for bv in bgrid:
    qb = np.array([np.exp(bv), 1, 1, 1]) / (np.exp(bv) + 3)
    wv, h, gap = max_entropy_weights(np.vstack([np.array(pi_in, float), qb]), starts=1)
    w_beta.append(wv[0])
w_beta = np.array(w_beta)
inside = bgrid[(w_beta > 1e-6) & (w_beta < 1 - 1e-6)]
print(f"beta-softmax: w_in* = {w_beta[0]:.2f} at beta = {bgrid[0]}, "
      f"{w_beta[-1]:.2f} at beta = {bgrid[-1]:.0f};")
print(f"interior only for beta in [{inside.min():.2f}, {inside.max():.2f}] on the grid")
record("beta-softmax shifts the attention", "numeric", "w_in* rises from 0 to 1",
       w_beta[0] < 1e-6 and w_beta[-1] > 1 - 1e-6 and np.all(np.diff(w_beta) > -1e-6))

# %%
fig, ax = plt.subplots(figsize=(5.0, 3.0))
ax.plot(bgrid, w_beta, "o-", ms=3)
ax.set(xlabel="beta (eq. 5)", ylabel="maximising w_in",
       title="pi_in = (.4, .3, .2, .1), program = e_1")
show(fig, "Entropy-maximising inner weight against beta, one exact instance.\n"
          "Solver on a grid of beta, no training run.")

# %% [markdown]
# **The library's fusion.** `kgrl_min.actors.kian.fuse_discrete` implements eq. 3
# (`beta=None`) and eq. 5. On random inputs it matches the equations written out by
# hand, its output is a simplex, and with eq. 3 it reproduces counterexample A's
# mixture.

# %%
import torch  # noqa: E402

from kgrl_min.actors.kian import fuse_discrete  # noqa: E402

torch.manual_seed(budget.seed(0))
for trial in range(30):
    B, Kn, A = int(rng.integers(1, 6)), int(rng.integers(1, 5)), int(rng.integers(2, 9))
    inner = torch.softmax(torch.randn(B, A, dtype=torch.float64) * 3, -1)
    know = torch.softmax(torch.randn(B, Kn, A, dtype=torch.float64) * 3, -1)
    w_hat = torch.softmax(torch.randn(B, 1 + Kn, dtype=torch.float64) * 3, -1)
    betas_t = torch.rand(B, Kn, dtype=torch.float64) * 20
    for bt in (None, betas_t):
        out = fuse_discrete(inner, know, w_hat, bt)
        kp = know if bt is None else torch.softmax(bt[..., None] * know, -1)
        by_hand = w_hat[:, :1] * inner + sum(w_hat[:, 1 + j, None] * kp[:, j]
                                             for j in range(Kn))
        record("library fuse_discrete", "numeric", "eq. 3 / eq. 5 by hand",
               out.shape == (B, A) and torch.allclose(out, by_hand, atol=1e-12))
P_lib = torch.tensor(np.array(P_a, dtype=float))
w_lib = torch.tensor([[1 / 3, 2 / 3]], dtype=torch.float64)
fused = fuse_discrete(P_lib[:1], P_lib[1:][None], w_lib).numpy()[0]
record("library fuse_discrete", "numeric", "counterexample A: H = ln 60",
       abs(entropy(fused) - np.log(60)) < 1e-12)

# %% [markdown]
# ## Verdict
#
# Computed from the checks above, word for word (`proofs/_evidence.py`); the cell below
# prints every claim's verdict and checks it against the table of `proofs/README.md`.
#
# * **Proposition A.1** holds as stated (proved). Its paraphrase "more uniform, hence
#   smaller infinity norm" is false for entropy (exact counterexample).
# * **Proposition 4.1** is false as stated: A ($m=2$, ratio $1/10$,
#   $\hat w_1^\star = 1/3$, and $\to0$ for $N = K^4$), B ($m=91$,
#   $\hat w_1^\star = 1/10$), C ($\pi_1 = u$ and $\hat w_1 = 0$ optimal), and the
#   certified random search. The proof fails at steps (i), (iii), (v).
# * Corrected statements, proved: (T1) the vertex criterion; (T2) the bound with uniform
#   reachable, sharp (B, C), and the hypothesis is needed (A); (T3) the quantitative
#   version, whose best constant $c^\star$ lies in $[1/\sqrt{2e}, 1]$ (the lower end a
#   SymPy limit of certified instances).
# * **eq. 5 ($\beta$-softmax)** shifts the attention toward the knowledge policy for
#   small $\beta$ (proved) but does not remove the all-or-nothing maximiser (exact
#   instance).

# %%
verdicts = EVIDENCE.report("prop_4_1_entropy_imbalance_discrete.py")
