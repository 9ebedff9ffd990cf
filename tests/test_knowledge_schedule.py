"""A knowledge set that changes within one run (Def. 3.5 (1)): ``--knowledge-schedule``
and :mod:`kgrl_min.knowledge.schedule`.

What must hold: the schedule parses or fails in one line naming the culprit; a change
leaves every parameter it does not concern, and the optimiser's state for it, bit for bit
as it was (KIAN: all but the added or removed key; A2T and KoGuN: all but the networks
whose shape depends on the set, which App. C rebuilds); a run killed and resumed across
changes ends bit-identical to an uninterrupted one; metrics.csv has a column per policy
that was ever present, empty while it is absent, and marks each change.
"""
import csv
import sys

import numpy as np
import pytest
import torch

from kgrl_min import ppo, sac
from kgrl_min.cli import train
from kgrl_min.actors import change_knowledge, make_actor, make_continuous_actor
from kgrl_min.knowledge import KnowledgeError, KnowledgeSet, minigrid_knowledge
from kgrl_min.knowledge.schedule import (
    KnowledgeCallback,
    change_seed,
    parse_schedule,
    resolve_schedule,
    subset,
)
import os
import subprocess

from test_resume import KILLER, ROOT, chain, same_run

DOORKEY = "MiniGrid-DoorKey-5x5-v0"
SCHEDULE = "0:pick_up_the_key,open_the_door;512:+go_to_the_goal;1024:-open_the_door"
TINY = ["--env", DOORKEY, "--frames", "1536", "--n-envs", "4", "--n-steps", "64",
        "--batch-size", "64", "--epochs", "1", "--no-progress"]


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --- the schedule's syntax -------------------------------------------------------------
def test_parse_plain_and_signed_entries():
    e = parse_schedule("0:a,b; 40_000:+c ;120000:-a,+d")
    assert [(x.frames, x.op, x.add, x.remove) for x in e] == [
        (0, "set", ("a", "b"), ()), (40000, "change", ("c",), ()),
        (120000, "change", ("d",), ("a",))]


def test_import_paths_keep_their_colon():
    (e,) = parse_schedule("300:+my.rules:turn_left")
    assert e.frames == 300 and e.add == ("my.rules:turn_left",)


@pytest.mark.parametrize("text, words", [
    ("", "empty"),
    ("0:a;;10:+b", "empty entry"),
    ("0:a;10:+b;", "empty entry"),
    ("zero:a", "is not FRAMES:ITEMS"),
    ("-5:a", "is not FRAMES:ITEMS"),
    ("0:a,,b", "empty item"),
    ("0:a;10:+", "empty item"),
    ("0:a;10:+b,c", "mixes plain and +/-"),
    ("0:a;10:+b;10:-a", "must increase"),
    ("0:a;20:+b;10:-a", "must increase"),
    ("0:+a", "initial set"),
    ("0:a;10:+b,-b", "adds and removes 'b'"),
])
def test_bad_syntax_is_one_line_naming_it(text, words):
    with pytest.raises(KnowledgeError) as exc:
        parse_schedule(text)
    assert words in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("text, words", [
    ("0:pick_up_the_key;10:+pick_up_the_key", "already in the set"),
    ("0:pick_up_the_key;10:-open_the_door", "not in the set"),
    ("0:pick_up_the_key;10:-pick_up_the_key", "is empty"),
    ("0:pick_up_the_key;10:+no_such_rule", "unknown knowledge program"),
    ("0:pick_up_the_key;10:+no_such_module_xyz:rule", "cannot import"),
])
def test_impossible_schedules_are_refused(text, words):
    with pytest.raises(KnowledgeError) as exc:
        resolve_schedule(DOORKEY, text, None, 7)
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_sets_over_time_and_the_initial_set_from_knowledge():
    s, sources = resolve_schedule(DOORKEY, SCHEDULE, None, 7)
    assert s.pool.names == ["go_to_the_goal", "open_the_door", "pick_up_the_key"]
    assert s.names_at(0) == s.names_at(511) == ("open_the_door", "pick_up_the_key")
    assert s.names_at(512) == ("go_to_the_goal", "open_the_door", "pick_up_the_key")
    assert s.names_at(10**9) == ("go_to_the_goal", "pick_up_the_key")
    assert set(sources.values()) == {None}
    # no entry at frame 0: the initial set is --knowledge's (or the task's default)
    s, _ = resolve_schedule(DOORKEY, "100:-open_the_door",
                            ["open_the_door", "pick_up_the_key"], 7)
    assert s.initial == ("open_the_door", "pick_up_the_key")
    s, _ = resolve_schedule(DOORKEY, "100:-open_the_door", None, 7)
    assert s.initial == ("go_to_the_goal", "open_the_door", "pick_up_the_key")
    with pytest.raises(KnowledgeError, match="give it once"):
        resolve_schedule(DOORKEY, "0:open_the_door", ["pick_up_the_key"], 7)


USER = """
import numpy as np
from kgrl_min.knowledge import knowledge_policy

@knowledge_policy(name="always_forward")
def always_forward(obs):
    out = np.zeros((len(obs), 7), np.float32)
    out[:, 2] = 1.0
    return out
"""


@pytest.fixture
def user_rules(tmp_path, monkeypatch):
    name = f"sched_rules_{tmp_path.name.replace('-', '_')}"
    (tmp_path / f"{name}.py").write_text(USER)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path), prepend=":")
    yield name
    sys.modules.pop(name, None)


def test_your_own_program_arrives_and_leaves(user_rules):
    spec = f"{user_rules}:always_forward"
    s, sources = resolve_schedule(DOORKEY, f"0:pick_up_the_key;64:+{spec};128:-{spec}",
                                  None, 7)
    assert sources == {"pick_up_the_key": None, "always_forward": spec}
    assert [s.names_at(f) for f in (0, 64, 128)] == [
        ("pick_up_the_key",), ("always_forward", "pick_up_the_key"),
        ("pick_up_the_key",)]


# --- a change touches only what it must ----------------------------------------------------
def one_update_then_change(method, before, after):
    """A PPO with ``before``, one update (so Adam has state), then ``after``. Returns the
    actor's tensors and the optimiser's per-parameter state, by name, on both sides."""
    pool = minigrid_knowledge(sorted(set(before) | set(after)), 7)
    torch.manual_seed(0)
    actor = make_actor(method, 7, before)
    algo = ppo.PPO(DOORKEY, actor, subset(pool, before), ppo.PPOConfig(
        n_envs=2, n_steps=16, batch_size=16, epochs=1), seed=0)
    try:
        algo.update(*algo.collect())

        def snapshot():
            names = {id(p): n for n, p in actor.named_parameters()}
            params = {n: p.detach().clone() for n, p in actor.named_parameters()}
            state = {names[id(p)]: {k: v.clone() for k, v in st.items()}
                     for p, st in algo.optimizer.state.items() if id(p) in names}
            return params, state

        old = snapshot()
        rng = torch.get_rng_state()
        rebuilt = change_knowledge(actor, after, change_seed(0, 1))
        assert torch.equal(torch.get_rng_state(), rng), "a change moved torch's stream"
        algo.set_knowledge(subset(pool, after))
        new = snapshot()
        algo.update(*algo.collect())  # the new set trains
    finally:
        algo.close()
    return old, new, rebuilt


def assert_kept(old, new, kept):
    for name in kept:
        assert torch.equal(old[0][name], new[0][name]), f"{name} changed"
        assert old[1].keys() >= {name} and new[1].keys() >= {name}, name
        for k, v in old[1][name].items():
            assert torch.equal(v, new[1][name][k]), f"Adam {k} of {name} changed"


@pytest.mark.parametrize("method", ["kian", "kian_naive"])
def test_kian_adds_and_removes_one_key_and_touches_nothing_else(method):
    before = ["open_the_door", "pick_up_the_key"]
    after = ["go_to_the_goal", "pick_up_the_key"]
    old, new, rebuilt = one_update_then_change(method, before, after)
    assert rebuilt == []
    gone, came = "knowledge_keys.open_the_door", "knowledge_keys.go_to_the_goal"
    assert gone in old[0] and gone not in new[0] and gone not in new[1]
    assert came in new[0] and came not in new[1], "a new key starts with fresh Adam state"
    kept = [n for n in old[0] if n != gone]
    assert set(new[0]) == set(kept) | {came}
    assert_kept(old, new, kept)
    # the parameters in the order a fresh actor of the new set has them (resume)
    fresh = make_actor(method, 7, after)
    assert [n for n, _ in fresh.named_parameters()] == list(new[0])


@pytest.mark.parametrize("method, rebuilt_parts", [
    ("a2t", ["inner_actor", "attention"]), ("kogun", ["actor"])])
def test_a2t_and_kogun_rebuild_what_depends_on_the_set(method, rebuilt_parts):
    before, after = ["pick_up_the_key"], ["open_the_door", "pick_up_the_key"]
    old, new, rebuilt = one_update_then_change(method, before, after)
    assert rebuilt == rebuilt_parts
    mine = [n for n in old[0] if n.split(".")[0] in rebuilt_parts]
    kept = [n for n in old[0] if n not in mine]
    assert mine and kept and all(n.split(".")[0] in ("encoder", "critic") for n in kept)
    assert_kept(old, new, kept)
    for n in mine:  # drawn afresh (another shape where it reads the set)
        assert n not in new[1]
        assert new[0][n].shape != old[0][n].shape or not torch.equal(new[0][n], old[0][n])
    fresh = make_actor(method, 7, after)
    assert {n: p.shape for n, p in fresh.named_parameters()} == {
        n: p.shape for n, p in new[0].items()}


def test_fetch_kian_change_keeps_the_other_keys_and_stds():
    torch.manual_seed(0)
    actor = make_continuous_actor("kian", 28, 4, ["move_forward_to_the_object"], [0.3],
                                  hidden=(8, 8))
    before = {n: p.detach().clone() for n, p in actor.named_parameters()}
    change_knowledge(actor, ["move_forward_to_the_goal", "move_forward_to_the_object"],
                     7, stds=[0.5, 0.3])
    assert actor.knowledge_names == ["move_forward_to_the_goal",
                                     "move_forward_to_the_object"]
    assert actor.knowledge_stds == [0.5, 0.3]
    after = dict(actor.named_parameters())
    for n, v in before.items():
        assert torch.equal(v, after[n]), n
    assert "knowledge_keys.move_forward_to_the_goal" in after
    # the same seed draws the same new key (what resume relies on)
    again = make_continuous_actor("kian", 28, 4, ["move_forward_to_the_object"], [0.3],
                                  hidden=(8, 8))
    change_knowledge(again, ["move_forward_to_the_goal", "move_forward_to_the_object"],
                     7, stds=[0.5, 0.3])
    assert torch.equal(again.knowledge_keys["move_forward_to_the_goal"],
                       actor.knowledge_keys["move_forward_to_the_goal"])


# --- from the shell ----------------------------------------------------------------------
def test_metrics_mark_the_changes_and_leave_absent_weights_empty(tmp_path):
    out = tmp_path / "run"
    assert train.main([*TINY, "--method", "kian", "--knowledge-schedule", SCHEDULE,
                       "--out", str(out)]) == 0
    r = rows(out / "metrics.csv")
    assert [x["knowledge_change"] for x in r if x["knowledge_change"]] == [
        "+go_to_the_goal", "-open_the_door"]
    first = next(i for i, x in enumerate(r) if x["knowledge_change"])
    # at the first update boundary at or after frame 512: the rollout after it is new
    assert int(r[first - 2]["frames"]) < 512 <= int(r[first - 1]["frames"])
    for x in r:
        names = x["knowledge"].split("+")
        for col in ("go_to_the_goal", "open_the_door", "pick_up_the_key"):
            assert (x[f"w_{col}"] != "") == (col in names), (x["update"], col)
        w = [float(x[f"w_{n}"]) for n in ["inner", *names]]
        assert abs(sum(w) - 1) < 1e-4
    import json

    cfg = json.loads((out / "config.json").read_text())
    assert cfg["knowledge_schedule"] == SCHEDULE
    assert cfg["knowledge"] == ["open_the_door", "pick_up_the_key"]
    assert cfg["knowledge_pool"] == ["go_to_the_goal", "open_the_door", "pick_up_the_key"]
    from kgrl_min.checkpoint import load_actor

    actor, _ = load_actor(out)
    assert actor.knowledge_names == ["go_to_the_goal", "pick_up_the_key"]


@pytest.mark.parametrize("method", ["kian", "a2t"])
def test_resumed_across_changes_equals_uninterrupted(tmp_path, method):
    # 6 updates of 256 frames; changes before updates 3 and 5. Killed in update 2's
    # rollout (before the first change), then while the 4th checkpoint is written (after
    # it), then in the last update's minibatches (after the second)
    argv = [*TINY, "--method", method, "--knowledge-schedule", SCHEDULE]
    chain(tmp_path, argv, ["step:40", "replace:2", "minibatch:5"])


def test_fetch_resumed_across_changes_equals_uninterrupted(tmp_path):
    argv = ["--env", "FetchPush-v4", "--method", "kian", "--seed", "1", "--frames", "250",
            "--sac-hidden", "16,16", "--sac-batch-size", "16", "--sac-learning-starts",
            "60", "--sac-eval-every", "0", "--sac-eval-episodes", "2", "--no-progress",
            "--knowledge-schedule", "0:move_forward_to_the_object;100:+move_forward_"
            "to_the_goal;200:-move_forward_to_the_object"]
    _, cut = chain(tmp_path, argv, ["update:70", "step:80"])
    changes = [x["knowledge_change"] for x in rows(cut / "metrics.csv")]
    assert [c for c in changes if c] == ["+move_forward_to_the_goal",
                                         "-move_forward_to_the_object"]


def test_your_own_program_from_the_shell_and_its_resume(tmp_path, user_rules, capsys):
    spec = f"{user_rules}:always_forward"
    sched = f"0:pick_up_the_key;512:+{spec}"
    argv = [*TINY, "--method", "kian", "--knowledge-schedule", sched]
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert train.main([*argv, "--out", str(ref)]) == 0
    # killed at its 3rd checkpoint (SIGKILL), the user's folder on its PYTHONPATH
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{os.environ['PYTHONPATH']}"}
    r = subprocess.run([sys.executable, "-c", KILLER, "replace:3", *argv, "--out",
                        str(cut), "--checkpoint-every", "1"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == -9, r.stderr[-800:]
    # the run folder names user code: kgrl_min will not import it on its own
    assert train.main(["--resume", str(cut), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--knowledge-schedule" in err and spec in err
    assert train.main(["--resume", str(cut), "--no-progress", "--knowledge-schedule",
                       sched]) == 0
    same_run(ref, cut)


@pytest.mark.parametrize("extra, words", [
    (["--method", "ppo", "--knowledge-schedule", SCHEDULE], "never reads"),
    (["--method", "kian", "--knowledge-schedule", "0:pick_up_the_key;5:+nope"],
     "unknown knowledge program"),
    (["--method", "kian", "--knowledge-schedule", "0:a;;"], "empty entry"),
    (["--method", "kian", "--knowledge", "pick_up_the_key", "--knowledge-schedule",
      "0:open_the_door"], "give it once"),
    (["--method", "kian", "--knowledge-schedule", SCHEDULE, "--init-keys", "somewhere"],
     "cannot be combined"),
])
def test_refusals_are_one_line(tmp_path, capsys, extra, words):
    assert train.main([*TINY, *extra, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err, err
    assert not (tmp_path / "x").exists()


def test_resume_refuses_another_schedule(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [*TINY, "--method", "kian", "--knowledge-schedule", SCHEDULE]
    from test_resume import killed

    killed("replace:2", [*argv, "--out", str(out), "--checkpoint-every", "1"])
    capsys.readouterr()
    assert train.main(["--resume", str(out), "--knowledge-schedule",
                       "0:pick_up_the_key"]) == 2
    err = capsys.readouterr().err.strip()
    assert "differs from the run's own" in err and "\n" not in err


# --- the library's callback --------------------------------------------------------------
def test_a_callback_adds_a_rule_when_the_return_stalls():
    pool = minigrid_knowledge(["go_to_the_goal", "open_the_door", "pick_up_the_key"], 7)

    def add_goal_when_stuck(frames, history, current):
        # stalled: three updates in a row without an episode that reached the goal
        last = [h["return_mean"] for h in history[-3:]]
        stuck = len(last) == 3 and all(not (r > 0) for r in last)
        return (*current, "go_to_the_goal") if stuck and len(current) == 2 else None

    cb = KnowledgeCallback(pool, ["open_the_door", "pick_up_the_key"],
                           add_goal_when_stuck)
    cfg = ppo.PPOConfig(n_envs=2, n_steps=32, batch_size=32, epochs=1)
    actor, history, _ = ppo.train(DOORKEY, "kian", 64 * 6, 0, None, cfg,
                                  progress=False, schedule=cb)
    changed = [h["update"] for h in history if h["knowledge_change"]]
    assert changed == [4], [(h["update"], h["return_mean"]) for h in history]
    assert actor.knowledge_names == ["go_to_the_goal", "open_the_door",
                                     "pick_up_the_key"]
    with pytest.raises(KnowledgeError, match="not in the schedule's pool"):
        KnowledgeCallback(pool, ["nope"], add_goal_when_stuck)
    bad = KnowledgeCallback(pool, ["open_the_door"], lambda f, h, c: "open_the_door")
    with pytest.raises(KnowledgeError, match="not a list of policy names"):
        bad.decide(0, [], ("open_the_door",))
