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
# **The idea.** Continuous KIAN samples an action in two stages. It first picks a policy $e$ with
# the weights. It then takes $a_t = a_{t,in}\sim\pi_{in}$ if $e = in$, or $a_t = \mu_{t,g_j}$
# (the knowledge policy's mean) if $e = g_j$. For the entropy term it needs a probability of
# $a_t$. The exact one is the mixture density (eq. 9 in the paper, called *exact* below)
# $$\pi^{\rm exact}(a_t) = \hat w_{in}\pi_{in}(a_t) + \textstyle\sum_j\hat w_{g_j}\pi_{g_j}(a_t).$$
# KIAN uses instead (eq. 8, called *KIAN* below)
# $$\pi^{\rm KIAN}(a_t) = \hat w_{in}\pi_{in}(a_{t,in}) + \textstyle\sum_j\hat w_{g_j}\pi_{g_j}(\mu_{t,g_j}),$$
# which does not even depend on which action was picked. Proposition 4.4 justifies this through a
# mixture of uniforms, all centred at $\mu_{in}$ (eq. 10, called *recentred* below):
# $$\tilde\pi(a) = \hat w_{in}\,\mathcal U(a;\mu_{in}\pm\gamma_{in}) + \textstyle\sum_j \hat w_{g_j}\,\mathcal U(a;\mu_{in}\pm\gamma_{g_j}),
# \qquad \gamma = 1/(2\,\text{peak density}) = \sigma\sqrt{p/2}.$$
#
# **Proposition 4.4 (as written, 1-D).** If for all $j$
# (I1) $|\mu_{in}-\mu_{g_j}| < \min\{\gamma_{in},\gamma_{g_j}\}$,
# (I2) $|a_{in}-\mu_{in}|<\min\{\gamma_{in},\gamma_{g_j}\}$,
# (I3) $|a_{in}-\mu_{g_j}|<\gamma_{g_j}$,
# then $\pi^{\rm exact}(a_t)$ for an action sampled from KIAN "can be approximated by"
# $\tilde\pi(a_t)$, and *$\pi^{\rm KIAN}$ is a lower bound of $\tilde\pi$*.
#
# **The proof.** (a) By the KL lemma, $\hat\pi$ (uniforms centred at their *own* means) is within
# $p/12$ nats of the exact mixture. (b) For every $a_t\in\{a_{in},\mu_{g_1},\dots,\mu_{g_n}\}$ each
# uniform in $\hat\pi$ and in $\tilde\pi$ evaluates to its full height $1/(2\gamma)$, so
# $\hat\pi(a_t) = \tilde\pi(a_t) = \sum\hat w/(2\gamma)$. (c) Since $\pi_{in}(a_{in})\le\pi_{in}(\mu_{in}) = 1/(2\gamma_{in})$,
# $\pi^{\rm KIAN}\le\tilde\pi(a_t)$.
#
# Result: **false as stated** for $n\ge2$ knowledge policies: step (b) fails at $a_t=\mu_{g_k}$,
# and the lower bound fails with it. It **holds for $n=1$**, or for any $n$ with (I1) strengthened.
# There a direct argument also gives what the proposition is really after: two-sided bounds on
# $\pi^{\rm KIAN}/\pi^{\rm exact}$. The first claim ("approximated by") is only true pointwise at
# the sampled actions; as densities, $\tilde\pi$ can be far from the mixture.

# %%
import numpy as np
import sympy as sp
from scipy.special import erf, logsumexp
import matplotlib.pyplot as plt

rng = np.random.default_rng(20230405)
HALF = np.sqrt(np.pi / 2)            # gamma = HALF * sigma


def npdf(xx, m, sd):
    return np.exp(-0.5 * ((xx - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


def unif(xx, centre, halfwidth):
    return (np.abs(xx - centre) < halfwidth) / (2 * halfwidth)


class Problem:
    """One state: inner policy N(mu_in, s_in^2), knowledge N(mu_g[j], s_g[j]^2), weights w (inner first), a_in."""

    def __init__(self, mu_in, s_in, mu_g, s_g, w, a_in):
        self.mu_in, self.s_in, self.a_in = float(mu_in), float(s_in), float(a_in)
        self.mu_g, self.s_g, self.w = (np.asarray(v, dtype=float) for v in (mu_g, s_g, w))
        self.g_in, self.g_g = HALF * self.s_in, HALF * self.s_g

    def actions(self):                         # the actions KIAN can output
        return np.concatenate([[self.a_in], self.mu_g])

    def exact(self, a):                        # the true mixture density at a
        return self.w[0] * npdf(a, self.mu_in, self.s_in) + (self.w[1:] * npdf(a, self.mu_g, self.s_g)).sum()

    def kian(self):                            # KIAN's eq. 8, the same for every sampled action
        return self.w[0] * npdf(self.a_in, self.mu_in, self.s_in) + (self.w[1:] / (np.sqrt(2 * np.pi) * self.s_g)).sum()

    def recentred(self, a):                    # eq. 10: all uniforms centred at mu_in
        return self.w[0] * unif(a, self.mu_in, self.g_in) + (self.w[1:] * unif(a, self.mu_in, self.g_g)).sum()

    def own_centred(self, a):                  # the lemma's pi_hat: each uniform at its own mean
        return self.w[0] * unif(a, self.mu_in, self.g_in) + (self.w[1:] * unif(a, self.mu_g, self.g_g)).sum()

    def full_height(self):                     # sum_e w_e / (2 gamma_e)
        return self.w[0] / (2 * self.g_in) + (self.w[1:] / (2 * self.g_g)).sum()

    def inequalities(self, strengthened=False):
        mins = np.minimum(self.g_in, self.g_g)
        i1 = np.abs(self.mu_in - self.mu_g) < (min(self.g_in, self.g_g.min()) if strengthened else mins)
        i2 = abs(self.a_in - self.mu_in) < mins
        i3 = np.abs(self.a_in - self.mu_g) < self.g_g
        return bool(np.all(i1) and np.all(i2) and np.all(i3))


# %% [markdown]
# ## 1. The symbolic facts the proof uses
#
# * the height of $\mathcal U(\mu\pm\gamma)$ equals the Gaussian's peak: $1/(2\gamma) = \mathcal N(\mu;\mu,\sigma^2)$;
# * the peak is the maximum: $\mathcal N(a)/\mathcal N(\mu) = e^{-(a-\mu)^2/(2\sigma^2)}\le1$;
# * within the interval, the Gaussian stays above a fixed fraction of its peak:
#   $|a-\mu|<\gamma\Rightarrow \mathcal N(a)/\mathcal N(\mu) > e^{-p/4}\approx0.456$. The
#   paper does not use this, but it gives the two-sided bounds below. At distance $2\gamma$ the
#   fraction is $e^{-p}\approx0.043$.

# %%
a, m_ = sp.symbols("a mu", real=True)
s = sp.symbols("sigma", positive=True)
N = lambda xx: sp.exp(-(xx - m_) ** 2 / (2 * s ** 2)) / sp.sqrt(2 * sp.pi * s ** 2)
gam = s * sp.sqrt(sp.pi / 2)
assert sp.simplify(1 / (2 * gam) - N(m_)) == 0
assert sp.simplify(N(a) / N(m_) - sp.exp(-(a - m_) ** 2 / (2 * s ** 2))) == 0
assert sp.simplify((N(m_ + gam) / N(m_)) - sp.exp(-sp.pi / 4)) == 0
assert sp.simplify((N(m_ + 2 * gam) / N(m_)) - sp.exp(-sp.pi)) == 0
print(f"e^(-pi/4) = {np.exp(-np.pi / 4):.4f},  e^(-pi) = {np.exp(-np.pi):.4f}")

# %% [markdown]
# ## 2. Random problems that satisfy (I1)–(I3)
#
# The sampler draws $\sigma$'s over two orders of magnitude and means inside the (I1) windows,
# often close to their edges (the adversarial region), and then $a_{in}$ by rejection so that (I2)
# and (I3) hold. Weights range from flat to very uneven. By translation invariance $\mu_{in} = 0$.

# %%
def sample_problem(n, gen, edge=False, strengthened=False):
    while True:
        s_in = np.exp(gen.uniform(-1.5, 1.5))
        s_g = np.exp(gen.uniform(-1.5, 1.5, n))
        g_in, g_g = HALF * s_in, HALF * s_g
        lim = np.minimum(g_in, g_g) if not strengthened else np.full(n, min(g_in, g_g.min()))
        frac = gen.beta(8, 1, n) if edge else gen.uniform(0, 1, n)
        mu_g = gen.choice([-1, 1], n) * frac * lim
        a_lim = np.minimum(g_in, g_g).min()
        w = gen.dirichlet(gen.choice([0.2, 1.0, 5.0]) * np.ones(n + 1))
        for _ in range(50):
            a_in = gen.uniform(-a_lim, a_lim)
            pb = Problem(0.0, s_in, mu_g, s_g, w, a_in)
            if pb.inequalities(strengthened):
                return pb


problems = {n: [sample_problem(n, rng, edge=(k % 2 == 0)) for k in range(300)] for n in (1, 2, 3, 4)}
assert all(p.inequalities() for ps in problems.values() for p in ps)

# %% [markdown]
# ## 3. Step (b): "every uniform is at full height at every sampled action"
#
# For $a_t = a_{in}$ this follows from (I2) and (I3), for any $n$. For $a_t=\mu_{g_k}$ it
# needs $|\mu_{g_k}-\mu_{g_j}|<\gamma_{g_j}$ (own-centred) and $|\mu_{g_k}-\mu_{in}|<\gamma_{g_j}$
# (recentred) for **every** $j$. (I1) only gives these for $j = k$. We count failures:

# %%
def step_b_holds(pb):
    full = pb.full_height()
    return all(abs(pb.recentred(at) - full) < 1e-12 and abs(pb.own_centred(at) - full) < 1e-12 for at in pb.actions())


def step_b_holds_at_a_in(pb):
    full = pb.full_height()
    return abs(pb.recentred(pb.a_in) - full) < 1e-12 and abs(pb.own_centred(pb.a_in) - full) < 1e-12


fail_rate = {}
for n, ps in problems.items():
    assert all(step_b_holds_at_a_in(p) for p in ps)           # a_t = a_in: always fine
    fail_rate[n] = np.mean([not step_b_holds(p) for p in ps])
    print(f"n = {n}: step (b) fails at some a_t = mu_gk in {fail_rate[n]:.0%} of problems")
assert fail_rate[1] == 0 and fail_rate[2] > 0.1

# %% [markdown]
# ## 4. Counterexample to the lower bound ($n = 2$)
#
# $\mu_{in} = 0$, $\sigma_{in} = 1$, $a_{in} = 0$. Knowledge $g_1 = \mathcal N(0.05, 0.1^2)$ and
# $g_2 = \mathcal N(-1, 1)$, with $\hat w = (0.2, 0.4, 0.4)$. Then $\gamma_{in} = \gamma_{g_2} = 1.2533$
# and $\gamma_{g_1} = 0.12533$, and all three inequalities hold. At the action $a_t = \mu_{g_2} = -1$,
# the narrow $g_1$ uniform (recentred at 0, half-width 0.125) is zero. But eq. 8 still counts
# $g_1$'s full peak height $0.4\times3.99$.

# %%
cx = Problem(0.0, 1.0, [0.05, -1.0], [0.1, 1.0], [0.2, 0.4, 0.4], 0.0)
assert cx.inequalities()
at = -1.0
vals = {"recentred (eq. 10)": cx.recentred(at), "KIAN (eq. 8)": cx.kian(), "exact mixture": cx.exact(at),
        "own-centred pi_hat": cx.own_centred(at)}
for k, v in vals.items():
    print(f"  at a_t = mu_g2 = -1: {k:22s} = {v:.4f}")
assert cx.kian() > 7 * cx.recentred(at)                 # "lower bound" violated by a factor 7.7
assert cx.kian() > 8 * cx.exact(at)                     # and eq. 8 overstates the true density ~8.8x
assert abs(cx.recentred(at) - 0.6 / (2 * HALF)) < 1e-12

# %% [markdown]
# How often does the lower bound fail on random problems that satisfy the hypotheses?

# %%
lb_fail = {}
for n, ps in problems.items():
    lb_fail[n] = np.mean([any(p.kian() > p.recentred(at) + 1e-12 for at in p.actions()) for p in ps])
    print(f"n = {n}: KIAN > recentred at some sampled action in {lb_fail[n]:.0%} of problems")
assert lb_fail[1] == 0 and lb_fail[2] > 0.05 and lb_fail[4] > lb_fail[2]

# %% [markdown]
# ## 5. What is true: corrected statements, checked
#
# **(C1) $n = 1$, hypotheses as stated.** For $a_t\in\{a_{in},\mu_g\}$:
# $\tilde\pi(a_t) = \hat\pi(a_t) = \hat w_{in}/(2\gamma_{in}) + \hat w_g/(2\gamma_g)$, and
# $$e^{-p/4}\,\tilde\pi(a_t) < \pi^{\rm KIAN} \le \tilde\pi(a_t),\qquad e^{-p/4}\,\tilde\pi(a_t) < \pi^{\rm exact}(a_t) \le \tilde\pi(a_t).$$
# So $e^{-p/4} < \pi^{\rm KIAN}/\pi^{\rm exact}(a_t) < e^{p/4}$, i.e. between 0.456 and 2.19.
# *Proof.* Every Gaussian term is at most its peak $1/(2\gamma)$, and at least $e^{-p/4}$ times its
# peak when evaluated within $\gamma$ of its mean. (I1)–(I3) say each relevant point is within
# $\gamma$ of the relevant mean. $\square$
#
# **(C2) any $n$, with (I1) strengthened to** $|\mu_{in}-\mu_{g_k}|<\min\{\gamma_{in},\gamma_{g_1},\dots,\gamma_{g_n}\}$ for all $k$.
# Then $\tilde\pi(a_t) = \sum\hat w/(2\gamma)$ at every sampled action, the lower bound
# $\pi^{\rm KIAN}\le\tilde\pi(a_t)$ holds, and $e^{-p}\tilde\pi(a_t)<\pi^{\rm exact}(a_t)\le\tilde\pi(a_t)$,
# since $|\mu_{g_k}-\mu_{g_j}|<2\gamma_{g_j}$. So $\pi^{\rm KIAN}/\pi^{\rm exact}\in(e^{-p/4},e^{p})$.
# The own-centred $\hat\pi(a_t)$ can still differ: the proof's route through $\hat\pi$ fails even
# here, but the direct bounds do not need it.

# %%
lo_c1, hi_c1 = np.inf, 0.0
for p in problems[1]:
    assert step_b_holds(p)
    for at in p.actions():
        rt, ex, ki = p.recentred(at), p.exact(at), p.kian()
        assert ki <= rt + 1e-12 and np.exp(-np.pi / 4) * rt < ki
        assert ex <= rt + 1e-12 and np.exp(-np.pi / 4) * rt < ex
        lo_c1, hi_c1 = min(lo_c1, ki / ex), max(hi_c1, ki / ex)
print(f"(C1) n = 1: KIAN / exact in [{lo_c1:.3f}, {hi_c1:.3f}] within (e^-pi/4, e^pi/4) = (0.456, 2.193)")
assert np.exp(-np.pi / 4) < lo_c1 and hi_c1 < np.exp(np.pi / 4)

own_differs = 0
lo_c2, hi_c2 = np.inf, 0.0
for n in (2, 3, 4):
    for k in range(200):
        p = sample_problem(n, rng, edge=(k % 2 == 0), strengthened=True)
        full = p.full_height()
        for at in p.actions():
            rt, ex, ki = p.recentred(at), p.exact(at), p.kian()
            assert abs(rt - full) < 1e-12 and ki <= rt + 1e-12 and np.exp(-np.pi / 4) * rt < ki
            assert ex <= rt + 1e-12 and np.exp(-np.pi) * rt < ex
            lo_c2, hi_c2 = min(lo_c2, ki / ex), max(hi_c2, ki / ex)
            own_differs += abs(p.own_centred(at) - full) > 1e-12
print(f"(C2) n = 2..4, strengthened (I1): KIAN / exact in [{lo_c2:.3f}, {hi_c2:.3f}] within (e^-pi/4, e^pi) = (0.456, 23.1);"
      f" own-centred pi_hat differs from the full height at {own_differs} sampled actions")
assert own_differs > 0

# %% [markdown]
# The extremes of the ratio are approached near the edges of the conditions. A targeted
# construction for $n=1$ comes close to both ends of (C1), with the inner weight dominating. With
# $a_{in}$ at the edge of its window, at $a_t = \mu_g = \mu_{in}$ the ratio tends to $e^{-p/4}$. With
# $a_{in} = \mu_{in}$ and $\mu_g$ at distance $\gamma_{in}$ (a wide knowledge policy), at
# $a_t = \mu_g$ it tends to $e^{p/4}$.

# %%
eps = 1e-3
near_low = Problem(0.0, 1.0, [0.0], [1.0], [1 - eps, eps], (1 - eps) * HALF)    # a_in at the edge, inner dominates
r_low = near_low.kian() / near_low.exact(near_low.mu_g[0])
near_high = Problem(0.0, 1.0, [(1 - eps) * HALF], [50.0], [1 - eps, eps], 0.0)  # mu_g at the edge, inner dominates
r_high = near_high.kian() / near_high.exact(near_high.mu_g[0])
print(f"targeted: ratio {r_low:.4f} (bound 0.4559) and {r_high:.4f} (bound 2.1933)")
assert near_low.inequalities() and near_high.inequalities()
assert abs(r_low - np.exp(-np.pi / 4)) < 0.01 and abs(r_high - np.exp(np.pi / 4)) < 0.01

# %% [markdown]
# ## 6. "Approximated by": as densities, $\tilde\pi$ is not within $p/12$ of the mixture
#
# The lemma bounds $D_{KL}(\hat\pi\Vert\pi^{\rm exact})$ for the **own-centred** $\hat\pi$. The
# recentred $\tilde\pi$ is a different density. For one recentred uniform,
# $D_{KL}(\mathcal U(c\pm\gamma)\Vert\mathcal N(\mu,\sigma^2)) = p/12 + (c-\mu)^2/(2\sigma^2)$.
# By joint convexity, $D_{KL}(\tilde\pi\Vert\pi^{\rm exact})\le p/12 + \sum_j\hat w_{g_j}(\mu_{in}-\mu_{g_j})^2/(2\sigma_{g_j}^2)$,
# which is $< p/12 + (p/4)(1-\hat w_{in})$ under (I1). The extra term is real. With one
# knowledge policy at $0.99\gamma_g$ from $\mu_{in}$ and $\hat w_g = 0.95$, the KL is $0.936$
# nats, 3.6 times $p/12$. So the first claim of the proposition holds only pointwise at the
# sampled actions, in the sense of (C1)/(C2).

# %%
xs_, c_, mu0 = sp.symbols("x c mu0", real=True)
g_ = s * sp.sqrt(sp.pi / 2)
log_n = sp.expand_log(sp.log(sp.exp(-(xs_ - mu0) ** 2 / (2 * s ** 2)) / sp.sqrt(2 * sp.pi * s ** 2)), force=True)
kl_shift = sp.integrate((sp.log(1 / (2 * g_)) - log_n) / (2 * g_), (xs_, c_ - g_, c_ + g_))
assert sp.simplify(sp.expand_log(kl_shift - sp.pi / 12 - (c_ - mu0) ** 2 / (2 * s ** 2), force=True)) == 0

GL_X, GL_W = np.polynomial.legendre.leggauss(64)


def kl_recentred_vs_exact(p):
    hs = np.concatenate([[p.g_in], p.g_g])
    br = np.unique(np.concatenate([p.mu_in - hs, p.mu_in + hs]))
    lo, hi = br[:-1], br[1:]
    xs = ((hi - lo)[:, None] / 2 * GL_X + (hi + lo)[:, None] / 2).ravel()
    qw = ((hi - lo)[:, None] / 2 * GL_W).ravel()
    q = np.array([p.recentred(v) for v in xs])
    mus, sds = np.concatenate([[p.mu_in], p.mu_g]), np.concatenate([[p.s_in], p.s_g])
    logp = logsumexp(np.log(p.w)[:, None] - 0.5 * ((xs[None] - mus[:, None]) / sds[:, None]) ** 2
                     - np.log(np.sqrt(2 * np.pi) * sds)[:, None], axis=0)
    keep = q > 0
    return float((qw[keep] * q[keep] * (np.log(q[keep]) - logp[keep])).sum())


big = Problem(0.0, 1.0, [0.99 * HALF], [1.0], [0.05, 0.95], 0.0)
kl_big = kl_recentred_vs_exact(big)
print(f"KL(recentred || exact) = {kl_big:.4f} nats vs pi/12 = {np.pi / 12:.4f}")
assert big.inequalities() and kl_big > 3.5 * np.pi / 12
for n in (1, 2, 3):
    for p in problems[n][:60]:
        kl = kl_recentred_vs_exact(p)
        shift_bound = np.pi / 12 + (p.w[1:] * (p.mu_in - p.mu_g) ** 2 / (2 * p.s_g ** 2)).sum()
        assert kl <= shift_bound + 1e-9 and shift_bound < np.pi / 12 + np.pi / 4 * (1 - p.w[0]) + 1e-12

# %% [markdown]
# ## 7. How often do the hypotheses hold in practice?
#
# (I2) is about the **sampled** $a_{in}\sim\mathcal N(\mu_{in},\sigma_{in}^2)$. With one knowledge
# policy and (I1) satisfied, the chance that (I2) holds is
# $P(|Z|<\min(\gamma_{in},\gamma_g)/\sigma_{in})$. That is $\mathrm{erf}(\sqrt p/2)\approx0.79$
# when $\sigma_g\ge\sigma_{in}$, and only about $0.1$ when the knowledge policy is ten times
# narrower. Narrow knowledge policies are common: the paper's programs are deterministic. We check
# this by Monte Carlo.

# %%
mc = np.random.default_rng(7)
for ratio in [1.0, 0.1]:
    s_in_, s_g_ = 1.0, ratio
    a_samples = mc.normal(0, s_in_, 200_000)
    hit = np.mean(np.abs(a_samples) < min(HALF * s_in_, HALF * s_g_))
    exact_p = erf(min(HALF * s_in_, HALF * s_g_) / (s_in_ * np.sqrt(2)))
    print(f"sigma_g / sigma_in = {ratio}: P(I2) = {exact_p:.3f} (Monte Carlo {hit:.3f})")
    assert abs(hit - exact_p) < 0.005
assert abs(erf(np.sqrt(np.pi) / 2) - 0.79) < 0.005

# %% [markdown]
# ## 8. Pictures

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 4))
for ax, pb, title in [(axes[0], Problem(0.0, 1.0, [0.6], [0.7], [0.5, 0.5], -0.2), "n = 1: the bounds hold"),
                      (axes[1], cx, "n = 2 counterexample")]:
    xx = np.linspace(-3, 3, 1201)
    ax.plot(xx, [pb.exact(v) for v in xx], label="exact mixture")
    ax.plot(xx, [pb.own_centred(v) for v in xx], label="own-centred pi_hat (lemma)")
    ax.plot(xx, [pb.recentred(v) for v in xx], "--", label="recentred (eq. 10)")
    ax.axhline(pb.kian(), color="k", lw=0.8, label="KIAN eq. 8 (any a_t)")
    for at in pb.actions():
        ax.plot([at], [pb.recentred(at)], "o", color="C2")
        ax.plot([at], [pb.exact(at)], "s", color="C0")
    ax.set(title=title, xlabel="a", ylim=(0, max(2.2, pb.kian() * 1.1)))
    assert pb.inequalities()
axes[1].set_ylim(0, 2.2)
axes[0].legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## 9. The library's eq. 8 against these bounds
#
# `kgrl_min.actors.continuous` computes eq. 8 (`kian_log_prob`) and the exact mixture
# (`mixture_log_prob`) in log space. Its inner policy is tanh-squashed, but these two functions
# take component log-densities, so we can feed them the unsquashed 1-D Gaussians of this
# notebook. We check that they reproduce `Problem.kian` and `Problem.exact` on the random problems
# above, that the (C1) bounds hold for the library's values with $n = 1$, and that the library
# reproduces the $n=2$ counterexample.

# %%
import os
import sys
from pathlib import Path

for root in [Path.cwd(), *Path.cwd().parents, *(Path(p) for p in os.environ.get("KGRL_ROOT", "").split(os.pathsep) if p)]:
    if (root / "kgrl_min" / "actors" / "continuous.py").exists():
        sys.path.insert(0, str(root))
        break
import torch  # noqa: E402
from kgrl_min.actors.continuous import kian_log_prob, gaussian_log_prob, gaussian_log_prob_at_mean, mixture_log_prob  # noqa: E402

torch.set_num_threads(1)
T = lambda v: torch.tensor(np.asarray(v, dtype=float), dtype=torch.float64)


def library_values(pb, at):
    log_w = torch.log(T(pb.w))[None]
    lp_in = gaussian_log_prob(T([[pb.a_in]]), T([[pb.mu_in]]), T([[np.log(pb.s_in)]]))
    lib_kian = kian_log_prob(log_w, lp_in, gaussian_log_prob_at_mean(T(pb.s_g), 1)).exp().item()
    mus, sds = np.concatenate([[pb.mu_in], pb.mu_g]), np.concatenate([[pb.s_in], pb.s_g])
    comp = gaussian_log_prob(T(np.full((len(mus), 1), at)), T(mus[:, None]), T(np.log(sds)[:, None]))[None]
    return lib_kian, mixture_log_prob(log_w, comp).exp().item()


for n in (1, 2, 3):
    for pb in problems[n][:50]:
        for at in pb.actions():
            lk, le = library_values(pb, at)
            assert abs(lk - pb.kian()) < 1e-12 * pb.kian() and abs(le - pb.exact(at)) < 1e-12 * max(pb.exact(at), 1e-300)
            if n == 1:
                assert np.exp(-np.pi / 4) < lk / le < np.exp(np.pi / 4) and lk <= pb.recentred(at) + 1e-12
lk, le = library_values(cx, -1.0)
print(f"library on the n = 2 counterexample at a_t = -1: eq. 8 = {lk:.4f}, exact = {le:.4f}, recentred = {cx.recentred(-1.0):.4f}")
assert lk > 7 * cx.recentred(-1.0)

# %% [markdown]
# ## Verdict
#
# **Proposition 4.4: false as stated** (for $n\ge2$ knowledge policies).
# * Counterexample, $n=2$, all three hypotheses satisfied: at $a_t=\mu_{g_2}$,
#   $\pi^{\rm KIAN} = 1.835$ but the recentred mixture is $0.239$ (the "lower bound" fails by a
#   factor 7.7), and the true density is $0.208$.
# * Step (b) of the proof fails at $a_t=\mu_{g_k}$ in a large share of random problems with
#   $n\ge2$.
#
# **It holds for $n = 1$** (the setting of Prop. 4.5). Corrected statements, verified:
# * (C1) $n=1$: $e^{-p/4}<\pi^{\rm KIAN}/\pi^{\rm exact}<e^{p/4}$ at the sampled actions, and
#   $\pi^{\rm KIAN}\le\tilde\pi$.
# * (C2) any $n$ with (I1) strengthened to $|\mu_{in}-\mu_{g_k}|<\min\{\gamma_{in},\gamma_{g_1..g_n}\}$:
#   $\pi^{\rm KIAN}\le\tilde\pi$, and $e^{-p/4}<\pi^{\rm KIAN}/\pi^{\rm exact}<e^{p}$.
#
# "Approximated by" holds only pointwise at the sampled actions. As densities, the recentred
# mixture can be $0.94$ nats from the true mixture, beyond the lemma's $p/12$. (I2) fails for
# most samples when knowledge policies are much narrower than the inner policy.

# %%
verdicts = {"Prop. 4.4": "false as stated (n >= 2); holds for n = 1 or with strengthened (I1)"}
assert lb_fail[2] > 0 and lb_fail[1] == 0 and cx.kian() > cx.recentred(-1.0)
print(verdicts)
