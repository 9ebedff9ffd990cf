"""Mutation test for the proof notebooks: a wrong claim must make its notebook fail.

Each mutant is one planned edit of one notebook's *claim* (a changed constant, a flipped
inequality, a dropped hypothesis, a wrong closed form). The notebook sources are copied
into a temporary folder, the edit is applied to the copy (never to ``proofs/``), and the
copy is executed directly as Python (``MPLBACKEND=Agg``), two at a time. A mutant is
*killed* when the run fails. The test requires:

* every unmutated notebook to pass (otherwise every mutant would be "killed" for free);
* every planned edit to match its notebook exactly once (a stale mutant is an error);
* at least 90% of the mutants killed, and every survivor listed in ``KNOWN_SURVIVORS``
  with the reason (an equivalent mutant, or a check to strengthen);
* the "Evidence" column of ``proofs/README.md`` to agree with the verdicts the
  notebooks compute.

Full run (every mutant; what CI runs)::

    .venv/bin/python -m pytest tests/test_proof_mutations.py -q

``KGRL_MUTANTS=sample`` runs a fixed third of the mutants (every third one) for a quick
local check; ``KGRL_MUTANT_WORKERS`` sets the number of parallel runs (default 2).
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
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
NOTEBOOKS = (NB41, NB42, NB43, NB44, NB45, NBKL)


@dataclass(frozen=True)
class Mutant:
    notebook: str
    name: str
    old: str
    new: str


MUTANTS = [
    # --- Prop. 4.1 -------------------------------------------------------------------
    Mutant(NB41, "T3: right-hand side x 0.1 (false: the tie family reaches 0.35)",
           "    return sqrt(2 * log1p(eta)) + 2 * eta",
           "    return 0.1 * (sqrt(2 * log1p(eta)) + 2 * eta)"),
    Mutant(NB41, "T3: constant 2 eta -> 20 eta (true but far from sharp)",
           "    return sqrt(2 * log1p(eta)) + 2 * eta",
           "    return sqrt(2 * log1p(eta)) + 20 * eta"),
    Mutant(NB41, "T2: constant 1 -> 9/10 (false: B attains 1)",
           "T2_CONST = 1\n", "T2_CONST = Q(9, 10)\n"),
    Mutant(NB41, "T2: constant 1 -> 11/10 (true, not sharp)",
           "T2_CONST = 1\n", "T2_CONST = Q(11, 10)\n"),
    Mutant(NB41, "A: maximiser 1/3 -> 1/4",
           "w_a = Q(1, 3)\n", "w_a = Q(1, 4)\n"),
    Mutant(NB41, "A: wrong closed form K / (K + sqrt N)",
           "sp.simplify(w_star_expr - K / (K + 2 * sp.sqrt(N))) == 0",
           "sp.simplify(w_star_expr - K / (K + sp.sqrt(N))) == 0"),
    Mutant(NB41, "A.1: flipped inequality, terms pi_i - M",
           "terms = [M - pi_i for pi_i in pis]", "terms = [pi_i - M for pi_i in pis]"),
    Mutant(NB41, "Pinsker: wrong derivative (1 - 2y) instead of (1 - 2y)^2",
           "- (y_ - x_) * (1 - 2 * y_) ** 2 / (y_ * (1 - y_))) == 0)",
           "- (y_ - x_) * (1 - 2 * y_) / (y_ * (1 - y_))) == 0)"),
    Mutant(NB41, "T1: flipped criterion (margin >= 0)",
           "(entropy(P[0]) >= h - 1e-9) == (margin <= 0))",
           "(entropy(P[0]) >= h - 1e-9) == (margin >= 0))"),
    Mutant(NB41, "random search: certificate asked for w1 < w1* - 0.01 (unsound)",
           "c = Q(round(wv[0] + 0.01, 3))", "c = Q(round(wv[0] - 0.01, 3))"),
    Mutant(NB41, "beta-softmax: small-beta slope with the wrong sign",
           "sp.simplify(lin_coef + (pin_s[0] - sp.Rational(1, 4))) == 0",
           "sp.simplify(lin_coef - (pin_s[0] - sp.Rational(1, 4))) == 0"),
    Mutant(NB41, "dH/dbeta = +beta Var (wrong sign)",
           "sp.simplify(sp.diff(H_beta, beta) + beta * var_x) == 0",
           "sp.simplify(sp.diff(H_beta, beta) - beta * var_x) == 0"),
    # --- Prop. 4.2 -------------------------------------------------------------------
    Mutant(NB42, "Shannon: bound ln(2 pi var)/2 + 1/3",
           "    return sp.log(2 * sp.pi * var) / 2 + sp.Rational(1, 2)",
           "    return sp.log(2 * sp.pi * var) / 2 + sp.Rational(1, 3)"),
    Mutant(NB42, "variance maximiser: clip(1/2 + (s1^2 - s2^2) / Delta^2)",
           "return float(np.clip(0.5 + (s1v ** 2 - s2v ** 2) / (2 * dv ** 2), 0, 1))",
           "return float(np.clip(0.5 + (s1v ** 2 - s2v ** 2) / (dv ** 2), 0, 1))"),
    Mutant(NB42, "threshold: slope s1^2 - s2^2 - 2 Delta^2",
           "sp.diff(V_D, w).subs(w, 1) - (s1 ** 2 - s2 ** 2 - D ** 2)",
           "sp.diff(V_D, w).subs(w, 1) - (s1 ** 2 - s2 ** 2 - 2 * D ** 2)"),
    Mutant(NB42, "'>>' factor: k >= 3 claimed sharp",
           "K_SHARP = 2  ", "K_SHARP = 3  "),
    Mutant(NB42, "'>>' factor: k >= 3/2 claimed sufficient",
           "K_SHARP = 2  ", "K_SHARP = R(3, 2)  "),
    Mutant(NB42, "entropy slope: s2^2 - Delta^2 - s1^2",
           "slope_toward_2 - (s2 ** 2 + (mu1 - mu2) ** 2 - s1 ** 2)",
           "slope_toward_2 - (s2 ** 2 - (mu1 - mu2) ** 2 - s1 ** 2)"),
    Mutant(NB42, "entropy criterion flipped (margin < 0)",
           "(wH == 1.0) == (margin > 0))", "(wH == 1.0) == (margin < 0))"),
    # --- Prop. 4.3 -------------------------------------------------------------------
    Mutant(NB43, "flow: Delta0 exp(2 w w2 t)",
           "sp.simplify(sol.rhs - D0 * sp.exp(4 * w * (1 - w) * t)) == 0",
           "sp.simplify(sol.rhs - D0 * sp.exp(2 * w * (1 - w) * t)) == 0"),
    Mutant(NB43, "finite step: factor 1 + 2 h w w2",
           "(1 + 4 * h * w * (1 - w)) * (mu1 - mu2)",
           "(1 + 2 * h * w * (1 - w)) * (mu1 - mu2)"),
    Mutant(NB43, "dropped hypothesis: w = 1/2 as the 'w1 w2 = 0' counterexample",
           "sp.diff(V.subs(w, 1), mu1) == 0 and sp.diff(V.subs(w, 1), mu2) == 0",
           "sp.diff(V.subs(w, R(1, 2)), mu1) == 0"),
    Mutant(NB43, "m = 3: wrong closed form 5 e^(t/5) - 4 e^(13 t/25)",
           "(5 * sp.exp(t / 5) - 4 * sp.exp(12 * t / 25))) == 0",
           "(5 * sp.exp(t / 5) - 4 * sp.exp(13 * t / 25))) == 0"),
    Mutant(NB43, "m = 3: crossing time (25/6) ln(5/4)",
           "t_star = R(25, 7) * sp.log(R(5, 4))",
           "t_star = R(25, 6) * sp.log(R(5, 4))"),
    Mutant(NB43, "Fisher information of sqrt(s) Z claimed 2/s",
           "sp.simplify(J_gauss - 1 / sq) == 0", "sp.simplify(J_gauss - 2 / sq) == 0"),
    # --- Prop. 4.4 -------------------------------------------------------------------
    Mutant(NB44, "C2: upper constant e^(0.9 pi) (false)",
           "C2_LOW, C2_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi) ",
           "C2_LOW, C2_HIGH = sp.exp(-sp.pi / 4), sp.exp(9 * sp.pi / 10) "),
    Mutant(NB44, "C1: lower constant e^(-pi/5) (false)",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi / 4) ",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 5), sp.exp(sp.pi / 4) "),
    Mutant(NB44, "C1: upper constant e^(pi/3) (true, not sharp)",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi / 4) ",
           "C1_LOW, C1_HIGH = sp.exp(-sp.pi / 4), sp.exp(sp.pi / 3) "),
    Mutant(NB44, "counterexample: factor 22/3 instead of 23/3",
           "sp.simplify(kian_cx / recentred_cx - R(23, 3)) == 0",
           "sp.simplify(kian_cx / recentred_cx - R(22, 3)) == 0"),
    Mutant(NB44, "dropped hypothesis: (I2) widened to 2 min(gamma)",
           "i2 = abs(self.a_in - self.mu_in) < mins",
           "i2 = abs(self.a_in - self.mu_in) < 2 * mins"),
    Mutant(NB44, "dropped hypothesis: (C2) without the strengthened (I1)",
           "p = sample_problem(n, rng, edge=(k % 2 == 0), strengthened=True)",
           "p = sample_problem(n, rng, edge=(k % 2 == 0), strengthened=False)"),
    Mutant(NB44, "(G1): exp(-pi t^2 / 2)",
           "sp.simplify(N(m_ + tt * gam) / N(m_) - sp.exp(-sp.pi * tt ** 2 / 4)) == 0",
           "sp.simplify(N(m_ + tt * gam) / N(m_) - sp.exp(-sp.pi * tt ** 2 / 2)) == 0"),
    Mutant(NB44, "Lemma R: (1 + c) B",
           "sp.expand(low_gap - (al_ + cc * be_ + (1 - cc) * B_)) == 0",
           "sp.expand(low_gap - (al_ + cc * be_ + (1 + cc) * B_)) == 0"),
    Mutant(NB44, "d_a dimensions: the 1-D constant e^(-pi/4) claimed",
           "sp.simplify(sp.limit(ratio_low_d, ep, 0) - sp.exp(-da * sp.pi / 4)) == 0",
           "sp.simplify(sp.limit(ratio_low_d, ep, 0) - sp.exp(-sp.pi / 4)) == 0"),
    # --- Prop. 4.5 -------------------------------------------------------------------
    Mutant(NB45, "surrogate variance (pi/4)(w s1^2 + w2 s2^2)",
           "V_hat_sigma - sp.pi / 6 * (w * s1 ** 2 + (1 - w) * s2 ** 2)) == 0",
           "V_hat_sigma - sp.pi / 4 * (w * s1 ** 2 + (1 - w) * s2 ** 2)) == 0"),
    Mutant(NB45, "literal reading claimed: moving mu2 leaves the variances unchanged",
           "ineq and all(ch == R(1, 400) for ch in changes))",
           "ineq and all(ch == 0 for ch in changes))"),
    Mutant(NB45, "recentring keeps Delta: V_own - V_rec = 0",
           "sp.simplify(V_own - V_rec - w * (1 - w) * (mu1 - mu2) ** 2) == 0)",
           "sp.simplify(V_own - V_rec) == 0)"),
    Mutant(NB45, "convexity: tie at s2^2 = e^2 s1^2",
           "sp.simplify((f1 - f0).subs(s2, sp.sqrt(sp.E) * s1)) == 0)",
           "sp.simplify((f1 - f0).subs(s2, sp.E * s1)) == 0)"),
    Mutant(NB45, "tanh: d/dmu1 log pi = r tanh(u) (factor 2 dropped)",
           "formula = 2 * r_t * torch.tanh(u_t[:, 0])",
           "formula = r_t * torch.tanh(u_t[:, 0])"),
    Mutant(NB45, "naive fusion claimed free of the knowledge means",
           'grads["modified"] == 0.0 and grads["naive"] > 1e-3 and picked == 3)',
           'grads["modified"] == 0.0 and grads["naive"] == 0.0 and picked == 3)'),
    # --- KL lemma --------------------------------------------------------------------
    Mutant(NBKL, "bound pi/13 (false)",
           "KL_BOUND = np.pi / 12  ", "KL_BOUND = np.pi / 13  "),
    Mutant(NBKL, "bound pi/11 (true, not sharp)",
           "KL_BOUND = np.pi / 12  ", "KL_BOUND = np.pi / 11  "),
    Mutant(NBKL, "half-width sigma sqrt(pi/3)",
           "sp.simplify(gamma_of_sigma - s * sp.sqrt(sp.pi / 2)) == 0",
           "sp.simplify(gamma_of_sigma - s * sp.sqrt(sp.pi / 3)) == 0"),
    Mutant(NBKL, "quadratic term gamma^2 / (3 sigma^2)",
           "sp.simplify(quad_term - g ** 2 / (6 * s ** 2)) == 0",
           "sp.simplify(quad_term - g ** 2 / (3 * s ** 2)) == 0"),
    Mutant(NBKL, "joint convexity of a ln(b/a) claimed (it is concave)",
           "persp = a_ * sp.log(a_ / b_)", "persp = a_ * sp.log(b_ / a_)"),
]

#: mutants that are expected to survive, with the reason (none at present)
KNOWN_SURVIVORS: dict[str, str] = {}


def _env():
    env = dict(os.environ)
    env.update(MPLBACKEND="Agg", PYTHONPATH=str(ROOT), KGRL_ROOT=str(ROOT),
               OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               PYTHONHASHSEED="0")
    return env


def _run(source: str, notebook: str):
    """Execute one (possibly mutated) notebook source in a fresh temporary folder."""
    with tempfile.TemporaryDirectory(prefix="kgrl-mutant-") as tmp:
        path = Path(tmp) / notebook
        path.write_text(source, encoding="utf-8")
        try:
            proc = subprocess.run([sys.executable, str(path)], cwd=tmp, env=_env(),
                                  capture_output=True, text=True, timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return -1, "", f"timed out after {TIMEOUT_S} s"
        return proc.returncode, proc.stdout, proc.stderr


def _selected_mutants():
    if os.environ.get("KGRL_MUTANTS", "all") == "sample":
        return MUTANTS[::3]
    return MUTANTS


@pytest.fixture(scope="module")
def results():
    sources = {nb: (PROOFS / nb).read_text(encoding="utf-8") for nb in NOTEBOOKS}
    stale = [m.name for m in MUTANTS if sources[m.notebook].count(m.old) != 1]
    assert not stale, f"mutants whose edit no longer matches exactly once: {stale}"
    jobs = [("baseline", nb, sources[nb]) for nb in NOTEBOOKS]
    jobs += [(m.name, m.notebook, sources[m.notebook].replace(m.old, m.new))
             for m in _selected_mutants()]
    workers = int(os.environ.get("KGRL_MUTANT_WORKERS", "2"))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        outs = list(pool.map(lambda job: _run(job[2], job[1]), jobs))
    baseline = {nb: out for (kind, nb, _), out in zip(jobs, outs) if kind == "baseline"}
    mutants = {name: out[0] for (name, _, _), out in zip(jobs, outs)
               if name != "baseline"}
    return baseline, mutants


def test_unmutated_notebooks_pass(results):
    baseline, _ = results
    failed = {nb: err[-2000:] for nb, (rc, _, err) in baseline.items() if rc != 0}
    assert not failed, f"unmutated notebooks fail: {failed}"


def test_mutants_are_killed(results):
    baseline, mutants = results
    assert all(rc == 0 for rc, _, _ in baseline.values()), "a baseline notebook fails"
    survivors = sorted(name for name, rc in mutants.items() if rc == 0)
    killed = len(mutants) - len(survivors)
    print(f"\nmutation score: {killed}/{len(mutants)} killed; survivors: {survivors}")
    unexplained = [s for s in survivors if s not in KNOWN_SURVIVORS]
    assert not unexplained, f"surviving mutants without a reason: {unexplained}"
    assert killed >= 0.9 * len(mutants)
    if _selected_mutants() is MUTANTS:
        assert len(MUTANTS) >= 30 and {m.notebook for m in MUTANTS} == set(NOTEBOOKS)


def _readme_evidence():
    """Claim -> evidence from the rows of the README table (first and last column)."""
    rows = {}
    for line in (PROOFS / "README.md").read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 4 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = cells[-1].strip("*")
    return rows


def test_readme_evidence_matches_the_notebooks(results):
    baseline, _ = results
    computed = {}
    for nb, (rc, out, _) in baseline.items():
        for claim, label in re.findall(r"^verdict: (.+)\n    .+ \((.+)\)$", out, re.M):
            computed[claim] = label
    readme = _readme_evidence()
    assert readme, "no claim rows found in proofs/README.md"
    wrong = {c: (e, computed.get(c)) for c, e in readme.items() if computed.get(c) != e}
    assert not wrong, f"README vs computed (claim: (README, notebook)): {wrong}"
