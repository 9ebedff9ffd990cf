"""The rule module on numbers whose verdicts are known (kgrl_min.lab.verdicts)."""
from __future__ import annotations

import numpy as np
import pytest

from kgrl_min.lab import verdicts as V


def test_delta_is_the_median_margin_of_the_papers_minigrid_lead():
    margins = V.paper_margins()
    assert margins and all(m > 0 for m in margins.values())
    assert V.DELTA == round(float(np.median(list(margins.values()))), 2)
    assert V.DELTA <= 0.05  # no wider than the old floor that let 0.96 vs 0.94 pass


@pytest.mark.parametrize("values, want", [
    ([0.95, 0.951, 0.949, 0.95, 0.95], "reproduced"),  # interval inside paper +- delta
    ([0.80, 0.81, 0.79, 0.80, 0.80], "not reproduced"),  # wholly outside
    ([0.90, 0.99, 0.93, 0.97, 0.95], "inconclusive"),  # straddles the band
    ([0.95] * 4, "not yet run"),  # under SEED_MIN
])
def test_value_claims_need_equivalence_shown(values, want):
    v = V.value_verdict(values, 0.95)
    assert v["verdict"] == want
    if want == "inconclusive":
        assert v["decide"] is None or v["decide"] > len(values)


def test_seeds_to_decide_shrinks_the_interval_into_the_room_left():
    values = [0.94, 0.95, 0.93, 0.96, 0.92]  # inconclusive at 5 seeds
    assert V.value_verdict(values, 0.95)["verdict"] == "inconclusive"
    n = V.seeds_to_decide(values, 0.95)
    assert n is not None and n > len(values)


def test_rankings_use_matched_seeds_and_an_interval_that_excludes_half():
    a = {s: 0.9 + 0.001 * s for s in range(10)}
    b = {s: 0.5 + 0.001 * s for s in range(5)}
    e = V.poi_matched(a, b)
    assert e[3] == [0, 1, 2, 3, 4] and V.rank(e) == "better"
    assert V.poi_matched(a, {0: 0.1, 1: 0.2}) is None  # under SEED_MIN matched
    assert V.rank((0.5, 0.3, 0.7)) == "undecided"
    assert V.versus({"x": e}, kian_learns=True, any_learns=True) == "reproduced"
    assert V.versus({"x": (0.1, 0.0, 0.3)}, True, True) == "not reproduced"
    assert V.versus({"x": (0.1, 0.0, 0.3)}, False, False) == "inconclusive"
    assert V.most(["better", "better", "worse"]) == "reproduced"
    assert V.most(["better", "undecided", "worse"]) == "inconclusive"
    assert V.most(["worse", "undecided", "worse"]) == "not reproduced"


def test_a_verdict_that_moves_with_the_protocol_says_so():
    same = V.value_verdict([0.95] * 5, 0.95)
    other = V.value_verdict([0.80] * 5, 0.95)
    assert V.protocol_verdict(same, other) == "protocol-dependent"
    assert V.protocol_verdict(same, same) == "reproduced"


def test_changes_read_a_reports_claims_table():
    text = ("| id | claim | paper | ours | verdict |\n|---|---|---|---|---|\n"
            "| table1/A->B | c | p | o | **reproduced** |\n"
            "| hypothesis | `kian_x` | 0-9 | a | **helps** |\n")
    old = V.report_verdicts(text)
    assert old == {"table1/A->B": "reproduced", "fidelity/kian_x": "helps"}
    assert V.changes(old, {"table1/A->B": "inconclusive", "new/c": "not yet run"}) == [
        ("table1/A->B", "reproduced", "inconclusive")]
