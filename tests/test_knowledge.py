import subprocess
import sys

import numpy as np
import pytest
from minigrid.core.actions import Actions

from helpers import empty_view, view_with
from kgrl_min.knowledge import KnowledgeError, KnowledgeSet, knowledge_for, knowledge_policy
from kgrl_min.knowledge import minigrid as mg

L, R, F, P, T = Actions.left, Actions.right, Actions.forward, Actions.pickup, Actions.toggle


def dist(program, view):
    out = program(view[None])
    assert out.shape == (1, 7)
    return out[0]


def onehot(*actions):
    d = np.zeros(7, np.float32)
    d[list(actions)] = 1.0 / len(actions)
    return d


@pytest.mark.parametrize(
    "program, objects, expected",
    [
        (mg.pick_up_the_key, [(3, 5, "key")], onehot(P)),
        (mg.pick_up_the_key, [(3, 2, "key")], onehot(F)),
        (mg.pick_up_the_key, [(5, 2, "key")], onehot(R, F)),
        (mg.pick_up_the_key, [(0, 6, "key")], onehot(L)),
        (mg.pick_up_the_ball, [(3, 5, "ball")], onehot(P)),
        (mg.go_to_the_goal, [(5, 6, "goal")], onehot(R)),
        (mg.go_to_the_goal, [(3, 5, "goal")], onehot(F)),  # stepping onto the goal ends the episode
        (mg.go_to_the_goal, [(1, 3, "goal")], onehot(L, F)),
        (mg.open_the_door, [(3, 5, "door", "closed")], onehot(T)),
        (mg.open_the_door, [(3, 5, "door", "locked")], onehot(T)),
        (mg.open_the_door, [(6, 4, "door", "locked")], onehot(R, F)),
        (mg.open_the_locked_door, [(3, 5, "door", "locked")], onehot(T)),
        (mg.open_the_unlocked_door, [(3, 5, "door", "closed")], onehot(T)),
        (mg.do_not_hit_walls, [(3, 5, "wall")], onehot(0, 1, 3, 4, 5, 6)),
        (mg.do_not_hit_balls, [(3, 5, "ball")], onehot(0, 1, 3, 4, 5, 6)),
        (mg.do_not_hit_lava, [(3, 5, "lava")], onehot(0, 1, 3, 4, 5, 6)),
    ],
)
def test_program_on_hand_built_view(program, objects, expected):
    np.testing.assert_allclose(dist(program, view_with(*objects)), expected, atol=1e-6)


UNIFORM = np.full(7, 1 / 7, np.float32)


@pytest.mark.parametrize(
    "program, objects",
    [
        (mg.pick_up_the_key, []),
        (mg.pick_up_the_key, [(3, 6, "key")]),  # the agent's own cell shows what it carries
        (mg.open_the_door, [(3, 5, "door", "open")]),  # an open door needs no opening
        (mg.open_the_locked_door, [(3, 5, "door", "closed")]),
        (mg.open_the_unlocked_door, [(3, 5, "door", "locked")]),
        (mg.do_not_hit_walls, [(2, 6, "wall"), (4, 6, "wall")]),  # turning never collides
        (mg.do_not_hit_balls, [(3, 4, "ball")]),
        (mg.go_to_the_goal, [(3, 5, "key")]),
    ],
)
def test_no_opinion_is_uniform(program, objects):
    np.testing.assert_allclose(dist(program, view_with(*objects)), UNIFORM, atol=1e-6)


def test_nearest_target_wins():
    v = view_with((0, 0, "key"), (4, 6, "key"))  # the second is 1 cell away, the first 9
    np.testing.assert_allclose(dist(mg.pick_up_the_key, v), onehot(R), atol=1e-6)


def test_programs_are_batched_and_row_independent():
    rng = np.random.default_rng(0)
    views = np.stack([empty_view() for _ in range(64)])
    objs = ["key", "ball", "door", "goal", "wall", "lava"]
    for b in range(64):
        for _ in range(4):
            x, y = rng.integers(0, 7, 2)
            views[b] = view_with((int(x), int(y), objs[rng.integers(len(objs))], "closed" if rng.random() < .5 else "locked"))
    for program in mg.PROGRAMS.values():
        batch = program(views)
        assert batch.shape == (64, 7) and batch.dtype == np.float32
        np.testing.assert_allclose(batch.sum(1), 1, atol=1e-6)
        assert (batch >= 0).all()
        single = np.concatenate([program(views[i : i + 1]) for i in range(64)])
        np.testing.assert_array_equal(batch, single)


def test_random_rules_are_fixed_confident_and_differ():
    """App. F's distractors: one-hot in every state, a pure function of the view (the
    same view gives the same action in any batch and any call), spread over the actions,
    and a different rule per seed."""
    rng = np.random.default_rng(1)
    views = rng.integers(0, 11, (256, 7, 7, 3)).astype(np.uint8)
    a, b = mg.DISTRACTORS["random_rule_0"], mg.DISTRACTORS["random_rule_1"]
    out = a(views)
    assert out.shape == (256, 7) and out.dtype == np.float32
    np.testing.assert_array_equal(out.max(1), 1.0)
    np.testing.assert_array_equal(out.sum(1), 1.0)
    np.testing.assert_array_equal(a(views[::-1]), out[::-1])  # no batch position in it
    np.testing.assert_array_equal(mg.RandomRule(0)(views), out)  # fixed by its seed
    counts = np.bincount(out.argmax(1), minlength=7)
    assert (counts > 256 / 7 / 2).all(), counts  # every action, none much favoured
    assert (b(views).argmax(1) != out.argmax(1)).mean() > 0.7
    three = knowledge_for("MiniGrid-Dynamic-Obstacles-16x16-v0", ["random_rule_0"],
                          n_actions=3)(views[:32], 3)
    assert three.shape == (1, 32, 3) and (three.sum(-1) == 1).all()


def test_fewer_actions_truncates_and_renormalises():
    kset = knowledge_for("MiniGrid-Dynamic-Obstacles-16x16-v0", n_actions=3)
    assert kset.names == ["do_not_hit_balls", "go_to_the_goal"]
    out = kset(view_with((3, 5, "ball"))[None], 3)
    np.testing.assert_allclose(out[0, 0], [0.5, 0.5, 0.0], atol=1e-6)  # avoid: left/right, never forward


def test_paper_knowledge_sets():
    assert knowledge_for("MiniGrid-DoorKey-8x8-v0").names == ["go_to_the_goal", "open_the_door", "pick_up_the_key"]
    assert knowledge_for("MiniGrid-Unlock-v0").names == ["open_the_door", "pick_up_the_key"]
    assert knowledge_for("MiniGrid-Empty-Random-5x5-v0").names == ["go_to_the_goal"]
    assert len(knowledge_for("MiniGrid-KeyCorridorS3R2-v0")) == 4
    with pytest.raises(KnowledgeError, match="unknown knowledge program"):
        knowledge_for("MiniGrid-Unlock-v0", ["pick_up_the_kee"])
    with pytest.raises(KnowledgeError, match="no default knowledge set"):
        knowledge_for("CartPole-v1")


def test_set_is_ordered_by_name():
    a = KnowledgeSet([mg.pick_up_the_key, mg.go_to_the_goal])
    b = KnowledgeSet([mg.go_to_the_goal, mg.pick_up_the_key])
    assert a.names == b.names == ["go_to_the_goal", "pick_up_the_key"]
    v = view_with((3, 5, "key"), (6, 0, "goal"))[None]
    np.testing.assert_array_equal(a(v, 7), b(v, 7))
    assert a.add(mg.open_the_door).names == ["go_to_the_goal", "open_the_door", "pick_up_the_key"]
    assert a.remove("go_to_the_goal").names == ["pick_up_the_key"]
    with pytest.raises(KnowledgeError, match="more than once"):
        KnowledgeSet([mg.go_to_the_goal, mg.go_to_the_goal])


def _bad(name, fn):
    return KnowledgeSet([knowledge_policy(name)(fn)])


@pytest.mark.parametrize(
    "fn, message",
    [
        (lambda obs: np.full((len(obs), 6), 1 / 6), r"'broken' returned shape \(4, 6\), expected \(4, 7\)"),
        (lambda obs: np.full((len(obs) + 1, 7), 1 / 7), r"'broken' returned shape \(5, 7\)"),
        (lambda obs: np.full((len(obs), 7), np.nan), r"'broken' returned NaN"),
        (lambda obs: np.tile([-0.5, 1.5, 0, 0, 0, 0, 0], (len(obs), 1)), r"'broken' returned negative"),
        (lambda obs: np.ones((len(obs), 7)), r"'broken' returned a row that sums to 7"),
        (lambda obs: "left", r"'broken' returned"),
    ],
)
def test_bad_outputs_name_the_policy_and_the_problem(fn, message):
    with pytest.raises(KnowledgeError, match=message):
        _bad("broken", fn)(np.stack([empty_view()] * 4), 7)


def test_user_policy_is_accepted():
    @knowledge_policy()
    def always_forward(obs):
        out = np.zeros((len(obs), 7))
        out[:, Actions.forward] = 1.0
        return out

    kset = KnowledgeSet([always_forward, mg.go_to_the_goal])
    out = kset(np.stack([empty_view()] * 3), 7)
    assert out.shape == (2, 3, 7) and kset.names == ["always_forward", "go_to_the_goal"]


def test_the_programs_read_every_view_the_envs_render():
    # knowledge/ reads observations and never imports an env module, so the view sizes
    # are written on both sides; they must agree
    from kgrl_min import envs
    from kgrl_min.knowledge import minigrid

    assert minigrid.VIEW_SIZES == envs.VIEW_SIZES


def test_the_knowledge_package_imports_no_env_module():
    # a fresh interpreter: what importing every knowledge module pulls in
    code = ("import sys, kgrl_min.knowledge, kgrl_min.knowledge.schedule; "
            "print(sorted(m for m in sys.modules if m.startswith('kgrl_min.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = set(eval(out))
    assert not loaded & {"kgrl_min.envs", "kgrl_min.fetch_envs", "kgrl_min.vec",
                         "kgrl_min.minigrid_view"}, sorted(loaded)
