"""Boundary cases of the actors and the knowledge checks that the formula tests do not
reach: a zero query, a temperature other than 1, the simplex tolerance at its edge,
Fetch's "near" at exactly eps, the straight-through gradient's direction, and A2T's -d_a
log w_in."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from kgrl_min.actors import KIANActorCritic, cosine_weights, make_actor
from kgrl_min.actors.continuous import (
    A2TActor,
    gaussian_log_prob,
    gaussian_log_prob_at_mean,
    gumbel_choice,
    make_continuous_actor,
    tanh_log_det,
)
from kgrl_min.knowledge import (
    KnowledgeError,
    KnowledgeSet,
    knowledge_policy,
    validate_output,
)
from kgrl_min.knowledge.fetch import EPS, FetchProgram

NAMES = ["go_to_the_goal", "open_the_door"]


# --- discrete KIAN --------------------------------------------------------------------
def test_zero_query_gives_zero_cosines_not_nan():
    keys = torch.tensor([[1.0, 0.0], [0.0, 2.0]])
    w, norms = cosine_weights(torch.zeros(2, 2), keys)
    assert torch.equal(w, torch.zeros(2, 2)) and torch.equal(norms, torch.zeros(2, 2))
    # a zero key too, beside a normal query
    w, _ = cosine_weights(
        torch.tensor([[3.0, 4.0]]), torch.tensor([[0.0, 0.0], [0.0, 1.0]])
    )
    torch.testing.assert_close(w, torch.tensor([[0.0, 0.8]]))


def test_kian_with_a_zero_query_fuses_uniform_weights_and_flat_programs():
    actor = make_actor("kian", 7, NAMES)
    with torch.no_grad():
        actor.query.weight.zero_()
        actor.query.bias.zero_()
    obs = torch.zeros(3, 7, 7, 3, dtype=torch.uint8)
    know = torch.nn.functional.one_hot(
        torch.tensor([[0, 1], [2, 3], [4, 5]]), 7
    ).float()
    probs, _, ex = actor(obs, know)
    torch.testing.assert_close(ex["w_hat"], torch.full((3, 3), 1 / 3))
    # beta = ||Phi|| ||k|| = 0: softmax(0 * pi_g) is uniform, whatever the program says
    expected = ex["inner_probs"] / 3 + 2 / 3 * torch.full((3, 7), 1 / 7)
    torch.testing.assert_close(probs, expected)


@pytest.mark.parametrize("fusion", ["modified", "naive"])
def test_kian_forward_by_hand(fusion):
    # eq. 6 weights, eq. 7 betas ||Phi|| ||k_j|| of the *knowledge* keys, eq. 5 / eq. 3
    # fusion
    torch.manual_seed(1)
    actor = KIANActorCritic(7, NAMES, fusion=fusion)
    obs = torch.randint(0, 6, (4, 7, 7, 3), dtype=torch.uint8)
    know = torch.softmax(2 * torch.randn(4, 2, 7), -1)
    probs, value, ex = actor(obs, know)
    z = actor.encoder(obs)
    hidden = actor.inner_hidden(z)
    q, keys = actor.query(hidden), actor.keys_matrix()
    w_hat = torch.softmax(
        q @ keys.T / (q.norm(dim=1, keepdim=True) * keys.norm(dim=1)), -1
    )
    inner = torch.softmax(actor.inner_logits(hidden), -1)
    expected = w_hat[:, :1] * inner
    for j, name in enumerate(NAMES):
        beta = q.norm(dim=1, keepdim=True) * actor.knowledge_keys[name].norm()
        pi_g = (
            torch.softmax(beta * know[:, j], -1) if fusion == "modified" else know[:, j]
        )
        expected = expected + w_hat[:, 1 + j : 2 + j] * pi_g
    torch.testing.assert_close(probs, expected)
    torch.testing.assert_close(value, actor.critic(z)[:, 0])
    torch.testing.assert_close(ex["inner_probs"], inner)


def test_reuse_keys_by_default_copies_every_shared_name():
    torch.manual_seed(0)
    src = make_actor("kian", 7, ["a", "b"])
    dst = make_actor("kian", 7, ["b", "c"])
    c_before = dst.knowledge_keys["c"].detach().clone()
    dst.reuse_keys(src)
    torch.testing.assert_close(dst.knowledge_keys["b"], src.knowledge_keys["b"])
    assert not dst.knowledge_keys["b"].requires_grad
    torch.testing.assert_close(dst.knowledge_keys["c"], c_before)
    assert dst.knowledge_keys["c"].requires_grad


@pytest.mark.parametrize("temperature", [0.5, 2.0, 4.0])
def test_temperature_divides_the_cosines(temperature):
    torch.manual_seed(0)
    actor = KIANActorCritic(7, NAMES, temperature=temperature)
    hidden = torch.randn(4, 64)
    w, w_hat, _ = actor.attention(hidden)
    q = actor.query(hidden)
    keys = actor.keys_matrix()
    cos = torch.stack(
        [torch.nn.functional.cosine_similarity(q, k[None], dim=-1) for k in keys], 1
    )
    torch.testing.assert_close(w, cos)
    torch.testing.assert_close(w_hat, torch.softmax(cos / temperature, -1))
    assert actor.extra_config()["temperature"] == temperature


# --- knowledge validation -------------------------------------------------------------
def row_summing_to(total, n=7):
    row = np.full((1, n), 1.0 / n)
    row[0, 0] += total - 1.0
    return row


@pytest.mark.parametrize(
    "off,ok", [(0.5, True), (0.9, True), (1.1, False), (3.0, False)]
)
def test_simplex_tolerance_boundary(off, ok):
    # rows may miss 1 by at most 1e-5 per action (float32 programs over many actions);
    # the
    # documented number, not the module's constant, so that a loosened constant shows
    total = 1.0 + off * 1e-5 * 7
    policy = knowledge_policy("p")(lambda obs: row_summing_to(total))
    for check in (
        lambda: validate_output(policy, policy(None), 1, 7),
        lambda: KnowledgeSet([policy])(np.zeros((1, 7, 7, 3), np.uint8), 7),
    ):
        if ok:
            check()
        else:
            with pytest.raises(KnowledgeError, match="'p' returned a row that sums to"):
                check()
    low = knowledge_policy("q")(
        lambda obs: row_summing_to(2.0 - total)
    )  # short of 1 as well
    if not ok:
        with pytest.raises(KnowledgeError, match="sums to"):
            validate_output(low, low(None), 1, 7)


def test_rows_summing_to_1_1_are_rejected():
    policy = knowledge_policy("loose")(lambda obs: row_summing_to(1.1))
    with pytest.raises(KnowledgeError, match="'loose' returned a row that sums to 1.1"):
        KnowledgeSet([policy])(np.zeros((2, 7, 7, 3), np.uint8)[:1], 7)


def test_zero_probabilities_are_fine_negative_ones_are_not():
    one_hot = knowledge_policy("one_hot")(lambda obs: np.eye(7)[[3]])
    validate_output(one_hot, one_hot(None), 1, 7)
    tiny_negative = knowledge_policy("neg")(
        lambda obs: np.eye(7)[[3]] * (1 + 1e-7) - 1e-7 * np.eye(7)[[0]]
    )
    with pytest.raises(KnowledgeError, match="'neg' returned negative"):
        validate_output(tiny_negative, tiny_negative(None), 1, 7)


@pytest.mark.parametrize(
    "bad,message",
    [
        (np.full(7, 0.2), "sums to 1.4"),
        (np.array([-0.1, 1.1, 0, 0, 0, 0, 0]), "negative"),
        (np.full(7, np.nan), "NaN or inf"),
    ],
)
def test_error_names_the_first_bad_row(bad, message):
    rows = np.stack([np.eye(7)[0], bad, bad, np.eye(7)[1]])
    policy = knowledge_policy("p")(lambda obs: rows)
    with pytest.raises(KnowledgeError, match=f"{message}.*row 1|row 1.*{message}"):
        KnowledgeSet([policy])(np.zeros((4, 7, 7, 3), np.uint8), 7)


def test_set_membership_and_lookup_by_name():
    d = knowledge_policy("d")(lambda obs: np.eye(4)[[0]])
    kset = KnowledgeSet([d])
    assert "d" in kset and "e" not in kset and kset["d"] is d
    with pytest.raises(
        KnowledgeError, match=r"no knowledge policy named 'e' in \['d'\]"
    ):
        kset["e"]


def test_a_set_may_not_mix_kinds():
    d = knowledge_policy("d")(lambda obs: np.eye(4)[[0]])
    g = knowledge_policy("g", kind="gaussian")(lambda obs: np.zeros((1, 4)))
    with pytest.raises(
        KnowledgeError, match=r"mixes policy kinds \['discrete', 'gaussian'\]"
    ):
        KnowledgeSet([d, g])


def test_unknown_policy_kind_is_named():
    policy = knowledge_policy("odd", kind="beta")(lambda obs: np.zeros((1, 4)))
    with pytest.raises(KnowledgeError, match="'odd' has unknown kind 'beta'"):
        validate_output(policy, policy(None), 1, 4)
    with pytest.raises(KnowledgeError, match=r"unknown policy kind\(s\) \['beta'\]"):
        KnowledgeSet([policy])


# --- Fetch programs -------------------------------------------------------------------
def push_obs(gripper, obj, goal=(1.3, 0.75, 0.42)):
    obs = np.zeros((1, 28), np.float32)
    obs[0, 0:3], obs[0, 3:6], obs[0, -3:] = gripper, obj, goal
    return obs


def test_near_is_strictly_less_than_eps():
    gripper = np.zeros(3, np.float32)
    at_eps = push_obs(gripper, [EPS, 0.0, 0.0])
    assert np.linalg.norm(at_eps[0, 3:6] - at_eps[0, 0:3]) == np.float32(
        EPS
    )  # exactly eps
    to_obj = FetchProgram("move_forward_to_the_object", "push")(at_eps)[0]
    to_goal = FetchProgram("move_forward_to_the_goal", "push")(at_eps)[0]
    assert (
        to_obj[0] > 0 and to_obj[3] == 1.0
    )  # not near: still approaching, gripper open
    assert np.all(to_goal == 0)
    inside = push_obs(gripper, [np.nextafter(np.float32(EPS), np.float32(0)), 0.0, 0.0])
    assert (
        FetchProgram("move_forward_to_the_goal", "push")(inside)[0, 3] == -1.0
    )  # near: closed
    # a custom eps is honoured
    wide = FetchProgram("move_forward_to_the_goal", "push", eps=0.25)
    assert wide(push_obs(gripper, [0.2, 0.0, 0.0]))[0, 3] == -1.0
    assert np.all(wide(push_obs(gripper, [0.25, 0.0, 0.0]))[0] == 0)


def test_slide_goal_program_at_the_goal_stays_finite():
    # full speed divides by the largest component: none when the object sits on the goal
    prog = FetchProgram("move_forward_to_the_goal", "slide")
    on_goal = prog(push_obs([1.0, 0.7, 0.4], [1.01, 0.7, 0.4], goal=(1.01, 0.7, 0.4)))[
        0
    ]
    np.testing.assert_array_equal(on_goal, [0.0, 0.0, 0.0, -1.0])


def test_fetch_programs_need_the_nine_columns_they_read():
    prog = FetchProgram("move_forward_to_the_goal", "push")
    obs = np.zeros(
        (2, 9), np.float32
    )  # gripper, object, goal: the least a program reads
    obs[:, 6:] = [0.1, 0.0, 0.0]
    assert prog(obs).shape == (2, 4)
    with pytest.raises(KnowledgeError, match=r"expects goal-conditioned Fetch"):
        prog(obs[:, :8])


def test_fetch_move_gain_and_saturation():
    prog = FetchProgram("move_forward_to_the_object", "push")
    out = prog(push_obs([1.0, 0.7, 0.4], [1.05, 0.62, 0.4]))[0]
    np.testing.assert_allclose(
        out, [0.5, -0.8, 0.0, 1.0], atol=1e-5
    )  # 10 x delta per axis
    far = prog(push_obs([1.0, 0.7, 0.4], [1.5, 0.7, 0.2]))[0]
    np.testing.assert_allclose(
        far, [1.0, 0.0, -1.0, 1.0], atol=1e-6
    )  # clipped to [-1, 1]


def test_kogun_reads_the_knowledge():
    torch.manual_seed(0)
    actor = make_actor("kogun", 7, NAMES)
    obs = torch.randint(0, 6, (3, 7, 7, 3), dtype=torch.uint8)
    know = torch.softmax(2 * torch.randn(3, 2, 7), -1)
    probs, value, _ = actor(obs, know)
    z = actor.encoder(obs)
    torch.testing.assert_close(
        probs, torch.softmax(actor.actor(torch.cat([z, know.flatten(1)], 1)), -1)
    )
    assert not torch.allclose(
        probs, actor(obs, know.flip(1))[0]
    )  # other advice, other policy


# --- continuous actors ----------------------------------------------------------------
def test_straight_through_gradient_is_that_of_the_soft_sample():
    logits = torch.randn(
        6, 4, generator=torch.Generator().manual_seed(0), requires_grad=True
    )
    c = torch.tensor([0.3, -1.0, 2.0, 0.5])
    hard = gumbel_choice(
        torch.log_softmax(logits, -1), generator=torch.Generator().manual_seed(1)
    )
    (g_hard,) = torch.autograd.grad((hard * c).sum(), logits)
    # the same noise, by hand: soft = softmax(log w_hat + Gumbel), tau = 1
    u = torch.rand(6, 4, generator=torch.Generator().manual_seed(1)).clamp(1e-10, 1.0)
    soft = torch.softmax(torch.log_softmax(logits, -1) - torch.log(-torch.log(u)), -1)
    (g_soft,) = torch.autograd.grad((soft * c).sum(), logits)
    assert torch.equal(hard, torch.nn.functional.one_hot(soft.argmax(-1), 4).float())
    torch.testing.assert_close(g_hard, g_soft)


def test_a2t_log_prob_has_the_d_a_jacobian_factor():
    torch.manual_seed(0)
    actor = A2TActor(9, 3, ["g1", "g2"], [0.3, 0.3], hidden=(8,), attention_hidden=(8,))
    obs, know = torch.randn(5, 9), torch.rand(5, 2, 3) * 2 - 1
    a, logp, ex = actor(obs, know, greedy=True)
    a_in, logp_in, _, _ = actor.inner_actor.sample(obs, greedy=True)
    w = ex["w_hat"]
    torch.testing.assert_close(a, w[:, :1] * a_in + (w[:, 1:, None] * know).sum(1))
    # a = w_in a_in + const: log pi(a) = log pi_in(a_in) - d_a log w_in
    torch.testing.assert_close(logp, logp_in - 3 * torch.log(w[:, 0]))
    with torch.no_grad():  # the floor on w_in keeps the density finite
        last = actor.attention[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([-40.0, 0.0, 0.0]))
    _, logp, _ = actor(obs, know, greedy=True)
    torch.testing.assert_close(logp, logp_in - 3 * math.log(A2TActor.W_MIN))


def test_gaussian_density_at_its_mean_and_tanh_jacobian():
    stds = torch.tensor([0.3, 1.0, 2.5])
    ref = torch.stack(
        [
            torch.distributions.Normal(torch.zeros(4), s).log_prob(torch.zeros(4)).sum()
            for s in stds
        ]
    )
    torch.testing.assert_close(gaussian_log_prob_at_mean(stds, 4), ref)
    u = torch.tensor(
        [[-3.0, -0.5, 0.0, 0.7, 4.0]], dtype=torch.float64
    )  # float64: 1 - tanh^2
    torch.testing.assert_close(
        tanh_log_det(u), torch.log(1 - torch.tanh(u) ** 2).sum(-1)
    )
    x, mu, log_std = (
        torch.tensor([[0.2, -1.0]]),
        torch.tensor([[0.0, 0.5]]),
        torch.tensor([[-1.0, 0.3]]),
    )
    ref = torch.distributions.Normal(mu, log_std.exp()).log_prob(x).sum(-1)
    torch.testing.assert_close(gaussian_log_prob(x, mu, log_std), ref)


def test_sac_actor_sample_is_reparameterised_tanh_gaussian():
    torch.manual_seed(0)
    actor = make_continuous_actor("sac", 9, 3, hidden=(8,))
    obs = torch.randn(4, 9)
    torch.manual_seed(5)
    a, logp, ex = actor(obs)
    mu, log_std = actor.inner_actor(obs)
    torch.manual_seed(5)
    u = mu + torch.randn_like(mu) * log_std.exp()
    torch.testing.assert_close(a, torch.tanh(u))
    normal = torch.distributions.Normal(mu, log_std.exp())
    torch.testing.assert_close(
        logp,
        (normal.log_prob(u) - torch.log(1 - torch.tanh(u) ** 2)).sum(-1),
        atol=1e-4,
        rtol=1e-4,
    )
    torch.testing.assert_close(ex["mean_action"], torch.tanh(mu))
    a.sum().backward()  # the sample carries gradients to the network
    assert all(p.grad is not None for p in actor.inner_actor.parameters())


def test_inner_log_std_is_clamped():
    from kgrl_min.actors.continuous import LOG_STD_MAX, LOG_STD_MIN, TanhGaussianActor

    actor = TanhGaussianActor(3, 2, hidden=(4,))
    with torch.no_grad():
        actor.head.weight.zero_()
        actor.head.bias.copy_(torch.tensor([0.0, 0.0, 50.0, -50.0]))
    mu, log_std = actor(torch.zeros(1, 3))
    assert log_std.tolist() == [[LOG_STD_MAX, LOG_STD_MIN]]


def test_continuous_bc_follows_one_program_or_their_mean():
    actor = make_continuous_actor("bc", 9, 2, ["a", "b"], [0.3, 0.3])
    know = torch.tensor([[[0.2, 0.4], [-0.6, 0.0]]]).repeat(200, 1, 1)
    a, logp, _ = actor(torch.zeros(200, 9), know, greedy=True)
    torch.testing.assert_close(a, torch.tensor([[-0.2, 0.2]]).repeat(200, 1))
    torch.manual_seed(0)
    a, _, _ = actor(torch.zeros(200, 9), know)
    first = (a == know[:, 0]).all(1)
    assert ((a == know[:, 1]).all(1) | first).all() and 0.3 < first.float().mean() < 0.7


@pytest.mark.parametrize("method", ["kian", "a2t", "kogun", "bc"])
def test_continuous_actors_check_the_knowledge_shape(method):
    actor = make_continuous_actor(method, 9, 2, ["a", "b"], [0.3, 0.3], hidden=(8,))
    with pytest.raises(
        ValueError, match=r"expects knowledge means of shape \(4, 2, 2\)"
    ):
        actor(torch.zeros(4, 9), torch.zeros(4, 1, 2))
    with pytest.raises(ValueError, match="got None"):
        actor(torch.zeros(4, 9), None)


def test_naive_log_prob_is_finite_at_a_saturated_program_action():
    # programs saturate at +-1 (Fetch's clipped moves); eq. 9 evaluates the inner tanh
    # density there, which needs atanh of a value just inside (-1, 1)
    from kgrl_min.actors.continuous import KIANActor

    torch.manual_seed(0)
    actor = KIANActor(9, 2, ["g"], [0.3], hidden=(8,), fusion="naive")
    with torch.no_grad():  # the program's weight dominates: greedy picks it
        actor.knowledge_keys["inner"].zero_()
        actor.knowledge_keys["g"].fill_(1.0)
        actor.query[-1].weight.zero_()
        actor.query[-1].bias.fill_(10.0)
    know = torch.tensor([[[1.0, -1.0]]]).repeat(3, 1, 1)
    a, logp, ex = actor(torch.randn(3, 9), know, greedy=True)
    assert torch.equal(ex["choice"], torch.ones(3, dtype=torch.long))
    assert torch.equal(a, know[:, 0]) and torch.isfinite(logp).all()
