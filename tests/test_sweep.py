"""The sweep runner: local and Ray backends agree, status, failures, reruns, reports."""
from __future__ import annotations

import csv
import json
import os
import shutil
import socket
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from safetensors import safe_open

from kgrl_min import locks
from kgrl_min.actors import CONTINUOUS_METHODS, METHODS
from kgrl_min.files import read_json
from kgrl_min.lab import experiments as E
from kgrl_min.lab import grid as G
from kgrl_min.lab import paper as P
from kgrl_min.lab import paper_claims, steps, sweep
from kgrl_min.lab import report as R
from kgrl_min.lab import runs as layout

ROOT = Path(__file__).resolve().parent.parent


def cli(*args, check=True):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "kgrl_min.sweep", *args], cwd=ROOT,
                       env=env, capture_output=True, text=True, timeout=300)
    if check and r.returncode != 0:
        raise AssertionError(f"sweep {args} exited {r.returncode}:\n"
                             f"{r.stdout}\n{r.stderr}")
    return r


def last_json(stdout: str):
    return json.loads(stdout.strip().splitlines()[-1])


def learning_columns(path: Path):
    with layout.open_metrics(path) as fh:  # a finished run's log is gzipped
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if k not in layout.TIMING_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def local_smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    r = cli("run", "smoke", "--out", str(out), "--jobs", "2")
    assert last_json(r.stdout)["done"] == 2
    return out


def smoke_runs(out: Path):
    return sorted((out / "smoke").glob("*/*/seed_*"))


def test_smoke_layout_and_provenance(local_smoke):
    runs = smoke_runs(local_smoke)
    assert [r.relative_to(local_smoke).as_posix() for r in runs] == [
        "smoke/Empty-Random-5x5/kian/seed_0", "smoke/Empty-Random-5x5/ppo/seed_0"]
    for run in runs:
        for f in ("config.json", "metrics.csv.gz", "model.safetensors", "provenance.json",
                  "eval_Empty-Random-6x6.json", "status.json"):
            assert (run / f).is_file(), f
        assert not (run / "metrics.csv").exists()  # packed when the run finished
        assert not (run / layout.TRAIN_DIR).exists()
        prov = json.loads((run / "provenance.json").read_text())
        # the checkout's commit (none in a copy outside git, as mutation_test.py makes)
        here = steps.git_info()["commit"]
        assert prov["commit"] == here and (here is None or len(here) == 40)
        assert prov["versions"]["torch"] and prov["machine"]["host"]
        assert [s["kind"] for s in prov["steps"]] == ["train", "eval_Empty-Random-6x6"]
        assert prov["steps"][0]["command"].startswith("python -m kgrl_min.train")
        assert prov["train"]["frames"] == 512 and prov["train"]["frames_per_s"] > 0
        ev = json.loads((run / "eval_Empty-Random-6x6.json").read_text())
        assert ev["episodes"] == 4 and ev["seed"] == G.EVAL_SEED_OFFSET


def test_rerun_skips_finished_runs(local_smoke):
    before = {p: p.stat().st_mtime_ns for p in local_smoke.rglob("*") if p.is_file()}
    r = cli("run", "smoke", "--out", str(local_smoke))
    assert "0 runs to do" in r.stdout
    assert before == {p: p.stat().st_mtime_ns for p in local_smoke.rglob("*")
                      if p.is_file()}


def test_ray_backend_gives_identical_metrics(local_smoke, tmp_path):
    pytest.importorskip("ray")
    r = cli("run", "smoke", "--out", str(tmp_path), "--backend", "ray")
    assert last_json(r.stdout)["done"] == 2
    for a, b in zip(smoke_runs(local_smoke), smoke_runs(tmp_path), strict=True):
        assert a.relative_to(local_smoke) == b.relative_to(tmp_path)
        assert learning_columns(a / "metrics.csv") == \
            learning_columns(b / "metrics.csv")
        ea = json.loads((a / "eval_Empty-Random-6x6.json").read_text())
        eb = json.loads((b / "eval_Empty-Random-6x6.json").read_text())
        assert ea == eb
        # same weights (the file's header order is not deterministic: compare contents)
        wa, wb = (safe_open(str(d / "model.safetensors"), "np") for d in (a, b))
        assert wa.metadata() == wb.metadata() and set(wa.keys()) == set(wb.keys())
        for k in wa.keys():
            assert np.array_equal(wa.get_tensor(k), wb.get_tensor(k)), k


def test_failed_run_is_recorded_and_others_go_on(tmp_path, monkeypatch):
    smoke = E.get("smoke")
    bad = replace(smoke.tasks[0], label="bad-lr",
                  train_args=smoke.tasks[0].train_args + ("--lr", "-1"))
    # a stale, uncheckpointed _train folder: the good run must restart from scratch
    exp = replace(smoke, name="t_fail", tasks=(smoke.tasks[0], bad), methods=("ppo",))
    monkeypatch.setitem(E.EXPERIMENTS, "t_fail", exp)
    stale = tmp_path / "t_fail/Empty-Random-5x5/ppo/seed_0" / layout.TRAIN_DIR
    stale.mkdir(parents=True)
    (stale / "metrics.csv").write_text("update,frames\n1,256\n")
    counts = sweep.run_cells(E.cells(exp), tmp_path, jobs=2, log=lambda *_: None)
    assert counts["done"] == 1 and counts["failed"] == 1
    st = json.loads((tmp_path / "t_fail/bad-lr/ppo/seed_0/status.json").read_text())
    # the trainer refuses the bad flag with its one-line message, which the sweep records
    assert st["state"] == "failed" and "train exited 2" in st["error"]
    assert "--lr must be a positive number" in st["error"]
    good = tmp_path / "t_fail/Empty-Random-5x5/ppo/seed_0"
    assert layout.training_done(good) and not (good / layout.TRAIN_DIR).exists()
    table = layout.status(tmp_path)["t_fail"]
    assert table["counts"]["done"] == 1 and table["counts"]["failed"] == 1
    assert table["failed"][0].startswith("t_fail/bad-lr/ppo/seed_0")


def test_status_counts_running_interrupted_and_missing(local_smoke, tmp_path):
    out = tmp_path
    run = out / "smoke/Empty-Random-5x5/ppo/seed_0"
    run.mkdir(parents=True)
    me = {"state": "running", "pid": os.getpid(), "host": socket.gethostname()}
    (run / "status.json").write_text(json.dumps(me))
    counts = layout.status(out)["smoke"]["counts"]
    assert counts["running"] == 1 and counts["missing"] == 1  # kian not started
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (run / "status.json").write_text(json.dumps({**me, "pid": dead.pid}))
    assert layout.status(out)["smoke"]["counts"]["interrupted"] == 1
    # a seed beyond the experiment's default (smoke: seed 0) that a sweep ran counts too
    shutil.copytree(local_smoke / "smoke/Empty-Random-5x5/kian/seed_0",
                    out / "smoke/Empty-Random-5x5/kian/seed_7")
    counts = layout.status(out)["smoke"]["counts"]
    assert counts["done"] == 1 and counts["missing"] == 1 and sum(counts.values()) == 3
    r = cli("status", str(local_smoke))
    assert last_json(r.stdout)["smoke"]["done"] == 2
    # Fig. 4's Fetch setups are blocked, its MiniGrid ones (key reuse) runnable
    fig4 = E.cells(E.get("fig4"))
    assert last_json(r.stdout)["fig4"]["blocked"] == sum(c.blocked is not None
                                                         for c in fig4)
    assert 0 < sum(c.blocked is None for c in fig4) < len(fig4)


def test_a_run_of_another_training_is_stale_never_counted_or_overwritten(local_smoke,
                                                                         tmp_path):
    # the grid changes under a stored run (here the env id, as when MultiRoom-N4-S5
    # moved from minigrid's 6-room v0 to the 4-room v1): the run is not this cell's
    shutil.copytree(local_smoke / "smoke", tmp_path / "smoke")
    smoke = E.get("smoke")
    task = replace(smoke.tasks[0], env="MiniGrid-Empty-Random-6x6-v0")
    moved = replace(smoke, tasks=(task,), methods=("ppo",))
    cell = E.cells(moved)[0]
    assert G.mismatch(cell, None) is None
    reason = layout.stale_reason(tmp_path, cell)
    assert reason == ("env 'MiniGrid-Empty-Random-5x5-v0', "
                      "not 'MiniGrid-Empty-Random-6x6-v0'")
    assert layout.cell_state(tmp_path, cell) == "stale"
    # the unchanged cell is still done; a changed budget or option is stale too
    assert layout.cell_state(tmp_path, E.cells(smoke)[0]) == "done"
    for t in (replace(smoke.tasks[0], frames=1024),
              replace(smoke.tasks[0], train_args=("--lr", "1e-4"))):
        assert layout.cell_state(tmp_path, E.cells(replace(moved, tasks=(t,)))[0]) \
            == "stale"
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    logged = []
    counts = sweep.run_cells([cell], tmp_path, log=logged.append)
    assert counts["stale"] == 1 and counts["done"] == 0
    assert any(m.startswith("stale smoke/Empty-Random-5x5/ppo/seed_0") and reason in m
               for m in logged)
    assert before == {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")
                      if p.is_file()}
    # and the report leaves it out of the experiment it no longer belongs to
    assert len(layout.load_runs(tmp_path, "smoke", method="ppo")) == 1
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(E.EXPERIMENTS, "smoke", moved)
        assert layout.load_runs(tmp_path, "smoke", method="ppo") == []
        assert layout.status(tmp_path)["smoke"]["counts"]["stale"] == 1


def test_multiroom_is_the_papers_four_room_task():
    # gym-minigrid 1.0.2 (the paper's) built 4 rooms in 80 steps; minigrid 3's v0 id
    # builds 6 in 120 (Farama-Foundation/Minigrid #471)
    from kgrl_min.envs import MINIGRID_TRAIN_IDS, make_env

    env_id = P.mg("MultiRoom-N4-S5")
    assert env_id in MINIGRID_TRAIN_IDS
    assert E.get("fig3").task("MultiRoom-N4-S5").env == env_id
    env = make_env(env_id)
    env.reset(seed=0)
    assert env.unwrapped.max_steps == 80 and len(env.unwrapped.rooms) == 4
    legacy = make_env(P.LEGACY_MULTIROOM)
    legacy.reset(seed=0)
    assert legacy.unwrapped.max_steps == 120 and len(legacy.unwrapped.rooms) == 6
    assert {t.env for t in E.get("multiroom_v0").tasks} == {P.LEGACY_MULTIROOM}
    # every fig4 MultiRoom setup runs the 4-room task too
    assert {c.env for c in E.cells(E.get("fig4")) if "MultiRoom" in c.task} == {env_id}


# (grid width, height, step limit, actions) of the paper's tasks as gym-minigrid 1.0.2
# built them (its formulas: Empty 4 n^2, DoorKey 10 n^2, Unlock 8 * 6^2, obstacles
# 4 n^2 with 3 actions, crossing 4 n^2, MultiRoom 20 per room, KeyCorridor 30 * 3^2):
# a minigrid upgrade that changes a task fails here, not in a sweep's numbers
PAPER_GRIDS = {
    "Empty-Random-5x5": (5, 5, 100, 7), "Unlock": (11, 6, 288, 7),
    "DoorKey-5x5": (5, 5, 250, 7), "DoorKey-8x8": (8, 8, 640, 7),
    "Dynamic-Obstacles-16x16": (16, 16, 1024, 3), "LavaCrossingS9N2": (9, 9, 324, 7),
    "MultiRoom-N4-S5": (25, 25, 80, 7), "KeyCorridorS3R2": (7, 5, 270, 7),
}


def test_the_paper_tasks_are_the_grids_the_paper_ran():
    from kgrl_min.envs import make_env

    assert set(PAPER_GRIDS) == set(P.MINIGRID_FRAMES)
    for name, want in PAPER_GRIDS.items():
        env = make_env(P.mg(name))
        env.reset(seed=0)
        u = env.unwrapped
        assert (u.width, u.height, u.max_steps, int(env.action_space.n)) == want, name


def test_cli_rejects_bad_arguments_with_one_line():
    r = cli("run", "nope", "--out", "x", check=False)
    assert r.returncode == 2 and "unknown experiment 'nope'" in r.stderr
    r = cli("run", "smoke", "--out", "x", "--methods", "kain", check=False)
    assert r.returncode == 2 and "method 'kain' is not in smoke" in r.stderr
    r = cli("run", "smoke", "--out", "x", "--seeds", "3-1", check=False)
    assert r.returncode == 2 and "bad seed range '3-1'" in r.stderr


def test_parse_seeds_and_cells():
    assert G.parse_seeds("0-2,5,7-8") == (0, 1, 2, 5, 7, 8)
    cells = E.cells(E.get("table1"), seeds=(0, 1), tasks=["DoorKey-5x5"])
    assert {c.method for c in cells} == set(P.TABLE_MINIGRID_METHODS)
    assert all(c.rel_dir.startswith("fig3/DoorKey-5x5/") for c in cells)
    assert [e.name for e in cells[0].evals] == ["DoorKey-8x8", "DoorKey-16x16"]
    # Table 2 reuses the same training runs, with its own evaluation
    t2 = E.cells(E.get("table2"), seeds=(0,), tasks=["DoorKey-5x5"], methods=["kian"])
    t1 = E.cells(E.get("table1"), seeds=(0,), tasks=["DoorKey-5x5"], methods=["kian"])
    assert t1[0].key == t2[0].key
    assert t2[0].evals[0].env == "MiniGrid-Empty-Random-5x5-v0"
    assert E.get("fig3").task("DoorKey-8x8").frames == 3_000_000
    # a variant (issue 12's fidelity options): own folder, the trainer's method + flags
    t1 = E.get("table1")
    exp = replace(t1, name="fid", methods=("ppo", "kian_t0.5"),
                  tasks=tuple(replace(t, methods=None) for t in t1.tasks),
                  variants={"kian_t0.5": ("kian", ("--temperature", "0.5"))})
    v, p = (E.cells(exp, seeds=(3,), tasks=["DoorKey-5x5"], methods=[m])[0]
            for m in ("kian_t0.5", "ppo"))
    assert v.rel_dir == "fid/DoorKey-5x5/kian_t0.5/seed_3"
    assert p.rel_dir == "fig3/DoorKey-5x5/ppo/seed_3"
    argv = v.train_argv("X")
    assert argv[argv.index("--method") + 1] == "kian" and argv[-2:] == ["--temperature",
                                                                       "0.5"]


def fake_run(root: Path, task, method, seed, evals, curve=(0.2, 0.6, 0.9)):
    run = root / "fig3" / task / method / f"seed_{seed}"
    run.mkdir(parents=True)
    config = {"frames": 75000, "interrupted": False}
    (run / "config.json").write_text(json.dumps(config))
    lines = ["update,frames,fps,return_mean,episodes"]
    lines += [f"{i + 1},{(i + 1) * 2048},1000,{v},{16 * (i + 1)}"
              for i, v in enumerate(curve)]
    (run / "metrics.csv").write_text("\n".join(lines) + "\n")
    for name, value in evals.items():
        (run / f"eval_{name}.json").write_text(json.dumps({"return_mean": value}))
    (run / "provenance.json").write_text(json.dumps(
        {"experiment": "fig3", "commit": "abcdef0" + "0" * 33,
         "finished": "2026-12-15T12:00:00+00:00"}))


def test_claims_verdicts_on_partial_results(tmp_path):
    assert {c["verdict"] for c in paper_claims.claims(tmp_path / "missing")} == {"not yet run"}
    # five seeds: the fewest a verdict takes (kgrl_min.lab.verdicts)
    for seed, (k8, p8) in enumerate([(0.75, 0.30), (0.77, 0.25), (0.76, 0.33),
                                     (0.76, 0.28), (0.76, 0.31)]):
        fake_run(tmp_path, "DoorKey-5x5", "kian", seed, {"DoorKey-8x8": k8},
                 curve=(0.5, 0.9, 0.95))
        fake_run(tmp_path, "DoorKey-5x5", "ppo", seed, {"DoorKey-8x8": p8},
                 curve=(0.0, 0.3, 0.9))
        fake_run(tmp_path, "Empty-Random-5x5", "kian", seed, {"Empty-16x16": 0.4})
        fake_run(tmp_path, "Empty-Random-5x5", "ppo", seed, {}, curve=(0.9, 0.95, 0.95))
    by_id = {c["id"]: c for c in paper_claims.claims(tmp_path)}
    c = by_id["table1/DoorKey-5x5->DoorKey-8x8"]
    assert c["verdict"] == "reproduced", c
    assert c["ours"].startswith("KIAN 0.760 [0.751, 0.769] (5 seeds)"), c["ours"]
    assert "RL 0.29 (5)" in c["ours"]
    assert "--seeds 0-4" in c["command"] and "seeds 0-4 (5)" in c["source"]
    assert "commit abcdef0" in c["source"] and "2026-12-15" in c["source"]
    assert by_id["table1/Empty-Random-5x5->Empty-16x16"]["verdict"] == "not reproduced"
    assert by_id["table1/Empty-Random-5x5->Empty-8x8"]["verdict"] == "not yet run"
    f3 = by_id["fig3/DoorKey-5x5"]  # ahead of PPO, but the other baselines are not run
    assert f3["verdict"] == "not yet run" and "P(kian > ppo) 1.00" in f3["ours"]
    for m in ("ppo_bc", "kogun", "a2t"):
        assert f"{m}: fewer than 5 matched seeds" in f3["ours"], f3["ours"]
    # one baseline ahead is enough to reject "faster than every baseline"
    assert by_id["fig3/Empty-Random-5x5"]["verdict"] == "not reproduced"
    assert by_id["table1/Push->Push-5x"]["ours"].startswith("blocked:")
    runs = layout.load_runs(tmp_path, "table1", task="DoorKey-5x5", method="ppo")
    assert [r["seed"] for r in runs] == [0, 1, 2, 3, 4]
    assert runs[0]["metrics"]["return_mean"].tolist() == [0.0, 0.3, 0.9]
    assert runs[0]["evals"]["DoorKey-8x8"]["return_mean"] == 0.30
    path = R.write_report(tmp_path)
    text = path.read_text()
    assert "| DoorKey-5x5 -> DoorKey-8x8 |" in text and "reproduced" in text


def test_report_cli_on_smoke_results(local_smoke):
    r = cli("report", str(local_smoke))
    assert Path(last_json(r.stdout)["report"]).is_file()


def test_report_refuses_to_overwrite_a_foreign_readme(tmp_path):
    (tmp_path / "README.md").write_text("# My project\n")
    with pytest.raises(SystemExit, match="README.md exists and was not written"):
        R.write_report(tmp_path)
    assert (tmp_path / "README.md").read_text() == "# My project\n"
    assert not (tmp_path / "REPORT.md").exists()


def test_a_killed_sweep_resumes_its_training_from_the_checkpoint(tmp_path):
    """SIGKILL leaves a cell's ``_train`` with resume.safetensors and no model: the rerun
    continues it (provenance says ``train-resume``) and ends as an uninterrupted sweep."""
    from test_resume import KILLER

    ref, cut = tmp_path / "ref", tmp_path / "cut"
    cli("run", "smoke", "--out", str(ref), "--methods", "ppo")
    cell = E.cells(E.EXPERIMENTS["smoke"], methods=["ppo"])[0]
    tdir = cut / cell.rel_dir / layout.TRAIN_DIR
    tdir.parent.mkdir(parents=True)
    argv = [*cell.train_argv(str(tdir), str(cut)), "--checkpoint-every", "1"]
    r = subprocess.run([sys.executable, "-c", KILLER, "step:100", *argv], cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == -9, r.stderr[-800:]
    assert (tdir / "resume.safetensors").exists()
    assert not (tdir / "model.safetensors").exists()
    cli("run", "smoke", "--out", str(cut), "--methods", "ppo")
    a, b = ref / cell.rel_dir, cut / cell.rel_dir
    prov = json.loads((b / "provenance.json").read_text())
    assert prov["steps"][0]["kind"] == "train-resume"
    assert "--resume" in prov["steps"][0]["command"]
    ta, tb = (safe_open(d / "model.safetensors", "pt") for d in (a, b))
    assert set(ta.keys()) == set(tb.keys())
    for k in ta.keys():
        assert ta.get_tensor(k).equal(tb.get_tensor(k)), k
    assert learning_columns(a / "metrics.csv") == learning_columns(b / "metrics.csv")


def _started(proc, ready, timeout=180.0) -> None:
    """Wait until ``ready()`` (``proc`` has begun its work: it holds its lock by then)."""
    deadline = time.monotonic() + timeout
    while not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the process never began"
        time.sleep(0.05)


def test_one_sweep_at_a_time_per_results_folder(tmp_path, capsys):
    """A second sweep on a folder a sweep is running is refused with one line naming the
    holder (exit 2), or with --wait runs once the first has ended; then a rerun works."""
    out = tmp_path / "res"
    argv = ["run", "smoke", "--out", str(out), "--methods", "ppo"]
    first = subprocess.Popen([sys.executable, "-m", "kgrl_min.sweep", *argv], cwd=ROOT,
                             env={**os.environ, "PYTHONPATH": str(ROOT)},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    watchdog = threading.Timer(300, first.kill)  # a hung first sweep must not hang --wait
    watchdog.start()
    status = out / "smoke/Empty-Random-5x5/ppo/seed_0/status.json"
    try:  # the first sweep is training its cell
        _started(first, lambda: (read_json(status) or {}).get("pid") == first.pid)
        capsys.readouterr()
        assert sweep.main(argv) == 2
        assert first.poll() is None, "the first sweep ended before the second was refused"
        err = capsys.readouterr().err
        lines = err.splitlines()
        assert len(lines) == 1 and "Traceback" not in err, err
        assert f"--out {out} is in use by another sweep" in lines[0]
        assert f"pid {first.pid} on {socket.gethostname()} since " in lines[0]
        assert "kgrl_min.sweep run smoke" in lines[0] and "--wait" in lines[0]
        assert sweep.main([*argv, "--wait"]) == 0
        stdout = capsys.readouterr().out
        # it waited, then found the cell done: it ran only once the first had let go
        assert f"waiting for the sweep that holds {out} (pid {first.pid}" in stdout
        assert "0 runs to do, 1 done" in stdout
    finally:
        try:
            first_out, first_err = first.communicate(timeout=300)
        finally:
            watchdog.cancel()
            if first.poll() is None:  # only if this test failed midway
                first.kill()
    assert first.returncode == 0, first_err
    assert last_json(first_out)["done"] == 1
    r = cli(*argv)
    assert "0 runs to do, 1 done" in r.stdout
    assert not (out / locks.SWEEP_LOCK).exists()  # a clean end removes the lock file
    st = json.loads((out / "smoke/Empty-Random-5x5/ppo/seed_0/status.json").read_text())
    assert st["state"] == "done" and st["pid"] == first.pid


def test_a_killed_holder_frees_its_lock(tmp_path):
    lock = tmp_path / locks.SWEEP_LOCK
    code = ("import os, signal, sys; from kgrl_min.locks import FolderLock; "
            "FolderLock(sys.argv[1]).acquire(); os.kill(os.getpid(), signal.SIGKILL)")
    r = subprocess.run([sys.executable, "-c", code, str(lock)], cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert r.returncode == -9
    dead = locks.holder(lock)  # its file stays behind, but the kernel freed the lock
    assert dead is not None and dead["pid"] != os.getpid() and not locks.held(lock)
    with locks.FolderLock(lock, command="test"):
        assert locks.held(lock) and locks.holder(lock)["pid"] == os.getpid()
        with pytest.raises(locks.Busy):  # another open file description: refused
            locks.FolderLock(lock).acquire()
    assert not lock.exists()


def test_a_training_in_progress_is_never_deleted(tmp_path):
    """A cell whose ``_train`` folder a trainer is writing (here one started by hand) is not
    restarted from scratch: the sweep leaves the folder, records why, and the training
    goes on; a second trainer (``--overwrite``) is refused there too."""
    cell = E.cells(E.EXPERIMENTS["smoke"], methods=["ppo"])[0]
    run = tmp_path / cell.rel_dir
    tdir = run / layout.TRAIN_DIR
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-m", "kgrl_min.train", *cell.train_argv(str(tdir), str(tmp_path))]
    trainer = subprocess.Popen([*argv, "--frames", "100000000"], cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:  # the trainer has begun: written its config.json
        _started(trainer, lambda: (tdir / "config.json").exists())
        st = sweep.run_cell(sweep._cell_dict(cell), str(run), {})
        assert st["state"] == "failed", st
        assert f"{tdir} is in use by a running training (pid {trainer.pid}" in st["error"]
        assert trainer.poll() is None and (tdir / "config.json").exists()
        r = subprocess.run([*argv, "--overwrite"], cwd=ROOT, env=env, capture_output=True,
                           text=True, timeout=300)
        assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
        assert f"in use by a running training (pid {trainer.pid}" in r.stderr
    finally:
        trainer.send_signal(signal.SIGTERM)  # it saves the agent trained so far
        _, err = trainer.communicate(timeout=300)
    assert trainer.returncode == 130, err
    assert json.loads((tdir / "config.json").read_text())["interrupted"] is True
    assert (tdir / "model.safetensors").exists() and not (tdir / locks.TRAIN_LOCK).exists()


def test_the_lab_names_only_the_library_actors():
    # the lab's method lists are the paper's rows (paper.PAPER_ROWS, written once);
    # each name is an actor of kgrl_min.actors, where the methods are defined (the lab
    # does not import the actors: the sweep driver never loads torch)
    assert set(P.MINIGRID_METHODS) <= set(METHODS)
    assert set(P.FETCH_METHODS) <= set(CONTINUOUS_METHODS)
    assert P.BASELINES == {"minigrid": ("ppo", "ppo_bc", "kogun", "a2t"),
                           "fetch": ("sac", "sac_bc", "kogun", "a2t")}
    assert {P.PAPER_NAME[m] for m in P.TABLE_MINIGRID_METHODS} == set(P.PAPER_ROWS)
    assert P.PAPER_NAME["sac_bc"] == "RL+BC" and P.MINIGRID_METHODS[-1] == "bc"
