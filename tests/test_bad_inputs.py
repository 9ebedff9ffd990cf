"""Bad inputs an attacker or a careless user tries (the reliability review): each is one line on
stderr naming the culprit and exit status 2, no traceback, no run folder left behind when it
is refused before any work; training that diverges stops (exit 1) keeping its last checkpoint.
Every command runs as the user runs it: a subprocess of the real command line."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import TINY_KIAN_RUN

ROOT = Path(__file__).resolve().parents[1]
ENV = "MiniGrid-DoorKey-5x5-v0"
TINY = ["--env", ENV, *TINY_KIAN_RUN]
FETCH = ["--env", "FetchReach-v4", "--method", "sac", "--frames", "50", "--no-progress",
         "--sac-hidden", "8,8"]

# a script that runs train.main with one failure injected: ``python -c FAULT KIND ARGS...``
FAULT = """
import errno, sys, torch
from kgrl_min import metrics, ppo
from kgrl_min.cli import train
kind, argv, rows, updates = sys.argv[1], sys.argv[2:], [], []
write, update = metrics.MetricsCSV.write, ppo.PPO.update

def failing_write(self, row):  # the third row meets a full disk / a revoked permission
    rows.append(row)
    if len(rows) == 3 and kind == "full":
        raise OSError(errno.ENOSPC, "No space left on device")
    if len(rows) == 3 and kind == "denied":
        raise PermissionError(errno.EACCES, "Permission denied", "run/metrics.csv")
    write(self, row)

def nan_update(self, adv, ret):  # the second update leaves a NaN weight behind
    out = update(self, adv, ret)
    updates.append(1)
    if len(updates) == 2 and kind == "nan":
        with torch.no_grad():
            next(self.actor.parameters()).view(-1)[0] = float("nan")
    return out

metrics.MetricsCSV.write, ppo.PPO.update = failing_write, nan_update
sys.exit(train.main(argv))
"""


def cli(module, *args, cwd, path=()):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *map(str, path)])}
    argv = ["-c", FAULT] if module == "fault" else ["-m", module]
    return subprocess.run([sys.executable, *argv, *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def refused(r, *culprits, code=2) -> str:
    """The one stderr line of a refused command, checked: exit ``code``, the culprits named."""
    assert "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == code and len(lines) == 1, (r.returncode, r.stderr)
    assert "error:" in lines[0]
    for text in culprits:
        assert text in lines[0], lines[0]
    return lines[0]


def strict_json(line: str):
    """``json.loads`` that refuses NaN and Infinity, as every parser but Python's does."""
    def no(name):
        raise AssertionError(f"{name} in {line}")
    return json.loads(line, parse_constant=no)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The smallest KIAN run, trained once."""
    out = tmp_path_factory.mktemp("trained") / "run"
    r = cli("kgrl_min.train", *TINY, "--out", out, cwd=out.parent)
    assert r.returncode == 0, r.stderr
    return out


def resumable(trained, dest, edit=None) -> Path:
    """A copy of ``trained`` that looks interrupted; ``edit(config)`` changes its config."""
    shutil.copytree(trained, dest)
    cfg = json.loads((dest / "config.json").read_text())
    cfg.update(frames=64, complete=False, interrupted=True)
    if edit:
        edit(cfg)
    (dest / "config.json").write_text(json.dumps(cfg))
    return dest


# --- 1. seeds -----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", ["-1", str(2**40), str(2**31)])
@pytest.mark.parametrize("command", ["minigrid", "fetch", "evaluate"])
def test_seed_out_of_range(trained, tmp_path, command, seed):
    out = tmp_path / "run"
    if command == "evaluate":
        r = cli("kgrl_min.evaluate", trained, "--env", ENV, "--seed", seed, cwd=tmp_path)
    else:
        base = TINY if command == "minigrid" else FETCH
        r = cli("kgrl_min.train", *base, "--out", out, "--seed", seed, cwd=tmp_path)
    refused(r, "--seed", repr(seed), "2**31")
    assert not out.exists()


def test_seed_range_is_in_the_help():
    from kgrl_min.cli import evaluate, train

    for parser in (train.build_parser(), evaluate.build_parser()):
        assert "0 <= S < 2**31" in " ".join(parser.format_help().split())


# --- 2. knowledge names torch cannot take ---------------------------------------------------
NAMED = """
import numpy as np
from kgrl_min.knowledge import knowledge_policy

@knowledge_policy(name="a.b")
def dotted(obs):
    return np.full((len(obs), 7), 1 / 7)

@knowledge_policy(name="keys")
def keys(obs):
    return np.full((len(obs), 7), 1 / 7)
"""


@pytest.mark.parametrize("item, culprit", [("named:dotted", "'a.b'"),
                                           ("named:keys", "'keys'")])
def test_knowledge_name_torch_cannot_take(tmp_path, item, culprit):
    (tmp_path / "named.py").write_text(NAMED)
    out = tmp_path / "run"
    r = cli("kgrl_min.train", *TINY, "--out", out, "--knowledge", f"go_to_the_goal,{item}",
            cwd=tmp_path, path=[tmp_path])
    refused(r, culprit)
    assert not out.exists()


def test_knowledge_set_refuses_a_dotted_name():
    from kgrl_min.knowledge import KnowledgeError, KnowledgeSet, knowledge_policy

    @knowledge_policy(name="a.b")
    def dotted(obs):
        return np.full((len(obs), 7), 1 / 7)

    with pytest.raises(KnowledgeError, match=r"'a\.b' holds a '\.'"):
        KnowledgeSet([dotted])


# --- 3. sizes that cannot be allocated ------------------------------------------------------
@pytest.mark.parametrize("flag", ["--n-envs", "--n-steps"])
def test_rollout_too_large_for_memory(tmp_path, flag):
    out = tmp_path / "run"
    r = cli("kgrl_min.train", *TINY, "--out", out, flag, "1000000000", cwd=tmp_path)
    refused(r, f"{flag} 1000000000", "GiB")
    assert not out.exists()


def test_replay_buffer_too_large_for_memory(tmp_path):
    out = tmp_path / "run"
    r = cli("kgrl_min.train", *FETCH, "--out", out, "--sac-buffer-size", str(10**12),
            cwd=tmp_path)
    refused(r, f"--sac-buffer-size {10**12}", "GiB")
    assert not out.exists()


# --- 4. folders it cannot write, errors while writing ---------------------------------------
def test_out_under_a_file(tmp_path):
    (tmp_path / "somefile").write_text("mine")
    r = cli("kgrl_min.train", *TINY, "--out", "somefile/run", cwd=tmp_path)
    refused(r, "somefile", "not a folder")
    assert (tmp_path / "somefile").read_text() == "mine"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_out_in_a_read_only_folder(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    try:
        r = cli("kgrl_min.train", *TINY, "--out", locked / "run", cwd=tmp_path)
        refused(r, str(locked), "cannot write")
    finally:
        locked.chmod(0o700)


@pytest.mark.parametrize("kind, reason", [("full", "No space left on device"),
                                          ("denied", "Permission denied")])
def test_write_error_mid_run_keeps_the_checkpoint(tmp_path, kind, reason):
    """The third metrics row fails: one line naming the folder or file, exit 2, and the
    resume checkpoint of the second update stays; --resume then finishes the run."""
    r = cli("fault", kind, *TINY, "--frames", "128", "--checkpoint-every", "1",
            "--out", "run", cwd=tmp_path)
    refused(r, "run", reason)
    run = tmp_path / "run"
    assert (run / "resume.safetensors").exists() and not (run / "model.safetensors").exists()
    if kind == "full":  # nothing lost: the run goes on from there
        r = cli("kgrl_min.train", "--resume", "run", "--no-progress", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        assert json.loads((run / "config.json").read_text())["complete"] is True


# --- 5. a broken config.json under --resume -------------------------------------------------
def _set(**kv):
    return lambda cfg: cfg.update(kv)


@pytest.mark.parametrize("edit, culprit", [
    (_set(frames="abc"), 'frames "abc"'),
    (_set(seed="x"), 'seed "x"'),
    (_set(seed=2**40), f"seed {2**40}"),
    (lambda cfg: cfg.pop("ppo"), "'ppo'"),
    (lambda cfg: cfg["ppo"].update(no_such_setting=1), "'no_such_setting'"),
    (lambda cfg: cfg["ppo"].update(lr="fast"), 'lr "fast"'),
    (_set(no_such_key=1), "'no_such_key'"),
    (_set(inner_key="sideways"), "'sideways'"),
])
def test_resume_of_a_broken_config(trained, tmp_path, edit, culprit):
    run = resumable(trained, tmp_path / "run", edit)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    r = cli("kgrl_min.train", "--resume", run, "--no-progress", cwd=tmp_path)
    refused(r, f"--resume {run}", "config.json is broken", culprit)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


def test_resume_accepts_what_train_writes(trained, tmp_path):
    """The control: numerics, resumed_under and every other key train writes pass."""
    run = resumable(trained, tmp_path / "run",
                    lambda cfg: cfg.update(resumed_under=[cfg["numerics"]]))
    r = cli("kgrl_min.train", "--resume", run, "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr


# --- 6. a crafted checkpoint ----------------------------------------------------------------
@pytest.mark.parametrize("n_actions", [-1, 0, "7", 10**9])
def test_checkpoint_with_a_crafted_action_count(tmp_path, n_actions):
    from kgrl_min.actors import make_actor
    from kgrl_min.checkpoint import write_tensors

    actor = make_actor("ppo", 7)
    meta = {"family": "minigrid", "method": "ppo", "n_actions": n_actions, "knowledge": [],
            "actor_kwargs": actor.extra_config(), "config": {"env": ENV}}
    write_tensors(tmp_path / "model.safetensors", actor.state_dict(), meta)
    r = cli("kgrl_min.evaluate", tmp_path, "--env", ENV, "--episodes", "1", cwd=tmp_path)
    refused(r, "n_actions", repr(n_actions))


# --- 7. training that diverges stops ---------------------------------------------------------
def test_diverging_training_stops(tmp_path):
    r = cli("kgrl_min.train", *TINY, "--lr", "1e30", "--out", "run", cwd=tmp_path)
    line = refused(r, "diverged at update 1 (frames 32)", "non-finite", "nothing saved",
                   code=1)
    assert "loss" in line or "weight" in line
    assert not (tmp_path / "run").exists(), "a diverged run left files behind"


def test_diverging_training_keeps_the_last_finite_checkpoint(tmp_path):
    from safetensors.torch import load_file
    import torch

    r = cli("fault", "nan", *TINY, "--frames", "128", "--checkpoint-every", "1",
            "--out", "run", cwd=tmp_path)
    refused(r, "diverged at update 2 (frames 64)", "non-finite weight",
            "kept the last checkpoint", code=1)
    run = tmp_path / "run"
    assert not (run / "model.safetensors").exists()
    saved = load_file(run / "resume.safetensors")
    assert all(torch.isfinite(v).all() for k, v in saved.items() if k.startswith("actor."))


def test_diverging_fetch_training_stops(tmp_path):
    r = cli("kgrl_min.train", *FETCH, "--frames", "150", "--sac-learning-starts", "50",
            "--sac-batch-size", "16", "--sac-lr", "1e30", "--out", "run", cwd=tmp_path)
    refused(r, "diverged", "non-finite", code=1)
    assert not (tmp_path / "run").exists()


# --- 8. an empty folder name ----------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["kgrl_min.train", *TINY, "--out", ""],
    ["kgrl_min.train", "--resume", ""],
    ["kgrl_min.evaluate", "", "--env", ENV],
    ["kgrl_min.sweep", "run", "smoke", "--out", ""],
    ["kgrl_min.sweep", "report", ""],
])
def test_empty_folder_name_is_refused(tmp_path, argv):
    r = cli(*argv, cwd=tmp_path)
    refused(r, "''")
    assert not list(tmp_path.iterdir()), "wrote into the current folder"


# --- 9. strict JSON on stdout ---------------------------------------------------------------
def test_json_summaries_hold_no_nan(trained, tmp_path):
    # a run this short ends before enough episodes for a mean return: null, not NaN
    r = cli("kgrl_min.train", *TINY, "--out", tmp_path / "run", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert strict_json(r.stdout.splitlines()[-1])["return_mean"] is None
    r = cli("kgrl_min.evaluate", trained, "--env", ENV, "--episodes", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    strict_json(r.stdout.splitlines()[-1])


def test_json_line_writes_null_for_non_finite_numbers():
    from kgrl_min.metrics import json_line

    line = json_line({"a": float("nan"), "b": [1.5, float("inf")], "c": np.float64("-inf")})
    assert strict_json(line) == {"a": None, "b": [1.5, None], "c": None}


# --- 10. the sweep --------------------------------------------------------------------------
@pytest.mark.parametrize("argv, culprit", [
    (["run", "smoke", "--out", "res", "--seeds", ""], "''"),
    (["run", "smoke", "--out", "res", "--seeds", "0-1000000000"], "'0-1000000000'"),
    (["run", "smoke", "--out", "res", "--jobs", "many"], "'many'"),
    (["run", "--out", "res"], "experiment"),
    (["nope"], "'nope'"),
    (["report", "missing"], "missing"),
    (["run", "smoke", "--out", "res", "--seeds=--"], "'--'"),  # found by test_cli_properties
])
def test_bad_sweep_arguments(tmp_path, argv, culprit):
    r = cli("kgrl_min.sweep", *argv, cwd=tmp_path)
    refused(r, culprit)
    assert not list(tmp_path.iterdir()), "a refused sweep wrote a folder"


@pytest.mark.parametrize("module, argv, culprit", [
    ("kgrl_min.train", [*TINY, "--out", "run", "--frames=--"], "--frames"),
    ("kgrl_min.train", [*TINY, "--out", "run", "--inner-key=--"], "--inner-key"),
    ("kgrl_min.evaluate", ["run", "--env", ENV, "--episodes=--"], "--episodes"),
])
def test_an_option_given_the_value_double_dash(tmp_path, module, argv, culprit):
    """``--opt=--``: Python 3.11's argparse stored [] unchecked (a traceback later)."""
    r = cli(module, *argv, cwd=tmp_path)
    refused(r, culprit, "'--'")
    assert not list(tmp_path.iterdir())


def test_sweep_status_over_a_folder_that_is_no_seed(tmp_path):
    from helpers import fake_run

    fake_run(tmp_path / "res", "smoke", "Empty-Random-5x5", "kian", 0, 0.5)
    for name in ("seed_x", "seed_", "seed_²"):
        (tmp_path / "res/smoke/Empty-Random-5x5/kian" / name).mkdir()
    for cmd in ("status", "report"):
        r = cli("kgrl_min.sweep", cmd, "res", cwd=tmp_path)
        assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
        strict_json(r.stdout.splitlines()[-1])


# --- 11. --overwrite replaces the old run only at the new run's first checkpoint -----------
def run_files(run: Path) -> dict:
    """The run folder's files and their bytes (hidden ones, a staging folder, left out)."""
    return {p.name: p.read_bytes() for p in run.iterdir()
            if p.is_file() and not p.name.startswith(".")}


def killed(*args, at, cwd):
    """``kgrl_min.train ARGS`` SIGKILLed at the ``at`` call (tests/test_resume.py's KILLER)."""
    from test_resume import KILLER

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-c", KILLER, at, *map(str, args)], cwd=cwd,
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == -9, r.stderr[-800:]


def test_overwrite_that_diverges_keeps_the_old_run(trained, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    (run / "notes.txt").write_text("mine")
    before = run_files(run)
    r = cli("kgrl_min.train", *TINY, "--lr", "1e30", "--seed", "5", "--overwrite",
            "--out", run, cwd=tmp_path)
    refused(r, "diverged at update 1", "nothing saved", f"the run already in {run} is kept",
            code=1)
    assert run_files(run) == before
    assert sorted(p.name for p in run.iterdir()) == sorted(before), "left files behind"


@pytest.mark.parametrize("at, replaced", [("step:5", False), ("step:24", True)])
def test_overwrite_killed_before_or_after_its_first_checkpoint(trained, tmp_path, at,
                                                              replaced):
    """Killed during its first update, the new run leaves the old one whole; killed after
    its first checkpoint (update 1 of 4), the folder holds the new run, which resumes."""
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    before = run_files(run)
    new = [*TINY, "--frames", "128", "--checkpoint-every", "1", "--seed", "5"]
    killed(*new, "--overwrite", "--out", run, at=at, cwd=tmp_path)
    cfg = json.loads((run / "config.json").read_text())
    if not replaced:
        assert run_files(run) == before
        r = cli("kgrl_min.evaluate", run, "--env", ENV, "--episodes", "1", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        # the next start on the folder drops what the killed run left in .overwrite/
        r = cli("kgrl_min.train", *new, "--overwrite", "--out", run, cwd=tmp_path)
    else:
        assert cfg["seed"] == 5 and cfg["complete"] is False
        assert (run / "resume.safetensors").exists()
        assert not (run / "model.safetensors").exists()  # the old run's model is gone
        r = cli("kgrl_min.train", "--resume", run, "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    cfg = json.loads((run / "config.json").read_text())
    assert (cfg["seed"], cfg["frames_done"], cfg["complete"]) == (5, 128, True)
    assert sorted(p.name for p in run.iterdir()) == ["config.json", "metrics.csv",
                                                     "model.safetensors"]


# --- 12. a knowledge module or program that calls sys.exit ---------------------------------
QUITS_AT_RUN_TIME = """
import sys
from kgrl_min.knowledge import knowledge_policy

@knowledge_policy(name="quits")
def quits(obs):
    sys.exit(0)
"""


@pytest.mark.parametrize("command, body, said", [
    ("train", "import sys\nsys.exit(0)\n", "it called sys.exit(0)"),
    ("train", "import sys\nsys.exit('bye')\n", "it called sys.exit('bye')"),
    ("train", "raise SystemExit(3)\n", "it called sys.exit(3)"),
    ("evaluate", "import sys\nsys.exit(0)\n", "it called sys.exit(0)"),
    ("train", QUITS_AT_RUN_TIME.replace("def quits(obs):\n    sys.exit(0)",
                                        "def quits(obs):\n    return None\nsys.exit()"),
     "it called sys.exit(None)"),
])
def test_knowledge_module_that_exits_on_import(trained, tmp_path, command, body, said):
    """``sys.exit()`` while importing a user's module used to end the run with exit 0 and
    no output at all: now one line naming the module, exit 2, nothing written."""
    (tmp_path / "quitter.py").write_text(body)
    out = tmp_path / "run"
    if command == "train":
        r = cli("kgrl_min.train", *TINY, "--out", out, "--knowledge",
                "go_to_the_goal,quitter:quits", cwd=tmp_path, path=[tmp_path])
    else:
        r = cli("kgrl_min.evaluate", trained, "--env", ENV, "--knowledge",
                "go_to_the_goal,open_the_door,quitter:quits", cwd=tmp_path, path=[tmp_path])
    refused(r, "importing 'quitter' for --knowledge quitter:quits failed", said)
    assert not out.exists()


def test_knowledge_program_that_exits_while_training(tmp_path):
    (tmp_path / "quitter.py").write_text(QUITS_AT_RUN_TIME)
    out = tmp_path / "run"
    r = cli("kgrl_min.train", *TINY, "--out", out, "--knowledge",
            "go_to_the_goal,quitter:quits", cwd=tmp_path, path=[tmp_path])
    refused(r, "knowledge policy 'quits' called sys.exit(0)")
    assert not out.exists()
