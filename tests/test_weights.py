"""Weights by need (kgrl_min.lab.weights): which runs' weights a stored evaluation or a
later experiment reads, and retraining a run for its weights with its record kept."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from helpers import fake_run
from kgrl_min.lab import runs as layout
from kgrl_min.lab import sweep
from kgrl_min.lab import weights as W


def git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


def stored(tmp_path):
    """A committed results tree: a Table 1 agent without weights, one with, and a run
    no rule needs (with weights)."""
    fake_run(tmp_path, "fig3", "Empty-Random-5x5", "kian", 0, 0.9, evals=("Empty-16x16",))
    need = tmp_path / "fig3/Empty-Random-5x5/kian/seed_0"
    (need / "provenance.json").write_text(json.dumps({
        "experiment": "fig3", "cell": {"method": "kian"}, "requested_by": ["table1"],
        "commit": "old0001", "machine": {"cpu": "x"}, "train": {"frames": 4096},
        "steps": [{"kind": "train", "command": "python -m kgrl_min.train ..."}]}))
    for task, level in (("DoorKey-5x5", 0.9), ("Dynamic-Obstacles-16x16", 0.1)):
        fake_run(tmp_path, "fig3", task, "ppo", 0, level)
        (tmp_path / "fig3" / task / "ppo/seed_0" / W.WEIGHTS).write_bytes(b"w")
    git(tmp_path, "init", "-q")
    git(tmp_path, "-c", "user.email=a@b", "-c", "user.name=t", "add", ".")
    git(tmp_path, "-c", "user.email=a@b", "-c", "user.name=t", "commit", "-qm", "runs")
    return need


def test_audit_sorts_runs_by_need(tmp_path):
    stored(tmp_path)
    found = W.audit(tmp_path)
    assert found["missing"] == ["fig3/Empty-Random-5x5/kian/seed_0"]
    assert found["kept"] == ["fig3/DoorKey-5x5/ppo/seed_0"]
    assert found["unneeded"] == ["fig3/Dynamic-Obstacles-16x16/ppo/seed_0"]


def test_supersede_keeps_the_record_and_frees_the_cell(tmp_path):
    need = stored(tmp_path)
    head = subprocess.run(["git", "-C", str(tmp_path), "rev-parse", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    assert W.supersede_missing(tmp_path) == ["fig3/Empty-Random-5x5/kian/seed_0"]
    prov = json.loads((need / "provenance.json").read_text())
    (old,) = prov["superseded"]
    assert old["commit"] == "old0001" and old["files_at"] == head
    assert old["evals"] == {"Empty-16x16": {"return_mean": 0.9}}
    assert old["steps"][0]["kind"] == "train" and "weights" in old["reason"]
    # the cell is to train again: no trainer's files, no top-level training record
    assert prov["steps"] == [] and "commit" not in prov
    assert prov["requested_by"] == ["table1"]
    assert not layout.training_done(need)
    assert sorted(p.name for p in need.iterdir()) == ["provenance.json"]
    # the other runs are untouched
    assert (tmp_path / "fig3/DoorKey-5x5/ppo/seed_0/metrics.csv").exists()


def test_supersede_refuses_uncommitted_runs(tmp_path):
    need = stored(tmp_path)
    (need / "eval_Empty-16x16.json").write_text(json.dumps({"return_mean": 0.1}))
    with pytest.raises(ValueError, match="not committed as it is"):
        W.supersede_missing(tmp_path)
    assert (need / "metrics.csv").exists()  # nothing removed


def test_the_weights_command(tmp_path, capsys):
    stored(tmp_path)
    assert sweep.main(["weights", str(tmp_path)]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1]) == {
        "kept": 1, "missing": 1, "unneeded": 1}
    assert sweep.main(["weights", str(tmp_path), "--supersede-missing"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1]) == {"superseded": 1}
    with pytest.raises(SystemExit):
        sweep.main(["weights", str(tmp_path / "nope")])


def test_every_needed_agent_is_kept_by_git():
    """The weights that needed_folders names are committed: results/.gitignore must not
    drop them (a clean clone would otherwise lose, say, chapter 10's agents)."""
    root = Path(__file__).resolve().parent.parent
    paths = [f"results/{f}/seed_0/{W.WEIGHTS}" for f in sorted(W.needed_folders())]
    assert paths
    res = subprocess.run(["git", "-C", str(root), "check-ignore", "--no-index", *paths],
                         capture_output=True, text=True)
    assert res.stdout.split() == [], f"ignored by git: {res.stdout.split()}"
    # and the rule does bite elsewhere: a run no rule needs keeps its weights out
    res = subprocess.run(["git", "-C", str(root), "check-ignore", "--no-index",
                          f"results/fidelity/DoorKey-5x5/kian_view5/seed_0/{W.WEIGHTS}"],
                         capture_output=True, text=True)
    assert res.returncode == 0
