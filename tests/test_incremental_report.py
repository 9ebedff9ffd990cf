"""The incremental experiment read back (kgrl_min.lab.incremental), on hand-made run folders
whose curves and weights are known: after-change efficiency, frames to 0.8 from the
change, the weights on both sides of it, Fig. 3's verdict rule, the REPORT section."""
import json
import math

import pytest

from kgrl_min.lab import experiments as E
from kgrl_min.lab import incremental as I
from kgrl_min.lab import paper_claims
from kgrl_min.lab import report as R

LATE = "DoorKey-8x8-goal-late"
STEP = 100_000  # frames per row of the hand-made runs


def schedule_run(root, method, seed, before, after, w_goal_after=0.5, change_row=2):
    """A finished goal-late run: running return ``before`` until the row after the
    change, ``after`` from there on; the goal rule's weight column empty before."""
    d = root / "incremental" / LATE / method / f"seed_{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"frames": E.INCREMENTAL_FRAMES,
                                               "interrupted": False}))
    head = ("update,frames,return_mean,episodes,w_inner,w_go_to_the_goal,"
            "w_open_the_door,w_pick_up_the_key,knowledge,knowledge_change")
    rows = [head]
    for u in range(1, 11):
        late = u > change_row
        names = ("go_to_the_goal+" if late else "") + "open_the_door+pick_up_the_key"
        w = (f"0.2,{w_goal_after},0.15,0.15" if late else "0.4,,0.3,0.3")
        mark = "+go_to_the_goal" if u == change_row + 1 else ""
        rows.append(f"{u},{STEP * u},{after if late else before},{100 * u},{w},"
                    f"{names},{mark}")
    (d / "metrics.csv").write_text("\n".join(rows) + "\n")


def test_rows_measure_after_the_change_and_the_weights_across_it(tmp_path):
    for s in range(3):
        schedule_run(tmp_path, "kian", s, 0.1, 0.9)
        schedule_run(tmp_path, "a2t", s, 0.3, 0.6 + 0.01 * s)
    got = {r["method"]: r for r in I.rows(tmp_path)}
    k = got["kian"]
    assert k["seeds"] == [0, 1, 2] and k["condition"] == LATE
    # rows at 300K..1M are after the change at 200K: all 0.9
    assert k["after"][0] == pytest.approx(0.9)
    assert k["to_threshold"] == pytest.approx(300_000 - E.INCREMENTAL_CHANGE)
    assert k["reaching"] == 3
    assert math.isnan(k["weights"]["go_to_the_goal"][0])
    assert k["weights"]["go_to_the_goal"][1] == pytest.approx(0.5)
    assert k["weights"]["inner"] == pytest.approx((0.4, 0.2))
    a = got["a2t"]
    assert a["to_threshold"] == math.inf and a["reaching"] == 0
    assert a["after"][0] == pytest.approx(0.61)


@pytest.mark.parametrize("kian, others, want", [
    (0.9, 0.6, "reproduced"), (0.6, 0.9, "not reproduced")])
def test_claims_use_fig3s_rule(tmp_path, kian, others, want):
    # kgrl_min.lab.verdicts.SEED_MIN matched seeds of each method
    for s in range(5):
        schedule_run(tmp_path, "kian", s, 0.1, kian)
        for m in ("a2t", "kogun"):
            schedule_run(tmp_path, m, s, 0.1, others + 0.001 * s)
    c = next(c for c in paper_claims.claims(tmp_path) if c["id"] == f"incremental/{LATE}")
    assert c["verdict"] == want, c
    assert "P(kian > a2t)" in c["ours"] and "P(kian > kogun)" in c["ours"]
    other = next(c for c in paper_claims.claims(tmp_path)
                 if c["id"] == "incremental/DoorKey-8x8-wrong-first")
    assert other["verdict"] == "not yet run"


def test_fig3_runs_are_cut_at_the_schedule_runs_length(tmp_path):
    d = tmp_path / "fig3" / "DoorKey-8x8" / "kian" / "seed_0"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"frames": 3_000_000,
                                               "interrupted": False}))
    rows = ["update,frames,return_mean,episodes"]
    # 0.2 up to 1M frames, 1.0 after: the cut run never sees the 1.0
    rows += [f"{u},{STEP * u},{0.2 if STEP * u <= 1_000_000 else 1.0},{100 * u}"
             for u in range(1, 31)]
    (d / "metrics.csv").write_text("\n".join(rows) + "\n")
    (row,) = I.rows(tmp_path)
    assert row["condition"] == "DoorKey-8x8" and row["final"][0] == pytest.approx(0.2)
    assert row["weights"] == {}


def test_report_has_the_section_only_with_schedule_runs(tmp_path):
    assert I.section(tmp_path, tmp_path) == []
    for s in range(3):
        schedule_run(tmp_path, "kian", s, 0.1, 0.9)
    text = R.write_report(tmp_path).read_text()
    assert "## Incremental learning within one run" in text
    assert "go_to_the_goal absent -> 0.50" in text
    assert (tmp_path / "figures" / f"incremental_{LATE}.png").is_file()
