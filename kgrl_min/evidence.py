"""The proof notebooks' evidence log: a claim's verdict is computed from its checks.

Every check of a claim is recorded with its kind and asserted on the spot; the verdict is a
function of the kinds recorded, never typed:

* ``"exact"``: an exact certificate of a counterexample -> "false as stated";
* ``"step"``: an asserted step of a derivation -> "holds", proved;
* ``"sharp"``: the constant of a proved bound is attained or approached;
* ``"numeric"``: a numerical check -> "holds on every instance checked".
"""
from __future__ import annotations


class Evidence(dict):
    """claim -> list of (kind, what) checks, in the order they were recorded."""

    def record(self, claim: str, kind: str, what: str, ok) -> None:
        """Record one check of ``claim``; stop here (AssertionError) if it failed."""
        self.setdefault(claim, []).append((kind, what))
        assert ok, f"{claim}: {what}"

    def verdict(self, claim: str) -> tuple[str, str]:
        """(verdict, kind of evidence) of ``claim`` from what was recorded for it."""
        kinds = {k for k, _ in self.get(claim, [])}
        if "exact" in kinds:
            return "false as stated", "counterexample exact"
        if "step" in kinds:
            return "holds", "proved"
        if "numeric" in kinds:
            return "holds on every instance checked", "checked numerically"
        return "unchecked", "unchecked"
