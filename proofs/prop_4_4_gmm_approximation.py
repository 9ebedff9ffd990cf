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
# # Proposition 4.4: approximating the probability of a Gaussian-mixture action
#
# **The idea.** Continuous KIAN samples an action in two stages. It first picks a policy
# $e$ with the weights. It then takes $a_t = a_{t,in}\sim\pi_{in}$ if $e = in$, or
# $a_t = \mu_{t,g_j}$ (the knowledge policy's mean) if $e = g_j$. For the entropy term
# it needs a probability of $a_t$. The exact one is the mixture density (eq. 9 in the
# paper, called *exact* below)
# $$\pi^{\rm exact}(a_t) = \hat w_{in}\pi_{in}(a_t)
# + \textstyle\sum_j\hat w_{g_j}\pi_{g_j}(a_t).$$
# KIAN uses instead (eq. 8, called *KIAN* below)
# $$\pi^{\rm KIAN}(a_t) = \hat w_{in}\pi_{in}(a_{t,in})
# + \textstyle\sum_j\hat w_{g_j}\pi_{g_j}(\mu_{t,g_j}),$$
# which does not even depend on which action was picked. Proposition 4.4 justifies this
# through a mixture of uniforms, all centred at $\mu_{in}$ (eq. 10, called *recentred*
# below):
# $$\tilde\pi(a) = \hat w_{in}\,\mathcal U(a;\mu_{in}\pm\gamma_{in})
# + \textstyle\sum_j \hat w_{g_j}\,\mathcal U(a;\mu_{in}\pm\gamma_{g_j}),
# \qquad \gamma = 1/(2\,\text{peak density}) = \sigma\sqrt{p/2}.$$
#
# **Proposition 4.4 (as written, 1-D).** If for all $j$
# (I1) $|\mu_{in}-\mu_{g_j}| < \min\{\gamma_{in},\gamma_{g_j}\}$,
# (I2) $|a_{in}-\mu_{in}|<\min\{\gamma_{in},\gamma_{g_j}\}$,
# (I3) $|a_{in}-\mu_{g_j}|<\gamma_{g_j}$,
# then $\pi^{\rm exact}(a_t)$ for an action sampled from KIAN "can be approximated by"
# $\tilde\pi(a_t)$, and *$\pi^{\rm KIAN}$ is a lower bound of $\tilde\pi$*.
#
# **The proof.** (a) By the KL lemma, $\hat\pi$ (uniforms centred at their *own* means)
# is within $p/12$ nats of the exact mixture. (b) For every
# $a_t\in\{a_{in},\mu_{g_1},\dots,\mu_{g_n}\}$ each uniform in $\hat\pi$ and in
# $\tilde\pi$ evaluates to its full height $1/(2\gamma)$, so
# $\hat\pi(a_t) = \tilde\pi(a_t) = \sum\hat w/(2\gamma)$. (c) Since
# $\pi_{in}(a_{in})\le\pi_{in}(\mu_{in}) = 1/(2\gamma_{in})$,
# $\pi^{\rm KIAN}\le\tilde\pi(a_t)$.
#
# Result: **false as stated** for $n\ge2$ knowledge policies: step (b) fails at
# $a_t=\mu_{g_k}$, and the lower bound fails with it. It **holds for $n=1$**, or for any
# $n$ with (I1) strengthened. There a direct argument also gives what the proposition is
# really after: two-sided bounds on $\pi^{\rm KIAN}/\pi^{\rm exact}$. The first claim
# ("approximated by") is only true pointwise at the sampled actions; as densities,
# $\tilde\pi$ can be far from the mixture.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # noqa: F401

import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from scipy.special import erf, logsumexp

from kgrl_min import budget
from kgrl_min.plotting import book_style, show
from proofs._evidence import Claims, say

book_style()
rng = np.random.default_rng(budget.seed(20230405))  # KGRL_SEED_OFFSET: other draws
HALF = np.sqrt(np.pi / 2)            # gamma = HALF * sigma
EVIDENCE = Claims()  # every check, by claim (proofs/_evidence.py)
record, verdict = EVIDENCE.record, EVIDENCE.verdict
for paper_claim in ("Prop. 4.4 (lower bound)", "proof step (b)"):
    EVIDENCE.claim(paper_claim, paper=True)
R = sp.Rational

# The corrected statements' constants, in one place (the checks below use these).
C1_LOW, C1_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi / 4)     # n = 1
C2_LOW, C2_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi)         # any n, strengthened (I1)


def npdf(xx, m, sd):
    return np.exp(-0.5 * ((xx - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


def unif(xx, centre, halfwidth):
    return (np.abs(xx - centre) < halfwidth) / (2 * halfwidth)


class Problem:
    """One state: inner N(mu_in, s_in^2), knowledge N(mu_g[j], s_g[j]^2), weights w
    (inner first), and the inner sample a_in."""

    def __init__(self, mu_in, s_in, mu_g, s_g, w, a_in):
        self.mu_in, self.s_in, self.a_in = float(mu_in), float(s_in), float(a_in)
        self.mu_g, self.s_g, self.w = (np.asarray(v, dtype=float)
                                       for v in (mu_g, s_g, w))
        self.g_in, self.g_g = HALF * self.s_in, HALF * self.s_g

    def actions(self):                         # the actions KIAN can output
        return np.concatenate([[self.a_in], self.mu_g])

    def exact(self, a):                        # the true mixture density at a
        return (self.w[0] * npdf(a, self.mu_in, self.s_in)
                + (self.w[1:] * npdf(a, self.mu_g, self.s_g)).sum())

    def kian(self):                            # eq. 8, the same for every action
        return (self.w[0] * npdf(self.a_in, self.mu_in, self.s_in)
                + (self.w[1:] / (np.sqrt(2 * np.pi) * self.s_g)).sum())

    def recentred(self, a):                    # eq. 10: all uniforms centred at mu_in
        return (self.w[0] * unif(a, self.mu_in, self.g_in)
                + (self.w[1:] * unif(a, self.mu_in, self.g_g)).sum())

    def own_centred(self, a):                  # the lemma's pi_hat: own means
        return (self.w[0] * unif(a, self.mu_in, self.g_in)
                + (self.w[1:] * unif(a, self.mu_g, self.g_g)).sum())

    def full_height(self):                     # sum_e w_e / (2 gamma_e)
        return self.w[0] / (2 * self.g_in) + (self.w[1:] / (2 * self.g_g)).sum()

    def hypotheses(self, strengthened=False):
        """(I1), (I2), (I3) as three booleans ((I1) optionally strengthened)."""
        mins = np.minimum(self.g_in, self.g_g)
        lim1 = min(self.g_in, self.g_g.min()) if strengthened else mins
        i1 = np.abs(self.mu_in - self.mu_g) < lim1
        i2 = abs(self.a_in - self.mu_in) < mins
        i3 = np.abs(self.a_in - self.mu_g) < self.g_g
        return bool(np.all(i1)), bool(np.all(i2)), bool(np.all(i3))

    def inequalities(self, strengthened=False):
        return all(self.hypotheses(strengthened))


class Exact(Problem):
    """The same state in exact numbers (SymPy): every hypothesis and density below is
    computed from these fields, and ``floats()`` is the same state as a Problem."""

    def __init__(self, mu_in, s_in, mu_g, s_g, w, a_in):
        self.mu_in, self.s_in, self.a_in = (sp.sympify(v) for v in (mu_in, s_in, a_in))
        self.mu_g, self.s_g, self.w = ([sp.sympify(x) for x in v]
                                       for v in (mu_g, s_g, w))
        self.g_in = self.s_in * sp.sqrt(sp.pi / 2)
        self.g_g = [sd * sp.sqrt(sp.pi / 2) for sd in self.s_g]

    def floats(self):
        return Problem(float(self.mu_in), float(self.s_in),
                       [float(v) for v in self.mu_g], [float(v) for v in self.s_g],
                       [float(v) for v in self.w], float(self.a_in))

    def actions(self):
        return [self.a_in, *self.mu_g]

    def exact(self, a):
        return self.w[0] * npdf_sym(a, self.mu_in, self.s_in) + sum(
            wj * npdf_sym(a, m, sd)
            for wj, m, sd in zip(self.w[1:], self.mu_g, self.s_g))

    def kian(self):
        return self.w[0] * npdf_sym(self.a_in, self.mu_in, self.s_in) + sum(
            wj / (sp.sqrt(2 * sp.pi) * sd) for wj, sd in zip(self.w[1:], self.s_g))

    def recentred(self, a):
        return sum(wj / (2 * g) for wj, g in zip(self.w, [self.g_in, *self.g_g])
                   if bool(abs(a - self.mu_in) < g))

    def full_height(self):
        return sum(wj / (2 * g) for wj, g in zip(self.w, [self.g_in, *self.g_g]))

    def hypotheses(self, strengthened=False):
        """(I1), (I2), (I3), each comparison of closed-form numbers decided by SymPy."""
        lims = [sp.Min(self.g_in, g) for g in self.g_g]
        lim1 = [sp.Min(self.g_in, *self.g_g)] * len(self.g_g) if strengthened else lims
        i1 = all(bool(abs(self.mu_in - m) < lim) for m, lim in zip(self.mu_g, lim1))
        i2 = all(bool(abs(self.a_in - self.mu_in) < lim) for lim in lims)
        i3 = all(bool(abs(self.a_in - m) < g) for m, g in zip(self.mu_g, self.g_g))
        return i1, i2, i3


def npdf_sym(v, m, sd):
    return sp.exp(-(v - m) ** 2 / (2 * sd ** 2)) / (sp.sqrt(2 * sp.pi) * sd)


# %% [markdown]
# ## 1. The symbolic facts the proofs use
#
# * the height of $\mathcal U(\mu\pm\gamma)$ equals the Gaussian's peak:
#   $1/(2\gamma) = \mathcal N(\mu;\mu,\sigma^2)$;
# * the peak is the maximum:
#   $\mathcal N(a)/\mathcal N(\mu) = e^{-(a-\mu)^2/(2\sigma^2)}$;
# * **(G1)** writing $a - \mu = t\gamma$, the ratio is $e^{-p t^2/4}$: within the
#   interval ($\lvert t\rvert < 1$) the Gaussian stays above $e^{-p/4}\approx0.456$ of
#   its peak;
# * **(G2)** writing $a - \mu = 2t\gamma$, the ratio is $e^{-p t^2}$: within $2\gamma$
#   it stays above $e^{-p}\approx0.043$ of its peak.

# %%
a, m_ = sp.symbols("a mu", real=True)
s = sp.symbols("sigma", positive=True)
tt = sp.symbols("t", real=True)


def N(xx):
    return sp.exp(-(xx - m_) ** 2 / (2 * s ** 2)) / sp.sqrt(2 * sp.pi * s ** 2)


gam = s * sp.sqrt(sp.pi / 2)
record("(G)", "step", "1/(2 gamma) = peak", sp.simplify(1 / (2 * gam) - N(m_)) == 0)
record("(G)", "step", "N(a)/N(mu) = exp(-(a - mu)^2 / (2 sigma^2))",
       sp.simplify(N(a) / N(m_) - sp.exp(-(a - m_) ** 2 / (2 * s ** 2))) == 0)
record("(G)", "step", "(G1) N(mu + t gamma)/N(mu) = exp(-pi t^2/4)",
       sp.simplify(N(m_ + tt * gam) / N(m_) - sp.exp(-sp.pi * tt ** 2 / 4)) == 0)
record("(G)", "step", "(G2) N(mu + 2 t gamma)/N(mu) = exp(-pi t^2)",
       sp.simplify(N(m_ + 2 * tt * gam) / N(m_) - sp.exp(-sp.pi * tt ** 2)) == 0)

# %% [markdown]
# ## 2. Random problems that satisfy (I1)–(I3)
#
# The sampler draws $\sigma$'s over two orders of magnitude and means up to and a little
# past the edges of the (I1) windows (the adversarial region), then $a_{in}$, and keeps
# a draw only if `Problem.hypotheses` (the one predicate every check below uses) says
# that (I1)–(I3) hold. By translation invariance $\mu_{in} = 0$.

# %%
def sample_problem(n, gen, edge=False, strengthened=False):
    while True:
        s_in = np.exp(gen.uniform(-1.5, 1.5))
        s_g = np.exp(gen.uniform(-1.5, 1.5, n))
        g_in, g_g = HALF * s_in, HALF * s_g
        lim = (np.minimum(g_in, g_g) if not strengthened
               else np.full(n, min(g_in, g_g.min())))
        frac = 1.02 * (gen.beta(8, 1, n) if edge else gen.uniform(0, 1, n))
        mu_g = gen.choice([-1, 1], n) * frac * lim
        a_lim = 1.02 * np.minimum(g_in, g_g).min()
        w = gen.dirichlet(gen.choice([0.2, 1.0, 5.0]) * np.ones(n + 1))
        for _ in range(50):
            a_in = gen.uniform(-a_lim, a_lim)
            pb = Problem(0.0, s_in, mu_g, s_g, w, a_in)
            if pb.inequalities(strengthened):
                return pb


problems = {n: [sample_problem(n, rng, edge=(k % 2 == 0)) for k in range(200)]
            for n in (1, 2, 3, 4)}

# %% [markdown]
# ## 3. Step (b): "every uniform is at full height at every sampled action"
#
# For $a_t = a_{in}$ this follows from (I2) and (I3), for any $n$. For $a_t=\mu_{g_k}$
# it needs $\lvert\mu_{g_k}-\mu_{g_j}\rvert<\gamma_{g_j}$ (own-centred) and
# $\lvert\mu_{g_k}-\mu_{in}\rvert<\gamma_{g_j}$ (recentred) for **every** $j$. (I1) only
# gives these for $j = k$. We count failures:

# %%
def step_b_holds(pb, actions=None):
    full = pb.full_height()
    return all(abs(pb.recentred(at) - full) < 1e-12
               and abs(pb.own_centred(at) - full) < 1e-12
               for at in (pb.actions() if actions is None else actions))


fail_rate = {}
for n, ps in problems.items():
    record("proof step (b) at a_in", "numeric", f"n = {n}",
           all(step_b_holds(p, [p.a_in]) for p in ps))
    fail_rate[n] = np.mean([not step_b_holds(p) for p in ps])
    print(f"n = {n}: step (b) fails at some a_t = mu_gk in {fail_rate[n]:.0%}")
# n = 1 never fails (it cannot: (I1)-(I3) give step (b)); for n >= 2 the rates over
# random draws are 0.52-0.82 at KGRL_SEED_OFFSET = 0..10, so "often" is checked as > 1/4
record("proof step (b)", "numeric", "never fails for n = 1, often for n >= 2",
       fail_rate[1] == 0 and min(fail_rate[2], fail_rate[3], fail_rate[4]) > 0.25)

# %% [markdown]
# ## 4. Counterexample to the lower bound ($n = 2$), exact
#
# $\mu_{in} = 0$, $\sigma_{in} = 1$, $a_{in} = 0$. Knowledge
# $g_1 = \mathcal N(\tfrac1{20}, \tfrac1{100})$ and $g_2 = \mathcal N(-1, 1)$, with
# $\hat w = (\tfrac15, \tfrac25, \tfrac25)$. Then
# $\gamma_{in} = \gamma_{g_2} = \sqrt{p/2}$ and $\gamma_{g_1} = \sqrt{p/2}/10$, and all
# three inequalities hold (SymPy decides each comparison of closed-form numbers). At
# $a_t = \mu_{g_2} = -1$ the narrow $g_1$ uniform, recentred at 0, is zero, so
# $\tilde\pi(-1) = (\tfrac15+\tfrac25)/\sqrt{2p}$, while eq. 8 counts $g_1$'s full peak:
# $\pi^{\rm KIAN} = (\tfrac15 + 4 + \tfrac25)/\sqrt{2p}$. The "lower bound" fails by the
# exact factor $23/3$.

# %%
cx_exact = Exact(mu_in=0, s_in=1, mu_g=[R(1, 20), -1], s_g=[R(1, 10), 1],
                 w=[R(1, 5), R(2, 5), R(2, 5)], a_in=0)
at_ = cx_exact.mu_g[1]                                    # a_t = mu_g2
kian_cx, recentred_cx = cx_exact.kian(), cx_exact.recentred(at_)
exact_cx = cx_exact.exact(at_)
record("Prop. 4.4 (lower bound)", "exact", "(I1)-(I3) hold (decided by SymPy)",
       all(cx_exact.hypotheses()))
record("Prop. 4.4 (lower bound)", "exact", "KIAN / recentred at mu_g2 = 23/3 exactly",
       sp.simplify(kian_cx / recentred_cx - R(23, 3)) == 0)
record("Prop. 4.4 (lower bound)", "exact", "KIAN > 8.8 x exact density",
       bool(kian_cx > R(88, 10) * exact_cx))
record("proof step (b)", "exact", "recentred(mu_g2) < full-height sum, (I1)-(I3) hold",
       bool(recentred_cx < cx_exact.full_height()) and all(cx_exact.hypotheses()))
cx = cx_exact.floats()
print(f"at a_t = -1: recentred {float(recentred_cx):.4f}, KIAN {float(kian_cx):.4f}, "
      f"exact {float(exact_cx):.4f}, own-centred {cx.own_centred(-1.0):.4f}")
record("Prop. 4.4 (lower bound)", "numeric", "the float model agrees",
       abs(cx.kian() - float(kian_cx)) < 1e-12 and abs(cx.recentred(-1.0)
                                                         - float(recentred_cx)) < 1e-12)

# %% [markdown]
# How often does the lower bound fail on random problems that satisfy the hypotheses?

# %%
lb_fail = {}
for n, ps in problems.items():
    lb_fail[n] = np.mean([any(p.kian() > p.recentred(at) + 1e-12 for at in p.actions())
                          for p in ps])
    print(f"n = {n}: KIAN > recentred at some sampled action in {lb_fail[n]:.0%}")
# rates over random draws at KGRL_SEED_OFFSET = 0..10: n = 2 0.39-0.50, n = 4 0.62-0.76
record("Prop. 4.4 (lower bound)", "numeric", "fails often for n >= 2, never for n = 1",
       lb_fail[1] == 0 and lb_fail[2] > 0.2 and lb_fail[4] > 0.4)

# %% [markdown]
# ## 5. What is true: corrected statements, proved
#
# **Lemma R.** If $0 < c < 1$, $B \ge 0$ and $x, y \in (cP, P]$, then
# $c < (x+B)/(y+B) < 1/c$. *Proof:* with $x = cP + \alpha$, $y = P - \beta$
# ($\alpha > 0$, $\beta \ge 0$), $(x + B) - c(y + B) = \alpha + c\beta + (1-c)B > 0$,
# and symmetrically. (Asserted below.)
#
# **(C1) $n = 1$, hypotheses as stated:**
# $e^{-p/4} < \pi^{\rm KIAN}/\pi^{\rm exact}(a_t) < e^{p/4}$ at both sampled actions.
# *Proof.* At $a_t = a_{in}$ the inner terms are equal and, by (I3) and (G1),
# $\pi_g(a_{in}) \in (e^{-p/4}P_g, P_g]$ against $\pi_g(\mu_g) = P_g$: Lemma R. At
# $a_t = \mu_g$ the knowledge terms are equal and, by (I1), (I2) and (G1), both
# $\pi_{in}(a_{in})$ and $\pi_{in}(\mu_g)$ lie in $(e^{-p/4}P_{in}, P_{in}]$: Lemma R.
# Also $\pi^{\rm KIAN} \le \tilde\pi(a_t)$ (every term is at most its peak). $\square$
#
# **Sharpness of (C1).** Both constants are limits of admissible families
# ($\sigma_{in} = \sigma_g = 1$, $\hat w = (1-\varepsilon, \varepsilon)$):
# $a_{in} = (1-\varepsilon)\gamma$, $\mu_g = 0$, $a_t = \mu_g$ gives
# $(1-\varepsilon)e^{-p(1-\varepsilon)^2/4} + \varepsilon \to e^{-p/4}$; $a_{in} = 0$,
# $\mu_g = (1-\varepsilon)\gamma$, $a_t = \mu_g$ gives the reciprocal form
# $\to e^{p/4}$. SymPy takes the limits, so the constants cannot be improved. The
# families' ratios are built from the instances (`Exact`), and their hypotheses are
# decided on the instances, by both the exact and the floating-point predicate.
#
# **The proof, where it is checked.** (G1) inside its window,
# $e^{-pt^2/4} = e^{-p/4}e^{pr/4}$ with $t^2 = 1 - r$, is asserted, and so is that Lemma
# R's $c$ is (G1) at the window's edge and the upper constant its reciprocal.
#
# **Each hypothesis is needed, and binds at its boundary.** For each of (I1), (I2),
# (I3) a one-parameter family crosses that hypothesis's boundary at $t = 1$ while the
# other two hold. The cell requires, exactly, the bounds for every $t < 1$ of a scan
# up to the boundary and their failure for every $t > 1$ of it, and records the
# instance $t = 101/100$ as a counterexample to (C1) without that hypothesis.

# %%
xx_, yy_, B_, P_, al_, be_, ka_ = sp.symbols("x y B P alpha beta kappa", positive=True)
cc = 1 / (1 + ka_)                                   # any c in (0, 1)
low_gap = ((xx_ + B_) - cc * (yy_ + B_)).subs({xx_: cc * P_ + al_, yy_: P_ - be_})
record("Lemma R", "step", "(x + B) - c (y + B) = alpha + c beta + (1 - c) B",
       sp.expand(low_gap - (al_ + cc * be_ + (1 - cc) * B_)) == 0)
record("Lemma R", "step", "alpha + c beta + (1 - c) B > 0",
       (al_ + cc * be_ + (1 - cc) * B_).is_positive)
up_gap = ((yy_ + B_) - cc * (xx_ + B_)).subs({xx_: P_ - be_, yy_: cc * P_ + al_})
record("Lemma R", "step", "and symmetrically for the upper bound",
       sp.expand(up_gap - (al_ + cc * be_ + (1 - cc) * B_)) == 0)
r_t = sp.symbols("r", positive=True)           # t^2 = 1 - r, 0 < r <= 1: |t| < 1
g1_t, g2_t = sp.exp(-sp.pi * tt ** 2 / 4), sp.exp(-sp.pi * tt ** 2)
record("(C1)", "step", "(G1) inside the window: e^(-pi t^2/4) = e^(-pi/4) e^(pi r/4)",
       sp.simplify(g1_t.subs(tt, sp.sqrt(1 - r_t)) - C1_LOW * sp.exp(sp.pi * r_t / 4))
       == 0 and (sp.pi * r_t / 4).is_positive and (-sp.pi * tt ** 2 / 4).is_nonpositive)
record("(C1)", "step", "Lemma R with c = (G1) at the window's edge; upper constant 1/c",
       sp.simplify(g1_t.subs(tt, 1) - C1_LOW) == 0
       and sp.simplify(C1_HIGH * C1_LOW - 1) == 0)

ep = sp.symbols("epsilon", positive=True)
gam1 = sp.sqrt(sp.pi / 2)                       # gamma of sigma = 1
fam_low = Exact(mu_in=0, s_in=1, mu_g=[0], s_g=[1],
                w=[1 - ep, ep], a_in=(1 - ep) * gam1)
fam_high = Exact(mu_in=0, s_in=1, mu_g=[(1 - ep) * gam1], s_g=[1], w=[1 - ep, ep],
                 a_in=0)
ratio_low = sp.simplify(fam_low.kian() / fam_low.exact(fam_low.mu_g[0]))
ratio_high = sp.simplify(fam_high.kian() / fam_high.exact(fam_high.mu_g[0]))
record("(C1)", "sharp", "lower family -> e^(-pi/4)",
       sp.simplify(sp.limit(ratio_low, ep, 0) - C1_LOW) == 0)
record("(C1)", "sharp", "upper family -> e^(pi/4)",
       sp.simplify(sp.limit(ratio_high, ep, 0) - C1_HIGH) == 0)
eps_num = R(1, 1000)
near_low, near_high = (Exact(f.mu_in, f.s_in, [m.subs(ep, eps_num) for m in f.mu_g],
                             f.s_g, [v.subs(ep, eps_num) for v in f.w],
                             f.a_in.subs(ep, eps_num)) for f in (fam_low, fam_high))
r_low, r_high = (float(r.subs(ep, eps_num)) for r in (ratio_low, ratio_high))
record("(C1)", "sharp", "the families satisfy (I1)-(I3) (exact and float predicates)",
       all(near_low.hypotheses()) and all(near_high.hypotheses())
       and near_low.floats().inequalities() and near_high.floats().inequalities()
       and abs(near_low.floats().kian() / near_low.floats().exact(0.0) - r_low) < 1e-12)


def c1_holds(inst):
    """(C1)'s conclusion at both sampled actions, decided exactly."""
    return all(bool(C1_LOW < inst.kian() / inst.exact(at) < C1_HIGH)
               and bool(inst.kian() <= inst.recentred(at)) for at in inst.actions())


# Where each hypothesis binds: a family that crosses its boundary at t = 1 while the
# other two hold. Inside (t < 1) the conclusion must hold; outside, this family must
# break it. Both predicates (exact and float) decide inside/outside, from the instance.
g_in3 = 3 * gam1                                 # gamma of sigma = 3
C1_FAMILIES = {
    "(I1)": lambda t: Exact(0, 1, [t * gam1], [3], [R(99, 100), R(1, 100)], 0),
    "(I2)": lambda t: Exact(0, 1, [0], [3], [R(99, 100), R(1, 100)], t * gam1),
    "(I3)": lambda t: Exact(0, 3, [-R(9, 10) * gam1], [1], [R(1, 100), R(99, 100)],
                            (t - R(9, 10)) * gam1),
}
T_SCAN = (R(1, 2), R(9, 10), R(99, 100), R(999, 1000), R(101, 100), R(11, 10), R(3, 2))
for k_h, (hyp_name, family) in enumerate(C1_FAMILIES.items()):
    for t_v in T_SCAN:
        inst = family(t_v)
        exact_h, float_h = inst.hypotheses(), inst.floats().hypotheses()
        inside = all(exact_h)
        record("(C1)", "numeric",
               f"{hyp_name} family, t = {t_v}: bounds hold iff (I1)-(I3) hold",
               exact_h == float_h and c1_holds(inst) == inside
               and all(h for j, h in enumerate(exact_h) if j != k_h)
               and exact_h[k_h] == bool(t_v < 1))
    just_out = family(R(101, 100))
    name_out = f"(C1) without {hyp_name}"
    record(name_out, "exact", "t = 101/100: the other two hold, a bound fails (exact)",
           not c1_holds(just_out)
           and [h for j, h in enumerate(just_out.hypotheses()) if j != k_h]
           == [True, True])
    EVIDENCE.needs("(C1)", hyp_name, name_out)
r_far = float(C1_FAMILIES["(I2)"](R(101, 100)).kian()
              / C1_FAMILIES["(I2)"](R(101, 100)).exact(0))
print(f"without (I2): a_in = 1.01 gamma_in, ratio {r_far:.4f} < {float(C1_LOW):.4f}")
lo_c1, hi_c1 = np.inf, 0.0
for p in problems[1]:
    for at in p.actions():
        rt, ex, ki = p.recentred(at), p.exact(at), p.kian()
        record("(C1)", "numeric", "bounds on random problems",
               ki <= rt + 1e-12 and float(C1_LOW) < ki / ex < float(C1_HIGH))
        lo_c1, hi_c1 = min(lo_c1, ki / ex), max(hi_c1, ki / ex)
print(f"(C1) n = 1: KIAN / exact in [{lo_c1:.3f}, {hi_c1:.3f}] on random problems;")
print(f"families at eps = 1e-3: {r_low:.4f}, {r_high:.4f}; "
      f"bounds {float(C1_LOW):.4f}, {float(C1_HIGH):.4f}")

# %% [markdown]
# **(C2) any $n$, with (I1) strengthened to**
# $\lvert\mu_{in}-\mu_{g_k}\rvert<\min\{\gamma_{in},\gamma_{g_1},\dots,\gamma_{g_n}\}$:
# $\pi^{\rm KIAN}\le\tilde\pi(a_t)$ and
# $e^{-p/4} < \pi^{\rm KIAN}/\pi^{\rm exact}(a_t) < e^{p}$.
# *Proof.* Every uniform of $\tilde\pi$ contains every sampled action, so
# $\tilde\pi(a_t) = \sum\hat w/(2\gamma) =: F$, and $\pi^{\rm KIAN} \le F$,
# $\pi^{\rm exact} \le F$. Lower: $\pi^{\rm KIAN} > e^{-p/4}F$ by (I2) and (G1), and
# $\pi^{\rm exact} \le F$. Upper: at $a_t = \mu_{g_k}$,
# $\lvert\mu_{g_k}-\mu_{g_j}\rvert \le \lvert\mu_{g_k}-\mu_{in}\rvert
# + \lvert\mu_{in}-\mu_{g_j}\rvert < 2\gamma_{g_j}$, so by (G2) every term of
# $\pi^{\rm exact}$ is $> e^{-p}$ of its peak: $\pi^{\rm exact} > e^{-p}F$; at
# $a_t = a_{in}$, (G1). $\square$ SymPy asserts (G2) inside its window and that the two
# constants are (G1) and the reciprocal of (G2) at the window's edge.
#
# **Sharpness of (C2)**: $n = 2$, all $\sigma = 1$, $\mu_{g_k} = (1-\varepsilon)\gamma$,
# $\mu_{g_j} = -(1-\varepsilon)\gamma$, $a_{in} = 0$,
# $\hat w = (\varepsilon, \varepsilon, 1 - 2\varepsilon)$, at $a_t = \mu_{g_k}$: the
# ratio is
# $$\frac{1}{\varepsilon e^{-p(1-\varepsilon)^2/4} + \varepsilon
# + (1-2\varepsilon)e^{-p(1-\varepsilon)^2}} \to e^{p}.$$
# The lower constant is approached by the (C1) family (it satisfies the strengthened
# (I1) too). **The strengthening is needed, and binds at its boundary:** with a narrow
# $g_1$ at $\mu_{in}$ and $\mu_{g_2} = t\gamma_{g_1}$, the original (I1)–(I3) hold for
# every $t$ of the scan, the strengthened (I1) exactly for $t < 1$, and for $t > 1$ the
# recentred uniform of $g_1$ misses $a_t = \mu_{g_2}$: the lower bound fails.
#
# **The proof's route through $\hat\pi$ fails even so.** Under the strengthened
# hypotheses $\tilde\pi$ is at full height at every sampled action, but the own-centred
# $\hat\pi$ of the KL lemma need not be: exact instance $n = 2$, all $\sigma = 1$,
# $\mu_{g_{1,2}} = \pm\tfrac9{10}\gamma$, $a_{in} = 0$, at $a_t = \mu_{g_1}$, where the
# uniform of $g_2$ (centred at $-\tfrac9{10}\gamma$) is zero.

# %%
record("(C2)", "step", "(G2) inside the window: e^(-pi t^2) = e^(-pi) e^(pi r)",
       sp.simplify(g2_t.subs(tt, sp.sqrt(1 - r_t))
                   - sp.exp(-sp.pi) * sp.exp(sp.pi * r_t))
       == 0 and (sp.pi * r_t).is_positive)
record("(C2)", "step", "constants: (G1) at the edge, 1 / (G2) at the edge",
       sp.simplify(g1_t.subs(tt, 1) - C2_LOW) == 0
       and sp.simplify(C2_HIGH * g2_t.subs(tt, 1) - 1) == 0)
fam_c2 = Exact(0, 1, [(1 - ep) * gam1, -(1 - ep) * gam1], [1, 1],
               [ep, ep, 1 - 2 * ep], 0)
ratio_c2 = sp.simplify(fam_c2.kian() / fam_c2.exact(fam_c2.mu_g[0]))
record("(C2)", "sharp", "upper family -> e^pi",
       sp.simplify(sp.limit(ratio_c2, ep, 0) - C2_HIGH) == 0)
record("(C2)", "sharp", "lower family -> e^(-pi/4)",
       sp.simplify(sp.limit(ratio_low, ep, 0) - C2_LOW) == 0)
near_c2 = Exact(0, 1, [m.subs(ep, eps_num) for m in fam_c2.mu_g], [1, 1],
                [v.subs(ep, eps_num) for v in fam_c2.w], 0)
r_c2 = float(ratio_c2.subs(ep, eps_num))
record("(C2)", "sharp", "the families satisfy the strengthened hypotheses",
       all(near_c2.hypotheses(strengthened=True)) and all(
           near_low.hypotheses(strengthened=True))
       and near_c2.floats().inequalities(strengthened=True))


def c2_holds(inst):
    """(C2)'s conclusion at every sampled action, decided exactly."""
    return all(bool(C2_LOW < inst.kian() / inst.exact(at) < C2_HIGH)
               and bool(inst.kian() <= inst.recentred(at)) for at in inst.actions())


def c2_family(t):                                # narrow g1 at mu_in, g2 at t gamma_g1
    return Exact(0, 1, [0, t * gam1 / 10], [R(1, 10), 1], [R(1, 5), R(2, 5), R(2, 5)],
                 0)


for t_v in T_SCAN:
    inst = c2_family(t_v)
    exact_h = inst.hypotheses(strengthened=True)
    record("(C2)", "numeric",
           f"strengthened (I1) family, t = {t_v}: bounds hold iff it holds",
           exact_h == inst.floats().hypotheses(strengthened=True)
           and all(inst.hypotheses()) and c2_holds(inst) == all(exact_h)
           and exact_h[0] == bool(t_v < 1))
record("(C2) without the strengthened (I1)", "exact",
       "t = 101/100: (I1)-(I3) as stated hold, KIAN > recentred at mu_g2",
       all(c2_family(R(101, 100)).hypotheses())
       and not c2_holds(c2_family(R(101, 100))))
EVIDENCE.needs("(C2)", "the strengthened (I1)", "(C2) without the strengthened (I1)")
own_cx = Exact(0, 1, [R(9, 10) * gam1, -R(9, 10) * gam1], [1, 1],
               [R(1, 3), R(1, 3), R(1, 3)], 0)
own_at = own_cx.mu_g[0]
own_height = sum(wj / (2 * g)                    # pi_hat: each uniform at its own mean
                 for wj, m, g in zip(own_cx.w, [own_cx.mu_in, *own_cx.mu_g],
                                     [own_cx.g_in, *own_cx.g_g])
                 if bool(abs(own_at - m) < g))
record("own-centred pi_hat at full height under the strengthened (I1)", "exact",
       "n = 2, mu_g = +-(9/10) gamma: pi_hat(mu_g1) < full height; hypotheses hold",
       all(own_cx.hypotheses(strengthened=True))
       and bool(own_height < own_cx.full_height())
       and bool(own_cx.recentred(own_at) == own_cx.full_height()))
own_differs, n_actions = 0, 0
lo_c2, hi_c2 = np.inf, 0.0
for n in (2, 3, 4):
    for k in range(100):
        p = sample_problem(n, rng, edge=(k % 2 == 0), strengthened=True)
        full = p.full_height()
        for at in p.actions():
            rt, ex, ki = p.recentred(at), p.exact(at), p.kian()
            record("(C2)", "numeric", "bounds on random problems",
                   abs(rt - full) < 1e-12 and ki <= rt + 1e-12
                   and float(C2_LOW) < ki / ex < float(C2_HIGH))
            lo_c2, hi_c2 = min(lo_c2, ki / ex), max(hi_c2, ki / ex)
            own_differs += abs(p.own_centred(at) - full) > 1e-12
            n_actions += 1
print(f"(C2) n = 2..4: KIAN / exact in [{lo_c2:.3f}, {hi_c2:.3f}] on random problems; "
      f"family: {r_c2:.2f}")
# the share over random draws: 0.19-0.25 at KGRL_SEED_OFFSET = 0..10 (measured)
OWN_MIN = 0.15
say(f"own-centred pi_hat differs from the full height at {own_differs} of "
    f"{n_actions} sampled actions (checked: more than {OWN_MIN:.0%})")
record("own-centred pi_hat at full height under the strengthened (I1)", "numeric",
       "often, on random problems", own_differs > OWN_MIN * n_actions)

# %% [markdown]
# ## 6. More than one action dimension
#
# Fetch has $d_a = 4$. With diagonal Gaussians, the uniform with the same peak height is
# a box with half-widths $\gamma_i = \sigma_i\sqrt{p/2}$: the peak-matching fixes the
# **volume** $\prod_i 2\gamma_i = 1/\text{peak}$, and (I1)–(I3) become per-coordinate
# conditions. The Gaussian ratio factorises, so (G1) becomes: inside the box,
# $\mathcal N(a)/\text{peak} = \prod_i e^{-p t_i^2/4} > e^{-d_a p/4}$. Hence:
#
# * **(C1) in $d_a$ dimensions:**
#   $e^{-d_a p/4} < \pi^{\rm KIAN}/\pi^{\rm exact} < e^{d_a p/4}$, by the same proof
#   (Lemma R with $c = e^{-d_a p/4}$), and sharp at both ends: the corner families
#   ($a_{in}$ at $(1-\varepsilon)$ times a corner of the inner box and
#   $\mu_g = \mu_{in}$, for the lower constant; $a_{in} = \mu_{in}$ and $\mu_g$ at
#   $(1-\varepsilon)$ times the corner, for the upper one;
#   $\hat w = (1-\varepsilon,\varepsilon)$, all $\sigma = 1$, $a_t = \mu_g$) have the
#   limits $e^{\mp d_a p/4}$. SymPy builds each family's ratio from the product of its
#   one-dimensional Gaussian factors.
# * **The 1-D constants do not carry over**: an exact 2-D instance of the lower family
#   ($\varepsilon = 1/10$) satisfies every per-coordinate hypothesis, checked on the
#   instance, and has ratio $< e^{-p/4}$. For $d_a = 4$ the range is
#   $(e^{-p}, e^{p}) \approx (0.043, 23)$.

# %%
da = sp.symbols("d_a", positive=True, integer=True)
t1, t2 = sp.symbols("t1 t2", real=True)
s1_, s2_ = sp.symbols("sigma1 sigma2", positive=True)
m1_, m2_ = sp.symbols("m1 m2", real=True)
N2 = (sp.exp(-((m1_ + t1 * s1_ * sp.sqrt(sp.pi / 2)) - m1_) ** 2 / (2 * s1_ ** 2)
             - ((m2_ + t2 * s2_ * sp.sqrt(sp.pi / 2)) - m2_) ** 2 / (2 * s2_ ** 2))
      / (2 * sp.pi * s1_ * s2_))
peak2 = 1 / (2 * sp.pi * s1_ * s2_)
record("(C1) in d_a dimensions", "step", "2-D ratio = exp(-pi (t1^2 + t2^2) / 4)",
       sp.simplify(N2 / peak2 - sp.exp(-sp.pi * (t1 ** 2 + t2 ** 2) / 4)) == 0)
record("(C1) in d_a dimensions", "step", "box volume = 1 / peak",
       sp.simplify(2 * s1_ * sp.sqrt(sp.pi / 2) * 2 * s2_ * sp.sqrt(sp.pi / 2)
                   - 1 / peak2) == 0)
r_ts = sp.symbols("r1 r2", positive=True)        # t_i^2 = 1 - r_i: inside the box
record("(C1) in d_a dimensions", "step",
       "inside the box: e^(-pi (t1^2 + t2^2)/4) = e^(-2 pi/4) e^(pi (r1 + r2)/4)",
       sp.simplify(sp.exp(-sp.pi * (t1 ** 2 + t2 ** 2) / 4).subs(
           {t1: sp.sqrt(1 - r_ts[0]), t2: sp.sqrt(1 - r_ts[1])})
           - sp.exp(-2 * sp.pi / 4) * sp.exp(sp.pi * (r_ts[0] + r_ts[1]) / 4)) == 0)
# one coordinate of a corner family: the Gaussian at (1 - eps) gamma over its peak
corner_1d = sp.simplify(npdf_sym((1 - ep) * gam1, 0, 1) / npdf_sym(0, 0, 1))
ratio_low_d = (1 - ep) * corner_1d ** da + ep
ratio_high_d = 1 / ((1 - ep) * corner_1d ** da + ep)
record("(C1) in d_a dimensions", "sharp", "corner family -> e^(-d_a pi / 4)",
       sp.simplify(sp.limit(ratio_low_d, ep, 0) - sp.exp(-da * sp.pi / 4)) == 0)
record("(C1) in d_a dimensions", "sharp", "upper corner family -> e^(d_a pi / 4)",
       sp.simplify(sp.limit(ratio_high_d, ep, 0) - sp.exp(da * sp.pi / 4)) == 0)


def box_instance(e, d_dims, upper=False):
    """(mu_in, mu_g, a_in) of a corner family in d_dims dimensions, all sigma = 1."""
    corner = [(1 - e) * gam1] * d_dims
    zero = [sp.Integer(0)] * d_dims
    return (zero, corner, zero) if upper else (zero, zero, corner)


def box_hypotheses(mu_in, mu_g, a_in):
    """(I1), (I2), (I3), coordinate by coordinate (sigma = 1: every gamma is gam1)."""
    return (all(bool(abs(i - g) < gam1) for i, g in zip(mu_in, mu_g)),
            all(bool(abs(a - i) < gam1) for a, i in zip(a_in, mu_in)),
            all(bool(abs(a - g) < gam1) for a, g in zip(a_in, mu_g)))


def box_ratio(mu_in, mu_g, a_in, e):
    """KIAN / exact at a_t = mu_g, w = (1 - e, e), from the instance's densities."""
    def dens(a, m):
        return sp.prod([npdf_sym(ai, mi, 1) for ai, mi in zip(a, m)])
    kian_v = (1 - e) * dens(a_in, mu_in) + e * dens(mu_g, mu_g)
    return kian_v / ((1 - e) * dens(mu_g, mu_in) + e * dens(mu_g, mu_g))


e2d = R(1, 10)
inst2d = box_instance(e2d, 2)
r2d = sp.simplify(box_ratio(*inst2d, e2d))
record("(C1) with 1-D constants, d_a = 2", "exact",
       "2-D instance (eps = 1/10): (I1)-(I3) per coordinate, ratio < e^(-pi/4)",
       all(box_hypotheses(*inst2d)) and bool(r2d < C1_LOW)
       and sp.simplify(r2d - ratio_low_d.subs({da: 2, ep: e2d})) == 0)
inst_up = box_instance(e2d, 2, upper=True)
record("(C1) in d_a dimensions", "sharp",
       "both 2-D families at eps = 1/10 satisfy (I1)-(I3) and match the closed forms",
       all(box_hypotheses(*inst_up)) and sp.simplify(
           box_ratio(*inst_up, e2d) - ratio_high_d.subs({da: 2, ep: e2d})) == 0
       and bool(sp.exp(-2 * sp.pi / 4) < r2d))
print(f"2-D corner instance, eps = 1/10: ratio {float(r2d):.4f} < e^(-pi/4) = "
      f"{float(C1_LOW):.4f}")

# %% [markdown]
# ## 7. "Approximated by": as densities, $\tilde\pi$ is not within $p/12$ of the mixture
#
# The lemma bounds $D_{KL}(\hat\pi\Vert\pi^{\rm exact})$ for the **own-centred**
# $\hat\pi$. For one recentred uniform,
# $$D_{KL}(\mathcal U(c\pm\gamma)\Vert\mathcal N(\mu,\sigma^2)) = p/12
# + (c-\mu)^2/(2\sigma^2).$$
# By joint convexity,
# $$D_{KL}(\tilde\pi\Vert\pi^{\rm exact})\le p/12
# + \textstyle\sum_j\hat w_{g_j}(\mu_{in}-\mu_{g_j})^2/(2\sigma_{g_j}^2).$$
# The extra term is real: one knowledge policy at $0.99\gamma_g$ from $\mu_{in}$ with
# $\hat w_g = 0.95$ gives $0.936$ nats, 3.6 times $p/12$.

# %%
xs_, c_, mu0 = sp.symbols("x c mu0", real=True)
g_ = s * sp.sqrt(sp.pi / 2)
log_n = sp.expand_log(sp.log(sp.exp(-(xs_ - mu0) ** 2 / (2 * s ** 2))
                             / sp.sqrt(2 * sp.pi * s ** 2)), force=True)
kl_shift = sp.integrate((sp.log(1 / (2 * g_)) - log_n) / (2 * g_),
                        (xs_, c_ - g_, c_ + g_))
record("recentred KL", "step", "KL(U(c +- gamma) || N) = pi/12 + (c - mu)^2/(2 s^2)",
       sp.simplify(sp.expand_log(kl_shift - sp.pi / 12 - (c_ - mu0) ** 2 / (2 * s ** 2),
                                 force=True)) == 0)

GL_X, GL_W = np.polynomial.legendre.leggauss(64)


def kl_recentred_vs_exact(p):
    hs = np.concatenate([[p.g_in], p.g_g])
    br = np.unique(np.concatenate([p.mu_in - hs, p.mu_in + hs]))
    lo, hi = br[:-1], br[1:]
    xs = ((hi - lo)[:, None] / 2 * GL_X + (hi + lo)[:, None] / 2).ravel()
    qw = ((hi - lo)[:, None] / 2 * GL_W).ravel()
    q = np.array([p.recentred(v) for v in xs])
    mus, sds = np.concatenate([[p.mu_in], p.mu_g]), np.concatenate([[p.s_in], p.s_g])
    logp = logsumexp(np.log(p.w)[:, None] - 0.5 * ((xs[None] - mus[:, None])
                                                   / sds[:, None]) ** 2
                     - np.log(np.sqrt(2 * np.pi) * sds)[:, None], axis=0)
    keep = q > 0
    return float((qw[keep] * q[keep] * (np.log(q[keep]) - logp[keep])).sum())


big = Problem(0.0, 1.0, [0.99 * HALF], [1.0], [0.05, 0.95], 0.0)
kl_big = kl_recentred_vs_exact(big)
print(f"KL(recentred || exact) = {kl_big:.4f} nats vs pi/12 = {np.pi / 12:.4f}")
record("recentred KL", "numeric", "0.936 nats on the example",
       big.inequalities() and abs(kl_big - 0.936) < 5e-4)
for n in (1, 2):
    for p in problems[n][:30]:
        shift = (p.w[1:] * (p.mu_in - p.mu_g) ** 2 / (2 * p.s_g ** 2)).sum()
        bound = np.pi / 12 + shift
        record("recentred KL", "numeric", "joint-convexity bound",
               kl_recentred_vs_exact(p) <= bound + 1e-9)

# %% [markdown]
# ## 8. How often do the hypotheses hold in practice?
#
# (I2) is about the **sampled** $a_{in}\sim\mathcal N(\mu_{in},\sigma_{in}^2)$. With one
# knowledge policy,
# $P(\text{I2}) = P(\lvert Z\rvert<\min(\gamma_{in},\gamma_g)/\sigma_{in})$:
# $\mathrm{erf}(\sqrt p/2)\approx0.79$ when $\sigma_g\ge\sigma_{in}$, and about $0.1$
# when the knowledge policy is ten times narrower. Narrow knowledge policies are common:
# the paper's programs are deterministic.

# %%
mc = np.random.default_rng(budget.seed(7))
p_i2 = {}
for ratio in [1.0, 0.1]:
    lim = min(HALF, HALF * ratio)
    a_samples = mc.normal(0, 1.0, 200_000)
    hit = np.mean(np.abs(a_samples) < lim)
    p_i2[ratio] = erf(lim / np.sqrt(2))
    print(f"sigma_g / sigma_in = {ratio}: P(I2) = {p_i2[ratio]:.3f} "
          f"(Monte Carlo {hit:.3f})")
    record("(I2) in practice", "numeric", "Monte Carlo within 4 standard errors",
           abs(hit - p_i2[ratio]) < 4 * np.sqrt(p_i2[ratio] * (1 - p_i2[ratio]) / 2e5))
record("(I2) in practice", "numeric", "erf(sqrt(pi)/2) = 0.79 and 0.10 (as stated)",
       abs(p_i2[1.0] - 0.79) < 0.005 and abs(p_i2[0.1] - 0.10) < 0.005)

# %% [markdown]
# ## 9. Pictures

# %%
fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.4), sharey=True)
demo = Problem(0.0, 1.0, [0.6], [0.7], [0.5, 0.5], -0.2)
for ax, pb, title in [(axes[0], demo, "n = 1: the bounds hold"),
                      (axes[1], cx, "n = 2 counterexample")]:
    xx = np.linspace(-3, 3, 1201)
    ax.plot(xx, [pb.exact(v) for v in xx], label="exact mixture")
    ax.plot(xx, [pb.own_centred(v) for v in xx], label="own-centred (lemma)")
    ax.plot(xx, [pb.recentred(v) for v in xx], "--", label="recentred (eq. 10)")
    ax.axhline(pb.kian(), color="k", lw=0.8, label="KIAN eq. 8")
    for at in pb.actions():
        ax.plot([at], [pb.recentred(at)], "o", color="C2")
        ax.plot([at], [pb.exact(at)], "s", color="C0")
    ax.set(title=title, xlabel="a", ylim=(0, 2.2))
axes[0].legend()
show(fig, "Densities at a state: exact mixture, the two uniform surrogates, eq. 8.\n"
          "Closed forms, no training run.")

# %% [markdown]
# ## 10. The library's eq. 8 against these bounds
#
# `kgrl_min.actors.continuous` computes eq. 8 (`kian_log_prob`) and the exact mixture of
# eq. 9 (`mixture_log_prob`) in log space. These take component log-densities, so we
# feed them the unsquashed Gaussians of this notebook (the tanh-squashed inner policy is
# treated in the Prop. 4.5 notebook). They reproduce `Problem.kian` and `Problem.exact`,
# the (C1) bounds, the $n=2$ counterexample, and, with `act_dim = 2`, the 2-D corner
# instance.

# %%
import torch  # noqa: E402

from kgrl_min.actors.continuous import (  # noqa: E402
    gaussian_log_prob, gaussian_log_prob_at_mean, kian_log_prob, mixture_log_prob)

torch.set_num_threads(1)


def T(v):
    return torch.tensor(np.asarray(v, dtype=float), dtype=torch.float64)


def library_values(pb, at):
    log_w = torch.log(T(pb.w))[None]
    lp_in = gaussian_log_prob(T([[pb.a_in]]), T([[pb.mu_in]]), T([[np.log(pb.s_in)]]))
    lib_kian = kian_log_prob(log_w, lp_in, gaussian_log_prob_at_mean(T(pb.s_g), 1))
    mus = np.concatenate([[pb.mu_in], pb.mu_g])
    sds = np.concatenate([[pb.s_in], pb.s_g])
    comp = gaussian_log_prob(T(np.full((len(mus), 1), at)), T(mus[:, None]),
                             T(np.log(sds)[:, None]))[None]
    return lib_kian.exp().item(), mixture_log_prob(log_w, comp).exp().item()


for n in (1, 2):
    for pb in problems[n][:30]:
        for at in pb.actions():
            lk, le = library_values(pb, at)
            record("library eq. 8 / eq. 9", "numeric", "matches the formulas",
                   abs(lk - pb.kian()) < 1e-12 * pb.kian()
                   and abs(le - pb.exact(at)) < 1e-12 * pb.exact(at))
lk, le = library_values(cx, -1.0)
print(f"library, n = 2 counterexample at a_t = -1: eq. 8 = {lk:.4f}, exact = {le:.4f}")
record("library eq. 8 / eq. 9", "numeric", "reproduces the 23/3 factor",
       abs(lk / cx.recentred(-1.0) - 23 / 3) < 1e-12)
# 2-D: inner N(0, I) sampled at (1 - eps) times the box corner, knowledge N(0, I)
e2 = 0.1
a2 = T([[(1 - e2) * HALF] * 2])
lp_in2 = gaussian_log_prob(a2, T([[0.0, 0.0]]), T([[0.0, 0.0]]))
log_w2 = torch.log(T([[1 - e2, e2]]))
k2 = kian_log_prob(log_w2, lp_in2, gaussian_log_prob_at_mean(T([1.0]), 2)).exp().item()
comp2 = torch.stack([gaussian_log_prob(T([[0.0, 0.0]]), T([[0.0, 0.0]]),
                                       T([[0.0, 0.0]]))] * 2, dim=1)
ex2 = mixture_log_prob(log_w2, comp2).exp().item()
record("library eq. 8 / eq. 9", "numeric", "2-D corner instance, act_dim = 2",
       abs(k2 / ex2 - float(r2d)) < 1e-12)

# %% [markdown]
# ## Verdict
#
# Computed from the checks above, word for word (`proofs/_evidence.py`); the cell
# below prints every verdict and checks it against `proofs/README.md`.
#
# * **Proposition 4.4's lower bound: false as stated** for $n\ge2$: exact counterexample
#   with all three hypotheses, where eq. 8 exceeds the recentred mixture by the factor
#   $23/3$; step (b) of the proof fails at $a_t = \mu_{g_k}$.
# * **(C1)** ($n = 1$) and **(C2)** (any $n$, strengthened (I1)) hold under their stated
#   conditions, with sharp constants $e^{\pm p/4}$ and $(e^{-p/4}, e^{p})$: each of
#   (I1)–(I3), and the strengthening, is needed (exact counterexamples just past each
#   boundary). The proof's route through the own-centred $\hat\pi$ fails even under the
#   strengthened (I1) (exact).
# * **More action dimensions:** (C1) holds with $e^{\pm d_a p/4}$ (proved, both
#   constants sharp); the 1-D constants fail for $d_a = 2$ (exact counterexample).
# * "Approximated by" holds only pointwise at the sampled actions; (I2) fails for most
#   samples when the knowledge policies are much narrower than the inner policy.

# %%
verdicts = EVIDENCE.report("prop_4_4_gmm_approximation.py")
