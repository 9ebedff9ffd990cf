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
# # Proposition 4.5: the maximised variance does not depend on the distance of the means
#
# **The idea.** Proposition 4.3 showed that an entropy (variance) bonus on the exact
# Gaussian mixture pushes the inner policy's mean away from the knowledge policy's mean.
# KIAN's fix is the probability of eq. 8. Proposition 4.5 argues that with it the
# separation pressure is gone.
#
# **Proposition 4.5 (as written).** Let
# $\pi=\hat w_1\mathcal N(\mu_1,\sigma_1^2)+\hat w_2\mathcal N(\mu_2,\sigma_2^2)$. *If
# $\pi(a\mid s)$ is approximated as in eq. 8, and the three inequalities of Prop. 4.4
# hold, then maximising the variance of $\pi$ will not affect the distance between
# $\mu_1$ and $\mu_2$.*
#
# **The proof** replaces $\pi$ by the recentred uniform mixture of Prop. 4.4,
# $$\hat\pi = \hat w_1\,\mathcal U(\mu_1\pm\gamma_1)
# + \hat w_2\,\mathcal U(\mu_1\pm\gamma_2)$$
# with $\gamma_j = \sigma_j\sqrt{p/2}$, and computes
# $\mathbb V_{\hat\pi} = \tfrac p6(\hat w_1\sigma_1^2+\hat w_2\sigma_2^2)$, which
# contains no $\mu$.
#
# **Result.** Read literally ("the variance of $\pi$", the fused policy) the proposition
# is **false**: that variance is $\dots + \hat w_1\hat w_2(\mu_1-\mu_2)^2$ (exact
# counterexample). It **holds for the recentred surrogate**, where $\mu_2$ is removed by
# construction: §1 shows the exact step where it drops out (the own-centred mixture of
# the KL lemma still has the $\Delta^2$ term). The substantive, correct statement is a
# different one, proved in §3: KIAN's entropy estimate $-\log\pi^{\rm KIAN}$ does not
# depend on the knowledge means; with the library's tanh-squashed inner policy it
# depends on the inner mean, but not on the distance (§5).
#
# Verdicts are computed from the checks (`record`, `proofs/_evidence.py`), to the last
# word: *proved* when each derivation step is asserted, *counterexample exact* when a
# counterexample is certified exactly, "by construction" when what is claimed is
# absent from the object by the way it is built (a symbol that the construction
# removes); the last cell checks them against `proofs/README.md`.

# %%
# importing kgrl_min first pins the numeric libraries to their AVX2 kernels, so that a
# seed gives the same bits on every CPU (kgrl_min.numerics)
import kgrl_min  # noqa: F401

import matplotlib.pyplot as plt
import numpy as np
import sympy as sp

from kgrl_min import budget
from kgrl_min.plotting import book_style, show
from proofs._evidence import Claims

book_style()
rng = np.random.default_rng(budget.seed(20230406))  # KGRL_SEED_OFFSET: other draws
x = sp.symbols("x", real=True)
mu1, mu2, D, eps_ = sp.symbols("mu1 mu2 Delta epsilon", real=True)
s1, s2, g1, g2, c = sp.symbols("sigma1 sigma2 gamma1 gamma2 c", positive=True)
w = sp.symbols("w", positive=True)              # hat w_1; hat w_2 = 1 - w
R = sp.Rational
EVIDENCE = Claims()  # every check, by claim (proofs/_evidence.py)
record, verdict = EVIDENCE.record, EVIDENCE.verdict
LITERAL = EVIDENCE.claim("Prop. 4.5 (literal: variance of the fused policy)",
                         paper=True)


# %% [markdown]
# ## 1. The proof's algebra, and where $\mu_2$ drops out
#
# A uniform on $[m-c, m+c]$ has mean $m$ and second moment $m^2 + c^2/3$. Mix two
# uniforms centred at **their own** means $\mu_1, \mu_2$ (the $\hat\pi$ of the KL lemma)
# and the variance is, like that of any two-component mixture,
# $$\mathbb V_{\rm own} = \tfrac13(\hat w_1\gamma_1^2 + \hat w_2\gamma_2^2)
# + \hat w_1\hat w_2(\mu_1-\mu_2)^2 .$$ The proof's surrogate centres the second uniform
# at $\mu_1$ instead. That substitution, $\mu_2 \to \mu_1$, is the one step where
# $\mu_2$ leaves:
# $\mathbb V_{\rm own} - \mathbb V_{\rm rec} = \hat w_1\hat w_2\Delta^2$. With
# $\gamma_j^2 = p\sigma_j^2/2$,
# $\mathbb V_{\rm rec} = \tfrac p6(\hat w_1\sigma_1^2+\hat w_2\sigma_2^2)$. That
# $\mathbb V_{\rm rec}$ is free of $\mu_2$ holds by construction: the surrogate is
# built with both uniforms centred at $\mu_1$, so $\mu_2$ never enters it (the check is
# that the symbol is absent), and the own-centred variance shows what that removes.

# %%
def uniform_moment(k, centre, half):
    return sp.integrate(x ** k / (2 * half), (x, centre - half, centre + half))


record("uniform moments", "step", "mass 1, mean m, second moment m^2 + c^2/3",
       sp.simplify(uniform_moment(0, mu1, c) - 1) == 0
       and sp.simplify(uniform_moment(1, mu1, c) - mu1) == 0
       and sp.simplify(uniform_moment(2, mu1, c) - mu1 ** 2 - c ** 2 / 3) == 0)


def mixture_variance(centre2):
    e1 = w * uniform_moment(1, mu1, g1) + (1 - w) * uniform_moment(1, centre2, g2)
    e2 = w * uniform_moment(2, mu1, g1) + (1 - w) * uniform_moment(2, centre2, g2)
    return sp.simplify(e2 - e1 ** 2)


V_own, V_rec = mixture_variance(mu2), mixture_variance(mu1)
record("where mu2 drops out", "step", "own-centred: (w g1^2 + w2 g2^2)/3 + w w2 D^2",
       sp.simplify(V_own - ((w * g1 ** 2 + (1 - w) * g2 ** 2) / 3
                            + w * (1 - w) * (mu1 - mu2) ** 2)) == 0)
record("where mu2 drops out", "step", "V_own - V_rec = w w2 Delta^2",
       sp.simplify(V_own - V_rec - w * (1 - w) * (mu1 - mu2) ** 2) == 0)
gam_sub = {g1: s1 * sp.sqrt(sp.pi / 2), g2: s2 * sp.sqrt(sp.pi / 2)}
V_hat_sigma = sp.simplify(V_rec.subs(gam_sub))
record("Prop. 4.5 (recentred surrogate)", "step", "V_rec = (pi/6)(w s1^2 + w2 s2^2)",
       sp.simplify(V_hat_sigma - sp.pi / 6 * (w * s1 ** 2 + (1 - w) * s2 ** 2)) == 0)
record("Prop. 4.5 (recentred surrogate)", "construction",
       "mu2 is absent from V_rec (both uniforms centred at mu1), present in V_own",
       mu2 not in V_rec.free_symbols and mu2 in V_own.free_symbols)
print("Var(recentred) =", sp.factor(V_hat_sigma))
print("Var(own-centred) - Var(recentred) =", sp.factor(V_own - V_rec))

# %% [markdown]
# **The literal reading is false.** The fused policy of eq. 3 has
# $\mathbb V = \hat w_1\sigma_1^2+\hat w_2\sigma_2^2+\hat w_1\hat w_2\Delta^2$ (Prop.
# 4.2), and KIAN's actual action distribution (with probability $\hat w_2$ the action is
# exactly $\mu_2$) has $\mathbb V = \hat w_1\sigma_1^2+\hat w_1\hat w_2\Delta^2$. Exact
# counterexample: $\hat w = (\tfrac12,\tfrac12)$, $\sigma_1 = 1/2$,
# $\sigma_2 = 1/10$ and $a_{in} = \mu_1$: moving $\mu_2$ from $\mu_1$ to
# $\mu_1 + \tfrac1{10}$ changes all three variances by exactly $\tfrac1{400}$, and
# ascent on them moves the means apart.
# The three inequalities of Prop. 4.4 are checked on the moved instance itself, with
# the half-widths computed from its $\sigma$'s.

# %%
E1_kian = w * mu1 + (1 - w) * mu2
E2_kian = w * (mu1 ** 2 + s1 ** 2) + (1 - w) * mu2 ** 2
V_kian_sampling = sp.simplify(E2_kian - E1_kian ** 2)
record("KIAN's sampled actions", "step", "Var = w s1^2 + w w2 Delta^2",
       sp.simplify(V_kian_sampling - (w * s1 ** 2 + w * (1 - w) * (mu1 - mu2) ** 2))
       == 0)
V_fused = w * s1 ** 2 + (1 - w) * s2 ** 2 + w * (1 - w) * (mu1 - mu2) ** 2
inst = {w: R(1, 2), s1: R(1, 2), s2: R(1, 10), mu1: 0}
shift = R(1, 10)                                 # mu2 moves from mu1 to mu1 + shift
changes = [sp.nsimplify(V.subs(gam_sub).subs(inst).subs(mu2, inst[mu1] + shift)
                        - V.subs(gam_sub).subs(inst).subs(mu2, inst[mu1]))
           for V in (V_fused, V_kian_sampling, V_own)]
# Prop. 4.4's (I1)-(I3) on the moved instance, gamma_j = sigma_j sqrt(pi/2) from inst
gam_i = [g.subs(gam_sub).subs(inst) for g in (g1, g2)]
mu_1v, mu_2v, a_inv = inst[mu1], inst[mu1] + shift, inst[mu1]    # a_in = mu1
ineq = (bool(abs(mu_1v - mu_2v) < min(gam_i)) and bool(abs(a_inv - mu_1v) < min(gam_i))
        and bool(abs(a_inv - mu_2v) < gam_i[1]))
record(LITERAL, "exact",
       "moving mu2 by 1/10 changes each variance by exactly 1/400; (I1)-(I3) hold",
       ineq and all(ch == R(1, 400) for ch in changes))

# %% [markdown]
# ## 2. What KIAN's entropy term actually does
#
# The entropy enters SAC as $-\mathbb E[\log\pi(a_t\mid s)]$ over the sampled actions,
# with eq. 8:
# $$\pi^{\rm KIAN} = \hat w_1\mathcal N(a_{in};\mu_1,\sigma_1^2)
# + \hat w_2\mathcal N(\mu_2;\mu_2,\sigma_2^2),\qquad a_{in} = \mu_1+\sigma_1\varepsilon
# .$$ The second term is the constant $\hat w_2/\sqrt{2p\sigma_2^2}$. With the
# reparameterisation the first is $\hat w_1\varphi(\varepsilon)/\sigma_1$. **Neither
# involves $\mu_1$ or $\mu_2$**, for every $\varepsilon$, without the three
# inequalities. By contrast, the exact mixture density (eq. 9, KIAN's "naive" ablation)
# at the sampled action depends on $\mu_2$: at $\varepsilon = 0$, $\mu_1 = 0$,
# $\mu_2 = 1$, $\sigma = 1$, $\hat w = (\tfrac12, \tfrac12)$ its derivative in $\mu_2$
# is exactly $-e^{-1/2}/(1 + e^{-1/2})$.

# %%
def normal_sym(v, m, sd):
    return sp.exp(-(v - m) ** 2 / (2 * sd ** 2)) / sp.sqrt(2 * sp.pi * sd ** 2)


a_in = mu1 + s1 * eps_
log_kian = sp.simplify(sp.log(w * normal_sym(a_in, mu1, s1)
                              + (1 - w) * normal_sym(mu2, mu2, s2)))
a_fixed = sp.symbols("a", real=True)             # an action held fixed instead
log_fixed = sp.log(w * normal_sym(a_fixed, mu1, s1)
                   + (1 - w) * normal_sym(a_fixed, mu2, s2))
record("eq. 8 estimate free of the means (unsquashed)", "construction",
       "no mean left once a_in = mu1 + s1 eps and g is taken at its own mean; at a "
       "fixed action both means are there",
       not {mu1, mu2} & log_kian.free_symbols
       and sp.diff(log_fixed, mu1) != 0 and sp.diff(log_fixed, mu2) != 0)
log_naive = sp.log(w * normal_sym(a_in, mu1, s1) + (1 - w) * normal_sym(a_in, mu2, s2))
slope_naive = sp.diff(log_naive, mu2).subs({eps_: 0, mu1: 0, mu2: 1, s1: 1, s2: 1,
                                            w: R(1, 2)})
record("eq. 9 estimate free of the means", "exact",
       "d/dmu2 = -e^(-1/2) / (1 + e^(-1/2)) at one point",
       sp.simplify(slope_naive + sp.exp(-R(1, 2)) / (1 + sp.exp(-R(1, 2)))) == 0)

# %% [markdown]
# ## 3. A remark beyond the paper: the weights
#
# With eq. 8 the entropy estimate is
# $f(\hat w_1) = -\mathbb E_\varepsilon\log\big(\hat w_1 A + (1-\hat w_1)B\big)$ with
# $A = \varphi(\varepsilon)/\sigma_1$, $B = 1/\sqrt{2p\sigma_2^2}$. *Proof of the claim
# that it is maximised at a vertex:* (1)
# $f'' = \mathbb E[(A-B)^2/(\hat w_1A + (1-\hat w_1)B)^2] \ge 0$, so $f$ is convex and
# its maximum over $[0,1]$ is at an end; (2) $f(1) = \tfrac12\ln(2pe\sigma_1^2)$ and
# $f(0) = \tfrac12\ln(2p\sigma_2^2)$ (SymPy integrates); (3)
# $f(1) - f(0) = \tfrac12\ln(e\sigma_1^2/\sigma_2^2)$. So all weight goes to the inner
# policy iff $e\sigma_1^2 > \sigma_2^2$. **Sharp:** at $\sigma_2^2 = e\sigma_1^2$ the
# two ends tie exactly. The surrogate variance
# $\tfrac p6(\hat w_1\sigma_1^2+\hat w_2\sigma_2^2)$ is linear in $\hat w$, also
# maximised at a vertex. So eq. 8 fixes the separation, not the imbalance.

# %%
e = sp.symbols("e", real=True)
A = sp.exp(-e ** 2 / 2) / sp.sqrt(2 * sp.pi) / s1
B = 1 / sp.sqrt(2 * sp.pi * s2 ** 2)
integrand = -sp.log(w * A + (1 - w) * B)
claim_cv = "eq. 8 estimate convex in the weights, vertex maximiser"
record(claim_cv, "step", "d2/dw2 = (A - B)^2 / (w A + (1 - w) B)^2",
       sp.simplify(sp.diff(integrand, w, 2) - (A - B) ** 2 / (w * A + (1 - w) * B) ** 2)
       == 0)
phi = sp.exp(-e ** 2 / 2) / sp.sqrt(2 * sp.pi)
f1 = sp.integrate(phi * sp.expand_log(-sp.log(A), force=True), (e, -sp.oo, sp.oo))
f0 = -sp.log(B)
record(claim_cv, "step", "f(1) = ln(2 pi e s1^2)/2",
       sp.simplify(f1 - sp.log(2 * sp.pi * sp.E * s1 ** 2) / 2) == 0)
record(claim_cv, "step", "f(1) - f(0) = ln(e s1^2 / s2^2) / 2",
       sp.simplify(sp.expand_log(f1 - f0 - sp.log(sp.E * s1 ** 2 / s2 ** 2) / 2,
                                 force=True)) == 0)
record(claim_cv, "sharp", "tie at s2^2 = e s1^2",
       sp.simplify((f1 - f0).subs(s2, sp.sqrt(sp.E) * s1)) == 0)
record(claim_cv, "step", "surrogate variance linear in w",
       sp.simplify(sp.diff(V_hat_sigma, w, 2)) == 0)

GH_X, GH_W = np.polynomial.hermite_e.hermegauss(80)
GH_W = GH_W / GH_W.sum()


def npdf(v, m, sd):
    return np.exp(-0.5 * ((v - m) / sd) ** 2) / (np.sqrt(2 * np.pi) * sd)


ws = np.linspace(0, 1, 101)
for trial in range(40):
    sd1, sd2 = np.exp(rng.uniform(-1.5, 1.5, 2))
    f = np.array([(-GH_W * np.log(wv * npdf(GH_X, 0, 1) / sd1
                                  + (1 - wv) * npdf(0, 0, sd2))).sum() for wv in ws])
    best = ws[np.argmax(f)]
    record(claim_cv, "numeric", "quadrature: convex, maximiser as predicted",
           np.all(np.diff(f, 2) >= -1e-9)
           and best in (0.0, 1.0) and (best == 1.0) == (np.e * sd1 ** 2 > sd2 ** 2))

# %% [markdown]
# ## 4. The library (unsquashed check)
#
# `kgrl_min.actors.continuous.KIANActor` implements eq. 8 (`fusion="modified"`) and the
# exact mixture at the action taken (`fusion="naive"`). Its `kian_log_prob` and
# `mixture_log_prob` agree with the formulas above, and the actor's log-probability has
# **zero gradient with respect to the knowledge means** under eq. 8 and a nonzero one
# under the naive fusion.

# %%
import torch  # noqa: E402

from kgrl_min.actors.continuous import (  # noqa: E402
    KIANActor, gaussian_log_prob, gaussian_log_prob_at_mean, kian_log_prob,
    mixture_log_prob, tanh_log_det)

torch.set_num_threads(1)   # small tensors: one thread is faster on a shared machine


def T(v):
    return torch.tensor(np.asarray(v, dtype=float), dtype=torch.float64)


for trial in range(20):
    wv, sd1, sd2 = rng.uniform(0.05, 0.95), *np.exp(rng.uniform(-1, 1, 2))
    m1v, m2v, ev = *rng.normal(0, 1, 2), rng.normal()
    a_inner = m1v + sd1 * ev
    log_w = torch.log(T([[wv, 1 - wv]]))
    lp_in = gaussian_log_prob(T([[a_inner]]), T([[m1v]]), T([[np.log(sd1)]]))
    lib8 = kian_log_prob(log_w, lp_in, gaussian_log_prob_at_mean(T([sd2]), 1)).item()
    by_hand8 = np.log(wv * npdf(a_inner, m1v, sd1) + (1 - wv) * npdf(m2v, m2v, sd2))
    comp = T([[np.log(npdf(a_inner, m1v, sd1)), np.log(npdf(a_inner, m2v, sd2))]])
    by_hand9 = np.log(wv * npdf(a_inner, m1v, sd1) + (1 - wv) * npdf(a_inner, m2v, sd2))
    record("library eq. 8 / eq. 9 (unsquashed, two policies)", "numeric",
           "matches the formulas",
           abs(lib8 - by_hand8) < 1e-12
           and abs(mixture_log_prob(log_w, comp).item() - by_hand9) < 1e-12)

grads = {}
for fusion in ("modified", "naive"):
    torch.manual_seed(budget.seed(1))
    actor = KIANActor(obs_dim=5, act_dim=2, knowledge_names=["g1", "g2"],
                      knowledge_stds=[0.3, 0.5], hidden=(32, 32), fusion=fusion)
    obs = torch.randn(256, 5)
    know = (torch.rand(256, 2, 2) * 1.6 - 0.8).requires_grad_(True)
    _, logp, extras = actor(obs, know)
    logp.sum().backward()
    # know.grad is None when log pi does not depend on the knowledge means at all
    grads[fusion] = 0.0 if know.grad is None else know.grad.abs().max().item()
    if fusion == "modified":
        picked = len(set(extras["choice"].tolist()))
print("max |d log pi / d knowledge means|:", {k: f"{v:.3g}" for k, v in grads.items()})
record("library: eq. 8 free of the knowledge means", "numeric",
       "zero gradient (modified), nonzero (naive), all three policies picked",
       grads["modified"] == 0.0 and grads["naive"] > 1e-3 and picked == 3)

# %% [markdown]
# ## 5. The library's tanh-squashed inner policy
#
# The library's inner policy is squashed: $a_{in} = \tanh(u)$,
# $u = \mu_1 + \sigma_1\varepsilon$, with density
# $\log\pi_{in}(a_{in}) = \log\mathcal N(u;\mu_1,\sigma_1^2) - \log(1-\tanh^2u)$. The
# first term is free of $\mu_1$ (as above), the Jacobian term is not:
# $\partial_{\mu_1}\log\pi_{in} = 2\tanh(u)$. So, unlike the unsquashed case,
# $$\partial_{\mu_1}\log\pi^{\rm KIAN} = 2 r\tanh(u),\qquad
# r = \frac{\hat w_1\pi_{in}(a_{in})}{\pi^{\rm KIAN}} \in (0, 1),$$ which is **not
# zero** (exact instance: $\varepsilon = 0$, $\mu_1 = \tfrac12$). The entropy bonus
# $-\log\pi$ pulls $u$ toward 0, the centre of the action box. But the knowledge means
# still do not appear, so $\partial_{\mu_g}\log\pi^{\rm KIAN} = 0$ and
# $\partial_{\mu_1}\partial_{\mu_g}\log\pi^{\rm KIAN} = 0$: the force on $\mu_1$ does
# not depend on where the knowledge policy is. Prop. 4.5's message (no separating force)
# survives the squashing; the statement "the estimate does not involve $\mu_1$" does
# not. SymPy proves the gradient formula symbolically (the Jacobian term, then the
# chain rule) and $0 < r < 1$; that no knowledge mean appears holds by construction
# (eq. 8 evaluates $\pi_g$ at its own mean), checked as the symbol's absence.

# %%
mg = sp.symbols("mu_g", real=True)
u = mu1 + s1 * eps_
log_pin_sq = sp.log(normal_sym(u, mu1, s1)) - sp.log(1 - sp.tanh(u) ** 2)
log_kian_sq = sp.log(w * sp.exp(log_pin_sq) + (1 - w) * normal_sym(mg, mg, s2))
claim_sq = "eq. 8 estimate free of the inner mean (tanh-squashed)"
NO_FORCE = "eq. 8, tanh-squashed: no separating force"
log_fixed_sq = sp.log(w * sp.exp(log_pin_sq) + (1 - w) * normal_sym(a_fixed, mg, s2))
record(NO_FORCE, "construction",
       "mu_g is absent from log pi_KIAN (g at its own mean), not at a fixed action",
       mg not in log_kian_sq.free_symbols and mg in log_fixed_sq.free_symbols)
GRAD = "eq. 8, tanh-squashed: d/dmu1 log pi_KIAN = 2 r tanh(u), 0 < r < 1"
record(GRAD, "step", "(1) d/dmu1 log pi_in = 2 tanh(u): the Jacobian term",
       sp.simplify(sp.diff(log_pin_sq, mu1) - 2 * sp.tanh(u)) == 0)
r_sym = w * sp.exp(log_pin_sq) / sp.exp(log_kian_sq)
record(GRAD, "step", "(2) d/dmu1 log pi_KIAN = 2 r tanh(u), for all symbols",
       sp.simplify(sp.diff(log_kian_sq, mu1) - 2 * r_sym * sp.tanh(u)) == 0)
ka_, q_ = sp.symbols("kappa q", positive=True)   # w = 1/(1 + kappa) in (0, 1)
on_01 = {w: 1 / (1 + ka_)}
sech = {sp.tanh(u) ** 2: 1 - q_}                  # 1 - tanh^2 u = sech^2 u = q > 0
record(GRAD, "step", "(3) 0 < r < 1: r > 0 and 1/r - 1 > 0 (w in (0, 1))",
       sp.simplify(r_sym.subs(on_01).subs(sech)).is_positive is True
       and sp.simplify((1 / r_sym - 1).subs(on_01).subs(sech)).is_positive is True)
at_pt = {eps_: 0, mu1: R(1, 2), s1: 1, s2: 1, w: R(1, 2), mg: 0}
slope_sq = sp.diff(log_kian_sq, mu1).subs(at_pt)
record(claim_sq, "exact", "d/dmu1 log pi_KIAN > 0 at eps = 0, mu1 = 1/2",
       bool(slope_sq > 0))

# the library: d log pi / d mu for the squashed inner actor, per sample, vs 2 r tanh(u)
mu_t = T(rng.normal(0, 0.8, (64, 1))).requires_grad_(True)
ls_t = T(rng.normal(-0.5, 0.3, (64, 1)))
u_t = mu_t + torch.exp(ls_t) * T(rng.normal(size=(64, 1)))
lp_t = gaussian_log_prob(u_t, mu_t, ls_t) - tanh_log_det(u_t)
log_w_t = torch.log(T([[0.6, 0.4]])).expand(64, -1)
lk_t = kian_log_prob(log_w_t, lp_t, gaussian_log_prob_at_mean(T([0.4]), 1))
(g_mu,) = torch.autograd.grad(lk_t.sum(), mu_t)
r_t = (log_w_t[:, 0] + lp_t - lk_t).exp()
formula = 2 * r_t * torch.tanh(u_t[:, 0])
record(GRAD, "numeric", "library gradient = 2 r tanh(u), per sample",
       torch.allclose(g_mu[:, 0], formula.detach(), atol=1e-12))
record(claim_sq, "numeric", "library gradient nonzero", g_mu.abs().max().item() > 1e-2)
torch.manual_seed(budget.seed(2))
actor = KIANActor(obs_dim=5, act_dim=2, knowledge_names=["g1"], knowledge_stds=[0.3],
                  hidden=(32, 32), fusion="modified")
obs = torch.randn(128, 5)
_, logp, _ = actor(obs, torch.rand(128, 1, 2) * 1.6 - 0.8)
mean_bias = actor.inner_actor.head.bias
(g_bias,) = torch.autograd.grad(logp.sum(), mean_bias)
print(f"KIANActor (eq. 8): |d log pi / d inner mean bias| = "
      f"{g_bias[:2].abs().max().item():.3g}")
record(claim_sq, "numeric", "KIANActor: the inner mean's gradient is nonzero",
       g_bias[:2].abs().max().item() > 1e-3)

# %% [markdown]
# ## 6. Picture

# %%
fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.2))
deltas = np.linspace(-5, 5, 201)
wv, sd1, sd2 = 0.6, 1.0, 0.4
rec = np.pi / 6 * (wv * sd1 ** 2 + (1 - wv) * sd2 ** 2)
axes[0].plot(deltas, np.full_like(deltas, rec), label="recentred (Prop. 4.5)")
axes[0].plot(deltas, rec + wv * (1 - wv) * deltas ** 2, ":", label="own-centred")
axes[0].plot(deltas, wv * sd1 ** 2 + (1 - wv) * sd2 ** 2 + wv * (1 - wv) * deltas ** 2,
             label="fused policy (eq. 3)")
axes[0].plot(deltas, wv * sd1 ** 2 + wv * (1 - wv) * deltas ** 2, "--",
             label="KIAN's samples")
axes[0].set(xlabel="Delta = mu_1 - mu_2", ylabel="variance", title="w_1 = 0.6")
axes[0].legend()
crn = np.random.default_rng(budget.seed(3)).normal(size=4000)
est8 = [-np.log(wv * npdf(crn, 0, sd1) + (1 - wv) * npdf(0, 0, sd2)).mean()
        for _ in deltas]
est9 = [(wv * -np.log(wv * npdf(d0 + sd1 * crn, d0, sd1)
                      + (1 - wv) * npdf(d0 + sd1 * crn, 0, sd2)).mean()
         + (1 - wv) * -np.log(wv * npdf(0, d0, sd1) + (1 - wv) * npdf(0, 0, sd2)))
        for d0 in deltas]
axes[1].plot(deltas, est8, label="eq. 8 (KIAN)")
axes[1].plot(deltas, est9, label="eq. 9 (naive)")
axes[1].set(xlabel="Delta", ylabel="-E log pi (nats)", title="what the bonus sees")
axes[1].legend()
show(fig, "Variances and entropy estimates against the distance of the means.\n"
          "Closed forms and 4000 common random numbers, no training run.")

# %% [markdown]
# ## Verdict
#
# Computed from the checks above, word for word (`proofs/_evidence.py`); the cell
# below prints every verdict and checks it against `proofs/README.md`.
#
# * **Prop. 4.5, read literally** (the variance of the fused policy, or of KIAN's
#   samples): **false**, exact counterexample.
# * **Prop. 4.5 for the recentred surrogate:** holds (proved), by construction: $\mu_2$
#   leaves at the recentring step $\mu_2\to\mu_1$; the own-centred mixture keeps
#   $\hat w_1\hat w_2\Delta^2$.
# * **KIAN's entropy estimate** (eq. 8) does not depend on the knowledge means, by
#   construction (zero gradient in the library). With the library's tanh squashing it
#   does depend on the inner mean (exact), through $2r\tanh(u)$ (proved), but not on
#   the distance (by construction).
# * Beyond the paper: the estimate is convex in the weights, maximised at a vertex
#   (inner policy iff $e\sigma_1^2>\sigma_2^2$, sharp).

# %%
verdicts = EVIDENCE.report("prop_4_5_variance_independence.py")
