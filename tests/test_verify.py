"""`sweep verify` on one short stored run (CI: seconds), its distribution test on
hand-made runs, and provenance that keeps the training's commit when a later step
evaluates the run."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import fake_run
from kgrl_min.lab import verify as V
from kgrl_min.lab.runs import open_metrics

ROOT = Path(__file__).resolve().parent.parent
RUN = "smoke/Empty-Random-5x5/kian/seed_0"


def cli(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "kgrl_min.sweep", *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """One short stored run, made by the sweep at HEAD (the smoke grid's KIAN)."""
    out = tmp_path_factory.mktemp("stored")
    r = cli("run", "smoke", "--out", str(out), "--methods", "kian", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    return out


def test_verify_rederives_a_stored_run_bit_for_bit(stored, tmp_path):
    record = tmp_path / "verify.json"
    r = cli("verify", str(stored), "--cells", RUN, "--record", str(record))
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["bit-identical"] == 1
    rec = json.loads(record.read_text())
    assert rec["runs"][0]["outcome"] == "bit-identical" and rec["commit"] is not None
    assert rec["runs"][0]["evals"] == ["Empty-Random-6x6"]


def test_a_changed_number_under_current_pins_is_drift(stored, tmp_path):
    copy = tmp_path / RUN
    copy.parent.mkdir(parents=True)
    subprocess.run(["cp", "-r", str(stored / RUN), str(copy)], check=True)
    # a finished run stores its log gzipped: change one number in it, store it plain
    assert (copy / "metrics.csv.gz").exists() and not (copy / "metrics.csv").exists()
    with open_metrics(copy) as fh:
        lines = fh.read().splitlines()
    head, first = lines[0].split(","), lines[1].split(",")
    first[head.index("value_loss")] = "123.0"
    (copy / "metrics.csv.gz").unlink()
    (copy / "metrics.csv").write_text("\n".join([lines[0], ",".join(first),
                                                 *lines[2:]]) + "\n")
    (row,) = V.verify(tmp_path, [copy], train_only=True, log=lambda *_: None)
    assert row["numerics"] and row["same_class"]
    assert row["outcome"] == "drifted"


def test_the_distribution_test_uses_the_stored_seeds(tmp_path):
    for s, level in enumerate((0.50, 0.52, 0.48, 0.51, 0.49)):
        fake_run(tmp_path, "fig3", "Unlock", "kian", s, level)
    d = tmp_path / "fig3" / "Unlock" / "kian" / "seed_0"
    lo, hi = V.prediction_interval([0.50, 0.52, 0.48, 0.51, 0.49])
    inside = V.distribution_test(d, {"final return": 0.53})["final return"]
    assert inside[4] is True and inside[1] == pytest.approx(lo)
    assert V.distribution_test(d, {"final return": 0.9})["final return"][4] is False


def test_the_distribution_test_corrects_for_the_number_of_scores(tmp_path):
    # two scores: each interval at 1 - 0.05 / 2 (Bonferroni), wider than the 95% one
    for s, level in enumerate((0.50, 0.52, 0.48, 0.51, 0.49)):
        fake_run(tmp_path, "fig3", "Unlock", "kian", s, level)
    d = tmp_path / "fig3" / "Unlock" / "kian" / "seed_0"
    vals = [0.50, 0.52, 0.48, 0.51, 0.49]
    lo95, hi95 = V.prediction_interval(vals)
    lo, hi = V.prediction_interval(vals, 0.975)
    assert lo < lo95 and hi > hi95
    v = (hi95 + hi) / 2  # outside the 95% interval, inside the corrected one
    one = V.distribution_test(d, {"final return": v})["final return"]
    two = V.distribution_test(d, {"final return": v, "AUC": 0.5})["final return"]
    assert one[4] is False and two[4] is True and two[2] == pytest.approx(hi)


def test_a_later_evaluation_keeps_the_trainings_commit(stored, tmp_path):
    """The training's commit, command and machine stay; the new step has its own."""
    run = tmp_path / RUN
    run.parent.mkdir(parents=True)
    subprocess.run(["cp", "-r", str(stored / RUN), str(run)], check=True)
    prov = json.loads((run / "provenance.json").read_text())
    prov.update(commit="0" * 40, sweep_command="the training's command",
                machine={"host": "the training's machine"})
    (run / "provenance.json").write_text(json.dumps(prov))
    (run / "eval_Empty-Random-6x6.json").unlink()
    r = cli("run", "smoke", "--out", str(tmp_path), "--methods", "kian", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    after = json.loads((run / "provenance.json").read_text())
    assert after["commit"] == "0" * 40
    assert after["sweep_command"] == "the training's command"
    assert after["machine"] == {"host": "the training's machine"}
    last = after["steps"][-1]
    assert last["kind"] == "eval_Empty-Random-6x6" and last["commit"] != "0" * 40
    assert last["sweep_command"].startswith("python -m kgrl_min.sweep run smoke")
    assert last["machine"]["host"]


def test_bad_arguments_are_one_line_and_exit_2(tmp_path):
    for args in (["verify", str(tmp_path / "missing")],
                 ["verify", str(tmp_path), "--cells", "fig3/X/kian/seed_0"],
                 ["verify", str(tmp_path), "--sample", "0"]):
        r = cli(*args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
