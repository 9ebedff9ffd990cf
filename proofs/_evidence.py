"""The proof notebooks' verdicts, computed to the last word from the evidence.

Every check of a claim is recorded with its *kind* (``Claims.record``, which asserts it
on the spot, as ``kgrl_min.evidence.Evidence`` does). The verdict's words and the
evidence label are a function of the kinds recorded and of one fact about the claim
itself, whether it is the paper's own statement (``Claims.claim(name, paper=True)``):

* ``"exact"``: a certified counterexample -> "false" ("false as stated" for the paper's
  statements), evidence "counterexample exact";
* ``"step"``: an asserted step of a derivation -> "holds" ("holds as stated" for the
  paper's statements), evidence "proved";
* ``"cited"``: a step that rests on a cited theorem -> evidence "proved from cited
  theorems";
* ``"construction"``: a check that the claim holds because of how its object is built
  (e.g. a symbol that the construction removed is absent) -> ", by construction";
* ``"sharp"``: the constant or threshold of a proved claim is attained or approached by
  an admissible instance -> ", sharp";
* ``"factor"``: a certified lower bound ``value`` on the best constant, as a fraction of
  the claimed one -> ", constant within a factor F of the best" (F is ``1 / value``
  rounded up to two decimals);
* ``"needs"``: a hypothesis of a proved claim is necessary (the claim without it has a
  certified counterexample) -> "holds under stated conditions";
* ``"numeric"``: a numerical check. A claim with numerical checks only "holds on every
  instance checked", evidence "checked numerically".

Contradictory evidence is an error, not a verdict: a certified counterexample together
with proof steps, a sharpness or a factor without a proof, or both "sharp" and a factor.

``Claims.report(notebook)`` prints every verdict and checks it against the table of
``proofs/README.md`` in both directions: every claim the notebook prints has a row there
(claim, notebook, verdict and evidence alike), and every row that names the notebook was
printed by it.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from kgrl_min.evidence import Evidence

README = Path(__file__).resolve().with_name("README.md")
PROOF_KINDS = {"step", "cited", "construction"}
QUALIFIERS = {"sharp", "factor", "needs"}
KINDS = PROOF_KINDS | QUALIFIERS | {"exact", "numeric"}


class Claims(Evidence):
    """claim -> list of (kind, what) checks; the paper's statements; factor values."""

    def __init__(self):
        super().__init__()
        self.paper: set[str] = set()
        self.factors: dict[str, list[float]] = {}

    def claim(self, name: str, paper: bool = False) -> str:
        """Declare ``name`` (the paper's own statement when ``paper``); returns it."""
        if paper:
            self.paper.add(name)
        return name

    def record(self, claim: str, kind: str, what: str, ok, value=None) -> None:
        """Record one check of ``claim``; stop here (AssertionError) if it failed."""
        if kind not in KINDS:
            raise ValueError(f"{claim}: unknown evidence kind {kind!r}")
        if (kind == "factor") != (value is not None):
            raise ValueError(f"{claim}: a 'factor' check, and only one, has a value")
        super().record(claim, kind, what, ok)
        if kind == "factor":
            if not 0 < float(value) <= 1:
                raise ValueError(f"{claim}: factor value {value} not in (0, 1]")
            self.factors.setdefault(claim, []).append(float(value))

    def needs(self, claim: str, hypothesis: str, without: str) -> None:
        """``claim`` needs ``hypothesis``: the claim ``without`` it is refuted."""
        self.record(claim, "needs", f"{hypothesis} is needed: '{without}' is false",
                    self.verdict(without)[1] == "counterexample exact")

    def verdict(self, claim: str) -> tuple[str, str]:
        """(verdict, evidence) of ``claim``, from the kinds of its checks."""
        kinds = {k for k, _ in self.get(claim, [])}
        if not kinds:
            raise ValueError(f"{claim}: no evidence recorded")
        proof = kinds & PROOF_KINDS
        qualified = kinds & QUALIFIERS
        if "exact" in kinds:
            if proof or qualified:
                raise ValueError(f"{claim}: a certified counterexample and "
                                 f"{sorted(proof | qualified)} contradict each other")
            return ("false as stated" if claim in self.paper else "false",
                    "counterexample exact")
        if qualified and not proof:
            raise ValueError(f"{claim}: {sorted(qualified)} qualify a proof: none")
        if {"sharp", "factor"} <= kinds:
            raise ValueError(f"{claim}: both sharp and within a factor of the best")
        if not proof:
            return "holds on every instance checked", "checked numerically"
        words = "holds"
        if "needs" in kinds:
            words += " under stated conditions"
        elif claim in self.paper:
            words += " as stated"
        if "construction" in kinds:
            words += ", by construction"
        if "sharp" in kinds:
            words += ", sharp"
        if "factor" in kinds:
            factor = math.ceil(100 / max(self.factors[claim]) - 1e-9) / 100
            words += f", constant within a factor {factor:g} of the best"
        return words, "proved from cited theorems" if "cited" in kinds else "proved"

    def report(self, notebook: str) -> dict[str, tuple[str, str]]:
        """Print every verdict; check them against ``proofs/README.md``'s table."""
        computed = {}
        for claim in self:
            computed[claim] = self.verdict(claim)
            print(f"verdict: {claim}\n    {computed[claim][0]} ({computed[claim][1]})")
        rows = readme_rows()
        mine = {c: r for c, r in rows.items() if r[0] == notebook}
        wrong = {c: (rows.get(c), (notebook, *v)) for c, v in computed.items()
                 if rows.get(c) != (notebook, *v)}
        assert not wrong, f"README rows (notebook, verdict, evidence) differ: {wrong}"
        unprinted = sorted(set(mine) - set(computed))
        assert not unprinted, f"README rows this notebook does not print: {unprinted}"
        return computed


def readme_rows(text: str | None = None) -> dict[str, tuple[str, str, str]]:
    """claim -> (notebook file, verdict, evidence) from the README's verdict table
    (bold markup removed)."""
    text = README.read_text(encoding="utf-8") if text is None else text
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 5 or not cells[0].startswith("`"):
            continue
        link = re.search(r"\]\(([^)]+\.py)\)", cells[2])
        claim = cells[0].strip("`")
        if claim in rows:
            raise ValueError(f"README: claim {claim!r} has two rows")
        rows[claim] = (link.group(1) if link else "",
                       cells[3].replace("**", "").strip(),
                       cells[4].replace("**", "").strip())
    return rows


def say(text: str) -> None:
    """Print ``text`` wrapped to the book's 88 columns (a long computed sentence)."""
    import textwrap

    print(textwrap.fill(text, 88, subsequent_indent="  "))
