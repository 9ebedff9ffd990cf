"""Mutation test for the proof notebooks: a wrong claim must make its notebook fail.

Each mutant is one planned edit of one notebook (a changed constant, a flipped
inequality, a wrong closed form, a hypothesis widened, an instance changed so that a
hypothesis it relies on fails, an evidence kind swapped, a sign flipped deep in a
derivation), applied to a copy of the source, never to ``proofs/``. A mutant is *killed*
when its notebook fails: an assertion, an error, the notebook's own check of its
verdicts against the table of ``proofs/README.md`` (``proofs/_evidence.py``), or a run
past ``TIMEOUT_S``. The test requires:

* every unmutated notebook to pass (otherwise every mutant would be "killed" for free);
* every planned edit to match its notebook exactly once, inside one cell (a stale mutant
  is an error);
* every mutant killed, unless it is listed in ``KNOWN_SURVIVORS`` with the reason (an
  equivalent mutant, or a check to strengthen); at least ``MIN_MUTANTS`` mutants, with
  at least ``MIN_PER_KIND`` of each kind the proofs' review asked for;
* the README's verdict table to agree, row for row and in both directions, with the
  verdicts the notebooks print.

How it runs. A driver process (this file run as a script) executes one notebook cell by
cell. Before the cell that holds a mutant's edit it forks: the child runs the mutated
cell and every cell after it, the parent goes on with the unmutated notebook. The
child's run is a full run of the mutated notebook (the cells before the edit are the
same code, run in the same order from the same seeds); only that shared prefix is run
once instead of once per mutant. Drivers for different notebooks run in parallel.

Full run (every mutant; what CI runs)::

    .venv/bin/python -m pytest tests/test_proof_mutations.py -q

``KGRL_MUTANTS=sample`` runs a fixed third of the mutants (every third one) for a quick
local check; ``KGRL_MUTANT_WORKERS`` sets the number of notebooks run in parallel
(default 2).
"""
from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROOFS = ROOT / "proofs"
TIMEOUT_S = 300

NB41 = "prop_4_1_entropy_imbalance_discrete.py"
NB42 = "prop_4_2_entropy_imbalance_continuous.py"
NB43 = "prop_4_3_distribution_separation.py"
NB44 = "prop_4_4_gmm_approximation.py"
NB45 = "prop_4_5_variance_independence.py"
NBKL = "lemma_kl_uniform_gaussian.py"
NOTEBOOKS = (NB41, NB44, NB42, NB45, NBKL, NB43)        # the longest first

CONST, FLIP, FORM = "constant", "inequality flipped", "closed form"
WIDE, INST = "hypothesis widened", "instance breaks a hypothesis"
KIND, SIGN = "evidence kind swapped", "sign flipped in a derivation"
#: the kinds the proofs' review asked for, each with at least MIN_PER_KIND mutants
REVIEW_KINDS = (WIDE, INST, KIND, SIGN)
MIN_MUTANTS, MIN_PER_KIND = 60, 8


@dataclass(frozen=True)
class Mutant:
    notebook: str
    kind: str
    name: str
    old: str
    new: str


MUTANTS = [
    # --- Prop. 4.1 -------------------------------------------------------------------
    Mutant(NB41, CONST, "T3: right-hand side x 0.1 (false: the pairs reach 0.39)",
           "    return sqrt(2 * log1p(eta)) + 2 * eta",
           "    return 0.1 * (sqrt(2 * log1p(eta)) + 2 * eta)"),
    Mutant(NB41, CONST, "T3: constant 2 eta -> 20 eta (true, changes the factor)",
           "    return sqrt(2 * log1p(eta)) + 2 * eta",
           "    return sqrt(2 * log1p(eta)) + 20 * eta"),
    Mutant(NB41, CONST, "T2: constant 1 -> 9/10 (false: B attains 1)",
           "T2_CONST = 1\n", "T2_CONST = Q(9, 10)\n"),
    Mutant(NB41, CONST, "T2: constant 1 -> 11/10 (true, not sharp)",
           "T2_CONST = 1\n", "T2_CONST = Q(11, 10)\n"),
    Mutant(NB41, CONST, "A: maximiser 1/3 -> 1/4",
           "w_a = Q(1, 3)\n", "w_a = Q(1, 4)\n"),
    Mutant(NB41, FORM, "A: wrong closed form K / (K + sqrt N)",
           "sp.simplify(w_star_expr - K / (K + 2 * sp.sqrt(N))) == 0",
           "sp.simplify(w_star_expr - K / (K + sp.sqrt(N))) == 0"),
    Mutant(NB41, FLIP, "A.1: flipped inequality, terms pi_i - M",
           "terms = [M - pi_i for pi_i in pis]", "terms = [pi_i - M for pi_i in pis]"),
    Mutant(NB41, SIGN, "Pinsker: dg/dy with (1 - 2y) instead of (1 - 2y)^2",
           "sign_factor = (1 - 2 * y_) ** 2 / (y_ * (1 - y_))",
           "sign_factor = (1 - 2 * y_) / (y_ * (1 - y_))"),
    Mutant(NB41, FLIP, "T1: flipped criterion (margin >= 0)",
           "(entropy(P[0]) >= h - 1e-9) == (margin <= 0))",
           "(entropy(P[0]) >= h - 1e-9) == (margin >= 0))"),
    Mutant(NB41, FLIP, "random search: certificate asked for w1 < w1* - 0.01 (unsound)",
           "c = Q(round(wv[0] + 0.01, 3))", "c = Q(round(wv[0] - 0.01, 3))"),
    Mutant(NB41, SIGN, "beta-softmax: small-beta slope with the wrong sign",
           "sp.simplify(lin_coef + (pin_s[0] - sp.Rational(1, 4))) == 0",
           "sp.simplify(lin_coef - (pin_s[0] - sp.Rational(1, 4))) == 0"),
    Mutant(NB41, SIGN, "dH/dbeta = +beta Var (wrong sign)",
           "sp.simplify(sp.diff(H_beta, beta) + beta * var_x) == 0",
           "sp.simplify(sp.diff(H_beta, beta) - beta * var_x) == 0"),
    Mutant(NB41, SIGN, "lemma L: d2H/dw2 = +sum (a - b)^2 / p",
           "second = sp.diff(H_line, w, 2) + sum(",
           "second = sp.diff(H_line, w, 2) - sum("),
    Mutant(NB41, SIGN, "(*): H - ln M = sum_i pi_i ln(M / pi_i)",
           "star_lower = sum(q * sp.log(M3 / q) for q in p3) - (H3 + sp.log(M3))",
           "star_lower = sum(q * sp.log(M3 / q) for q in p3) - (H3 - sp.log(M3))"),
    Mutant(NB41, SIGN, "beta-softmax: ln softmax = beta x + ln Z",
           "H_beta = -sum(pk_ * (beta * xi - sp.log(Z))",
           "H_beta = -sum(pk_ * (beta * xi + sp.log(Z))"),
    Mutant(NB41, SIGN, "T2 step (4): M_1 = (1 - eta) / d",
           "gap_t2 = (((1 + eta2) / dd) / Mj", "gap_t2 = (((1 - eta2) / dd) / Mj"),
    Mutant(NB41, SIGN, "T3 step (5): (1 - w1)(u - q) in the decomposition",
           "- (w1 * (p1s - us) + (1 - w1) * (q_ - us))) == 0)",
           "- (w1 * (p1s - us) + (1 - w1) * (us - q_))) == 0)"),
    Mutant(NB41, SIGN, "T3 step (5): triangle with |a||b| + ab",
           "- 2 * (sp.Abs(ra) * sp.Abs(rb) - ra * rb)) == 0",
           "- 2 * (sp.Abs(ra) * sp.Abs(rb) + ra * rb)) == 0"),
    Mutant(NB41, SIGN, "T3 limit family: an entry 1 - tau + s (no longer sums to 1)",
           "up_h, down_h = 1 + tau_h + s_h, 1 + tau_h - s_h",
           "up_h, down_h = 1 - tau_h + s_h, 1 + tau_h - s_h"),
    Mutant(NB41, INST, "T3 stored pair: mass moved to A, vertex condition fails",
           "[Q(156637124, 10 ** 9)] * 5 + [Q(97225030, 10 ** 9)] * 2\n"
           "        + [Q(22364320, 10 ** 9)]]",
           "[Q(158000000, 10 ** 9)] * 5 + [Q(97225030, 10 ** 9)] * 2\n"
           "        + [Q(15549940, 10 ** 9)]]"),
    Mutant(NB41, INST, "T3 family member: sigma^2 > 1/e, vertex condition fails",
           "Q(3679, 10 ** 4), Q(606, 10 ** 6)", "Q(3679, 10 ** 4), Q(616, 10 ** 6)"),
    Mutant(NB41, INST, "paraphrase: p_b = (13/15, 1/15, 1/15, 0), lower entropy",
           "pb = [Q(3, 5)] + [Q(2, 15)] * 3",
           "pb = [Q(13, 15)] + [Q(1, 15)] * 2 + [Q(0)]"),
    Mutant(NB41, INST, "B: w1 = 1/5, the weights no longer sum to 1",
           "w_b = [Q(1, 10)] + [Q(1, 100)] * (d_b - k_b)",
           "w_b = [Q(1, 5)] + [Q(1, 100)] * (d_b - k_b)"),
    Mutant(NB41, KIND, "Prop. 4.1's exact check B recorded as a proof step",
           'record("Prop. 4.1", "exact", "B: every ratio of norms is 1/10"',
           'record("Prop. 4.1", "step", "B: every ratio of norms is 1/10"'),
    Mutant(NB41, KIND, "proof step (iii) recorded as numeric (prints 'holds')",
           'record("proof step (iii)", "exact", "argmax pi_1 != argmin pi_2",',
           'record("proof step (iii)", "numeric", "argmax pi_1 != argmin pi_2",'),
    Mutant(NB41, KIND, "(T1)'s proof step recorded as numeric",
           'record("(T1)", "step", "slope from e_1 toward e_2',
           'record("(T1)", "numeric", "slope from e_1 toward e_2'),
    Mutant(NB41, KIND, "(T2): its hypothesis no longer shown needed",
           'EVIDENCE.needs("(T2)", "u reachable", claim_t2_free)', "pass"),
    Mutant(NB41, KIND, "the paper's statements not marked as the paper's",
           "    claim(paper_claim, paper=True)", "    claim(paper_claim, paper=False)"),
    Mutant(NB41, KIND, "(T3) limit family recorded as sharp",
           'record("(T3)", "factor", "limit family: c* >= 1/sqrt(2e)",',
           'record("(T3)", "sharp", "limit family: c* >= 1/sqrt(2e)",'),
    # --- Prop. 4.2 -------------------------------------------------------------------
    Mutant(NB42, CONST, "Shannon: bound ln(2 pi var)/2 + 1/3",
           "    return sp.log(2 * sp.pi * var) / 2 + sp.Rational(1, 2)",
           "    return sp.log(2 * sp.pi * var) / 2 + sp.Rational(1, 3)"),
    Mutant(NB42, FORM, "variance maximiser: clip(1/2 + (s1^2 - s2^2) / Delta^2)",
           "return float(np.clip(0.5 + (s1v ** 2 - s2v ** 2) / (2 * dv ** 2), 0, 1))",
           "return float(np.clip(0.5 + (s1v ** 2 - s2v ** 2) / (dv ** 2), 0, 1))"),
    Mutant(NB42, FORM, "threshold: slope s1^2 - s2^2 - 2 Delta^2",
           "sp.diff(V_D, w).subs(w, 1) - (s1 ** 2 - s2 ** 2 - D ** 2)",
           "sp.diff(V_D, w).subs(w, 1) - (s1 ** 2 - s2 ** 2 - 2 * D ** 2)"),
    Mutant(NB42, CONST, "'>>' factor: k >= 3 claimed sharp",
           "K_SHARP = 2  ", "K_SHARP = 3  "),
    Mutant(NB42, CONST, "'>>' factor: k >= 3/2 claimed sufficient",
           "K_SHARP = 2  ", "K_SHARP = R(3, 2)  "),
    Mutant(NB42, SIGN, "entropy slope: s2^2 - Delta^2 - s1^2",
           "slope_toward_2 - (s2 ** 2 + (mu1 - mu2) ** 2 - s1 ** 2)",
           "slope_toward_2 - (s2 ** 2 - (mu1 - mu2) ** 2 - s1 ** 2)"),
    Mutant(NB42, FLIP, "entropy criterion flipped (margin < 0)",
           "(wH == 1.0) == (margin > 0))", "(wH == 1.0) == (margin < 0))"),
    Mutant(NB42, SIGN, "variance, line 2: + 2 w1 w2 mu1 mu2",
           "    - 2 * W1 * W2 * mu1 * mu2,", "    + 2 * W1 * W2 * mu1 * mu2,"),
    Mutant(NB42, SIGN, "Shannon step (2): E_f[-ln g] with - c1 mu",
           "ce_f = c2_ * (mu ** 2 + s ** 2) + c1_ * mu + c0_",
           "ce_f = c2_ * (mu ** 2 + s ** 2) - c1_ * mu + c0_"),
    Mutant(NB42, SIGN, "entropy criterion step (1): d/dt (-p ln p) sign",
           "sp.diff(-pt * sp.log(pt), tt) + (Pj - P1) * (sp.log(pt) + 1)) == 0)",
           "sp.diff(-pt * sp.log(pt), tt) - (Pj - P1) * (sp.log(pt) + 1)) == 0)"),
    Mutant(NB42, SIGN, "'>>' factor: margin s1^2 (1 - 2/k) - alpha + beta",
           "(s1 ** 2 * (1 - 2 / k_) + al_ + be_)",
           "(s1 ** 2 * (1 - 2 / k_) - al_ + be_)"),
    Mutant(NB42, WIDE, "sharp form: w* = 1 claimed down to margin -1e-5",
           "           bool(w_st == 1) == bool(margin_at >= 0))",
           "           bool(w_st == 1) == bool(margin_at >= R(-1, 10 ** 5)))"),
    Mutant(NB42, INST, "only s1^2 >> s2^2: Delta^2 = 1/200, so both conditions hold",
           '"only s1^2 >> s2^2 suffices": (1, R(1, 100), 4),',
           '"only s1^2 >> s2^2 suffices": (1, R(1, 100), R(1, 200)),'),
    Mutant(NB42, INST, "sharp form: the scan's instance moved off the threshold",
           "at = {s1: 1, D: R(1, 2), s2: sp.sqrt(R(3, 4) + delta)}",
           "at = {s1: 1, D: R(1, 3), s2: sp.sqrt(R(3, 4) + delta)}"),
    Mutant(NB42, KIND, "Shannon's equality for a Gaussian recorded as a step",
           'record("Shannon\'s bound", "sharp", "equality for a Gaussian",',
           'record("Shannon\'s bound", "step", "equality for a Gaussian",'),
    Mutant(NB42, KIND, "Shannon's bound not marked as the paper's",
           'SHANNON = EVIDENCE.claim("Shannon\'s bound", paper=True)',
           'SHANNON = EVIDENCE.claim("Shannon\'s bound", paper=False)'),
    Mutant(NB42, KIND, "dropped '>>' condition: counterexample recorded as numeric",
           '    record(name, "exact", f"s1^2 >= {k_drop}',
           '    record(name, "numeric", f"s1^2 >= {k_drop}'),
    # --- Prop. 4.3 -------------------------------------------------------------------
    Mutant(NB43, FORM, "flow: Delta0 exp(2 w w2 t)",
           "sp.simplify(sol.rhs - D0 * sp.exp(4 * w * (1 - w) * t)) == 0",
           "sp.simplify(sol.rhs - D0 * sp.exp(2 * w * (1 - w) * t)) == 0"),
    Mutant(NB43, FORM, "finite step: factor 1 + 2 h w w2",
           "(1 + 4 * h * w * (1 - w)) * (mu1 - mu2)",
           "(1 + 2 * h * w * (1 - w)) * (mu1 - mu2)"),
    Mutant(NB43, WIDE, "dropped hypothesis: w = 1/2 as the 'w1 w2 = 0' counterexample",
           "sp.diff(V.subs(w, 1), mu1) == 0 and sp.diff(V.subs(w, 1), mu2) == 0",
           "sp.diff(V.subs(w, R(1, 2)), mu1) == 0"),
    Mutant(NB43, FORM, "m = 3: wrong closed form 5 e^(t/5) - 4 e^(13 t/25)",
           "(5 * sp.exp(t / 5) - 4 * sp.exp(12 * t / 25))) == 0",
           "(5 * sp.exp(t / 5) - 4 * sp.exp(13 * t / 25))) == 0"),
    Mutant(NB43, CONST, "m = 3: crossing time (25/6) ln(5/4)",
           "t_star = R(25, 7) * sp.log(R(5, 4))",
           "t_star = R(25, 6) * sp.log(R(5, 4))"),
    Mutant(NB43, FORM, "Fisher information of sqrt(s) Z claimed 2/s",
           "sp.simplify(J_gauss - 1 / sq) == 0", "sp.simplify(J_gauss - 2 / sq) == 0"),
    Mutant(NB43, WIDE, "conditions widened to w1 w2 >= 0 (w = 0, 1 inside)",
           "inside = w_b * (1 - w_b) > 0 and d_b != 0",
           "inside = w_b * (1 - w_b) >= 0 and d_b != 0"),
    Mutant(NB43, SIGN, "flow: rate from g1 + g2",
           "rate = sp.simplify((g1 - g2).subs(mu1, mu2 + Delta_t(t)))",
           "rate = sp.simplify((g1 + g2).subs(mu1, mu2 + Delta_t(t)))"),
    Mutant(NB43, SIGN, "m >= 3: gradient 2 w_j (mean - mu_j)",
           "(sp.diff(V3, mm[j]) - 2 * v[j] * (mm[j] - mbar))",
           "(sp.diff(V3, mm[j]) - 2 * v[j] * (mbar - mm[j]))"),
    Mutant(NB43, SIGN, "variance model with - w w2 Delta^2",
           "V = w * s1 ** 2 + (1 - w) * s2 ** 2 + w * (1 - w) * (mu1 - mu2) ** 2",
           "V = w * s1 ** 2 + (1 - w) * s2 ** 2 - w * (1 - w) * (mu1 - mu2) ** 2"),
    Mutant(NB43, KIND, "m = 3 closed form recorded as a proof step",
           'record(claim3, "exact", "mu2 - mu1 = 5 e^(t/5) - 4 e^(12 t/25)",',
           'record(claim3, "step", "mu2 - mu1 = 5 e^(t/5) - 4 e^(12 t/25)",'),
    Mutant(NB43, KIND, "the unstable point's proof step recorded as exact",
           'record("Delta0 = 0 is an unstable stationary point", "step",',
           'record("Delta0 = 0 is an unstable stationary point", "exact",'),
    Mutant(NB43, KIND, "m >= 3 gradient's proof step recorded as numeric",
           'record("m >= 3: gradient 2 w_j (mu_j - mean)", "step",',
           'record("m >= 3: gradient 2 w_j (mu_j - mean)", "numeric",'),
    # --- Prop. 4.4 -------------------------------------------------------------------
    Mutant(NB44, CONST, "C2: upper constant e^(0.9 pi) (false)",
           "C2_LOW, C2_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi) ",
           "C2_LOW, C2_HIGH = sp.exp(-sp.pi / 4), sp.exp(9 * sp.pi / 10) "),
    Mutant(NB44, CONST, "C1: lower constant e^(-pi/5) (false)",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi / 4) ",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 5), sp.exp(sp.pi / 4) "),
    Mutant(NB44, CONST, "C1: upper constant e^(pi/3) (true, not sharp)",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi / 4) ",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi / 3) "),
    Mutant(NB44, CONST, "counterexample: factor 22/3 instead of 23/3",
           "sp.simplify(kian_cx / recentred_cx - R(23, 3)) == 0",
           "sp.simplify(kian_cx / recentred_cx - R(22, 3)) == 0"),
    Mutant(NB44, WIDE, "(I2) widened to 2 min(gamma)",
           "i2 = abs(self.a_in - self.mu_in) < mins",
           "i2 = abs(self.a_in - self.mu_in) < 2 * mins"),
    Mutant(NB44, WIDE, "(C2) sampled without the strengthened (I1)",
           "p = sample_problem(n, rng, edge=(k % 2 == 0), strengthened=True)",
           "p = sample_problem(n, rng, edge=(k % 2 == 0), strengthened=False)"),
    Mutant(NB44, WIDE, "(C2): strengthened (I1) widened to 2 min(gamma)",
           "lim1 = min(self.g_in, self.g_g.min()) if strengthened else mins",
           "lim1 = 2 * min(self.g_in, self.g_g.min()) if strengthened else mins"),
    Mutant(NB44, WIDE, "(I1) widened to 1.5 min(gamma_in, gamma_g)",
           "i1 = np.abs(self.mu_in - self.mu_g) < lim1",
           "i1 = np.abs(self.mu_in - self.mu_g) < 1.5 * lim1"),
    Mutant(NB44, WIDE, "(I3) widened to 2 gamma_g",
           "i3 = np.abs(self.a_in - self.mu_g) < self.g_g",
           "i3 = np.abs(self.a_in - self.mu_g) < 2 * self.g_g"),
    Mutant(NB44, WIDE, "exact (I3) widened to 2 gamma_g",
           "i3 = all(bool(abs(self.a_in - m) < g) for m, g in",
           "i3 = all(bool(abs(self.a_in - m) < 2 * g) for m, g in"),
    Mutant(NB44, WIDE, "exact strengthened (I1) widened to 2 min(gamma)",
           "lim1 = [sp.Min(self.g_in, *self.g_g)] * len(self.g_g)",
           "lim1 = [2 * sp.Min(self.g_in, *self.g_g)] * len(self.g_g)"),
    Mutant(NB44, INST, "counterexample: mu_g2 = -2, (I1) fails",
           "mu_g=[R(1, 20), -1], s_g=[R(1, 10), 1],",
           "mu_g=[R(1, 20), -2], s_g=[R(1, 10), 1],"),
    Mutant(NB44, INST, "(C1) lower family: a_in at (1 + eps) gamma, (I2) fails",
           "w=[1 - ep, ep], a_in=(1 - ep) * gam1)",
           "w=[1 - ep, ep], a_in=(1 + ep) * gam1)"),
    Mutant(NB44, INST, "d_a corner families outside the box",
           "corner = [(1 - e) * gam1] * d_dims", "corner = [(1 + e) * gam1] * d_dims"),
    Mutant(NB44, INST, "own-centred instance: mu_g at 11/10 gamma, hypothesis fails",
           "own_cx = Exact(0, 1, [R(9, 10) * gam1, -R(9, 10) * gam1]",
           "own_cx = Exact(0, 1, [R(11, 10) * gam1, -R(9, 10) * gam1]"),
    Mutant(NB44, INST, "(C2) family: the boundary moved to t = 1/2",
           "return Exact(0, 1, [0, t * gam1 / 10], [R(1, 10), 1]",
           "return Exact(0, 1, [0, t * gam1 / 5], [R(1, 10), 1]"),
    Mutant(NB44, FORM, "(G1): exp(-pi t^2 / 2)",
           "sp.simplify(N(m_ + tt * gam) / N(m_) - sp.exp(-sp.pi * tt ** 2 / 4)) == 0",
           "sp.simplify(N(m_ + tt * gam) / N(m_) - sp.exp(-sp.pi * tt ** 2 / 2)) == 0"),
    Mutant(NB44, SIGN, "Lemma R: (1 + c) B",
           "sp.expand(low_gap - (al_ + cc * be_ + (1 - cc) * B_)) == 0",
           "sp.expand(low_gap - (al_ + cc * be_ + (1 + cc) * B_)) == 0"),
    Mutant(NB44, CONST, "d_a dimensions: the 1-D constant e^(-pi/4) claimed",
           "sp.simplify(sp.limit(ratio_low_d, ep, 0) - sp.exp(-da * sp.pi / 4)) == 0",
           "sp.simplify(sp.limit(ratio_low_d, ep, 0) - sp.exp(-sp.pi / 4)) == 0"),
    Mutant(NB44, SIGN, "(G2) written as exp(+pi t^2)",
           "g1_t, g2_t = sp.exp(-sp.pi * tt ** 2 / 4), sp.exp(-sp.pi * tt ** 2)",
           "g1_t, g2_t = sp.exp(-sp.pi * tt ** 2 / 4), sp.exp(sp.pi * tt ** 2)"),
    Mutant(NB44, SIGN, "recentred KL: pi/12 - (c - mu)^2 / (2 s^2)",
           "kl_shift - sp.pi / 12 - (c_ - mu0) ** 2 / (2 * s ** 2)",
           "kl_shift - sp.pi / 12 + (c_ - mu0) ** 2 / (2 * s ** 2)"),
    Mutant(NB44, KIND, "2-D counterexample recorded as a proof step",
           'record("(C1) with 1-D constants, d_a = 2", "exact",',
           'record("(C1) with 1-D constants, d_a = 2", "step",'),
    Mutant(NB44, KIND, "(C1) without a hypothesis: counterexamples recorded as numeric",
           'record(name_out, "exact", "t = 101/100:',
           'record(name_out, "numeric", "t = 101/100:'),
    Mutant(NB44, KIND, "Prop. 4.4 not marked as the paper's",
           "    EVIDENCE.claim(paper_claim, paper=True)",
           "    EVIDENCE.claim(paper_claim, paper=False)"),
    # --- Prop. 4.5 -------------------------------------------------------------------
    Mutant(NB45, FORM, "surrogate variance (pi/4)(w s1^2 + w2 s2^2)",
           "V_hat_sigma - sp.pi / 6 * (w * s1 ** 2 + (1 - w) * s2 ** 2)) == 0",
           "V_hat_sigma - sp.pi / 4 * (w * s1 ** 2 + (1 - w) * s2 ** 2)) == 0"),
    Mutant(NB45, CONST, "literal reading claimed: moving mu2 leaves the variances",
           "ineq and all(ch == R(1, 400) for ch in changes))",
           "ineq and all(ch == 0 for ch in changes))"),
    Mutant(NB45, FORM, "recentring keeps Delta: V_own - V_rec = 0",
           "sp.simplify(V_own - V_rec - w * (1 - w) * (mu1 - mu2) ** 2) == 0)",
           "sp.simplify(V_own - V_rec) == 0)"),
    Mutant(NB45, CONST, "convexity: tie at s2^2 = e^2 s1^2",
           "sp.simplify((f1 - f0).subs(s2, sp.sqrt(sp.E) * s1)) == 0)",
           "sp.simplify((f1 - f0).subs(s2, sp.E * s1)) == 0)"),
    Mutant(NB45, FORM, "tanh, library: d/dmu1 log pi = r tanh(u) (factor 2 dropped)",
           "formula = 2 * r_t * torch.tanh(u_t[:, 0])",
           "formula = r_t * torch.tanh(u_t[:, 0])"),
    Mutant(NB45, FLIP, "naive fusion claimed free of the knowledge means",
           'grads["modified"] == 0.0 and grads["naive"] > 1e-3 and picked == 3)',
           'grads["modified"] == 0.0 and grads["naive"] == 0.0 and picked == 3)'),
    Mutant(NB45, INST, "literal counterexample: sigma2 = 1/20, (I1) fails",
           "inst = {w: R(1, 2), s1: R(1, 2), s2: R(1, 10), mu1: 0}",
           "inst = {w: R(1, 2), s1: R(1, 2), s2: R(1, 20), mu1: 0}"),
    Mutant(NB45, SIGN, "own-centred variance with - w w2 Delta^2",
           "                            + w * (1 - w) * (mu1 - mu2) ** 2)) == 0)",
           "                            - w * (1 - w) * (mu1 - mu2) ** 2)) == 0)"),
    Mutant(NB45, SIGN, "tanh: Jacobian term with + log(1 - tanh^2 u)",
           "log_pin_sq = sp.log(normal_sym(u, mu1, s1)) - sp.log(1 - sp.tanh(u) ** 2)",
           "log_pin_sq = sp.log(normal_sym(u, mu1, s1)) + sp.log(1 - sp.tanh(u) ** 2)"),
    Mutant(NB45, SIGN, "tanh, symbolic: d/dmu1 log pi_in = -2 tanh(u)",
           "sp.simplify(sp.diff(log_pin_sq, mu1) - 2 * sp.tanh(u)) == 0)",
           "sp.simplify(sp.diff(log_pin_sq, mu1) + 2 * sp.tanh(u)) == 0)"),
    Mutant(NB45, FORM, "tanh, symbolic: d/dmu1 log pi_KIAN = r tanh(u)",
           "sp.simplify(sp.diff(log_kian_sq, mu1) - 2 * r_sym * sp.tanh(u)) == 0)",
           "sp.simplify(sp.diff(log_kian_sq, mu1) - r_sym * sp.tanh(u)) == 0)"),
    Mutant(NB45, KIND, "the literal counterexample recorded as a proof step",
           "record(LITERAL, \"exact\",", "record(LITERAL, \"step\","),
    Mutant(NB45, KIND, "the surrogate's 'by construction' recorded as a step",
           'record("Prop. 4.5 (recentred surrogate)", "construction",',
           'record("Prop. 4.5 (recentred surrogate)", "step",'),
    # --- KL lemma --------------------------------------------------------------------
    Mutant(NBKL, CONST, "bound pi/13 (false)",
           "KL_BOUND = np.pi / 12  ", "KL_BOUND = np.pi / 13  "),
    Mutant(NBKL, CONST, "bound pi/11 (true, not sharp)",
           "KL_BOUND = np.pi / 12  ", "KL_BOUND = np.pi / 11  "),
    Mutant(NBKL, FORM, "half-width sigma sqrt(pi/3)",
           "sp.simplify(gamma_of_sigma - s * sp.sqrt(sp.pi / 2)) == 0",
           "sp.simplify(gamma_of_sigma - s * sp.sqrt(sp.pi / 3)) == 0"),
    Mutant(NBKL, FORM, "quadratic term gamma^2 / (3 sigma^2)",
           "sp.simplify(quad_term - g ** 2 / (6 * s ** 2)) == 0",
           "sp.simplify(quad_term - g ** 2 / (3 * s ** 2)) == 0"),
    Mutant(NBKL, FLIP, "joint convexity of a ln(b/a) claimed (it is concave)",
           "persp = a_ * sp.log(a_ / b_)", "persp = a_ * sp.log(b_ / a_)"),
    Mutant(NBKL, SIGN, "KL before the substitution: - gamma^2 / (6 sigma^2)",
           "                   + g ** 2 / (6 * s ** 2))",
           "                   - g ** 2 / (6 * s ** 2))"),
    Mutant(NBKL, WIDE, "the width claimed to bind only below 99/100 gamma",
           "bool(kl_t <= sp.pi / 12) == bool(t_w >= 1))",
           "bool(kl_t <= sp.pi / 12) == bool(t_w >= sp.Rational(99, 100)))"),
    Mutant(NBKL, KIND, "the narrower-width counterexample recorded as numeric",
           'record(NARROW, "exact",', 'record(NARROW, "numeric",'),
    Mutant(NBKL, KIND, "the lemma not marked as the paper's",
           "                       paper=True)", "                       paper=False)"),
]

#: mutants that are expected to survive, with the reason (none at present)
KNOWN_SURVIVORS: dict[str, str] = {}


# --- the driver: one notebook, cell by cell, forking a child per mutant ------------
def _cells(source: str) -> list[tuple[int, str]]:
    """(index of the first line, text) of each cell; a cell starts at a '# %%' line."""
    lines = source.splitlines(keepends=True)
    starts = [i for i, line in enumerate(lines) if line.startswith("# %%")]
    starts = sorted({0, *starts})
    return [(a, "".join(lines[a:b])) for a, b in zip(starts, starts[1:] + [len(lines)])]


def _exec(first: int, text: str, ns: dict, path: str) -> None:
    exec(compile("\n" * first + text, path, "exec"), ns)  # line numbers as in the file


def _wait(pid: int, deadline: float) -> int:
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return -signal.SIGKILL
        time.sleep(0.02)


def _fork_mutant(cells, i, mutated, ns, path, log) -> int:
    """Run cell i mutated and the cells after it in a forked child; its exit code."""
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:                                   # the child
        code = 1
        try:
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            _exec(cells[i][0], mutated, ns, path)
            for first, text in cells[i + 1:]:
                _exec(first, text, ns, path)
            code = 0
        except BaseException:                      # noqa: BLE001 (any failure kills)
            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    return _wait(pid, time.monotonic() + TIMEOUT_S)


def drive(notebook: str, jobs: list[tuple[str, str, str]], out: str) -> None:
    """Run ``notebook`` unmutated, forking one child per (name, old, new) job before the
    cell that holds ``old``; write {"baseline": ..., "mutants": ...} to ``out``."""
    cells = _cells((PROOFS / notebook).read_text(encoding="utf-8"))
    at_cell: dict[int, list] = {}
    result = {"baseline": {}, "mutants": {}}
    for name, old, new in jobs:
        where = [i for i, (_, text) in enumerate(cells) if old in text]
        if len(where) != 1 or cells[where[0]][1].count(old) != 1:
            result["mutants"][name] = {"rc": None, "log": "stale: not once in one cell"}
            continue
        at_cell.setdefault(where[0], []).append((name, old, new))
    tmp = tempfile.mkdtemp(prefix="kgrl-mutant-")
    os.chdir(tmp)
    path = str(Path(tmp) / notebook)
    base_log = os.path.join(tmp, "baseline.log")
    fd = os.open(base_log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    saved = os.dup(1), os.dup(2)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    ns = {"__name__": "__main__", "__file__": path}
    rc, t0 = 0, time.monotonic()
    try:
        for i, (first, text) in enumerate(cells):
            for k, (name, old, new) in enumerate(at_cell.get(i, [])):
                log = os.path.join(tmp, f"cell{i}-{k}.log")
                t_m = time.monotonic()
                code = _fork_mutant(cells, i, text.replace(old, new), ns, path, log)
                result["mutants"][name] = {
                    "rc": code, "s": round(time.monotonic() - t_m, 2),
                    "log": Path(log).read_text(errors="replace")[-1500:]}
            _exec(first, text, ns, path)
    except BaseException:                          # noqa: BLE001
        traceback.print_exc()
        rc = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(saved[0], 1)
    os.dup2(saved[1], 2)
    result["baseline"] = {"rc": rc, "s": round(time.monotonic() - t0, 2),
                          "log": Path(base_log).read_text(errors="replace")}
    for name, *_ in jobs:                          # never reached: the baseline failed
        result["mutants"].setdefault(name, {"rc": None, "log": "not run"})
    Path(out).write_text(json.dumps(result), encoding="utf-8")
    os.chdir(Path(out).parent)
    shutil.rmtree(tmp, ignore_errors=True)


# --- the test -----------------------------------------------------------------------
def _env():
    env = dict(os.environ)
    env.update(MPLBACKEND="Agg", PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", PYTHONHASHSEED="0")
    return env


def _selected_mutants():
    if os.environ.get("KGRL_MUTANTS", "all") == "sample":
        return MUTANTS[::3]
    return MUTANTS


def _run_notebook(notebook: str, mutants: list[Mutant]) -> dict:
    with tempfile.TemporaryDirectory(prefix="kgrl-mutants-") as tmp:
        jobs, out = Path(tmp) / "jobs.json", Path(tmp) / "out.json"
        jobs.write_text(json.dumps([(m.name, m.old, m.new) for m in mutants]))
        limit = TIMEOUT_S * (len(mutants) + 1)
        try:
            subprocess.run([sys.executable, __file__, notebook, str(jobs), str(out)],
                           env=_env(), cwd=tmp, timeout=limit, capture_output=True)
        except subprocess.TimeoutExpired:
            pass
        if not out.exists():
            return {"baseline": {"rc": -1, "log": "the driver did not finish"},
                    "mutants": {m.name: {"rc": None, "log": "not run"}
                                for m in mutants}}
        return json.loads(out.read_text())


@pytest.fixture(scope="module")
def results():
    names = [m.name for m in MUTANTS]
    assert len(names) == len(set(names)), "two mutants share a name"
    sources = {nb: (PROOFS / nb).read_text(encoding="utf-8") for nb in NOTEBOOKS}
    stale = [m.name for m in MUTANTS if sources[m.notebook].count(m.old) != 1]
    assert not stale, f"mutants whose edit no longer matches exactly once: {stale}"
    chosen = _selected_mutants()
    workers = int(os.environ.get("KGRL_MUTANT_WORKERS", "2"))
    t0 = time.monotonic()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        outs = dict(zip(NOTEBOOKS, pool.map(
            lambda nb: _run_notebook(nb, [m for m in chosen if m.notebook == nb]),
            NOTEBOOKS)))
    print(f"\nproof mutants: {len(chosen)} run in {time.monotonic() - t0:.0f} s wall")
    for nb, r in outs.items():
        spent = r["baseline"].get("s", 0.0)
        print(f"  {nb}: {len(r['mutants'])} mutants, driver {spent:.0f} s wall")
    return outs


def test_unmutated_notebooks_pass(results):
    failed = {nb: r["baseline"]["log"][-2000:] for nb, r in results.items()
              if r["baseline"]["rc"] != 0}
    assert not failed, f"unmutated notebooks fail: {failed}"


def test_mutants_are_killed(results):
    assert all(r["baseline"]["rc"] == 0 for r in results.values()), "a baseline fails"
    runs = {name: m for r in results.values() for name, m in r["mutants"].items()}
    not_run = sorted(name for name, m in runs.items() if m["rc"] is None)
    assert not not_run, f"mutants not run: {not_run}"
    survivors = sorted(name for name, m in runs.items() if m["rc"] == 0)
    print(f"\nmutation score: {len(runs) - len(survivors)}/{len(runs)} killed; "
          f"survivors: {survivors}")
    unexplained = [s for s in survivors if s not in KNOWN_SURVIVORS]
    assert not unexplained, f"surviving mutants without a reason: {unexplained}"


def test_the_plan_covers_every_notebook_and_kind():
    assert len(MUTANTS) >= MIN_MUTANTS
    assert {m.notebook for m in MUTANTS} == set(NOTEBOOKS)
    counts = {k: sum(m.kind == k for m in MUTANTS) for k in REVIEW_KINDS}
    assert all(n >= MIN_PER_KIND for n in counts.values()), counts


def _evidence_module():
    spec = importlib.util.spec_from_file_location("kgrl_proof_evidence",
                                                  PROOFS / "_evidence.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_table_matches_the_printed_verdicts(results):
    """Every printed verdict has its README row (notebook, verdict and evidence alike),
    and every row was printed."""
    printed = {}
    for nb, r in results.items():
        for claim, words, kind in re.findall(r"^verdict: (.+)\n    (.+) \((.+)\)$",
                                             r["baseline"]["log"], re.M):
            assert claim not in printed, f"{claim!r} printed by two notebooks"
            printed[claim] = (nb, words, kind)
    rows = _evidence_module().readme_rows()
    assert rows, "no claim rows found in proofs/README.md"
    wrong = {c: (rows.get(c), v) for c, v in printed.items() if rows.get(c) != v}
    assert not wrong, f"README vs printed (claim: (README, notebook)): {wrong}"
    assert not set(rows) - set(printed), f"rows no notebook printed: "\
        f"{sorted(set(rows) - set(printed))}"


def test_verdict_words_come_from_the_evidence():
    """The rules of proofs/_evidence.py: words from kinds, contradictions refused."""
    claims = _evidence_module().Claims()
    claims.claim("P", paper=True)
    claims.record("P", "step", "s", True)
    claims.record("P", "sharp", "attained", True)
    claims.record("Q", "step", "s", True)
    claims.record("Q", "factor", "a bound", True, value=0.4)
    claims.record("R", "exact", "cx", True)
    claims.record("S", "cited", "a theorem", True)
    claims.needs("S", "h", "R")
    claims.record("T", "construction", "absent", True)
    claims.record("U", "numeric", "n", True)
    assert claims.verdict("P") == ("holds as stated, sharp", "proved")
    assert claims.verdict("Q") == ("holds, constant within a factor 2.5 of the best",
                                   "proved")
    assert claims.verdict("R") == ("false", "counterexample exact")
    assert claims.verdict("S") == ("holds under stated conditions",
                                   "proved from cited theorems")
    assert claims.verdict("T") == ("holds, by construction", "proved")
    assert claims.verdict("U") == ("holds on every instance checked",
                                   "checked numerically")
    contradictions = (
        [("exact", None), ("step", None)],                    # refuted and proved
        [("numeric", None), ("sharp", None)],                 # sharp without a proof
        [("step", None), ("sharp", None), ("factor", 0.5)],   # sharp and a factor
    )
    for checks in contradictions:
        c = _evidence_module().Claims()
        for kind, value in checks:
            c.record("X", kind, "a check", True, value=value)
        with pytest.raises(ValueError):
            c.verdict("X")
    with pytest.raises(AssertionError):
        claims.record("U", "numeric", "a failing check", False)


if __name__ == "__main__":   # the driver: python test_proof_mutations.py NB JOBS OUT
    drive(sys.argv[1], [tuple(j) for j in json.loads(Path(sys.argv[2]).read_text())],
          sys.argv[3])
