"""Your own knowledge on the command line: ``--knowledge package.module:NAME`` for train,
evaluate and resume; a run folder or checkpoint never makes kgrl_min import anything."""

import json
import sys

import numpy as np
import pytest

from kgrl_min.cli import evaluate, train
from kgrl_min.knowledge import KnowledgeError, knowledge_policy, resolve_knowledge
from kgrl_min.knowledge.minigrid import PROGRAMS
from helpers import TINY_KIAN_RUN

ENV = "MiniGrid-DoorKey-5x5-v0"
TINY = ["--env", ENV, *TINY_KIAN_RUN]

USER_MODULE = """
import builtins

import numpy as np
from kgrl_min.knowledge import KnowledgeSet, knowledge_policy

IMPORTS.append(__name__)  # the test's witness of every import


@knowledge_policy(name="turn_left")
def turn_left(obs):
    out = np.zeros((len(obs), 7), np.float32)
    out[:, 0] = 1.0
    return out


@knowledge_policy(name="uniform")
def uniform(obs):
    return np.full((len(obs), 7), 1 / 7, np.float32)


BOTH = [turn_left, uniform]
SET = KnowledgeSet(BOTH)


def make():
    return [turn_left]


def not_a_program(obs):
    return obs


GAUSS = knowledge_policy("gauss", kind="gaussian")(lambda obs: np.zeros((len(obs), 4)))
NUMBER = 3
"""


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    """A fresh module ``my_rules_<n>`` in a folder on sys.path; yields its name and the list
    its top level appends to on every import."""
    import builtins

    name = f"my_rules_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(
        USER_MODULE.replace("IMPORTS", "builtins._kgrl_imports")
    )
    imports = []
    monkeypatch.setattr(builtins, "_kgrl_imports", imports, raising=False)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield name, imports
    sys.modules.pop(name, None)


def call(module, argv, capsys):
    try:
        code = module.main(argv)
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize(
    "attr, names",
    [
        ("turn_left", ["turn_left"]),
        ("BOTH", ["turn_left", "uniform"]),
        ("SET", ["turn_left", "uniform"]),
        ("make", ["turn_left"]),
    ],
)
def test_an_import_path_names_a_program_a_list_a_set_or_a_factory(
    user_module, attr, names
):
    mod, _ = user_module
    kset, sources = resolve_knowledge(ENV, ["go_to_the_goal", f"{mod}:{attr}"])
    assert kset.names == sorted(["go_to_the_goal", *names])
    assert sources == {"go_to_the_goal": None, **{n: f"{mod}:{attr}" for n in names}}


@pytest.mark.parametrize(
    "item, message",
    [
        ("{mod}:nope", "has no 'nope'"),
        ("{mod}:NUMBER", "is a int, not a knowledge policy"),
        ("{mod}:not_a_program", "@knowledge_policy decorator"),
        ("{mod}:GAUSS", "'gauss'.*is 'gaussian'.*needs discrete"),
        ("kgrl_no_such_pkg.rules:x", "cannot import 'kgrl_no_such_pkg.rules'"),
        ("{mod}:", "not an import path"),
    ],
)
def test_bad_import_paths_are_named(user_module, item, message):
    mod, _ = user_module
    with pytest.raises(KnowledgeError, match=message):
        resolve_knowledge(ENV, [item.format(mod=mod)])


def test_a_user_program_may_not_take_a_built_in_name(user_module, tmp_path):
    mod, _ = user_module
    (tmp_path / "clash_rules.py").write_text(
        "from kgrl_min.knowledge.minigrid import go_to_the_goal as mine\n"
    )
    with pytest.raises(KnowledgeError, match="'go_to_the_goal'.*taken by a built-in"):
        resolve_knowledge(ENV, ["go_to_the_goal", "clash_rules:mine"])
    sys.modules.pop("clash_rules", None)


def test_train_evaluate_resume_round_trip(user_module, tmp_path, capsys):
    mod, imports = user_module
    out = tmp_path / "run"
    spec = f"go_to_the_goal,{mod}:turn_left"
    code, _, err = call(train, [*TINY, "--out", str(out), "--knowledge", spec], capsys)
    assert code == 0, err
    assert imports == [mod]
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["knowledge"] == ["go_to_the_goal", "turn_left"]
    assert cfg["knowledge_sources"] == {
        "go_to_the_goal": None,
        "turn_left": f"{mod}:turn_left",
    }
    from kgrl_min.checkpoint import read_tensors

    _, meta = read_tensors(out)  # the checkpoint records names and import paths
    assert meta["knowledge"] == ["go_to_the_goal", "turn_left"]
    assert meta["config"]["knowledge_sources"]["turn_left"] == f"{mod}:turn_left"

    # evaluate without --knowledge: refused with the exact flag to pass, and nothing imported
    sys.modules.pop(mod)
    args = [str(out), "--env", ENV, "--episodes", "2"]
    code, _, err = call(evaluate, args, capsys)
    assert code == 2 and f"--knowledge go_to_the_goal,{mod}:turn_left" in err
    assert imports == [mod] and mod not in sys.modules
    code, stdout, err = call(evaluate, [*args, "--knowledge", spec], capsys)
    assert code == 0, err
    assert json.loads(stdout.splitlines()[-1])["knowledge"] == [
        "go_to_the_goal",
        "turn_left",
    ]
    assert imports == [mod, mod]
    code, _, err = call(evaluate, [*args, "--knowledge", f"{mod}:BOTH"], capsys)
    assert code == 2 and "missing ['go_to_the_goal']" in err and "['uniform']" in err

    # resume: the same rule (an interrupted run is simulated by marking it incomplete)
    cfg.update(complete=False, interrupted=True, frames=64)
    (out / "config.json").write_text(json.dumps(cfg))
    sys.modules.pop(mod)
    code, _, err = call(train, ["--resume", str(out)], capsys)
    assert code == 2 and f"--knowledge go_to_the_goal,{mod}:turn_left" in err
    assert mod not in sys.modules
    code, _, err = call(train, ["--resume", str(out), "--knowledge", spec], capsys)
    assert code == 0, err
    assert json.loads((out / "config.json").read_text())["frames_done"] == 64


def test_a_decorated_program_in_the_registry_works(monkeypatch):
    """Putting a @knowledge_policy program into PROGRAMS by hand used to crash (no
    ``with_actions``); it is now used as written."""

    @knowledge_policy(name="always_forward")
    def always_forward(obs):
        out = np.zeros((len(obs), 7), np.float32)
        out[:, 2] = 1.0
        return out

    monkeypatch.setitem(PROGRAMS, "always_forward", always_forward)
    kset, _ = resolve_knowledge(ENV, ["always_forward", "go_to_the_goal"])
    out = kset(np.zeros((3, 7, 7, 3), np.uint8), 7)
    assert out.shape == (2, 3, 7) and (out[0, :, 2] == 1).all()


def test_fetch_takes_user_gaussian_programs(user_module):
    mod, _ = user_module
    kset, sources = resolve_knowledge(
        "FetchReach-v4", [f"{mod}:GAUSS", "move_forward_to_the_goal"]
    )
    assert (
        kset.names == ["gauss", "move_forward_to_the_goal"] and kset.kind == "gaussian"
    )
    with pytest.raises(
        KnowledgeError, match="'turn_left'.*is 'discrete'.*needs gaussian"
    ):
        resolve_knowledge("FetchReach-v4", [f"{mod}:turn_left"])
