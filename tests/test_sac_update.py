"""SAC.update against its formulas on a hand-made batch: critic target and loss, actor
loss, BC term, temperature step, Polyak target update.

The actor is a small deterministic stand-in (a = tanh(obs W [+ knowledge]), log pi = obs
. c - |a|^2), so the test knows a' and log pi(a'|s') without sampling; the replay buffer
is replaced by one that returns the chosen batch. The optimisers are swapped for plain
SGD, so each parameter's step is -lr times the gradient of the formula the test writes
out itself.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from kgrl_min.actors.continuous import ContinuousActor, KIANActor
from kgrl_min.knowledge import FunctionPolicy, KnowledgeSet
from kgrl_min.sac import SAC, SACConfig

ENV = "FetchReach-v4"
OBS, ACT, B = 13, 4, 5


class StubActor(ContinuousActor):
    def __init__(self, names=(), uses_knowledge=False, seed=0):
        super().__init__(OBS, ACT, names, [0.3] * len(names), hidden=(4,))
        self.uses_knowledge = uses_knowledge
        g = torch.Generator().manual_seed(seed)
        self.W = torch.nn.Parameter(0.3 * torch.randn(OBS, ACT, generator=g))
        self.c = torch.nn.Parameter(0.3 * torch.randn(OBS, generator=g))

    def forward(self, obs, knowledge=None, greedy=False):
        pre = obs @ self.W
        if self.uses_knowledge:
            pre = pre + knowledge.sum(1)
        a = torch.tanh(pre)
        return a, obs @ self.c - (a * a).sum(-1), {"mean_action": torch.tanh(pre + 0.1)}


class FixedBatch:
    """Stands in for the HER buffer: always the same chosen transitions."""

    def __init__(self, seed=0):
        rng = np.random.default_rng(seed)
        self.batch = {
            "obs": rng.normal(size=(B, OBS)).astype(np.float32),
            "next_obs": rng.normal(size=(B, OBS)).astype(np.float32),
            "action": rng.uniform(-1, 1, (B, ACT)).astype(np.float32),
            "reward": np.array([-1.0, 0.0, -1.0, -1.0, 0.0], np.float32),
        }

    def sample(self, batch):
        assert batch == B
        return self.batch


def program(obs):
    return 0.5 * np.tanh(
        obs[:, :ACT]
    )  # depends on the state: s and s' get different means


class StubKIAN(KIANActor):
    """A deterministic KIAN stand-in: a_in = tanh(obs W), w_hat = softmax(obs V), the
    choice is the argmax with a straight-through gradient (as the Gumbel one has)."""

    def __init__(self, names, seed=0):
        super().__init__(OBS, ACT, names, [0.3] * len(names), hidden=(4,))
        g = torch.Generator().manual_seed(seed)
        self.W = torch.nn.Parameter(0.3 * torch.randn(OBS, ACT, generator=g))
        self.V = torch.nn.Parameter(0.5 * torch.randn(OBS, 1 + len(names), generator=g))
        self.c = torch.nn.Parameter(0.3 * torch.randn(OBS, generator=g))

    def forward(self, obs, knowledge, greedy=False):
        w_hat = torch.softmax(obs @ self.V, -1)
        hard = torch.nn.functional.one_hot(w_hat.argmax(-1), w_hat.shape[1])
        choice = hard + w_hat - w_hat.detach()
        cand = torch.cat([torch.tanh(obs @ self.W)[:, None], knowledge], 1)
        a = (choice[..., None] * cand).sum(1)
        logp = obs @ self.c + torch.log(w_hat).sum(-1)
        return a, logp, {"w_hat": w_hat, "candidates": cand}


def actor_params(actor):
    return [actor.W, actor.c] + ([actor.V] if hasattr(actor, "V") else [])


def make_agent(cfg, actor, kset=None, optimiser="sgd", init_log_alpha=None):
    torch.manual_seed(0)
    agent = SAC(ENV, actor, kset or KnowledgeSet(), cfg)
    agent.close()
    agent.buffer = FixedBatch()
    with torch.no_grad():  # a target that differs from the online critic
        for p in agent.critic_target.parameters():
            p.add_(0.1 * torch.randn_like(p))
        if init_log_alpha is not None:
            agent.log_alpha.fill_(init_log_alpha)
    if optimiser == "sgd":
        agent.critic_opt = torch.optim.SGD(agent.critic.parameters(), lr=cfg.lr)
        agent.actor_opt = torch.optim.SGD(actor_params(actor), lr=cfg.lr)
        agent.alpha_opt = torch.optim.SGD([agent.log_alpha], lr=cfg.lr)
    return agent


def cfg_for(**kw):
    return SACConfig(
        hidden=(6,), batch_size=B, lr=0.05, gamma=0.9, tau=0.2, init_alpha=0.5, **kw
    )


def reference_step(agent, cfg, know_fn=None):
    """One update from the formulas, on copies: the new parameters and the losses."""
    b = agent.buffer.batch
    obs, next_obs = torch.from_numpy(b["obs"]), torch.from_numpy(b["next_obs"])
    action, reward = torch.from_numpy(b["action"]), torch.from_numpy(b["reward"])
    know = next_know = None
    if know_fn is not None:
        know = torch.from_numpy(know_fn(b["obs"]))
        next_know = torch.from_numpy(know_fn(b["next_obs"]))
    actor, critic = copy.deepcopy(agent.actor), copy.deepcopy(agent.critic)
    target = copy.deepcopy(agent.critic_target)
    log_alpha = agent.log_alpha.detach().clone()
    alpha = log_alpha.exp()

    with torch.no_grad():
        a2, logp2, _ = actor(next_obs, next_know)
        q1_next, q2_next = target(next_obs, a2)
        y = reward + cfg.gamma * (torch.minimum(q1_next, q2_next) - alpha * logp2)
    q1, q2 = critic(obs, action)
    critic_loss = 0.5 * ((q1 - y) ** 2).mean() + 0.5 * ((q2 - y) ** 2).mean()
    grads = torch.autograd.grad(critic_loss, list(critic.parameters()))
    with torch.no_grad():
        for p, g in zip(critic.parameters(), grads):
            p.sub_(cfg.lr * g)

    a, logp, extras = actor(obs, know)
    if cfg.choice_gradient == "expected":  # sum_e w_hat_e min_i Q_i(s, a_e)
        q_e = [torch.minimum(*critic(obs, extras["candidates"][:, e]))
               for e in range(extras["candidates"].shape[1])]
        q_pi = (extras["w_hat"] * torch.stack(q_e, 1)).sum(1)
    else:
        q1_pi, q2_pi = critic(obs, a)
        q_pi = torch.minimum(q1_pi, q2_pi)
    actor_loss = (alpha * logp - q_pi).mean()
    if cfg.bc_coef > 0:
        bc = ((extras["mean_action"] - know.mean(1)) ** 2).sum(-1).mean()
        actor_loss = actor_loss + cfg.bc_coef * bc
    params = actor_params(actor)
    grads = torch.autograd.grad(actor_loss, params)
    with torch.no_grad():
        for p, g in zip(params, grads):
            p.sub_(cfg.lr * g)

    # d/d log_alpha of -log_alpha (log pi + target entropy), target entropy = -d_a
    new_log_alpha = log_alpha + cfg.lr * (logp.detach().mean() - ACT)
    new_target = [
        t + cfg.tau * (c - t) for t, c in zip(target.parameters(), critic.parameters())
    ]
    return {
        "actor": actor,
        "critic": critic,
        "target": new_target,
        "log_alpha": new_log_alpha,
        "critic_loss": critic_loss.item(),
        "actor_loss": actor_loss.item(),
        "entropy": -logp.mean().item(),
    }


def check_against_reference(agent, ref):
    stats = agent.pop_stats()
    assert stats["critic_loss"] == pytest.approx(ref["critic_loss"], rel=1e-5)
    assert stats["actor_loss"] == pytest.approx(ref["actor_loss"], rel=1e-5)
    assert stats["entropy"] == pytest.approx(ref["entropy"], rel=1e-5)
    for mine, theirs in zip(agent.critic.parameters(), ref["critic"].parameters()):
        torch.testing.assert_close(mine, theirs, atol=1e-6, rtol=1e-5)
    for mine, theirs in zip(actor_params(agent.actor), actor_params(ref["actor"])):
        torch.testing.assert_close(mine, theirs, atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(
        agent.log_alpha.detach(), ref["log_alpha"], atol=1e-6, rtol=1e-5
    )
    assert stats["alpha"] == pytest.approx(float(ref["log_alpha"].exp()), rel=1e-5)
    for mine, theirs in zip(agent.critic_target.parameters(), ref["target"]):
        torch.testing.assert_close(mine, theirs, atol=1e-6, rtol=1e-5)


def test_one_update_follows_the_sac_formulas():
    cfg = cfg_for()
    agent = make_agent(cfg, StubActor())
    assert agent.target_entropy == -ACT
    assert agent.log_alpha.exp().item() == pytest.approx(
        cfg.init_alpha
    )  # alpha, not log alpha
    ref = reference_step(agent, cfg)
    agent.update()
    assert agent.updates == 1
    check_against_reference(agent, ref)


def test_twin_minimum_matters_on_this_batch():
    # the check above would not see min vs max unless the two critics disagree here
    agent = make_agent(cfg_for(), StubActor())
    b = agent.buffer.batch
    q = agent.critic_target(torch.from_numpy(b["next_obs"]), torch.zeros(B, ACT))
    assert (q[0] - q[1]).abs().min() > 1e-3


def program2(obs):
    return -0.3 * np.ones((len(obs), ACT), np.float32)


def both_programs(obs):
    return np.stack([program(obs), program2(obs)], 1)  # (B, K, d_a) in name order


def test_update_with_knowledge_and_bc_term_follows_the_formulas():
    # knowledge means of s for the actor loss, of s' for the critic target, BC toward
    # their mean
    kset = KnowledgeSet(
        [
            FunctionPolicy("g", program, kind="gaussian", std=0.3),
            FunctionPolicy("h", program2, kind="gaussian", std=0.3),
        ]
    )
    cfg = cfg_for(bc_coef=0.7)
    agent = make_agent(cfg, StubActor(["g", "h"], uses_knowledge=True), kset)
    ref = reference_step(agent, cfg, both_programs)
    agent.update()
    check_against_reference(agent, ref)


@pytest.mark.parametrize("logp_scale,alpha_rises", [(5.0, True), (0.0, False)])
def test_temperature_moves_toward_the_target_entropy(logp_scale, alpha_rises):
    # entropy -log pi below the target -d_a -> alpha grows; above it -> alpha shrinks
    # (with
    # log pi near 0 the entropy is above -d_a but below +d_a: a flipped target shows)
    actor = StubActor()
    agent = make_agent(cfg_for(), actor, optimiser="adam", init_log_alpha=0.0)
    b = agent.buffer.batch
    with torch.no_grad():
        obs = torch.from_numpy(b["obs"])
        # log pi = obs . c - |a|^2 = logp_scale * ACT + O(1) on every sample
        actor.c.copy_(
            torch.linalg.lstsq(obs, torch.full((B,), logp_scale * ACT)).solution
        )
        logp = actor(obs)[1]
    assert (logp > ACT).all() if alpha_rises else (logp.abs() < ACT).all()
    agent.update()
    assert (agent.log_alpha.item() > 0) == alpha_rises


def test_twin_q_is_two_separate_relu_mlps():
    from kgrl_min.nets import TwinQ

    torch.manual_seed(0)
    q = TwinQ(OBS, ACT, (6, 5))
    obs, act = torch.randn(3, OBS), torch.randn(3, ACT)
    out = q(obs, act)
    for i in range(2):
        h = torch.cat([obs, act], -1)
        for layer, (w, b) in enumerate(zip(q.weights, q.biases)):
            h = h @ w[i] + b[i, 0]
            if layer < len(q.weights) - 1:
                h = torch.relu(h)
        torch.testing.assert_close(out[i], h[:, 0])
    assert not torch.allclose(out[0], out[1])  # independent initialisations


def test_step_warm_up_updates_and_episode_bookkeeping():
    # random actions (the agent's own rng) before learning_starts, then one update per
    # step
    # once an episode is in the buffer; returns reset with each episode
    cfg = SACConfig(hidden=(6,), batch_size=8, learning_starts=60, eval_every=0)
    torch.manual_seed(0)
    agent = SAC(ENV, StubActor(), KnowledgeSet(), cfg, seed=3)
    rng = np.random.default_rng(3 + 1)
    ended = [agent.step() for _ in range(100)]
    agent.close()
    assert [i for i, e in enumerate(ended) if e] == [49, 99]  # 50-step episodes
    assert agent.steps == 100 and agent.updates == 100 - 60 + 1  # steps 60..100 update
    warm = rng.uniform(-1.0, 1.0, (61, ACT)).astype(np.float32)
    np.testing.assert_array_equal(
        agent.buffer.act[0], warm[:50]
    )  # episode 1: all random
    np.testing.assert_array_equal(agent.buffer.act[1, :10], warm[50:60])
    assert not np.allclose(agent.buffer.act[1, 10], warm[60])  # step 60: the actor acts
    assert agent.buffer.n_transitions == 100
    r = agent.episode_returns
    assert (
        len(r) == 2
        and all(-50 <= x <= 0 for x in r)
        and len(agent.episode_success) == 2
    )


def test_her_sample_on_a_hand_built_buffer():
    # achieved goal = the step index, desired goal never reached: a relabelled
    # transition is a
    # success exactly when its goal is the achieved goal right after the step (future_t
    # = t + 1)
    from kgrl_min.her import HerReplayBuffer

    T = 5

    def reward(ag, goal, info):
        return -(np.abs(ag - goal)[:, 0] > 0.25).astype(np.float32)

    buf = HerReplayBuffer(3 * T, T, 2, 1, 1, reward, n_sampled_goal=4, seed=0)
    for e in range(2):
        slots = buf.start_episodes(1)
        for t in range(T):
            obs = {
                "observation": np.array([[e, t]], np.float32),
                "achieved_goal": np.array([[t]], np.float32),
                "desired_goal": np.array([[10.0 + e]], np.float32),
            }
            buf.store(slots, t, obs, np.array([[t / 10]], np.float32))
        buf.finish(
            slots,
            {
                "observation": np.array([[e, T]], np.float32),
                "achieved_goal": np.array([[T]], np.float32),
            },
        )
    b = buf.sample(4000)
    t, ep, rel = b["t"], b["episode"], b["relabelled"]
    np.testing.assert_array_equal(b["next_achieved_goal"][:, 0], t + 1)
    np.testing.assert_array_equal(b["obs"][:, :2], np.stack([ep, t], 1))
    np.testing.assert_array_equal(b["next_obs"][:, :2], np.stack([ep, t + 1], 1))
    np.testing.assert_allclose(b["action"][:, 0], t / 10, rtol=1e-6)
    np.testing.assert_array_equal(b["goal"][~rel, 0], 10.0 + ep[~rel])
    np.testing.assert_array_equal(b["goal"][rel, 0], b["future_t"][rel])
    assert (b["future_t"][rel] > t[rel]).all() and (b["future_t"][rel] <= T).all()
    expected = np.where(rel & (b["future_t"] == t + 1), 0.0, -1.0)
    np.testing.assert_array_equal(b["reward"], expected)
    assert (expected == 0).sum() > 200  # successes do occur
    np.testing.assert_array_equal(b["obs"][:, 2], b["goal"][:, 0])
    np.testing.assert_array_equal(b["next_obs"][:, 2], b["goal"][:, 0])


def test_run_takes_exactly_the_steps_asked_for():
    cfg = SACConfig(hidden=(6,), batch_size=8, learning_starts=1000, eval_every=0)
    agent = SAC(ENV, StubActor(), KnowledgeSet(), cfg)
    agent.run(7)
    assert agent.steps == 7
    agent.run(3)
    assert agent.steps == 10 and agent.updates == 0
    agent.close()


def test_no_update_before_the_first_episode_is_in_the_buffer():
    # learning_starts below the 50-step horizon: updates wait for a finished episode
    cfg = SACConfig(hidden=(6,), batch_size=8, learning_starts=10, eval_every=0)
    agent = SAC(ENV, StubActor(), KnowledgeSet(), cfg)
    agent.run(49)
    assert agent.updates == 0 and agent.buffer.n_transitions == 0
    agent.run(1)
    assert agent.updates == 1 and agent.buffer.n_transitions == 50
    agent.close()


def test_twin_q_init_is_that_of_nn_linear():
    from kgrl_min.nets import TwinQ

    torch.manual_seed(0)
    q = TwinQ(OBS, ACT, (64, 32))
    for w, b in zip(q.weights, q.biases):
        bound = 1 / np.sqrt(w.shape[1])  # U(-1/sqrt(fan_in), 1/sqrt(fan_in))
        for p in (w, b):
            assert p.abs().max() <= bound
            if p.numel() >= 32:  # enough draws to see both ends of the interval
                assert p.min() < -bound / 2 and p.max() > bound / 2


def test_presets_and_the_paper_slide_learning_rate():
    from kgrl_min.configs import BC_COEF, preset_config

    assert preset_config("paper", "FetchSlide-v4", "sac").lr == 4e-4  # App. B
    assert preset_config("paper", "FetchPush-v4", "sac").lr == 5e-4
    tut = preset_config("tutorial", "FetchSlide-v4", "sac_bc", batch_size=64)
    assert (tut.lr, tut.hidden, tut.batch_size, tut.bc_coef) == (
        1e-3,
        (256,) * 3,
        64,
        BC_COEF,
    )
    with pytest.raises(ValueError, match="unknown preset 'fast'"):
        preset_config("fast", "FetchPush-v4", "sac")


def two_programs():
    return KnowledgeSet(
        [
            FunctionPolicy("g", program, kind="gaussian", std=0.3),
            FunctionPolicy("h", program2, kind="gaussian", std=0.3),
        ]
    )


@pytest.mark.parametrize("choice_gradient", ["straight-through", "expected"])
def test_kian_update_follows_its_choice_gradient(choice_gradient):
    # "expected": the actor loss scores every candidate (a_in and each program's mean)
    # by the twin-minimum Q and weights them by w_hat; straight-through: Q at the
    # chosen action only, its gradient reaching w_hat through the one-hot's soft part
    cfg = cfg_for(choice_gradient=choice_gradient)
    agent = make_agent(cfg, StubKIAN(["g", "h"]), two_programs())
    ref = reference_step(agent, cfg, both_programs)
    agent.update()
    check_against_reference(agent, ref)


def test_the_two_choice_gradients_move_the_weights_differently():
    # the test above could not tell the two apart if they gave the same step here
    steps = {}
    for cg in ("straight-through", "expected"):
        agent = make_agent(cfg_for(choice_gradient=cg), StubKIAN(["g", "h"]), two_programs())
        agent.update()
        steps[cg] = agent.actor.V.detach().clone()
    assert (steps["expected"] - steps["straight-through"]).abs().max() > 1e-4


def test_choice_gradient_is_checked():
    with pytest.raises(ValueError, match="--sac-choice-gradient must be one of"):
        SACConfig(choice_gradient="exact").validate(lambda n: "--sac-" + n.replace("_", "-"))
    with pytest.raises(ValueError, match="applies to KIAN.*StubActor"):
        SAC(ENV, StubActor(), KnowledgeSet(), cfg_for(choice_gradient="expected"))
