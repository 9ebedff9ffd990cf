import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from kgrl_min.actors import METHODS, KIANActorCritic, cosine_weights, fuse_discrete, make_actor

NAMES = ["go_to_the_goal", "open_the_door", "pick_up_the_key"]


def random_inputs(batch, k, a=7, seed=0):
    g = torch.Generator().manual_seed(seed)
    obs = torch.randint(0, 11, (batch, 7, 7, 3), generator=g).to(torch.uint8)
    # mix one-hot, uniform and random rows: the shapes knowledge programs really return
    know = torch.softmax(3 * torch.randn(batch, k, a, generator=g), -1)
    know[:, 0] = torch.nn.functional.one_hot(torch.randint(0, a, (batch,), generator=g), a).float()
    return obs, know


@settings(max_examples=40, deadline=None)
@given(
    batch=st.integers(1, 6),
    k=st.integers(1, 4),
    scale=st.floats(0.01, 100.0),
    method=st.sampled_from(sorted(METHODS)),
    seed=st.integers(0, 10_000),
)
def test_fused_distribution_is_a_simplex(batch, k, scale, method, seed):
    torch.manual_seed(seed)
    names = [f"p{i}" for i in range(k)]
    actor = make_actor(method, 7, names)
    if isinstance(actor, KIANActorCritic):
        with torch.no_grad():  # extreme keys and queries: large and tiny betas
            for p in actor.knowledge_keys.values():
                p.mul_(scale)
            actor.query.weight.mul_(scale)
    obs, know = random_inputs(batch, k, seed=seed)
    probs, value, _ = actor(obs, know)
    assert probs.shape == (batch, 7) and value.shape == (batch,)
    assert torch.isfinite(probs).all() and (probs >= 0).all()
    torch.testing.assert_close(probs.sum(-1), torch.ones(batch), atol=1e-5, rtol=0)


@settings(max_examples=30, deadline=None)
@given(b=st.integers(1, 5), k=st.integers(0, 5), seed=st.integers(0, 10_000))
def test_fuse_discrete_matches_eq_6_and_eq_3(b, k, seed):
    g = torch.Generator().manual_seed(seed)
    inner = torch.softmax(torch.randn(b, 7, generator=g), -1)
    know = torch.softmax(torch.randn(b, k, 7, generator=g), -1)
    w_hat = torch.softmax(torch.randn(b, k + 1, generator=g), -1)
    beta = torch.rand(b, k, generator=g) * 10
    fused = fuse_discrete(inner, know, w_hat, beta)
    naive = fuse_discrete(inner, know, w_hat, None)
    for i in range(b):  # one sample, one policy at a time, straight from the equations
        e6 = w_hat[i, 0] * inner[i] + sum(w_hat[i, 1 + j] * torch.softmax(beta[i, j] * know[i, j], -1) for j in range(k))
        e3 = w_hat[i, 0] * inner[i] + sum(w_hat[i, 1 + j] * know[i, j] for j in range(k))
        torch.testing.assert_close(fused[i], e6)
        torch.testing.assert_close(naive[i], e3)


def test_cosine_weights_and_betas():
    q = torch.tensor([[3.0, 4.0]])
    keys = torch.tensor([[1.0, 0.0], [0.0, 2.0], [-3.0, -4.0]])
    w, norms = cosine_weights(q, keys)
    torch.testing.assert_close(w, torch.tensor([[0.6, 0.8, -1.0]]))
    torch.testing.assert_close(norms, torch.tensor([[5.0, 10.0, 25.0]]))


@pytest.mark.parametrize("method", ["kian", "kian_naive", "bc", "a2t", "kogun"])
def test_permuting_the_knowledge_names_permutes_nothing(method):
    """An actor built with the names in any order reads knowledge in a KnowledgeSet's order
    (sorted by name), so it agrees with a set of the same names, column for column."""
    from kgrl_min.knowledge import KnowledgeSet, knowledge_policy

    torch.manual_seed(0)
    actor = make_actor(method, 7, NAMES)
    obs, _ = random_inputs(5, 3)
    probs_by_name = {n: torch.softmax(torch.randn(5, 7), -1) for n in NAMES}
    kset = KnowledgeSet(knowledge_policy(n)(lambda o, p=p: p.numpy()) for n, p in
                        reversed(probs_by_name.items()))
    know = torch.from_numpy(kset(obs.numpy(), 7)).transpose(0, 1)
    probs, _, _ = actor(obs, know)
    state = actor.state_dict()
    for perm in ([2, 0, 1], [1, 2, 0], [2, 1, 0]):
        permuted = make_actor(method, 7, [NAMES[i] for i in perm])
        assert permuted.knowledge_names == kset.names == sorted(NAMES)
        permuted.load_state_dict(state)
        probs2, _, _ = permuted(obs, know)
        torch.testing.assert_close(probs, probs2)


def test_an_actor_refuses_a_knowledge_set_of_other_names():
    actor = make_actor("kian", 7, NAMES)
    actor.check_knowledge_set(list(reversed(NAMES)))  # the same names: fine
    with pytest.raises(ValueError, match=r"missing \['open_the_door'\].*unknown to the actor "
                                         r"\['do_not_hit_walls'\]"):
        actor.check_knowledge_set(["go_to_the_goal", "pick_up_the_key", "do_not_hit_walls"])
    with pytest.raises(ValueError, match="more than once"):
        make_actor("kian", 7, ["go_to_the_goal", "go_to_the_goal"])


def test_adding_removing_freezing_leave_other_weight_logits_unchanged():
    torch.manual_seed(0)
    actor = make_actor("kian", 7, NAMES)
    obs, know = random_inputs(8, 3)
    _, _, ex = actor(obs, know)
    keys_before = {n: p.detach().clone() for n, p in actor.knowledge_keys.items()}

    actor.add_knowledge("do_not_hit_walls")
    assert actor.knowledge_names == sorted(NAMES + ["do_not_hit_walls"])
    know4 = torch.cat([know[:, :0], torch.full((8, 1, 7), 1 / 7), know], 1)  # do_not... sorts first
    _, _, ex4 = actor(obs, know4)
    # inner is column 0; the new policy is column 1; the old ones keep their logits
    torch.testing.assert_close(ex4["w"][:, [0, 2, 3, 4]], ex["w"])
    for n, k in keys_before.items():
        torch.testing.assert_close(actor.knowledge_keys[n], k)

    actor.remove_knowledge("do_not_hit_walls")
    _, _, ex3 = actor(obs, know)
    torch.testing.assert_close(ex3["w"], ex["w"])

    actor.freeze_knowledge("open_the_door")
    probs, value, _ = actor(obs, know)
    (probs[:, 2].log().sum() + value.sum()).backward()
    assert actor.knowledge_keys["open_the_door"].grad is None
    assert actor.knowledge_keys["pick_up_the_key"].grad is not None


def test_inner_weight_cap_of_cosine_weights():
    # cosines lie in [-1, 1]: the inner weight is at most e^2 / (e^2 + K)
    actor = make_actor("kian", 7, NAMES)
    with torch.no_grad():
        actor.knowledge_keys["inner"].copy_(torch.ones(8))
        for n in NAMES:
            actor.knowledge_keys[n].copy_(-torch.ones(8))
    hidden = torch.zeros(1, 64)
    with torch.no_grad():
        actor.query.weight.zero_()
        actor.query.bias.copy_(torch.ones(8))
    _, w_hat, _ = actor.attention(hidden)
    e2 = np.exp(2.0)
    assert w_hat[0, 0].item() == pytest.approx(e2 / (e2 + 3), rel=1e-5)


def test_wrong_knowledge_shape_is_a_clear_error():
    actor = make_actor("kian", 7, NAMES)
    obs, know = random_inputs(2, 2)
    with pytest.raises(ValueError, match=r"expects knowledge of shape \(2, 3, 7\)"):
        actor(obs, know)


def test_reuse_keys_copies_and_freezes_by_name():
    torch.manual_seed(0)
    src = make_actor("kian", 7, ["open_the_door", "pick_up_the_key"])
    dst = make_actor("kian", 7, ["go_to_the_goal", "open_the_unlocked_door", "pick_up_the_key"])
    before = dst.knowledge_keys["go_to_the_goal"].detach().clone()
    dst.reuse_keys(src, {"open_the_unlocked_door": "open_the_door", "pick_up_the_key": "pick_up_the_key"})
    torch.testing.assert_close(dst.knowledge_keys["open_the_unlocked_door"], src.knowledge_keys["open_the_door"])
    assert not dst.knowledge_keys["pick_up_the_key"].requires_grad
    assert dst.knowledge_keys["go_to_the_goal"].requires_grad
    torch.testing.assert_close(dst.knowledge_keys["go_to_the_goal"], before)
    with pytest.raises(ValueError, match="cannot map"):
        dst.reuse_keys(src, {"go_to_the_goal": "nope"})
