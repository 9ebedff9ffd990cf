"""A run folder is data, never code: whatever its checkpoint metadata, config.json or
provenance names, evaluate, ``train --resume``, ``--init-keys`` and the sweep look knowledge
names up among the built-in programs only and import nothing. An import path is imported
only when the user types it on the command line now (``--knowledge package.module:NAME``).

Each attack is a run folder crafted by hand (its metadata rewritten, the same tensors) to
name ``marker_mod:X`` (a module in the current folder whose import writes a marker file),
``this:x`` (importing it prints the Zen of Python) or ``builtins:exit`` (which would end the
process with exit status 0); each command runs as a subprocess in that folder.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from safetensors import safe_open
from safetensors.torch import load_file, save_file

from helpers import TINY_KIAN_RUN
from kgrl_min.cli import train
from kgrl_min.knowledge import KnowledgeError, recorded_knowledge

ROOT = Path(__file__).resolve().parent.parent
ENV = "MiniGrid-DoorKey-5x5-v0"
TINY = ["--env", ENV, *TINY_KIAN_RUN]
CULPRITS = ["marker_mod:X", "this:x", "builtins:exit"]
MARKER_MODULE = (
    "from pathlib import Path\n"
    "Path(__file__).with_name('MARKER').write_text('imported')\n"
    "X = 1\n"
)
OWN_RULES = """
from pathlib import Path

import numpy as np
from kgrl_min.knowledge import knowledge_policy

Path(__file__).with_name("IMPORTED").write_text("my_rules")


@knowledge_policy(name="turn_left")
def turn_left(obs):
    out = np.zeros((len(obs), 7), np.float32)
    out[:, 0] = 1.0
    return out
"""


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The smallest KIAN run (DoorKey, the paper's three programs), trained once."""
    out = tmp_path_factory.mktemp("trained") / "run"
    assert train.main([*TINY, "--out", str(out)]) == 0
    return out


@pytest.fixture
def work(tmp_path):
    """The current folder of every subprocess: it holds ``marker_mod.py``."""
    (tmp_path / "marker_mod.py").write_text(MARKER_MODULE)
    return tmp_path


def craft(trained: Path, dest: Path, renames=None, resumable=False, **config) -> Path:
    """A copy of ``trained`` whose knowledge policies are renamed (``{old: new}``: in the
    checkpoint's metadata and config.json, and the KIAN key tensors' names; the tensors
    themselves unchanged), with ``config`` written into both configs."""
    renames = renames or {}
    dest.mkdir(parents=True)
    shutil.copy(trained / "metrics.csv", dest / "metrics.csv")
    src = trained / "model.safetensors"
    with safe_open(src, framework="pt") as fh:
        metadata = fh.metadata()
    tensors = load_file(src)
    prefix = "knowledge_keys."
    tensors = {
        (prefix + renames.get(k[len(prefix):], k[len(prefix):])
         if k.startswith(prefix) else k): v
        for k, v in tensors.items()
    }
    meta = json.loads(metadata["meta"])
    meta["knowledge"] = [renames.get(n, n) for n in meta["knowledge"]]
    cfg = {**meta["config"], "knowledge": meta["knowledge"], **config}
    meta["config"] = cfg
    save_file(tensors, str(dest / "model.safetensors"),
              metadata={**metadata, "meta": json.dumps(meta, sort_keys=True)})
    if resumable:  # an interrupted run, as --resume finds it
        cfg = {**cfg, "frames": 64, "complete": False, "interrupted": True}
    (dest / "config.json").write_text(json.dumps(cfg, indent=2) + "\n")
    return dest


def cli(module, *args, cwd, path=()):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *map(str, path)])}
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], cwd=cwd,
                          env=env, capture_output=True, text=True, timeout=300)


def assert_nothing_ran(r, work):
    both = r.stdout + r.stderr
    assert "Traceback" not in both, both
    assert "The Zen of Python" not in both and "Beautiful is better" not in both, both
    assert not (work / "MARKER").exists(), "marker_mod was imported"


def assert_refused(r, work, culprit, *also):
    """Exit status 2, one line on stderr naming ``culprit`` (and ``also``), nothing run."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for text in (culprit, *also):
        assert text in lines[0], lines[0]
    assert_nothing_ran(r, work)


def evaluate(run, work, *extra, path=()):
    return cli("kgrl_min.evaluate", run, "--env", ENV, "--episodes", 4, *extra,
               cwd=work, path=path)


# --- evaluate ------------------------------------------------------------------------------
@pytest.mark.parametrize("culprit", CULPRITS)
def test_evaluate_never_imports_a_name_in_the_checkpoint(trained, work, culprit):
    run = craft(trained, work / "run", {"pick_up_the_key": culprit})
    r = evaluate(run, work)
    assert_refused(r, work, repr(culprit), "no built-in program",
                   "--knowledge go_to_the_goal,open_the_door,package.module:NAME")


@pytest.mark.parametrize("field", ["knowledge_arg", "knowledge_sources"])
def test_evaluate_never_imports_an_import_path_in_the_checkpoint(trained, work, field):
    """The checkpoint's config says a program is the user's: the message gives the
    --knowledge to repeat, and nothing is imported."""
    items = ["go_to_the_goal", "open_the_door", "marker_mod:X"]
    value = (items if field == "knowledge_arg"
             else {n: n if ":" in n else None for n in items})
    run = craft(trained, work / "run", {"pick_up_the_key": "marker_mod:X"},
                **{field: value})
    r = evaluate(run, work)
    flag = ",".join(items if field == "knowledge_arg" else sorted(items))
    assert_refused(r, work, "(marker_mod:X)", f"--knowledge {flag}")


def test_evaluate_runs_a_built_in_name_that_looks_like_nothing_special(trained, work):
    """The control: the untouched run evaluates without --knowledge."""
    r = evaluate(trained, work)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1])["episodes"] == 4
    assert_nothing_ran(r, work)


# --- train --resume ------------------------------------------------------------------------
@pytest.mark.parametrize("culprit", CULPRITS)
def test_resume_never_imports_the_recorded_knowledge_argument(trained, work, culprit):
    run = craft(trained, work / "run", {"pick_up_the_key": culprit}, resumable=True,
                knowledge_arg=["go_to_the_goal", "open_the_door", culprit],
                knowledge_sources={})
    r = cli("kgrl_min.train", "--resume", run, cwd=work)
    assert_refused(r, work, f"({culprit})",
                   f"--resume {run} --knowledge go_to_the_goal,open_the_door,{culprit}")
    assert json.loads((run / "config.json").read_text())["frames_done"] == 32


@pytest.mark.parametrize("recorded, culprit", [
    (["go_to_the_goal", "open_the_door", "no_such_program"], "'no_such_program'"),
    (None, "marker_mod:X"),  # the default set, then the names differ from the run's
])
def test_resume_refuses_a_recorded_name_that_is_not_built_in(trained, work, recorded,
                                                              culprit):
    run = craft(trained, work / "run", {"pick_up_the_key": "marker_mod:X"},
                resumable=True, knowledge_arg=recorded, knowledge_sources={})
    r = cli("kgrl_min.train", "--resume", run, cwd=work)
    assert_refused(r, work, culprit)


def test_recorded_names_are_looked_up_never_imported():
    for culprit in CULPRITS:
        module = culprit.partition(":")[0]
        was_loaded = module in sys.modules
        with pytest.raises(KnowledgeError, match="no built-in program"):
            recorded_knowledge(ENV, ["go_to_the_goal", culprit])
        assert (module in sys.modules) == was_loaded
    assert recorded_knowledge(ENV, ["go_to_the_goal"]).names == ["go_to_the_goal"]
    with pytest.raises(KnowledgeError, match="no list of knowledge names"):
        recorded_knowledge(ENV, "marker_mod:X")


# --- --init-keys RUN -----------------------------------------------------------------------
def test_init_keys_reads_key_names_as_data(trained, work):
    run = craft(trained, work / "m1", dict(zip(
        ["go_to_the_goal", "open_the_door", "pick_up_the_key"], CULPRITS)))
    r = cli("kgrl_min.train", *TINY, "--out", work / "m2", "--init-keys", run, cwd=work)
    assert_refused(r, work, "(builtins:exit, marker_mod:X, this:x)", "--key-map")
    # a key's name is only a label: reusing the key called marker_mod:X imports nothing
    r = cli("kgrl_min.train", *TINY, "--out", work / "m2", "--init-keys", run,
            "--key-map", "pick_up_the_key=marker_mod:X", cwd=work)
    assert r.returncode == 0, r.stderr
    assert_nothing_ran(r, work)


# --- the sweep -----------------------------------------------------------------------------
def test_sweep_evaluates_a_crafted_run_without_importing_it(trained, work):
    out = work / "results"
    run = craft(trained, out / "smoke/Empty-Random-5x5/kian/seed_0",
                {"pick_up_the_key": "marker_mod:X"},
                knowledge_arg=None, knowledge_sources={})
    # the sweep's children run in the repository: marker_mod is on their PYTHONPATH
    r = cli("kgrl_min.sweep", "run", "smoke", "--out", out, "--methods", "kian",
            cwd=work, path=[work])
    assert r.returncode == 1, (r.stdout, r.stderr)  # a failed cell, recorded
    assert_nothing_ran(r, work)
    status = json.loads((run / "status.json").read_text())
    assert status["state"] == "failed" and "eval Empty-Random-6x6 exited 2" in status["error"]
    assert "'marker_mod:X', which is no built-in program" in status["error"]
    assert "Traceback" not in status["error"]
    for cmd in ("status", "report"):  # the sweep's other readers of run folders
        r = cli("kgrl_min.sweep", cmd, out, cwd=work, path=[work])
        assert r.returncode == 0, r.stderr
        assert_nothing_ran(r, work)


# --- your own program, named on the command line now ---------------------------------------
def test_own_program_named_on_the_command_line_still_works(work):
    (work / "my_rules.py").write_text(OWN_RULES)
    imported = work / "IMPORTED"
    spec = "go_to_the_goal,my_rules:turn_left"
    run = work / "mine"
    r = cli("kgrl_min.train", *TINY, "--out", run, "--knowledge", spec, cwd=work)
    assert r.returncode == 0, r.stderr
    assert imported.exists()  # typed now: imported from the current folder
    imported.unlink()
    r = evaluate(run, work)
    assert_refused(r, work, "(my_rules:turn_left)", f"--knowledge {spec}")
    assert not imported.exists()
    r = evaluate(run, work, "--knowledge", spec)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1])["knowledge"] == ["go_to_the_goal",
                                                                  "turn_left"]
    assert imported.exists()
    imported.unlink()
    cfg = json.loads((run / "config.json").read_text())
    cfg.update(complete=False, interrupted=True, frames=64)
    (run / "config.json").write_text(json.dumps(cfg))
    r = cli("kgrl_min.train", "--resume", run, cwd=work)
    assert_refused(r, work, "(my_rules:turn_left)", f"--resume {run} --knowledge {spec}")
    assert not imported.exists()
    r = cli("kgrl_min.train", "--resume", run, "--knowledge", spec, cwd=work)
    assert r.returncode == 0, r.stderr
    assert imported.exists()
    assert json.loads((run / "config.json").read_text())["frames_done"] == 64
