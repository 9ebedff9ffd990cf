"""Property: whatever argument vector a user types, ``kgrl_min.train``, ``evaluate`` and
``sweep`` end with exit status 0 or 2 (1 only for the documented divergence of a training),
never a traceback, at most one line on stderr for an error, and nothing left on disk when
they refuse (exit 2). A successful command's last stdout line is strict JSON.

The vectors are generated from the parsers themselves: every option of
``train.build_parser()``, ``evaluate.build_parser()`` and each ``sweep`` subcommand gets
valid values (its ``choices``; its type's values in the range the code documents:
``PPOConfig``/``SACConfig`` validation rules, seeds ``0 <= S < 2**31``, ...) and invalid
ones (wrong types, out-of-range numbers, NaN, empty strings, garbage), plus unknown flags,
dropped required arguments and values in the wrong place. An option this file has no
strategy for fails ``test_every_option_has_a_strategy``, so a new flag gets covered.

Budget (a busy 2-core machine): valid trainings stay tiny (the base vector forces a few
frames, 2 envs x 16 steps; drawn sizes stay small, but for the sizes the memory check
refuses, 10**9), and a valid ``sweep run`` executes no cell (``_run_local``/``_run_ray``
are replaced by stubs that report every cell done; the lock, cell states and everything
before are real). Each vector runs in-process (``main(argv)``, stdout/stderr captured, the
current folder a fresh temporary one). Knowledge import paths name only modules that do
not exist (importing arbitrary names could run anything installed). ``-s`` prints how many
vectors ran and their exit statuses; ``KGRL_CLI_EXAMPLES=N`` sets the examples per command,
``KGRL_CLI_LOG=FILE`` appends each vector, its exit status, error line and seconds to FILE.

What in-process runs cannot see: warnings (pytest records them instead of printing them),
and anything that only a fresh interpreter does; ``tests/test_bad_inputs.py`` runs the
error paths that matter as subprocesses.
"""
from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import os
import shutil
import signal
import string
import tempfile
import time
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from helpers import TINY_KIAN_RUN, fake_run
from kgrl_min.cli import arg_types, evaluate, flags, knowledge_args, train
from kgrl_min.lab import experiments as E
from kgrl_min.lab import sweep
from kgrl_min.envs import ACTION_SETS
from kgrl_min.knowledge.minigrid import PROGRAMS
from kgrl_min.configs import (CHOICE_GRADIENTS, ENTROPY_OF, PPO_RULES, SAC_RULES,
                              WEIGHT_LOGITS)
from kgrl_min.cli.train import FETCH_METHODS

MG_ENV = "MiniGrid-Empty-5x5-v0"
KIAN_ENV = "MiniGrid-DoorKey-5x5-v0"
FETCH_ENV = "FetchReach-v4"
TINY_PPO = ["--n-envs", "2", "--n-steps", "16", "--batch-size", "16", "--epochs", "1"]
TINY_SAC = ["--sac-hidden", "8,8", "--sac-batch-size", "16", "--sac-buffer-size", "1000",
            "--sac-eval-episodes", "1"]
#: what the vectors tried: command -> count (printed by test_report_the_count, -s)
COUNT = {"train": 0, "evaluate": 0, "sweep": 0}
CODES: dict[str, dict] = {k: {} for k in COUNT}  # command -> exit status -> count
STARTED = time.monotonic()

# --- values --------------------------------------------------------------------------------
junk = st.one_of(
    st.text(string.ascii_letters + string.digits + "_.,:=é -", min_size=1, max_size=10),
    st.sampled_from(["", " ", "-", "--", "nan", "inf", "-inf", "1e400", "0x10", "1_0",
                     "None", "true", "\x00", "é"]),
)
# drawn sizes a tiny run can afford; 10**9 only where the memory check refuses it at once
SMALL = {"n_envs": 2, "n_steps": 16, "epochs": 2, "batch_size": 64, "threads": 2,
         "env_groups": 2, "frames": 64, "episodes": 3, "jobs": 4, "sac_batch_size": 32,
         "sac_buffer_size": 5000, "sac_n_envs": 2, "sac_gradient_steps": 2,
         "sac_eval_episodes": 2, "sac_threads": 2, "sac_learning_starts": 100,
         "sac_eval_every": 100, "sac_n_sampled_goal": 4}
HUGE_OK = {"n_envs", "n_steps", "sac_buffer_size"}


def ints(dest: str, test) -> tuple:
    """(valid, invalid) strategies of an integer option whose validation is ``test``."""
    hi = SMALL.get(dest.removeprefix("ppo_"), 10)
    valid = st.integers(0, hi).filter(test).map(str)
    bad = st.integers(-3, hi).filter(lambda v: not test(v)).map(str) \
        if any(not test(v) for v in range(-3, hi + 1)) else st.nothing()
    if dest in HUGE_OK:
        bad = st.one_of(bad, st.just(str(10**9)))
    return valid, st.one_of(bad, junk, st.sampled_from(["1.5", "1e3", "2**3"]))


def floats(test) -> tuple:
    pool = st.one_of(st.floats(-2, 2, allow_nan=False).map(repr),
                     st.sampled_from(["0", "1", "1e-3", "0.5", "1e30", "-1e-9", "1e-300"]))
    return (pool.filter(lambda v: _ok(test, v)),
            st.one_of(pool.filter(lambda v: not _ok(test, v)), junk,
                      st.sampled_from(["nan", "inf", "-inf"])))


def _ok(test, text) -> bool:
    v = float(text)
    return math.isfinite(v) and bool(test(v))


def rule_values(dest: str, rules: dict, prefix: str = ""):
    """From the config's own validation rules (``PPO_RULES``, ``SAC_RULES``)."""
    name = dest[len(prefix):]
    test, what = rules[name]
    return ints(dest, test) if "integer" in what else floats(test)


@functools.cache
def registered_ids() -> list[str]:
    import gymnasium as gym

    from kgrl_min.envs import _gymnasium_robotics, is_fetch, is_minigrid

    gym.register_envs(_gymnasium_robotics())
    return sorted(k for k in gym.registry if is_minigrid(k) or is_fetch(k))


def texts(valid):
    return st.sampled_from(list(valid)), junk.filter(lambda s: s not in valid)


def folders(*valid):
    """Paths relative to the example's folder (never absolute: nothing outside it)."""
    return (st.sampled_from(valid),
            st.sampled_from(["", " ", "missing", "a_file", "a_file/run", "empty_dir"]))


KNOWLEDGE = (
    st.lists(st.sampled_from(sorted(PROGRAMS)), min_size=1, max_size=3).map(",".join),
    st.one_of(
        st.sampled_from(["", ",", " , ", ":x", "m:", "a:b:c", "kgrl_no_such_mod:x",
                         "go_to_the_goal,,", "go_to_the_goal,kgrl_no_such.mod:y"]),
        st.text(string.ascii_lowercase + "_", min_size=1, max_size=8).filter(
            lambda s: s not in PROGRAMS),
        st.text(string.ascii_lowercase, min_size=1, max_size=6).map(
            lambda s: f"kgrl_no_such_{s}:x"),
    ),
)


def strategy(cmd: str, action) -> tuple:
    """(valid, invalid) value strategies of one option; None for a flag that takes none."""
    dest, t = action.dest, action.type
    if action.nargs == 0:
        return None
    if action.choices and cmd != "sweep-top":
        return texts(action.choices)
    if t is arg_types.positive_int or t is arg_types.count:
        test = (lambda v: v >= 1) if t is arg_types.positive_int else (lambda v: v >= 0)
        return ints(dest, test)
    if t is arg_types.minutes:
        return (st.sampled_from(["0", "0.5", "5", "1e-9"]),
                st.one_of(st.sampled_from(["-1", "nan", "inf", "-0.5", "1e400"]), junk))
    if t is arg_types.seed:
        return (st.integers(0, 2**31 - 1).map(str),
                st.one_of(st.sampled_from(["-1", str(2**31), str(2**40), "1.0"]), junk))
    if t is knowledge_args.parse_knowledge:
        return KNOWLEDGE
    if dest == "knowledge_schedule":
        return (st.sampled_from(["0:go_to_the_goal",
                                 "0:pick_up_the_key;16:+open_the_door",
                                 "0:go_to_the_goal,open_the_door;32:-open_the_door"]),
                st.one_of(st.sampled_from(["", ";", "0:", "x:go_to_the_goal", "-1:a",
                                           "0:go_to_the_goal;0:+open_the_door",
                                           "16:go_to_the_goal"]), junk))
    if t is knowledge_args.parse_key_map:
        return (st.sampled_from(["go_to_the_goal", "go_to_the_goal=open_the_door"]),
                st.sampled_from(["", "=", "a=", "=b", "a=b,a=c", ",", "a=b=c"]))
    if t is flags.int_tuple:
        return (st.lists(st.integers(1, 16), min_size=1, max_size=3).map(
                    lambda xs: ",".join(map(str, xs))),
                st.one_of(st.sampled_from(["", "0", "a,b", "-1,2", "8,,0", ","]), junk))
    if dest.startswith("ppo_"):
        if dest == "ppo_entropy_of":
            return texts(ENTROPY_OF)
        if dest == "ppo_actions":
            return texts(ACTION_SETS)
        return rule_values(dest, PPO_RULES, "ppo_")
    if dest.startswith("sac_"):
        if dest == "sac_choice_gradient":
            return texts(CHOICE_GRADIENTS)
        if dest == "sac_weight_logits":
            return texts(WEIGHT_LOGITS)
        return rule_values(dest, SAC_RULES, "sac_")
    if dest in ("temperature", "query_gain"):  # documented: a positive number
        return floats(lambda v: v > 0)
    if dest == "env":  # every MiniGrid and Fetch id Gymnasium knows, the paper's first
        return (st.one_of(st.sampled_from([MG_ENV, KIAN_ENV, FETCH_ENV]),
                          st.sampled_from(registered_ids())),
                st.one_of(junk, st.sampled_from(["CartPole-v1", "MiniGrid-Nope-v0",
                                                 "FetchNope-v4", "Fetch", "BabyAI-GoTo-v0"])))
    if dest == "method":
        return texts((*train.DISCRETE_METHODS, *FETCH_METHODS))
    if dest in ("out", "resume", "run_dir", "init_keys"):
        valid = {"out": ("run", "new/deeper/run", "empty_dir"),
                 "resume": ("interrupted", "trained"), "run_dir": ("trained", "fetched"),
                 "init_keys": ("trained",)}[dest]
        return folders(*valid)
    if dest == "experiment":
        return texts(E.EXPERIMENTS)
    if dest == "seeds":
        return (st.sampled_from(["0", "0-1", "1,3", "0-2,5"]),
                st.one_of(st.sampled_from(["", "3-1", "-1", "0-1000000000", "a-b", ",",
                                           "1.5"]), junk))
    if dest in ("methods", "tasks"):
        names = sorted({getattr(c, dest[:-1]) for c in E.cells(E.get("smoke"))})
        return texts(names)
    if dest == "jobs":
        return ints(dest, lambda v: v >= 1)
    if dest == "address":
        return st.sampled_from(["127.0.0.1:6379", "auto"]), junk
    raise KeyError(f"{cmd}: no strategy for {action.option_strings or dest}")


def options(parser, cmd):
    """The parser's options (not positionals, not -h), each as (action, strategies)."""
    return [(a, strategy(cmd, a)) for a in parser._actions
            if a.option_strings and a.dest != "help"]


def sweep_parsers():
    top = sweep.build_parser()
    sub = next(a for a in top._actions if a.choices and isinstance(a.choices, dict))
    # "run" / "status" / "report" / "weights" -> its parser; "verify" re-runs trainings
    # (minutes per vector), so its CLI is tested on one short run in tests/test_verify.py
    return {k: v for k, v in sub.choices.items() if k != "verify"}


@st.composite
def option_items(draw, opts, max_n=3):
    """Up to ``max_n`` options with a valid or an invalid value each, and now and then an
    unknown flag or a stray value."""
    out = []
    for _ in range(draw(st.integers(0, max_n)) if opts else 0):
        action, strat = draw(st.sampled_from(opts))
        flag = draw(st.sampled_from(action.option_strings))
        valid = draw(st.integers(0, 3)) > 0  # mostly valid: enough vectors run for real
        if strat is None:  # a flag: present, or given a value it does not take
            out += [flag] if valid else [f"{flag}={draw(junk)}"]
            continue
        value = draw(strat[0] if valid else strat[1])
        if action.nargs == "+" and valid and draw(st.booleans()):
            out += [flag, value, draw(strat[0])]
        elif draw(st.integers(0, 9)) == 0:
            out += [flag]  # the value missing
        else:
            out += [flag, value] if draw(st.booleans()) else [f"{flag}={value}"]
    extra = draw(st.integers(0, 12))
    if extra == 0:
        out += [draw(st.sampled_from(["--no-such-flag", "--lrr", "--n-env", "-x", "---",
                                      "--frames-", "--sac"]))]
    elif extra == 1:
        out += [draw(junk)]  # a stray positional
    return out


# --- running one vector --------------------------------------------------------------------
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Trained runs every example may copy: a KIAN run (DoorKey), the same run marked
    interrupted (resumable), and a Fetch SAC run."""
    root = tmp_path_factory.mktemp("cli_props")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert train.main(["--env", KIAN_ENV, *TINY_KIAN_RUN,
                           "--out", str(root / "trained")]) == 0
        assert train.main(["--env", FETCH_ENV, "--method", "sac", "--frames", "10",
                           "--no-progress", *TINY_SAC, "--out", str(root / "fetched")]) == 0
    shutil.copytree(root / "trained", root / "interrupted")
    cfg = json.loads((root / "interrupted/config.json").read_text())
    cfg.update(frames=64, complete=False, interrupted=True)
    (root / "interrupted/config.json").write_text(json.dumps(cfg))
    res = root / "res"  # a results folder with finished runs, for status and report
    fake_run(res, "smoke", "Empty-Random-5x5", "kian", 0, 0.5, ["Empty-Random-6x6"])
    fake_run(res, "smoke", "Empty-Random-5x5", "ppo", 0, 0.2, ["Empty-Random-6x6"])
    torch.set_num_threads(1)
    return root


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def seen_lines(err: str) -> list[str]:
    """stderr as a terminal shows it: a progress bar redraws its line with ``\\r``."""
    return [ln.rsplit("\r", 1)[-1] for ln in err.split("\n")
            if ln.rsplit("\r", 1)[-1].strip()]


def fake_runner(todo, out, info, *rest):
    """Stands in for ``_run_local``/``_run_ray``: every cell reported done, none run."""
    return [(c, {"state": "done"}) for c in todo]


def check(module, cmd: str, argv: list[str], runs: Path) -> None:
    """Run ``argv`` in a fresh folder holding copies of the runs; assert the property."""
    COUNT[cmd] += 1
    t0 = time.monotonic()
    here = os.getcwd()
    handlers = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as mp:
        tmp = Path(tmp)
        for name in ("trained", "interrupted", "fetched", "res"):
            shutil.copytree(runs / name, tmp / name)
        (tmp / "a_file").write_text("mine")
        (tmp / "empty_dir").mkdir()
        before = snapshot(tmp)
        mp.setattr(sweep, "_run_local", fake_runner)
        mp.setattr(sweep, "_run_ray", fake_runner)
        out, err = io.StringIO(), io.StringIO()
        os.chdir(tmp)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = module.main(argv)
                except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
                    code = exc.code
        except BaseException as exc:  # what the user would see as a traceback
            raise AssertionError(f"{cmd} {argv}: {type(exc).__name__}: {exc}\n"
                                 f"stderr: {err.getvalue()[-800:]}") from exc
        finally:
            os.chdir(here)
            torch.set_num_threads(1)  # --threads set it for this process
            for s, h in handlers.items():
                signal.signal(s, h)
        after = snapshot(tmp)
    CODES[cmd][code] = CODES[cmd].get(code, 0) + 1
    if os.environ.get("KGRL_CLI_LOG"):
        with open(os.environ["KGRL_CLI_LOG"], "a") as fh:
            fh.write(json.dumps([cmd, argv, code, seen_lines(err.getvalue())[-1:],
                                 round(time.monotonic() - t0, 2)]) + "\n")
    text, lines = out.getvalue(), seen_lines(err.getvalue())
    where = f"{cmd} {argv} -> {code}\nstdout: {text[-600:]}\nstderr: {err.getvalue()[-1200:]}"
    assert "Traceback" not in text + err.getvalue(), where
    diverged = code == 1 and cmd == "train" and len(lines) == 1 and "diverged" in lines[0]
    assert code in (0, 2) or diverged, where
    if code != 0:
        assert len(lines) == 1 and "error:" in lines[0], where
    if code == 2:
        assert after == before, f"a refused command changed the folder: {where}"
    if code == 0 and not text.startswith("usage:"):  # (a stray "-h" asks for the help)
        last = text.strip().splitlines()[-1] if text.strip() else ""
        json.loads(last, parse_constant=lambda c: pytest.fail(f"{c} in {where}"))


# --- the vectors ---------------------------------------------------------------------------
@functools.cache
def parsers() -> dict:
    """(options, positionals) of each command, read from its parser."""
    out = {"train": train.build_parser(), "evaluate": evaluate.build_parser(),
           **{f"sweep {n}": p for n, p in sweep_parsers().items()}}
    return {name: (options(p, name.split()[0]),
                   [(a, strategy(name.split()[0], a)) for a in p._actions
                    if not a.option_strings])
            for name, p in out.items()}


def test_every_option_has_a_strategy():
    """Every option and positional of the three CLIs (6 parsers) has value strategies."""
    table = parsers()
    assert set(table) == {"train", "evaluate", "sweep run", "sweep status", "sweep report",
                          "sweep weights"}
    assert len(table["train"][0]) > 50
    flags = {f for opts, _ in table.values() for a, _ in opts for f in a.option_strings}
    assert {"--n-envs", "--sac-tau", "--knowledge", "--episodes", "--wait",
            "--view-size", "--actions", "--ent-coef"} <= flags


@st.composite
def train_vectors(draw):
    kind = draw(st.sampled_from(["minigrid"] * 4 + ["kian"] * 2 + ["fetch", "resume"]
                                + ["registered"] * 2))
    if kind == "resume":
        base = ["--resume", draw(st.sampled_from(["interrupted", "trained", "missing",
                                                  "empty_dir", "a_file"]))]
    elif kind == "fetch" or (kind == "registered" and draw(st.integers(0, 2)) == 0):
        env = FETCH_ENV if kind == "fetch" else draw(st.sampled_from(
            [e for e in registered_ids() if e.startswith("Fetch")]))
        base = ["--env", env, "--method", draw(st.sampled_from(FETCH_METHODS)),
                "--frames", "10", "--out", "run", "--no-progress", *TINY_SAC]
    else:
        minigrid = [e for e in registered_ids() if e.startswith("MiniGrid")]
        env = (KIAN_ENV if kind == "kian" else MG_ENV if kind == "minigrid" else
               draw(st.sampled_from(minigrid)))
        method = "kian" if kind == "kian" else draw(st.sampled_from(train.DISCRETE_METHODS))
        base = ["--env", env, "--method", method, "--frames", "32", "--out", "run",
                "--no-progress", *TINY_PPO]
    if kind != "resume" and draw(st.integers(0, 9)) == 0:  # a required flag dropped
        i = draw(st.sampled_from([0, 2, 4, 6]))
        base = base[:i] + base[i + 2:]
    items = draw(option_items(parsers()["train"][0]))
    return items + base if draw(st.integers(0, 4)) == 0 else base + items


@st.composite
def evaluate_vectors(draw):
    (_, (valid, invalid)), = parsers()["evaluate"][1]
    run_dir = draw(invalid if draw(st.integers(0, 4)) == 0 else valid)
    fits = [FETCH_ENV] if run_dir == "fetched" else [KIAN_ENV, MG_ENV,
                                                     "MiniGrid-DoorKey-6x6-v0"]
    env = draw(st.sampled_from(fits) if draw(st.integers(0, 2)) else
               st.sampled_from(registered_ids()))
    base = [run_dir, "--env", env, "--episodes", "2"]
    if draw(st.integers(0, 9)) == 0:
        base = base[:1] if draw(st.booleans()) else base[1:]
    return base + draw(option_items(parsers()["evaluate"][0]))


@st.composite
def sweep_vectors(draw):
    name = draw(st.sampled_from(["run"] * 3 + ["status", "report", "weights"]))
    argv = [name]
    opts, positionals = parsers()[f"sweep {name}"]
    for a, (valid, invalid) in positionals:
        if a.dest == "out":
            valid = st.sampled_from(["res", "new_res", "empty_dir"])
        if draw(st.integers(0, 4)) == 0:
            argv += [draw(invalid)] if draw(st.booleans()) else []
        else:
            argv += [draw(st.sampled_from(["smoke", "smoke", *E.EXPERIMENTS]))
                     if a.dest == "experiment" else draw(valid)]
    if name == "run" and draw(st.integers(0, 5)):
        argv += ["--out", draw(st.sampled_from(["res", "new_res", "empty_dir", ""]))]
    argv += draw(option_items(opts))
    if draw(st.integers(0, 15)) == 0:
        argv = [draw(st.sampled_from(["", "nope", "-x", "--wait", "runn"]))] + argv[1:]
    return argv


#: the same vectors in every run (CI cannot be flaky); KGRL_CLI_RANDOM=1 explores new ones
DERANDOMIZE = os.environ.get("KGRL_CLI_RANDOM", "0") != "1"


def vector_settings(default: int):
    """Hypothesis settings of one CLI's test: ``default`` vectors (``KGRL_CLI_EXAMPLES``
    overrides), no deadline (a vector may train), the same vectors every run."""
    return settings(max_examples=int(os.environ.get("KGRL_CLI_EXAMPLES", default)),
                    deadline=None, derandomize=DERANDOMIZE,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow,
                                           HealthCheck.filter_too_much])


@vector_settings(250)
@given(argv=train_vectors())
def test_train_argument_vectors(runs, argv):
    check(train, "train", argv, runs)


@vector_settings(80)
@given(argv=evaluate_vectors())
def test_evaluate_argument_vectors(runs, argv):
    check(evaluate, "evaluate", argv, runs)


@vector_settings(100)
@given(argv=sweep_vectors())
def test_sweep_argument_vectors(runs, argv):
    check(sweep, "sweep", argv, runs)


def test_report_the_count():
    total = sum(COUNT.values())
    each = ", ".join(f"{k} {v}" for k, v in COUNT.items())
    print(f"\nCLI property vectors: {total} ({each}) in {time.monotonic() - STARTED:.0f} s;"
          f" exit statuses {CODES}")
