"""App. F in the report, on hand-made run folders: one figure per kind of irrelevant
policy, PPO and KIAN with each knowledge set, and a claim per kind."""

from __future__ import annotations

from helpers import fake_run
from kgrl_min.lab import paper_claims
from kgrl_min.lab import report as R


def test_appf_groups_and_claims(tmp_path):
    for s in range(5):
        fake_run(tmp_path, "fig3", "Unlock", "ppo", s, 0.5)
        fake_run(tmp_path, "fig3", "Unlock", "kian", s, 0.93 + 0.001 * s)
        # within kgrl_min.lab.verdicts.DELTA of the 2-program runs, seed by seed
        fake_run(tmp_path, "appF", "Unlock-2+2", "kian", s, 0.925)
        fake_run(tmp_path, "appF", "Unlock-2+4", "kian", s, 0.925)
        fake_run(tmp_path, "appF", "Unlock-2+2random", "kian", s, 0.70)
    groups = dict(R._appf_groups(tmp_path))
    # the random kind lacks its 2+4 runs but still has more than fig3's own runs
    assert set(groups) == {"Unlock (irrelevant programs)", "Unlock-random (random rules)"}
    real = groups["Unlock (irrelevant programs)"]
    assert set(real) == {"ppo", "kian, G = 2", "kian, G = 2+2", "kian, G = 2+4"}
    assert {r["task"] for r in real["kian, G = 2+4"]} == {"Unlock-2+4"}
    rand = groups["Unlock-random (random rules)"]
    assert set(rand) == {"ppo", "kian, G = 2", "kian, G = 2+2random"}
    claims = {c["id"]: c for c in paper_claims.claims(tmp_path) if c["experiment"] == "appF"}
    assert claims["appF/Unlock"]["verdict"] == "reproduced"
    assert claims["appF/Unlock-random"]["verdict"] == "not yet run"  # no 2+4 runs
    for s in range(5):
        fake_run(tmp_path, "appF", "Unlock-2+4random", "kian", s, 0.70)
    claims = {c["id"]: c for c in paper_claims.claims(tmp_path) if c["experiment"] == "appF"}
    assert claims["appF/Unlock-random"]["verdict"] == "not reproduced"  # 0.23 lower
    (tmp_path / "figures").mkdir()
    lines = R._curves_section(tmp_path, "appF", tmp_path / "figures")
    assert sum(line.startswith("### appF: ") for line in lines) == 2
    assert (tmp_path / "figures" / "appF_Unlock-random.png").exists()
