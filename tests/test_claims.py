"""kgrl_min.claims: a claim is asserted exactly when its evidence suffices, NaN-safely."""
import math

import pytest

from kgrl_min.claims import ClaimFailed, Claims, finite_mean, first_with_episodes


def test_enough_evidence_asserts_and_records():
    c = Claims()
    assert c.check("a beats b", True, have=10, need=10, unit="episodes") is None
    assert c.items[-1].status == "holds" and c.tested("a beats b")
    with pytest.raises(ClaimFailed, match="claim failed: b beats a .0.1 vs 0.2."):
        c.check("b beats a", False, have=11, need=10, unit="episodes", detail="0.1 vs 0.2")


def test_too_little_evidence_is_recorded_not_passed(capsys):
    c = Claims()
    calls = []
    c.check("late claim", lambda: calls.append(1) or False, have=9, need=10,
            unit="episodes")
    # not tested: the check is not even evaluated, so NaN-laden values cannot fail it
    assert calls == [] and not c.tested("late claim")
    assert c.items[-1].status == "not tested at this size"
    out = capsys.readouterr().out
    assert "not tested at this size: late claim (needs 10 episodes, has 9)" in out
    assert all(len(line) <= 88 for line in out.splitlines())


def test_nan_evidence_counts_as_none_and_nan_verdict_fails():
    c = Claims()
    c.check("x", True, have=math.nan, need=1, unit="frames")
    c.check("y", True, have=None, need=1, unit="frames")
    assert not c.tested("x") and not c.tested("y")
    with pytest.raises(ClaimFailed, match="returned nan"):
        c.check("z", lambda: math.nan, have=5, need=1, unit="frames")


def test_markdown_lists_every_claim_with_its_outcome():
    c = Claims()
    c.check("held", True, have=3, need=2, unit="seeds", detail="0.9 > 0.5")
    c.check("untested", True, have=1, need=2, unit="seeds")
    md = c.markdown().splitlines()
    assert md[0].startswith("| claim |") and len(md) == 4
    assert "| held | 2 seeds | 3 seeds | holds (0.9 > 0.5) |" in md
    assert "| untested | 2 seeds | 1 seeds | not tested at this size |" in md


def test_finite_mean_and_first_with_episodes():
    assert finite_mean([1.0, math.nan, 3.0]) == 2.0
    assert math.isnan(finite_mean([math.nan]))
    hist = [{"episodes": 5, "return_mean": math.nan},
            {"episodes": 20, "return_mean": math.nan},
            {"episodes": 40, "return_mean": 0.5}]
    assert first_with_episodes(hist, 16) is hist[2]
    assert first_with_episodes(hist, 41) is None


def test_evidence_verdicts_follow_the_kinds_recorded():
    from kgrl_min.evidence import Evidence

    ev = Evidence()
    ev.record("a", "numeric", "random instances", True)
    assert ev.verdict("a") == ("holds on every instance checked", "checked numerically")
    ev.record("a", "step", "an asserted identity", True)
    assert ev.verdict("a") == ("holds", "proved")
    ev.record("a", "exact", "a rational counterexample", True)
    assert ev.verdict("a") == ("false as stated", "counterexample exact")
    assert ev.verdict("never checked") == ("unchecked", "unchecked")
    with pytest.raises(AssertionError, match="b: a failing step"):
        ev.record("b", "step", "a failing step", False)
    assert list(ev) == ["a", "b"] and ev["b"] == [("step", "a failing step")]
