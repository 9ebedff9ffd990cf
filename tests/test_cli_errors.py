"""Every bad input a new user tried (issue 10): one line naming the culprit, exit status 2, no
traceback, nothing left on disk. Plus the flags' semantics: booleans, exit 0 for a complete
run however short, file modes, existing runs."""

import json
import os
import stat
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kgrl_min.cli import evaluate, train
from kgrl_min.actors import make_actor
from kgrl_min.checkpoint import save_actor, write_tensors
from kgrl_min.files import atomic_write_text
from helpers import TINY_KIAN_RUN

ENV = "MiniGrid-DoorKey-5x5-v0"
TINY = TINY_KIAN_RUN


def call(module, argv, capsys):
    """(exit status, stdout, stderr) of a CLI's ``main`` in this process."""
    try:
        code = module.main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip() and "AdroitHand" not in ln]
    assert len(lines) == 1, err
    assert "error:" in lines[0]
    return lines[0]


@pytest.mark.parametrize(
    "extra, culprit",
    [
        (["--env", "CartPole-v1"], "CartPole-v1"),
        (["--env", ENV, "--threads", "0"], "--threads"),
        (["--env", ENV, "--n-envs", "0"], "--n-envs"),
        (["--env", ENV, "--batch-size", "-3"], "--batch-size"),
        (["--env", ENV, "--lr", "nan"], "--lr"),
        (["--env", ENV, "--gamma", "1.5"], "--gamma"),
        (["--env", ENV, "--pipeline", "False"], "False"),  # a boolean takes no value
        (["--env", ENV, "--frames", "0"], "--frames"),
        (["--env", ENV, "--knowledge", "go_to_the_goal,avoid_lava"], "avoid_lava"),
        (["--env", ENV, "--knowledge", "kgrl_no_such_module:x"], "kgrl_no_such_module"),
        (["--env", ENV, "--knowledge", "a:b:c"], "a:b:c"),
        (["--env", ENV, "--sac-batch-size", "8"], "--sac-batch-size"),
        (["--env", ENV, "--checkpoint-minutes", "-1"], "--checkpoint-minutes"),
        (["--env", "FetchReach-v4", "--sac-tau", "0"], "--sac-tau"),
        (["--env", "FetchReach-v4", "--sac-choice-gradient", "exact"],
         "--sac-choice-gradient"),
        # a choice gradient without a choice: plain SAC
        (["--env", "FetchReach-v4", "--sac-choice-gradient", "expected"],
         "--sac-choice-gradient"),
        (["--env", "FetchReach-v4", "--lr", "0.1"], "--lr"),
    ],
)
def test_bad_train_arguments(tmp_path, capsys, extra, culprit):
    out = tmp_path / "run"
    base = ["--method", "sac", "--frames", "50"] if "FetchReach-v4" in extra else TINY
    code, _, err = call(train, [*base, "--out", str(out), *extra], capsys)
    assert code == 2
    assert culprit in one_line_error(err)
    assert not out.exists(), "a failed run left a folder behind"


def test_out_naming_a_file(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("mine")
    code, _, err = call(train, ["--env", ENV, *TINY, "--out", str(f)], capsys)
    assert code == 2 and "is a file" in one_line_error(err) and f.read_text() == "mine"


def test_existing_run_is_refused_then_overwritten(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        call(train, ["--env", ENV, *TINY, "--out", str(out), "--seed", "1"], capsys)[0]
        == 0
    )
    (out / "notes.txt").write_text("the user's own file")
    before = (out / "model.safetensors").read_bytes()
    # another env, method and seed: refused, and the run is untouched
    code, _, err = call(
        train,
        [
            "--env",
            "MiniGrid-Empty-5x5-v0",
            *TINY,
            "--method",
            "ppo",
            "--seed",
            "2",
            "--out",
            str(out),
        ],
        capsys,
    )
    line = one_line_error(err)
    assert code == 2 and "--resume" in line and "--overwrite" in line
    assert (out / "model.safetensors").read_bytes() == before
    code, _, err = call(
        train,
        [
            "--env",
            "MiniGrid-Empty-5x5-v0",
            *TINY,
            "--method",
            "ppo",
            "--seed",
            "2",
            "--out",
            str(out),
            "--overwrite",
        ],
        capsys,
    )
    assert code == 0, err
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["env"], cfg["method"], cfg["seed"]) == (
        "MiniGrid-Empty-5x5-v0",
        "ppo",
        2,
    )
    assert (
        out / "notes.txt"
    ).read_text() == "the user's own file"  # only run files replaced


def test_an_empty_existing_folder_is_used(tmp_path, capsys):
    out = tmp_path / "empty"
    out.mkdir()
    assert call(train, ["--env", ENV, *TINY, "--out", str(out)], capsys)[0] == 0


def test_booleans_are_flags(tmp_path):
    p = train.build_parser()
    base = ["--env", ENV, "--method", "kian", "--frames", "1", "--out", str(tmp_path)]
    assert p.parse_args(base).ppo_pipeline is None  # the config's default (off)
    assert p.parse_args([*base, "--pipeline"]).ppo_pipeline is True
    assert p.parse_args([*base, "--no-pipeline"]).ppo_pipeline is False
    assert p.parse_args([*base, "--no-progress"]).progress is False
    assert (
        evaluate.build_parser().parse_args(["d", "--env", ENV, "--greedy"]).greedy
        is True
    )


def test_files_follow_the_umask(tmp_path, capsys):
    old = os.umask(0o027)
    try:
        atomic_write_text(tmp_path / "a.json", "{}")
        assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o640
        os.umask(0o022)
        out = tmp_path / "run"
        assert call(train, ["--env", ENV, *TINY, "--out", str(out)], capsys)[0] == 0
        for f in ("config.json", "model.safetensors", "metrics.csv"):
            assert stat.S_IMODE((out / f).stat().st_mode) == 0o644, f
    finally:
        os.umask(old)


def test_a_short_fetch_run_completes(tmp_path, capsys):
    """--frames 10 is less than one 50-step episode: the run trains whole episodes, so it
    completes one, saves the agent and exits 0 (it used to say "nothing saved", exit 130)."""
    out = tmp_path / "short"
    code, stdout, err = call(
        train,
        [
            "--env",
            "FetchReach-v4",
            "--method",
            "sac",
            "--frames",
            "10",
            "--out",
            str(out),
            "--no-progress",
            "--sac-hidden",
            "8,8",
        ],
        capsys,
    )
    assert code == 0, err
    cfg = json.loads((out / "config.json").read_text())
    assert (
        cfg["frames_done"] == 50 and cfg["complete"] is True and not cfg["interrupted"]
    )
    assert (out / "model.safetensors").exists()


def test_checkpoint_whose_metadata_and_weights_disagree(tmp_path, capsys):
    actor = make_actor("kian", 7, ["go_to_the_goal"])
    meta = {
        "family": "minigrid",
        "method": "kian",
        "n_actions": 3,  # the weights have 7
        "knowledge": ["go_to_the_goal"],
        "actor_kwargs": actor.extra_config(),
        "config": {"env": ENV},
    }
    write_tensors(tmp_path / "model.safetensors", actor.state_dict(), meta)
    code, _, err = call(
        evaluate, [str(tmp_path), "--env", ENV, "--episodes", "1"], capsys
    )
    assert code == 2 and "do not fit" in one_line_error(err)
    meta.update(n_actions=7, actor_kwargs={"no_such_argument": 1})
    write_tensors(tmp_path / "model.safetensors", actor.state_dict(), meta)
    code, _, err = call(
        evaluate, [str(tmp_path), "--env", ENV, "--episodes", "1"], capsys
    )
    assert code == 2 and "no_such_argument" in one_line_error(err)


@pytest.mark.parametrize(
    "argv, culprit",
    [
        (["--episodes", "0"], "--episodes"),
        (["--threads", "0"], "--threads"),
        (["--env", "CartPole-v1"], "CartPole-v1"),
        (["--env", "MiniGrid-Nope-v0"], "MiniGrid-Nope-v0"),
        (
            ["--env", "FetchReach-v4"],
            "FetchReach-v4",
        ),  # a MiniGrid agent cannot act there
    ],
)
def test_bad_evaluate_arguments(tmp_path, capsys, argv, culprit):
    save_actor(
        tmp_path / "model.safetensors",
        make_actor("ppo", 7),
        {"method": "ppo", "env": ENV},
    )
    code, _, err = call(evaluate, [str(tmp_path), "--env", ENV, *argv], capsys)
    assert code == 2 and culprit in one_line_error(err)


def test_evaluate_a_missing_run(tmp_path, capsys):
    code, _, err = call(evaluate, [str(tmp_path / "nope"), "--env", ENV], capsys)
    assert code == 2 and "nope" in one_line_error(err)


# --- the library API's errors -----------------------------------------------------------------
def test_freeze_unknown_knowledge_names_it():
    from kgrl_min.actors.continuous import make_continuous_actor

    with pytest.raises(ValueError, match="no_such"):
        make_actor("kian", 7, ["go_to_the_goal"]).freeze_knowledge("no_such")
    with pytest.raises(ValueError, match="no_such"):
        make_continuous_actor("kian", 13, 4, ["g"]).freeze_knowledge("no_such")


def test_reuse_keys_of_another_size_is_refused():
    src = make_actor("kian", 7, ["go_to_the_goal"], d_k=4)
    dst = make_actor("kian", 7, ["go_to_the_goal"])
    with pytest.raises(ValueError, match=r"'go_to_the_goal'.*d_k = 4.*d_k = 8"):
        dst.reuse_keys(src)


def test_a_program_returning_none_is_named():
    from kgrl_min.knowledge import KnowledgeError, KnowledgeSet, knowledge_policy

    @knowledge_policy(name="forgot_return")
    def forgot_return(obs):
        np.ones(3)

    with pytest.raises(KnowledgeError, match="'forgot_return' returned None"):
        KnowledgeSet([forgot_return])(np.zeros((2, 7, 7, 3), np.uint8), 7)


# --- property tests: random bad input never gives a traceback ------------------------------
POS_INT = [
    "--n-envs",
    "--n-steps",
    "--epochs",
    "--batch-size",
    "--threads",
    "--env-groups",
    "--frames",
]
POS_FLOAT = ["--lr", "--adam-eps", "--clip", "--max-grad-norm"]
UNIT = ["--gamma", "--gae-lambda"]
NON_NEG = ["--ent-coef", "--vf-coef", "--bc-coef", "--checkpoint-minutes"]
junk = st.text(string.ascii_letters + "_.é ", min_size=1, max_size=8).filter(
    lambda s: s.strip() and not s.startswith("-")
)
nan_inf = st.sampled_from(["nan", "inf", "-inf"])


def bad_value(flag):
    if flag in POS_INT:
        return st.one_of(st.integers(max_value=0).map(str), junk, st.just("1.5"))
    if flag in POS_FLOAT:
        return st.one_of(
            st.floats(max_value=0, allow_nan=False).map(repr), nan_inf, junk
        )
    if flag in UNIT:
        return st.one_of(
            st.floats(min_value=1.0001, allow_infinity=False).map(repr),
            st.floats(max_value=-1e-9, allow_infinity=False).map(repr),
            nan_inf,
            junk,
        )
    if flag in NON_NEG:
        return st.one_of(
            st.floats(max_value=-1e-9, allow_infinity=False).map(repr),
            st.sampled_from(["nan", "inf"]),
            junk,
        )
    if flag == "--checkpoint-every":
        return st.one_of(st.integers(max_value=-1).map(str), junk)
    if flag == "--env":
        return st.one_of(junk, junk.map(lambda s: f"MiniGrid-{s}"))
    if flag == "--method":
        return junk.filter(lambda s: s not in train.DISCRETE_METHODS)
    if flag == "--knowledge":  # unknown names, malformed or unimportable import paths
        from kgrl_min.knowledge.minigrid import PROGRAMS

        name = st.text(string.ascii_lowercase + "_", min_size=1, max_size=8).filter(
            lambda s: s not in PROGRAMS
        )
        path = st.text(string.ascii_lowercase, min_size=1, max_size=6).map(
            lambda s: f"kgrl_no_such_{s}:x"
        )
        return st.one_of(name, path, st.sampled_from([":x", "m:", "a:b:c"]))
    raise AssertionError(flag)


FLAGS = [
    *POS_INT,
    *POS_FLOAT,
    *UNIT,
    *NON_NEG,
    "--checkpoint-every",
    "--env",
    "--method",
    "--knowledge",
]


@settings(
    max_examples=80,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_random_bad_train_arguments_give_one_line_naming_the_culprit(
    tmp_path, capsys, data
):
    flag = data.draw(st.sampled_from(FLAGS), label="flag")
    value = data.draw(bad_value(flag), label="value")
    out = tmp_path / "never"
    argv = ["--env", ENV, *TINY, "--out", str(out), flag, value]
    code, _, err = call(train, argv, capsys)
    line = one_line_error(err)
    assert code == 2
    named = {flag, value, value.split(":")[0], repr(value)}
    assert any(n in line for n in named), (flag, value, line)
    assert not out.exists()


@settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(flag=st.sampled_from(["--episodes", "--threads", "--env"]), data=st.data())
def test_random_bad_evaluate_arguments(tmp_path, capsys, flag, data):
    if not (tmp_path / "model.safetensors").exists():
        save_actor(
            tmp_path / "model.safetensors",
            make_actor("ppo", 7),
            {"method": "ppo", "env": ENV},
        )
    value = data.draw(
        bad_value("--env" if flag == "--env" else "--frames"), label="value"
    )
    code, _, err = call(evaluate, [str(tmp_path), "--env", ENV, flag, value], capsys)
    line = one_line_error(err)
    assert code == 2 and any(n in line for n in (flag, value, repr(value))), line


def _outputs():
    from hypothesis.extra import numpy as hnp

    dtypes = st.one_of(
        hnp.floating_dtypes(),
        hnp.integer_dtypes(),
        hnp.boolean_dtypes(),
        hnp.complex_number_dtypes(),
        hnp.unicode_string_dtypes(max_len=3),
    )
    arrays = hnp.arrays(dtypes, hnp.array_shapes(min_dims=0, max_dims=3, max_side=8))
    return st.one_of(
        arrays,
        st.none(),
        st.text(max_size=5),
        st.integers(),
        st.lists(st.lists(st.floats(), max_size=8), max_size=3),
        st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    )


@settings(max_examples=200, deadline=None)
@given(
    output=_outputs(),
    n_actions=st.integers(1, 8),
    batch=st.integers(1, 4),
    name=st.text(string.ascii_letters, min_size=1, max_size=10),
)
def test_knowledge_set_names_the_culprit_of_any_bad_output(
    output, n_actions, batch, name
):
    from kgrl_min.knowledge import KnowledgeError, KnowledgeSet, knowledge_policy

    @knowledge_policy(name=name)
    def program(obs):
        return output

    @knowledge_policy(name=name + "_ok")
    def fine(obs):
        return np.full((len(obs), n_actions), 1 / n_actions)

    kset = KnowledgeSet([program, fine])
    try:
        out = kset(np.zeros((batch, 7, 7, 3), np.uint8), n_actions)
    except KnowledgeError as exc:
        assert repr(name) in str(exc) and repr(name + "_ok") not in str(exc)
    else:  # a valid output by chance: rows of the simplex
        assert out.shape == (2, batch, n_actions)
        assert np.isfinite(out).all() and (out >= 0).all()


@settings(max_examples=50, deadline=None)
@given(
    exc=st.sampled_from(
        [ValueError, IndexError, ZeroDivisionError, KeyError, TypeError]
    ),
    msg=st.text(max_size=10),
)
def test_a_program_that_raises_is_named(exc, msg):
    from kgrl_min.knowledge import KnowledgeError, KnowledgeSet, knowledge_policy

    @knowledge_policy(name="buggy")
    def buggy(obs):
        raise exc(msg)

    with pytest.raises(KnowledgeError, match=f"'buggy' raised {exc.__name__}"):
        KnowledgeSet([buggy])(np.zeros((1, 7, 7, 3), np.uint8), 7)
