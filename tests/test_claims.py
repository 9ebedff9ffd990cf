"""kgrl_min.claims: a claim is asserted exactly when its evidence suffices, NaN-safely."""
import math

import numpy as np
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


def test_history_reads_a_stored_run_as_a_live_one():
    from kgrl_min.claims import history

    metrics = {"frames": np.array([2048.0, 4096.0]), "episodes": np.array([3.0, 40.0]),
               "return_mean": np.array([math.nan, 0.5]), "w_inner": np.array([.5, .4])}
    rows = history(metrics, ("frames", "episodes", "return_mean", "w_inner"))
    assert rows[1] == {"frames": 4096, "episodes": 40.0, "return_mean": 0.5,
                       "w_inner": 0.4}
    assert type(rows[0]["frames"]) is int
    assert history(metrics, ("frames", "entropy")) is None


def test_early_and_late_use_the_first_frames_every_run_has_evidence_at():
    from kgrl_min.claims import early_and_late

    def run(eps, ret, w):
        return [{"frames": 100 * (i + 1), "episodes": e, "return_mean": r, "w_inner": x}
                for i, (e, r, x) in enumerate(zip(eps, ret, w))]

    group = {"a": [run([10, 40, 80], [math.nan, 0.2, 0.4], [.5, .5, .2])],
             "b": [run([40, 50, 90], [0.1, 0.3, 0.9], [.9, .8, .7]),
                   run([5, 33, 70], [math.nan, 0.5, 0.7], [.6, .6, .6])]}
    at, early, late, w_end = early_and_late(group, 32)
    assert at == 200  # the first frames at which every run had 32 episodes
    assert early == {"a": 0.2, "b": 0.4}
    # the last 3 updates of each run (NaN-safe), then the mean over the method's runs
    assert math.isclose(late["a"], 0.3) and math.isclose(late["b"], (1.3 / 3 + 0.6) / 2)
    assert math.isclose(w_end["a"], 0.4) and math.isclose(w_end["b"], 0.7)
    at, early, *_ = early_and_late(group, 1000)
    assert at is None and math.isnan(early["a"])


def test_paper_verdict_sentence():
    from kgrl_min.claims import paper_verdict

    c = {"claim": "KIAN learns faster.", "verdict": "inconclusive", "ours": "P 0.6"}
    assert paper_verdict(c) == "KIAN learns faster. **inconclusive** (ours: P 0.6)."
    assert paper_verdict({**c, "ours": None}).endswith("**inconclusive**.")
