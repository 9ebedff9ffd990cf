"""PPO.update against its formula, term by term, on a hand-made rollout.

The actor is a lookup table (one row of logits and one value per state), so every loss
term is a known function of numbers the test chose: ratios on both sides of the clip
range, a value prediction inside and outside the value clip, advantages different from
returns. The reference loss below is written in the per-case form of the PPO paper (A >=
0: min(r, 1 + eps), A < 0: max(r, 1 - eps)), not in the library's min-of-two-products
form, and the update it implies (gradient, norm clip, optimiser step) is applied to a
copy of the table.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from kgrl_min.actors.base import ActorCritic
from kgrl_min.knowledge import KnowledgeSet, knowledge_policy
from kgrl_min.ppo import PPO, PPOConfig

ENV = "MiniGrid-Empty-5x5-v0"
T, N, A = 4, 2, 7
S = T * N  # one table state per rollout sample
#: ratios pi/pi_old: both sides of 1 +- 0.2, inside it, and inside 1 +- 0.2 but outside
#: 1 +- 0.1
RATIOS = torch.tensor([0.5, 0.85, 1.0, 1.15, 1.5, 0.5, 0.85, 1.5])
ADV = torch.tensor([1.0, 0.7, 0.3, 0.9, 1.2, -0.8, -0.6, -1.1])
RET = torch.tensor([1.0, -1.0, 0.4, 0.25, -0.2, 0.9, -0.5, 0.05])
OLD_V = torch.tensor([0.0, 0.0, 0.3, 0.1, -0.4, 0.5, 0.0, 0.2])
#: current values: 0.5 and 0.45 away from the old ones (clipped), the rest inside the
#: clip range
NEW_V = torch.tensor([0.5, 0.5, 0.35, 0.0, 0.05, 0.4, -0.1, 0.1])
ACTIONS = torch.tensor([0, 1, 2, 3, 4, 5, 6, 0])


class TableActor(ActorCritic):
    """pi(.|s) = softmax(logits[s]), V(s) = v[s]; s is the view's first byte."""

    uses_knowledge = False

    def __init__(self, seed=0):
        super().__init__(A, [])
        del self.encoder, self.critic  # only the table is learned
        g = torch.Generator().manual_seed(seed)
        self.logits = torch.nn.Parameter(torch.randn(S, A, generator=g))
        self.v = torch.nn.Parameter(NEW_V.clone())

    def state(self, obs):
        return obs[:, 0, 0, 0].long()

    def value(self, obs):
        return self.v[self.state(obs)]

    def forward(self, obs, knowledge=None):
        s = self.state(obs)
        return torch.softmax(self.logits[s], -1), self.v[s], {}


def make_ppo(cfg, kset=None, seed=0):
    actor = TableActor(seed)
    algo = PPO(ENV, actor, kset or KnowledgeSet(), cfg)
    algo.close()  # the env is never stepped: the rollout is written by hand
    b = algo.buf
    b.obs.zero_()
    b.obs[..., 0, 0, 0] = torch.arange(S, dtype=torch.uint8).reshape(T, N)
    b.actions.copy_(ACTIONS.reshape(T, N))
    with torch.no_grad():
        logp_now = torch.log_softmax(actor.logits, -1)[torch.arange(S), ACTIONS]
    b.logprobs.copy_(
        (logp_now - RATIOS.log()).reshape(T, N)
    )  # so that pi / pi_old = RATIOS
    b.values.copy_(OLD_V.reshape(T, N))
    return algo


def reference_losses(logits, v, old_logp, idx, cfg, know=None):
    """Loss terms of one minibatch ``idx`` of the table, straight from the PPO paper."""
    logp_all = torch.log_softmax(logits[idx], -1)
    p = logp_all.exp()
    logp = logp_all[torch.arange(len(idx)), ACTIONS[idx]]
    r, adv = (logp - old_logp[idx]).exp(), ADV[idx]
    # per-case form of the clipped surrogate
    surrogate = torch.where(
        adv >= 0,
        torch.minimum(r, torch.tensor(1 + cfg.clip)) * adv,
        torch.maximum(r, torch.tensor(1 - cfg.clip)) * adv,
    )
    policy_loss = -surrogate.mean()
    old_v, ret = OLD_V[idx], RET[idx]
    v_clip = torch.clamp(v[idx], old_v - cfg.clip, old_v + cfg.clip)
    value_loss = torch.maximum((v[idx] - ret) ** 2, (v_clip - ret) ** 2).mean()
    entropy = -(p * logp_all).sum(-1).mean()
    total = policy_loss - cfg.ent_coef * entropy + cfg.vf_coef * value_loss
    if know is not None:  # KL(pi_G || pi), pi_G the mean of the programs
        pi_g = know[idx].mean(1)
        total = (
            total
            + cfg.bc_coef * (torch.xlogy(pi_g, pi_g) - pi_g * logp_all).sum(-1).mean()
        )
    return total, policy_loss, value_loss, entropy


def reference_update(actor, cfg, optimizer, know=None, seed=0):
    """Apply cfg.epochs x minibatches of the reference loss to a copy of the table."""
    ref = copy.deepcopy(actor)
    params = [ref.logits, ref.v]
    opt = optimizer(params)
    with torch.no_grad():  # pi_old: the table before the update
        old_logp = (
            torch.log_softmax(ref.logits, -1)[torch.arange(S), ACTIONS] - RATIOS.log()
        )
    torch.manual_seed(seed)
    stats = []
    for _ in range(cfg.epochs):
        perm = torch.randperm(S)
        for start in range(0, S, cfg.batch_size):
            idx = perm[start : start + cfg.batch_size]
            total, pl, vl, ent = reference_losses(
                ref.logits, ref.v, old_logp, idx, cfg, know
            )
            opt.zero_grad()
            total.backward()
            norm = torch.sqrt(sum((q.grad**2).sum() for q in params))
            scale = min(1.0, cfg.max_grad_norm / (float(norm) + 1e-6))
            for q in params:
                q.grad.mul_(scale)
            opt.step()
            stats.append((pl.item(), vl.item(), ent.item(), float(norm)))
    return ref, np.array(stats)


def sgd(lr):
    return lambda params: torch.optim.SGD(params, lr=lr)


def run_update(cfg, optimizer=None, kset=None, know=None, seed=0):
    algo = make_ppo(cfg, kset)
    if know is not None:
        algo.buf.knowledge.copy_(know.reshape(T, N, *know.shape[1:]))
    ref, ref_stats = reference_update(
        algo.actor,
        cfg,
        optimizer or (lambda p: torch.optim.Adam(p, lr=cfg.lr, eps=cfg.adam_eps)),
        know,
        seed,
    )
    if (
        optimizer is not None
    ):  # plain SGD shows the raw (clipped) gradient, not its sign
        algo.optimizer = optimizer(list(algo.actor.parameters()))
    torch.manual_seed(seed)
    stats = algo.update(ADV.reshape(T, N), RET.reshape(T, N))
    return algo.actor, ref, stats, ref_stats


def test_policy_value_and_entropy_terms_match_the_formula():
    # one epoch, one minibatch: the reported terms are the loss at the chosen numbers
    cfg = PPOConfig(n_envs=N, n_steps=T, epochs=1, batch_size=S)
    _, _, stats, ref_stats = run_update(cfg)
    pl, vl, ent, _ = ref_stats[0]
    assert stats["policy_loss"] == pytest.approx(pl, abs=1e-6)
    assert stats["value_loss"] == pytest.approx(vl, abs=1e-6)
    assert stats["entropy"] == pytest.approx(ent, abs=1e-6)


def test_ratio_clip_both_sides_and_not_a_fixed_range():
    # by hand, sample by sample: A > 0 caps r at 1 + clip, A < 0 floors it at 1 - clip
    by_hand = {
        0.2: [
            0.5,
            0.85 * 0.7,
            0.3,
            1.15 * 0.9,
            1.2 * 1.2,
            0.8 * -0.8,
            0.85 * -0.6,
            1.5 * -1.1,
        ],
        0.3: [
            0.5,
            0.85 * 0.7,
            0.3,
            1.15 * 0.9,
            1.3 * 1.2,
            0.7 * -0.8,
            0.85 * -0.6,
            1.5 * -1.1,
        ],
    }
    for clip, surrogate in by_hand.items():
        cfg = PPOConfig(n_envs=N, n_steps=T, epochs=1, batch_size=S, clip=clip)
        _, _, stats, ref_stats = run_update(cfg)
        assert ref_stats[0][0] == pytest.approx(-np.mean(surrogate), abs=1e-6)
        assert stats["policy_loss"] == pytest.approx(-np.mean(surrogate), abs=1e-6), (
            f"clip {clip}"
        )


def test_value_clip_takes_the_larger_error():
    cfg = PPOConfig(n_envs=N, n_steps=T, epochs=1, batch_size=S)
    _, _, stats, ref_stats = run_update(cfg)
    plain = ((NEW_V - RET) ** 2).mean().item()
    clipped = ((OLD_V + (NEW_V - OLD_V).clamp(-0.2, 0.2) - RET) ** 2).mean().item()
    assert stats["value_loss"] == pytest.approx(ref_stats[0][1], abs=1e-6)
    assert (
        stats["value_loss"] > max(plain, clipped) + 1e-3
    )  # per sample max, not either one


@pytest.mark.parametrize(
    "ent_coef,max_grad_norm", [(0.01, 1e9), (0.3, 1e9), (0.01, 0.05)]
)
def test_sgd_step_is_the_gradient_of_the_formula(ent_coef, max_grad_norm):
    # entropy sign, advantage / return roles and the gradient-norm clip all show in the
    # step
    cfg = PPOConfig(
        n_envs=N,
        n_steps=T,
        epochs=1,
        batch_size=S,
        lr=0.1,
        ent_coef=ent_coef,
        max_grad_norm=max_grad_norm,
    )
    actor, ref, _, ref_stats = run_update(cfg, sgd(cfg.lr))
    if max_grad_norm < 1:
        assert ref_stats[0][3] > 2 * max_grad_norm  # the clip is active
    torch.testing.assert_close(actor.logits, ref.logits, atol=1e-6, rtol=0)
    torch.testing.assert_close(actor.v, ref.v, atol=1e-6, rtol=0)


def test_entropy_bonus_raises_the_entropy():
    # with no advantage and no value error, the only force is the entropy bonus
    cfg = PPOConfig(n_envs=N, n_steps=T, epochs=1, batch_size=S, lr=0.5, vf_coef=0.0)
    algo = make_ppo(cfg)
    algo.optimizer = torch.optim.SGD(list(algo.actor.parameters()), lr=cfg.lr)
    before = algo.actor(algo.buf.obs.reshape(S, 7, 7, 3))[0]
    algo.update(torch.zeros(T, N), torch.zeros(T, N))
    after = algo.actor(algo.buf.obs.reshape(S, 7, 7, 3))[0]
    h = lambda p: -(p * p.log()).sum(-1)  # noqa: E731
    assert (h(after) > h(before)).all()


def test_epochs_and_minibatches_follow_the_formula():
    cfg = PPOConfig(
        n_envs=N, n_steps=T, epochs=2, batch_size=3, lr=0.1, max_grad_norm=1e9
    )
    actor, ref, stats, ref_stats = run_update(cfg, sgd(cfg.lr), seed=7)
    assert len(ref_stats) == 6  # 2 epochs x batches of 3, 3, 2
    torch.testing.assert_close(actor.logits, ref.logits, atol=1e-6, rtol=0)
    torch.testing.assert_close(actor.v, ref.v, atol=1e-6, rtol=0)
    assert stats["policy_loss"] == pytest.approx(ref_stats[:, 0].mean(), abs=1e-6)
    assert stats["value_loss"] == pytest.approx(ref_stats[:, 1].mean(), abs=1e-6)


def test_adam_step_uses_the_configured_lr_and_eps():
    cfg = PPOConfig(
        n_envs=N,
        n_steps=T,
        epochs=1,
        batch_size=S,
        lr=0.03,
        adam_eps=1e-3,
        max_grad_norm=1e9,
    )
    actor, ref, _, _ = run_update(cfg)
    moved = (actor.logits - TableActor(0).logits).abs().max()
    assert 0.01 < moved <= 0.03 + 1e-6  # an Adam first step moves each weight by < lr
    torch.testing.assert_close(actor.logits, ref.logits, atol=1e-6, rtol=0)
    torch.testing.assert_close(actor.v, ref.v, atol=1e-6, rtol=0)


def test_bc_term_is_kl_from_the_programs_mixture():
    @knowledge_policy("fixed")
    def fixed(obs):
        return np.full((len(obs), A), 1.0 / A, np.float32)

    g = torch.Generator().manual_seed(1)
    know = torch.softmax(3 * torch.randn(S, 2, A, generator=g), -1)
    know[0, 0] = torch.nn.functional.one_hot(
        torch.tensor(2), A
    ).float()  # zeros in pi_G's rows
    kset = KnowledgeSet([fixed, knowledge_policy("other")(fixed.fn)])
    cfg = PPOConfig(
        n_envs=N,
        n_steps=T,
        epochs=1,
        batch_size=S,
        lr=0.1,
        bc_coef=0.5,
        max_grad_norm=1e9,
    )
    actor, ref, _, _ = run_update(cfg, sgd(cfg.lr), kset, know)
    torch.testing.assert_close(actor.logits, ref.logits, atol=1e-6, rtol=0)
    # the BC term pulls pi toward pi_G: compared with no BC, the step differs
    plain, ref_plain, _, _ = run_update(
        PPOConfig(
            n_envs=N, n_steps=T, epochs=1, batch_size=S, lr=0.1, max_grad_norm=1e9
        ),
        sgd(0.1),
    )
    assert (actor.logits - plain.logits).abs().max() > 1e-3


def test_an_actor_that_does_not_learn_is_left_alone():
    from kgrl_min.actors import make_actor
    from kgrl_min.knowledge import knowledge_for

    kset = knowledge_for("MiniGrid-Empty-5x5-v0")
    algo = PPO(
        ENV, make_actor("bc", A, kset.names), kset, PPOConfig(n_envs=N, n_steps=T)
    )
    algo.close()
    assert (
        algo.optimizer is None
        and algo.update(torch.zeros(T, N), torch.zeros(T, N)) == {}
    )


def test_sample_inverts_the_cdf_of_unnormalised_rows():
    from kgrl_min.ppo import sample

    torch.manual_seed(0)
    weights = torch.tensor([[0.0, 2.0, 0.0, 5.0, 3.0, 0.0, 0.0]])  # sums to 10
    draws = sample(weights.repeat(20_000, 1))
    freq = torch.bincount(draws, minlength=7).float() / len(draws)
    torch.testing.assert_close(freq, weights[0] / 10, atol=0.015, rtol=0)
