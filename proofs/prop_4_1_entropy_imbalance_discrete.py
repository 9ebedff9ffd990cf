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
# **The idea.** KIAN mixes an inner policy $\pi_{in}$ and knowledge policies $\pi_{g_j}$ with
# attention weights (eq. 3 of the paper). With an entropy bonus the agent is pushed toward a fused
# policy of maximal entropy. The paper argues that this drags *all* the attention onto whichever
# policy looks most uniform, which is what it calls *entropy imbalance*, and it measures
# "looks most uniform" by the infinity norm $\lVert\pi\rVert_\infty = \max_i \pi_i$.
#
# This notebook checks that argument. In short: the infinity-norm version is **false as stated**.
# A correct version exists, but it has to measure how close $\pi_1$ is to uniform in absolute
# terms, and it needs the other policies to stay away from uniform *as a group*.
#
# **Proposition 4.1 (as written).** Let $\pi = \sum_{j=1}^m \hat w_j \pi_j \in \Delta^{d_a}$ with
# $\pi_j \in \Delta^{d_a}$, $\hat w_j \ge 0$, $\sum_j \hat w_j = 1$. *If the entropy of $\pi$ is
# maximised and $\lVert\pi_1\rVert_\infty \ll \lVert\pi_j\rVert_\infty$ for all $j \ge 2$, then
# $\hat w_1 \to 1$.*
#
# The policies $\pi_j$ are fixed and only the weights move, so the statement is about the set of
# maximisers
# $$\hat w^\star \in \arg\max_{\hat w \in \Delta^m} H\Big(\sum_j \hat w_j \pi_j\Big),\qquad H(p) = -\sum_i p_i \ln p_i .$$
#
# **Proposition A.1 (appendix, `prop:infinity_norm`).** If $\pi_1$ is uniform and $\pi_2$ is not,
# then $\lVert\pi_1\rVert_\infty = 1/d_a < \lVert\pi_2\rVert_\infty$. The main text then
# paraphrases it as "if $\pi_1$ is *more uniform* than $\pi_j$, then
# $\lVert\pi_1\rVert_\infty < \lVert\pi_j\rVert_\infty$". We check that paraphrase as well.
#
# Plan: (1) Prop. A.1 and its paraphrase; (2) the structure of the optimisation (concavity,
# optimality conditions) derived with SymPy; (3) a solver for the maximiser that comes with a
# certificate of optimality; (4) each step of the paper's proof; (5) counterexamples; (6) corrected
# statements, checked the same way; (7) the remedy of Sec. 4.4 (softmax with $\beta$) and the
# library's fusion function.

# %%
import numpy as np
import sympy as sp
import scipy.optimize as so
import matplotlib.pyplot as plt

rng = np.random.default_rng(20230401)  # seeded: every run is the same


def entropy(p):
    """Shannon entropy in nats, with 0 ln 0 = 0."""
    p = np.asarray(p, dtype=float)
    nz = p > 0
    return float(-(p[nz] * np.log(p[nz])).sum())


def cross_entropies(P, p):
    """CE(pi_j || p) = -sum_i pi_j[i] ln p[i] for each row pi_j of P (inf if p misses pi_j's support)."""
    P = np.atleast_2d(np.asarray(P, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        logp = np.log(np.asarray(p, dtype=float))
        return -np.where(P > 0, P * logp, 0.0).sum(axis=1)


# %% [markdown]
# ## 1. Proposition A.1: the infinity norm of a simplex
#
# The paper's proof writes a non-uniform $\pi_2$ as $1/d_a + \varepsilon_{2,i}$ with
# $\sum_i \varepsilon_{2,i} = 0$ and not all $\varepsilon_{2,i}=0$, so some $\varepsilon_{2,i} > 0$.
# The one fact behind this is that the maximum of the entries is at least their mean, $1/d_a$.
# SymPy confirms the bookkeeping: the entries of $1/d + \varepsilon$ sum to one exactly when the
# $\varepsilon$ sum to zero, and their mean is then $1/d$.

# %%
d_sym = 5
eps = sp.symbols(f"varepsilon_1:{d_sym + 1}", real=True)
entries = [sp.Rational(1, d_sym) + e for e in eps]
assert sp.simplify(sum(entries) - 1 - sum(eps)) == 0
eps_last = -sum(eps[:-1])                       # impose sum eps = 0
mean_entry = sum(entries).subs(eps[-1], eps_last) / d_sym
assert sp.simplify(mean_entry - sp.Rational(1, d_sym)) == 0

# %% [markdown]
# Numerically: for many random simplices (from almost uniform to one-hot, in dimensions 2 to 200)
# the infinity norm is at least $1/d$, strictly so unless the simplex is uniform.

# %%
n_checked = 0
for d in [2, 3, 7, 50, 200]:
    u = np.full(d, 1.0 / d)
    assert u.max() == 1.0 / d
    for alpha in [0.05, 0.5, 5.0, 500.0]:
        P = rng.dirichlet(alpha * np.ones(d), size=400)
        assert np.all(P.max(axis=1) > 1.0 / d)   # none of these draws is exactly uniform
        n_checked += len(P)
    # the hardest cases: tiny perturbations of the uniform distribution
    for scale in [1e-3, 1e-6, 1e-9]:
        delta = rng.normal(size=(100, d)) * scale / d
        delta -= delta.mean(axis=1, keepdims=True)
        near = u + delta
        assert np.all(near.max(axis=1) > 1.0 / d)
        n_checked += len(near)
    P = np.eye(d)                                # vertices: norm 1
    assert np.all(P.max(axis=1) == 1.0)
print(f"Prop. A.1 checked on {n_checked} random simplices: holds")

# %% [markdown]
# **The paraphrase "more uniform means smaller infinity norm" is false** when "more uniform" means
# higher entropy (the sense the entropy bonus cares about). Take $d=4$:

# %%
pa = np.array([0.5, 0.5, 0.0, 0.0])
pb = np.array([0.6, 0.4 / 3, 0.4 / 3, 0.4 / 3])
print(f"H(pa) = {entropy(pa):.4f}, ||pa||_inf = {pa.max():.2f}")
print(f"H(pb) = {entropy(pb):.4f}, ||pb||_inf = {pb.max():.2f}")
assert entropy(pb) > entropy(pa) + 0.4 and pb.max() > pa.max()

# %% [markdown]
# What *is* true is a one-way link. Since $-\ln \pi_i \ge -\ln \max_k \pi_k$ for every $i$,
# $$ -\ln \lVert\pi\rVert_\infty \;\le\; H(\pi) \;\le\; \ln d . \qquad (\ast)$$
# So a small infinity norm forces high entropy, but high entropy does not force a small infinity
# norm. We use $(\ast)$ below.

# %%
for d in [3, 10, 100]:
    for alpha in [0.1, 1.0, 10.0]:
        P = rng.dirichlet(alpha * np.ones(d), size=300)
        H = -(np.where(P > 0, P * np.log(np.where(P > 0, P, 1.0)), 0.0)).sum(axis=1)
        assert np.all(-np.log(P.max(axis=1)) <= H + 1e-12) and np.all(H <= np.log(d) + 1e-12)

# %% [markdown]
# ## 2. The optimisation problem, derived with SymPy
#
# Let $p(\hat w) = \sum_j \hat w_j \pi_j$. Treat the weights as free symbols first. Then
# $$\frac{\partial H}{\partial \hat w_j} = -\sum_i \pi_{j,i}(\ln p_i + 1) = \mathrm{CE}(\pi_j\Vert p) - 1,
# \qquad \sum_j \hat w_j\, \mathrm{CE}(\pi_j \Vert p) = H(p),$$
# and along the simplex ($\hat w_1 = w$, $\hat w_2 = 1-w$)
# $$\frac{d^2 H}{dw^2} = -\sum_i \frac{(\pi_{1,i}-\pi_{2,i})^2}{p_i} \le 0 .$$
# So $H$ is concave in the weights, and first-order conditions are both necessary and sufficient.
# SymPy checks these identities for $m = 2$, $d = 3$ with symbolic entries.

# %%
w1, w2, w = sp.symbols("w1 w2 w", positive=True)
a = sp.symbols("a1:4", positive=True)   # pi_1
b = sp.symbols("b1:4", positive=True)   # pi_2
p_free = [w1 * a[i] + w2 * b[i] for i in range(3)]
H_free = -sum(pi * sp.log(pi) for pi in p_free)
CE_a = -sum(a[i] * sp.log(p_free[i]) for i in range(3))
CE_b = -sum(b[i] * sp.log(p_free[i]) for i in range(3))
# gradient = CE - 1, using sum(a) = sum(b) = 1
grad_a = sp.diff(H_free, w1) - (CE_a - sum(a))
assert sp.simplify(grad_a) == 0
# the weighted cross-entropies add up to H(p)
assert sp.simplify(sp.expand_log(w1 * CE_a + w2 * CE_b - H_free, force=True)) == 0

p_line = [w * a[i] + (1 - w) * b[i] for i in range(3)]
H_line = -sum(pi * sp.log(pi) for pi in p_line)
second = sp.diff(H_line, w, 2) + sum((a[i] - b[i]) ** 2 / p_line[i] for i in range(3))
assert sp.simplify(second) == 0
print("dH/dw_j = CE(pi_j||p) - 1,  sum_j w_j CE_j = H,  d2H/dw2 = -sum (a-b)^2/p  (all verified)")

# %% [markdown]
# Two consequences that drive the rest of the notebook.
#
# * **A certificate.** Concavity gives, for any feasible $\hat w'$,
#   $H(p(\hat w')) \le H(p) + \sum_j (\hat w'_j - \hat w_j)(\mathrm{CE}_j - 1) = \sum_j \hat w'_j \mathrm{CE}_j
#   \le \max_j \mathrm{CE}(\pi_j\Vert p)$. So $\mathrm{gap}(\hat w) = \max_j \mathrm{CE}(\pi_j\Vert p) - H(p)$
#   bounds how far $H(p)$ is from the true maximum. A numerical optimum with $\mathrm{gap}\approx 0$
#   is certified.
# * **A vertex test.** $\hat w = e_1$ (all attention on $\pi_1$) is a maximiser if and only if
#   $\mathrm{CE}(\pi_j\Vert\pi_1) \le H(\pi_1)$ for every $j$. The directional derivative from $e_1$
#   toward $e_j$ is $\mathrm{CE}(\pi_j\Vert\pi_1) - H(\pi_1)$. SymPy checks that directional
#   derivative:

# %%
p_at_vertex = [w * a[i] + (1 - w) * b[i] for i in range(3)]
H_vertex = -sum(pi * sp.log(pi) for pi in p_at_vertex)
slope_toward_2 = -sp.diff(H_vertex, w).subs(w, 1)         # moving weight from pi_1 to pi_2
claimed = -sum(b[i] * sp.log(a[i]) for i in range(3)) + sum(a[i] * sp.log(a[i]) for i in range(3))
assert sp.simplify((slope_toward_2 - claimed).subs(b[2], 1 - b[0] - b[1]).subs(a[2], 1 - a[0] - a[1])) == 0

# %% [markdown]
# ## 3. A certified solver for the entropy-maximising weights
#
# We run SLSQP on the simplex from a few starts, also try every vertex, keep the best point, and
# return its certificate gap. Every optimum reported below has a gap under $10^{-7}$ nats.

# %%
def max_entropy_weights(P, starts=3, seed=0):
    """argmax_w H(w @ P) over the simplex. Returns (w, H, gap) with gap >= H* - H."""
    P = np.asarray(P, dtype=float)
    m = len(P)
    local = np.random.default_rng(seed)

    def neg_h(wv):
        p = np.clip(wv @ P, 1e-300, None)
        lp = np.log(p)
        return float((p * lp).sum()), P @ (lp + 1.0)

    cons = [{"type": "eq", "fun": lambda wv: wv.sum() - 1.0, "jac": lambda wv: np.ones(m)}]
    candidates = list(np.eye(m))
    for s in range(starts):
        w0 = np.full(m, 1.0 / m) if s == 0 else local.dirichlet(np.ones(m))
        res = so.minimize(neg_h, w0, jac=True, method="SLSQP", bounds=[(0.0, 1.0)] * m,
                          constraints=cons, options={"ftol": 1e-15, "maxiter": 2000})
        wv = np.clip(res.x, 0.0, None)
        candidates.append(wv / wv.sum())
    best = polish(P, max(candidates, key=lambda wv: entropy(wv @ P)))
    h = entropy(best @ P)
    return best, h, float(cross_entropies(P, best @ P).max() - h)


def certificate_gap(P, wv):
    p = wv @ P
    return float(cross_entropies(P, p).max() - entropy(p))


def polish(P, wv, iters=30):
    """Newton steps on the face of the simplex where wv > 0 (equality-constrained KKT system),
    accepted while they shrink the certificate gap (entropy differences drown in rounding)."""
    for _ in range(iters):
        S = np.flatnonzero(wv > 1e-12)
        p = wv @ P
        if len(S) < 2 or p.min() <= 0:
            break
        g = P[S] @ (-np.log(p)) - 1.0                    # gradient of H on the face
        Hs = -(P[S] / p) @ P[S].T                         # Hessian of H on the face
        kkt = np.block([[Hs, -np.ones((len(S), 1))], [np.ones((1, len(S))), np.zeros((1, 1))]])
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


# sanity check of the solver on random problems, m = 2..6
for trial in range(60):
    d, m = rng.integers(3, 40), rng.integers(2, 7)
    P = rng.dirichlet(rng.choice([0.2, 1.0, 5.0]) * np.ones(d), size=m)
    wv, h, gap = max_entropy_weights(P, seed=trial)
    assert -1e-12 <= gap < 1e-7 and abs(wv.sum() - 1) < 1e-12 and wv.min() >= 0

# %% [markdown]
# ## 4. The paper's proof, step by step
#
# The proof goes: (i) at the maximum, $\pi$ is uniform; (ii) write $\pi_j = 1/d + \varepsilon_j$ with
# $\sum_i\varepsilon_{j,i} = 0$; (iii) "without loss of generality" index 1 is simultaneously the
# argmax of $\varepsilon_1$ and the argmin of every $\varepsilon_j$, $j \ge 2$, with
# $\varepsilon_{j,1}\le0$; (iv) the first coordinate gives
# $\hat w_1 \varepsilon_{1,1} = -\sum_{j\ge2}\hat w_j\varepsilon_{j,1}$; (v) the infinity-norm
# assumption gives $\varepsilon_{1,1} \ll -\varepsilon_{j,1}$; hence (vi) $\hat w_1 \to 1$.
#
# **Step (i) fails in general.** The uniform distribution is the entropy maximiser over the whole
# simplex, but the fused policy can only reach the convex hull of $\pi_1,\dots,\pi_m$. Unless that
# hull contains the uniform distribution, the maximum is below $\ln d$ and $\pi$ is not uniform:

# %%
n_uniform, n_trials = 0, 150
for trial in range(n_trials):
    d, m = rng.integers(3, 30), rng.integers(2, 6)
    P = rng.dirichlet(np.ones(d), size=m)
    wv, h, gap = max_entropy_weights(P, starts=1, seed=trial)
    assert gap < 1e-7
    n_uniform += h > np.log(d) - 1e-6
print(f"step (i): the maximiser is uniform in {n_uniform}/{n_trials} random problems")
assert n_uniform < n_trials // 10

P_ex = np.array([[0.40, 0.35, 0.25], [0.70, 0.20, 0.10]])
w_ex, h_ex, gap_ex = max_entropy_weights(P_ex)
print("example:", P_ex.tolist(), "-> w* =", w_ex.round(6), f"H* = {h_ex:.4f} < ln 3 = {np.log(3):.4f}")
assert gap_ex < 1e-9 and np.log(3) - h_ex > 0.01

# %% [markdown]
# **Step (iv) is fine.** When $\pi$ *is* uniform, every coordinate gives
# $\hat w_1\varepsilon_{1,i} = -\sum_{j\ge2}\hat w_j \varepsilon_{j,i}$. The infinity norm is not
# needed. We check this on random problems whose hull contains the uniform distribution (built by
# solving for $\pi_1$).

# %%
def reachable_problem(d, m, gen):
    """Random pi_2..pi_m and weights, and pi_1 chosen so that the mixture is exactly uniform."""
    while True:
        others = gen.dirichlet(0.5 * np.ones(d), size=m - 1)
        w_rest = gen.dirichlet(np.ones(m - 1)) * gen.uniform(0.05, 0.9)
        w_rest *= min(1.0, 0.999 / (d * (w_rest @ others).max()))   # keep sum_j w_j pi_j <= u
        w_first = 1.0 - w_rest.sum()
        first = (1.0 / d - w_rest @ others) / w_first
        if first.min() >= 0:
            return np.vstack([first, others]), np.concatenate([[w_first], w_rest])


for trial in range(200):
    d, m = int(rng.integers(3, 20)), int(rng.integers(2, 6))
    P, wv = reachable_problem(d, m, rng)
    eps_mat = P - 1.0 / d
    assert np.allclose(wv @ P, 1.0 / d) and np.allclose(eps_mat.sum(axis=1), 0)
    assert np.allclose(wv[0] * eps_mat[0], -(wv[1:, None] * eps_mat[1:]).sum(axis=0), atol=1e-12)

# %% [markdown]
# **Step (iii) is not "without loss of generality".** One permutation of the actions can put the
# argmax of $\pi_1$ first, but it cannot also make index 1 the argmin of every other $\pi_j$. Random
# problems almost never have this shared index:

# %%
shared = 0
for trial in range(300):
    d, m = rng.integers(3, 10), rng.integers(3, 6)
    P = rng.dirichlet(np.ones(d), size=m)
    i_star = P[0].argmax()
    shared += all(P[j].argmin() == i_star for j in range(1, m))
print(f"step (iii): argmax pi_1 = argmin pi_j for all j in {shared}/300 random problems")
assert shared < 15

# %% [markdown]
# **Step (v) does not follow.** At $i^\star = \arg\max_i \pi_{1,i}$ we have
# $\varepsilon_{1,i^\star} = \lVert\pi_1\rVert_\infty - 1/d$, but $-\varepsilon_{j,i^\star} =
# 1/d - \pi_{j,i^\star} \le 1/d$ involves the entry of $\pi_j$ at $i^\star$, not its *largest*
# entry. The assumption $\lVert\pi_1\rVert_\infty \ll \lVert\pi_j\rVert_\infty$ constrains the
# wrong entries. Counterexample B below makes $\varepsilon_{1,i^\star} = 9/100$ and
# $-\varepsilon_{j,i^\star} = 1/100$ for every $j$ while every $\lVert\pi_j\rVert_\infty = 1$.
#
# Step (vi) is fine given its premises. If $\varepsilon_{1,i^\star} \le c\,(-\varepsilon_{j,i^\star})$
# for all $j$, then $(1-\hat w_1)/\hat w_1 \le c$. The weak points are (i), (iii) and (v).
#
# ## 5. Counterexamples to Proposition 4.1
#
# ### A. Two policies ($m = 2$): the more "uniform" policy gets only a third of the weight, or less
#
# $\pi_1$ is uniform on $K$ actions. $\pi_2$ puts $1/2$ on one other action and spreads the other
# $1/2$ evenly over $N$ further actions. The supports are disjoint and $d = K + 1 + N$. Then
# $\lVert\pi_1\rVert_\infty = 1/K$ and $\lVert\pi_2\rVert_\infty = 1/2$, so the ratio $2/K$ is as
# small as we like. With disjoint supports
# $H(w\pi_1 + (1-w)\pi_2) = h(w) + wH(\pi_1) + (1-w)H(\pi_2)$, where $h$ is the binary entropy, and
# the maximiser is $w^\star = e^{H_1}/(e^{H_1}+e^{H_2}) = K/(K + 2\sqrt N)$. SymPy derives it:

# %%
K, N = sp.symbols("K N", positive=True)
p_blocks = [(K, w / K), (1, (1 - w) / 2), (N, (1 - w) / (2 * N))]   # (multiplicity, probability)
H_blocks = -sum(mult * prob * sp.log(prob) for mult, prob in p_blocks)
dH_blocks = sp.simplify(sp.expand_log(sp.diff(H_blocks, w), force=True))
print("dH/dw =", dH_blocks)
sol = sp.solve(sp.Eq(dH_blocks, 0), w)
assert len(sol) == 1
w_star_expr = sol[0]
assert sp.simplify(w_star_expr - K / (K + 2 * sp.sqrt(N))) == 0
assert sp.simplify(sp.diff(H_blocks, w, 2) + 1 / w + 1 / (1 - w)) == 0    # strictly concave: unique
print("w* =", sp.simplify(w_star_expr))


# %%
def counterexample_a(Kv, Nv):
    d = Kv + 1 + Nv
    p1 = np.zeros(d)
    p1[:Kv] = 1.0 / Kv
    p2 = np.zeros(d)
    p2[Kv] = 0.5
    p2[Kv + 1:] = 0.5 / Nv
    return np.vstack([p1, p2])


for Kv, Nv in [(20, 400), (10, 10_000)]:
    P = counterexample_a(Kv, Nv)
    wv, h, gap = max_entropy_weights(P)
    exact = float(w_star_expr.subs({K: Kv, N: Nv}))
    ratio = P[0].max() / P[1].max()
    print(f"K={Kv}, N={Nv}, d={P.shape[1]}: ||pi1||/||pi2|| = {ratio:.2f}, "
          f"w1* = {wv[0]:.6f} (closed form {exact:.6f}), H* = {h:.4f} vs H(pi1) = {entropy(P[0]):.4f}")
    print(f"   certificate gap {gap:.1e}")
    assert gap < 1e-7 and abs(wv[0] - exact) < 1e-6
    assert ratio <= 0.2 and wv[0] < 0.34
w_a = float(w_star_expr.subs({K: 20, N: 400}))
assert abs(w_a - 1 / 3) < 1e-15

# %% [markdown]
# With $N = K^2$ the maximiser stays at $w^\star = 1/3$ however small the ratio $2/K$ gets. With
# $N = K^4$, $w^\star = 1/(1+2K) \to 0$ while the ratio goes to 0. The policy with the much smaller
# infinity norm ends up with almost **no** weight. The entropy bonus rewards entropy, and a policy
# can have a large infinity norm and still have large entropy.
#
# ### B. Uniform reachable, many policies ($m \ge 3$): $\hat w_1 = 0.1$
#
# $d = 100$. $\pi_1$ is uniform on the first $k = 10$ actions, and $\pi_2,\dots,\pi_{91}$ are the
# one-hot policies on the other 90 actions. The uniform distribution is reachable, with the unique
# weights $\hat w_1 = k/d$ and $\hat w_j = 1/d$ (the policies are linearly independent). Every ratio
# $\lVert\pi_1\rVert_\infty/\lVert\pi_j\rVert_\infty = 0.1$, yet $\hat w_1^\star = 0.1$. With
# $k = \sqrt d$ the ratio $1/\sqrt d \to 0$ and $\hat w_1^\star = 1/\sqrt d \to 0$.

# %%
kk, dd = sp.symbols("k d", positive=True)
# first coordinate of sum_j w_j pi_j = u gives w_1/k = 1/d; each one-hot coordinate gives w_j = 1/d
w1_b = sp.solve(sp.Eq(w1 / kk, 1 / dd), w1)[0]
assert sp.simplify(w1_b + (dd - kk) / dd - 1) == 0 and sp.simplify(w1_b - kk / dd) == 0

d_b, k_b = 100, 10
P_b = np.zeros((1 + d_b - k_b, d_b))
P_b[0, :k_b] = 1.0 / k_b
P_b[1:, k_b:] = np.eye(d_b - k_b)
w_b, h_b, gap_b = max_entropy_weights(P_b, starts=1)
ratios_b = P_b[0].max() / P_b[1:].max(axis=1)
print(f"m = {len(P_b)}, all ratios = {ratios_b.max():.2f}, w1* = {w_b[0]:.6f}, H* - ln d = {h_b - np.log(d_b):.2e}")
assert gap_b < 1e-7 and abs(w_b[0] - 0.1) < 1e-5 and np.all(ratios_b == 0.1)
# step (v) in numbers: at i* = argmax pi_1
i_star = P_b[0].argmax()
print("eps_1,i* =", P_b[0, i_star] - 1 / d_b, "  -eps_j,i* =", 1 / d_b - P_b[1, i_star])

# %% [markdown]
# ### C. $\pi_1$ exactly uniform, and still $\hat w_1 = 0$ is a maximiser
#
# Take $\pi_1 = u$ in $d = 5$ and $\pi_{j+1} = e_j$, the five one-hot policies. Any weights with
# $\hat w_2=\dots=\hat w_6$ give the uniform mixture, so the maximisers form the whole segment
# $\{(t, \tfrac{1-t}{5},\dots,\tfrac{1-t}{5}) : t \in [0,1]\}$. Maximising entropy does not pin
# $\hat w_1$ down at all, and $t = 0$ ignores $\pi_1$ completely.

# %%
d_c = 5
P_c = np.vstack([np.full(d_c, 1.0 / d_c), np.eye(d_c)])
for t in [1.0, 0.5, 0.0]:
    wv = np.concatenate([[t], np.full(d_c, (1 - t) / d_c)])
    gap = cross_entropies(P_c, wv @ P_c).max() - entropy(wv @ P_c)
    assert abs(entropy(wv @ P_c) - np.log(d_c)) < 1e-12 and gap < 1e-12
print("C: w = (0, .2, .2, .2, .2, .2) attains the maximum ln 5, like w = e_1")

# %% [markdown]
# ### An active random search
#
# Random problems with $\lVert\pi_1\rVert_\infty \le 0.25\,\lVert\pi_j\rVert_\infty$ for *every*
# $j$: $\pi_1$ is near uniform on a random subset of the actions, and the $\pi_j$ are peaked
# Dirichlet draws, with $m$ from 2 to 6 and $d$ from 20 to 150. If the proposition were right, the
# maximising $\hat w_1$ would be close to 1 in all of them.

# %%
found = []
while len(found) < 100:
    d, m = int(rng.integers(20, 150)), int(rng.integers(2, 7))
    support = rng.choice(d, size=int(rng.integers(d // 4, d)), replace=False)
    p1 = np.zeros(d)
    p1[support] = rng.dirichlet(100 * np.ones(len(support)))
    P = np.vstack([p1, rng.dirichlet(0.1 * np.ones(d), size=m - 1)])
    if (P[0].max() / P[1:].max(axis=1)).max() > 0.25:
        continue
    wv, h, gap = max_entropy_weights(P, starts=1, seed=len(found))
    assert gap < 1e-7
    found.append((wv[0], m, d))
w1_found = np.array([f[0] for f in found])
print(f"random search: min w1* = {w1_found.min():.3f}, median = {np.median(w1_found):.3f}, "
      f"fraction with w1* < 0.9: {np.mean(w1_found < 0.9):.2f}")
assert w1_found.min() < 0.9

# %% [markdown]
# ## 6. What is true instead
#
# **(T1) Exact vertex criterion** (from §2). All attention on $\pi_1$ maximises the entropy if and
# only if $\mathrm{CE}(\pi_j\Vert\pi_1) \le H(\pi_1)$ for all $j$. For $m = 2$ and $\pi_1 \ne \pi_2$
# the maximiser is unique, because $H$ is strictly concave along the segment (§2). We check the
# criterion against the certified solver on random problems, skipping near-ties (margin
# $< 10^{-3}$), where the answer depends on the solver's tolerance:

# %%
agree = 0
for trial in range(200):
    d, m = int(rng.integers(3, 25)), int(rng.integers(2, 6))
    t = rng.uniform(0, 0.6)
    p1 = (1 - t) / d + t * rng.dirichlet(np.ones(d))              # often close to uniform
    P = np.vstack([p1, rng.dirichlet(rng.choice([0.3, 1.0, 3.0]) * np.ones(d), size=m - 1)])
    margin = (cross_entropies(P[1:], P[0]) - entropy(P[0])).max()
    if abs(margin) < 1e-3:
        continue
    wv, h, gap = max_entropy_weights(P, starts=2, seed=trial)
    assert gap < 1e-7
    vertex_optimal = entropy(P[0]) >= h - 1e-9
    assert vertex_optimal == (margin <= 0), (trial, margin, h - entropy(P[0]))
    agree += 1
print(f"(T1) vertex criterion agrees with the solver on {agree} problems")

# %% [markdown]
# **(T2) If the uniform distribution is reachable** (so step (i) holds), then every maximiser has
# $\sum_j \hat w_j\pi_j = u$, hence $\hat w_j \pi_j \le u$ entrywise and
# $$\hat w_j \le \frac{1}{d\,\lVert\pi_j\rVert_\infty},\qquad
# \hat w_1 \ge 1 - \sum_{j\ge2} \frac{1}{d\,\lVert\pi_j\rVert_\infty} \ge
# 1 - \sum_{j\ge2}\frac{\lVert\pi_1\rVert_\infty}{\lVert\pi_j\rVert_\infty}.$$
# The last step uses $d\lVert\pi_1\rVert_\infty\ge1$ (Prop. A.1). So for a *fixed* number of
# policies, and when the uniform policy is reachable, the paper's conclusion does hold: the ratios
# go to 0 and $\hat w_1\to1$. On counterexample B the first bound is tight
# ($1 - 90/100 = 0.1 = \hat w_1^\star$). There the ratios sum to 9, so the ratio form says
# nothing. What matters is the *sum* of the ratios, not their maximum.

# %%
for trial in range(200):
    d, m = int(rng.integers(3, 30)), int(rng.integers(2, 7))
    P, w_true = reachable_problem(d, m, rng)
    wv, h, gap = max_entropy_weights(P, starts=1, seed=trial)
    assert gap < 1e-7 and h > np.log(d) - 1e-7
    norms = P.max(axis=1)
    # test the bound on the solver's maximiser and on the weights the problem was built from
    for cand in (w_true, wv):
        assert np.all(cand <= 1.0 / (d * norms) + 1e-6)
        assert cand[0] >= 1 - (1.0 / (d * norms[1:])).sum() - 1e-6
        assert cand[0] >= 1 - (norms[0] / norms[1:]).sum() - 1e-6
    assert np.all(w_true <= 1.0 / (d * norms) + 1e-12)
bound_b = 1 - (1.0 / (d_b * P_b[1:].max(axis=1))).sum()
ratio_sum_b = (P_b[0].max() / P_b[1:].max(axis=1)).sum()
assert abs(bound_b - 0.1) < 1e-12 and abs(w_b[0] - bound_b) < 1e-5 and abs(ratio_sum_b - 9) < 1e-9
print("(T2) holds on 200 reachable problems; tight on counterexample B")

# %% [markdown]
# **(T3) The general, quantitative version.** Measure how far $\pi_1$ is from uniform by
# $\eta = d\lVert\pi_1\rVert_\infty - 1 \ge 0$ ($\eta = 0$ iff $\pi_1 = u$). Measure how far the
# *other* policies stay from uniform by $\rho = \min_{q\in\mathrm{conv}\{\pi_2,\dots,\pi_m\}}\lVert q - u\rVert_1$.
# Then every maximiser, and indeed every $\hat w$ with $H(p(\hat w))\ge H(\pi_1)$, satisfies
# $$ (1-\hat w_1)\,\rho \;\le\; \sqrt{2\ln(1+\eta)} + 2\eta .$$
# *Proof.* $H(p)\ge H(\pi_1)\ge -\ln\lVert\pi_1\rVert_\infty = \ln d - \ln(1+\eta)$ by $(\ast)$, so
# $\mathrm{KL}(p\Vert u)\le\ln(1+\eta)$, and Pinsker gives $\lVert p-u\rVert_1 \le \sqrt{2\ln(1+\eta)}$.
# Also $\lVert\pi_1-u\rVert_1 = 2\sum_i(\pi_{1,i}-1/d)_+ \le 2\eta$. Writing
# $p - u = \hat w_1(\pi_1-u) + (1-\hat w_1)(q-u)$ with $q$ in the hull gives the claim. $\square$
#
# So $\hat w_1\to1$ when $\pi_1\to u$ **in absolute terms** ($d\lVert\pi_1\rVert_\infty\to1$) and
# the others' hull stays away from $u$ ($\rho>0$ fixed). Counterexample A breaks the first
# condition ($\eta = d/K - 1$ is large) and C breaks the second ($\rho = 0$). We compute $\rho$ by
# linear programming and test the inequality on random problems, many of them with $\pi_1$ close to
# uniform:

# %%
def hull_l1_distance_to_uniform(Q):
    """min over the convex hull of the rows of Q of ||q - u||_1, as a linear program."""
    k, d = Q.shape
    # variables: lambda (k), s (d); minimise sum s with -s <= lambda @ Q - u <= s, lambda in simplex
    c = np.concatenate([np.zeros(k), np.ones(d)])
    A_ub = np.block([[Q.T, -np.eye(d)], [-Q.T, -np.eye(d)]])
    b_ub = np.concatenate([np.full(d, 1.0 / d), np.full(d, -1.0 / d)])
    A_eq = np.concatenate([np.ones(k), np.zeros(d)])[None]
    res = so.linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0], bounds=[(0, None)] * (k + d))
    assert res.status == 0
    return res.fun


def t3_bound(P):
    eta = len(P[0]) * P[0].max() - 1
    return np.sqrt(2 * np.log1p(eta)) + 2 * eta, hull_l1_distance_to_uniform(P[1:])


assert hull_l1_distance_to_uniform(P_c[1:]) < 1e-9          # C: rho = 0, so (T3) says nothing
tightest = 0.0
for trial in range(150):
    d, m = int(rng.integers(3, 20)), int(rng.integers(2, 6))
    t = 10 ** rng.uniform(-4, -0.3)
    p1 = (1 - t) / d + t * rng.dirichlet(np.ones(d))
    P = np.vstack([p1, rng.dirichlet(rng.choice([0.2, 1.0]) * np.ones(d), size=m - 1)])
    wv, h, gap = max_entropy_weights(P, starts=1, seed=trial)
    assert gap < 1e-7 and h >= entropy(P[0]) - 1e-12
    rhs, rho = t3_bound(P)
    assert (1 - wv[0]) * rho <= rhs + 1e-9
    if rhs > 0:
        tightest = max(tightest, (1 - wv[0]) * rho / rhs)
print(f"(T3) holds on 150 random problems; largest lhs/rhs = {tightest:.3f}")

# %% [markdown]
# ### Picture: the maximising weight against the distance of $\pi_1$ from uniform
#
# Left: $\pi_1(t) = (1-t)\,u + t\,q$ moves from uniform ($t=0$) toward a random $q$, against one or
# two fixed random knowledge policies ($d = 8$). The maximising $\hat w_1$ is 1 at $t = 0$ and then
# falls. The dotted lines are the (T3) lower bounds. Right: counterexample A. The paper predicts
# $\hat w_1 \to 1$ as the ratio of infinity norms goes to 0; the truth is flat ($N = K^2$) or goes
# to 0 ($N = K^4$).

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
ts = np.linspace(0, 1, 26)
colors = ["C0", "C1", "C2"]
for c_idx, m in enumerate([2, 2, 3]):
    local = np.random.default_rng(100 + c_idx)
    dd_, q = 8, local.dirichlet(np.ones(8))
    others = local.dirichlet(0.5 * np.ones(dd_), size=m - 1)
    w_curve, bound_curve = [], []
    for t in ts:
        P = np.vstack([(1 - t) / dd_ + t * q, others])
        wv, h, gap = max_entropy_weights(P, starts=1)
        assert gap < 1e-7
        rhs, rho = t3_bound(P)
        w_curve.append(wv[0])
        bound_curve.append(max(0.0, 1 - rhs / rho))
        assert wv[0] >= 1 - rhs / rho - 1e-9
    assert abs(w_curve[0] - 1) < 1e-6
    axes[0].plot(ts, w_curve, color=colors[c_idx], label=f"m = {m}, draw {c_idx}")
    axes[0].plot(ts, bound_curve, ":", color=colors[c_idx])
axes[0].set(xlabel="t  (pi_1 = (1-t) u + t q)", ylabel="maximising w_1", ylim=(-0.02, 1.02),
            title="w_1* = 1 at t = 0, then falls; dotted: bound (T3)")
axes[0].legend()
Ks = np.array([4, 8, 16, 32, 64, 128])
for Nfun, lab in [(lambda k: k ** 2, "N = K^2"), (lambda k: k ** 4, "N = K^4")]:
    r = 2.0 / Ks
    wstar = np.array([float(w_star_expr.subs({K: int(k), N: int(Nfun(k))})) for k in Ks])
    axes[1].plot(r, wstar, "o-", label=lab)
axes[1].set_xscale("log")
axes[1].set_xticks(2.0 / Ks, [f"{v:.3g}" for v in 2.0 / Ks])
axes[1].minorticks_off()
axes[1].axhline(1.0, color="gray", ls="--", label="paper: w_1 -> 1")
axes[1].set(xlabel="||pi_1||_inf / ||pi_2||_inf", ylabel="maximising w_1", ylim=(-0.02, 1.05),
            title="Counterexample A (m = 2)")
axes[1].invert_xaxis()
axes[1].legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# ## 7. The remedy of Sec. 4.4 and the library
#
# KIAN replaces each $\pi_{g_j}$ by $\mathrm{softmax}(\beta_{g_j}\pi_{g_j})$ (eq. 5). The text says
# that a smaller $\beta$ gives a more uniform, higher-entropy distribution. For
# $p(\beta)=\mathrm{softmax}(\beta x)$ one has $\frac{dH}{d\beta} = -\beta\,\mathrm{Var}_{p}(x)$, so
# $H$ is non-increasing in $\beta \ge 0$ and equals $\ln d$ at $\beta = 0$. SymPy checks the
# derivative for $d = 3$, and numpy checks monotonicity on random policies. Because
# $\pi_{g_j}\in[0,1]^d$, $\lVert\mathrm{softmax}(\beta\pi_{g_j})\rVert_\infty \le e^\beta/(e^\beta+d-1)$:
# a modest $\beta$ keeps a knowledge policy close to uniform.

# %%
beta = sp.symbols("beta", positive=True)
x = sp.symbols("x1:4", real=True)
Z = sum(sp.exp(beta * xi) for xi in x)
probs = [sp.exp(beta * xi) / Z for xi in x]
for pk, xi in zip(probs, x):                      # ln softmax = beta x - ln Z
    assert sp.simplify(sp.expand_log(sp.log(pk), force=True) - (beta * xi - sp.log(Z))) == 0
H_beta = -sum(pk * (beta * xi - sp.log(Z)) for pk, xi in zip(probs, x))
mean_x = sum(pk * xi for pk, xi in zip(probs, x))
var_x = sum(pk * xi ** 2 for pk, xi in zip(probs, x)) - mean_x ** 2
assert sp.simplify(sp.diff(H_beta, beta) + beta * var_x) == 0
for trial in range(200):
    d = int(rng.integers(2, 20))
    pg = rng.dirichlet(rng.choice([0.1, 1.0]) * np.ones(d))
    betas = np.linspace(0, 30, 121)
    Sm = np.exp(betas[:, None] * pg[None])
    Sm /= Sm.sum(axis=1, keepdims=True)
    Hs = np.array([entropy(s) for s in Sm])
    assert abs(Hs[0] - np.log(d)) < 1e-12 and np.all(np.diff(Hs) <= 1e-12)
    assert np.all(Sm.max(axis=1) <= np.exp(betas) / (np.exp(betas) + d - 1) + 1e-12)
print("dH/dbeta = -beta Var_p(x): entropy of softmax(beta pi) decreases in beta (verified)")

# %% [markdown]
# **The library's fusion.** `kgrl_min.actors.kian.fuse_discrete` implements eq. 3
# (`beta=None`) and eq. 5. On random inputs we check that it matches the equations written out by
# hand, that its output is a probability simplex, and that with eq. 3 it reproduces the
# maximum-entropy mixture of counterexample A.

# %%
import sys
from pathlib import Path

import os

for root in [Path.cwd(), *Path.cwd().parents, *(Path(p) for p in os.environ.get("KGRL_ROOT", "").split(os.pathsep) if p)]:
    if (root / "kgrl_min" / "actors" / "kian.py").exists():
        sys.path.insert(0, str(root))
        break
import torch  # noqa: E402
from kgrl_min.actors.kian import fuse_discrete  # noqa: E402

torch.manual_seed(0)
for trial in range(50):
    B, Kn, A = int(rng.integers(1, 6)), int(rng.integers(1, 5)), int(rng.integers(2, 9))
    inner = torch.softmax(torch.randn(B, A, dtype=torch.float64) * 3, -1)
    know = torch.softmax(torch.randn(B, Kn, A, dtype=torch.float64) * 3, -1)
    if trial % 5 == 0:                                   # degenerate: one-hot knowledge, one-hot weights
        know = torch.nn.functional.one_hot(torch.randint(A, (B, Kn)), A).double()
    w_hat = torch.softmax(torch.randn(B, 1 + Kn, dtype=torch.float64) * (10 if trial % 3 == 0 else 1), -1)
    betas_t = torch.rand(B, Kn, dtype=torch.float64) * 20
    for bt in (None, betas_t):
        out = fuse_discrete(inner, know, w_hat, bt)
        kp = know if bt is None else torch.softmax(bt[..., None] * know, -1)
        by_hand = w_hat[:, :1] * inner + sum(w_hat[:, 1 + j, None] * kp[:, j] for j in range(Kn))
        assert out.shape == (B, A) and torch.allclose(out, by_hand, atol=1e-12)
        assert torch.all(out >= 0) and torch.allclose(out.sum(-1), torch.ones(B, dtype=torch.float64))
P_lib = torch.tensor(counterexample_a(20, 400))
w_lib = torch.tensor([[w_a, 1 - w_a]], dtype=torch.float64)
fused = fuse_discrete(P_lib[:1], P_lib[1:][None], w_lib).numpy()[0]
assert abs(entropy(fused) - np.log(60)) < 1e-12
print("kgrl_min fuse_discrete: eq. 3 and eq. 5 match, outputs are simplices")

# %% [markdown]
# ## Verdict
#
# * **Proposition A.1** (uniform vs non-uniform infinity norm): **holds as stated.** Its
#   paraphrase in the main text ("more uniform, hence smaller infinity norm") is false for entropy
#   ($[.5,.5,0,0]$ vs $[.6,.133,.133,.133]$). Only $-\ln\lVert\pi\rVert_\infty\le H(\pi)$ holds.
# * **Proposition 4.1: false as stated.**
#   - A ($m=2$): ratio of infinity norms $0.1$, yet $\hat w_1^\star = 1/3$ (and $\to 0$ for
#     $N=K^4$).
#   - B ($m=91$, uniform reachable): every ratio $0.1$, $\hat w_1^\star = 0.1$.
#   - C: $\pi_1$ exactly uniform, and $\hat w_1 = 0$ is a maximiser too.
#
#   In the proof, step (i) (the maximum is uniform) fails whenever the uniform distribution is
#   outside the hull of the policies. Step (iii)'s "without loss of generality" is not, and step (v)
#   compares the wrong entries.
# * **Corrected statements (verified above):**
#   - (T1) $\hat w=e_1$ is optimal iff $\mathrm{CE}(\pi_j\Vert\pi_1)\le H(\pi_1)$ for all $j$.
#   - (T2) With the uniform distribution reachable, $\hat w_1\ge 1-\sum_{j\ge2}\lVert\pi_1\rVert_\infty/\lVert\pi_j\rVert_\infty$:
#     the paper's conclusion for a fixed number of policies.
#   - (T3) In general, $(1-\hat w_1)\rho\le\sqrt{2\ln(1+\eta)}+2\eta$: $\hat w_1\to1$ when
#     $d\lVert\pi_1\rVert_\infty\to1$ and the other policies' hull stays at $L_1$ distance
#     $\rho>0$ from uniform.
#
#   The qualitative message survives in that form: maximising entropy favours a policy that is
#   close to uniform in absolute terms.

# %%
verdicts = {"Prop. A.1": "holds as stated", "Prop. 4.1": "false as stated"}
assert w_a < 0.34 and abs(w_b[0] - 0.1) < 1e-5          # counterexamples A and B
assert agree > 150 and tightest <= 1.0                  # (T1) and (T3) checked
print(verdicts)
