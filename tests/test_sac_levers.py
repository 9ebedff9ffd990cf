"""The CPU budget's levers of SAC + HER: input normalisation and the update ratio.

Normalisation: the actor and both critics read ``(clip(x) - mean) / std`` with the
running statistics of every network input seen so far (each stored observation with its
desired goal and with the goal achieved next), the programs read the raw observation,
and a saved agent carries the statistics. The ratio: ``n_envs * gradient_steps`` updates
after every ``train_every``-th lockstep.
"""
import numpy as np
import pytest
import torch

from kgrl_min.actors import make_continuous_actor
from kgrl_min.checkpoint import load_fetch_actor, save_fetch_agent
from kgrl_min.configs import preset_config
from kgrl_min.evaluation import evaluate_policy
from kgrl_min.knowledge import knowledge_for
from kgrl_min.nets import InputNorm
from kgrl_min.normalizer import RunningNormalizer
from kgrl_min.sac import SAC

ENV = "FetchReach-v4"


def agent_for(method="kian", **over):
    over = {"hidden": (16, 16), "batch_size": 16, "learning_starts": 60,
            "buffer_size": 2000, **over}
    cfg = preset_config("tutorial", ENV, method, **over)
    kset = knowledge_for(ENV, None) if method != "sac" else knowledge_for(ENV, [])
    actor = make_continuous_actor(method, 13, 4, kset.names, kset.stds, hidden=cfg.hidden)
    return SAC(ENV, actor, kset, cfg, seed=3)


def test_input_norm_matches_the_numpy_normaliser():
    rng = np.random.default_rng(0)
    rows = rng.normal(3.0, [0.001, 1.0, 50.0], (500, 3))
    n = RunningNormalizer(3)
    n.update(rows)
    m = InputNorm(3)
    x = rng.normal(3.0, [0.001, 1.0, 50.0], (7, 3)) * 2
    assert torch.equal(m(torch.tensor(x, dtype=torch.float32)),
                       torch.tensor(x, dtype=torch.float32).clamp(-200, 200).clamp(-5, 5))
    m.set_stats(n)
    got = m(torch.tensor(x, dtype=torch.float32)).numpy()
    assert np.allclose(got, n(x), atol=1e-5)
    assert np.abs(got).max() <= 5.0 and (n.std[0] == n.eps)  # the std floor acted


def test_statistics_are_those_of_the_stored_inputs_and_reach_every_network():
    agent = agent_for(normalize=True)
    agent.run(150)  # 3 episodes of 50 steps, updates from step 60
    b = agent.buffer
    o = b.obs[:3, :-1].reshape(-1, b.obs.shape[-1])
    ref = RunningNormalizer(13)
    for ep in range(3):  # one episode per batch (n_envs 1), in the order they ended
        oe = b.obs[ep, :-1]
        ref.update(np.concatenate([oe, b.goal[ep]], 1))
        ref.update(np.concatenate([oe, b.ag[ep, 1:]], 1))
    assert agent.norm.count == 2 * len(o) == ref.count
    assert np.array_equal(agent.norm.sum, ref.sum)
    for net in (agent.actor, agent.critic, agent.critic_target):
        assert torch.equal(net.obs_norm.mean, torch.from_numpy(ref.mean).float())
        assert torch.equal(net.obs_norm.std, torch.from_numpy(ref.std).float())
    # the programs read the raw observation: the same knowledge tensor with or without
    flat = np.concatenate([b.obs[0, :5], b.goal[0, :5]], 1)
    assert torch.equal(agent.knowledge(flat), agent_for().knowledge(flat))
    agent.close()


def test_a_saved_agent_carries_its_statistics(tmp_path):
    agent = agent_for(normalize=True)
    agent.run(100)
    path = tmp_path / "model.safetensors"
    save_fetch_agent(path, agent, {"method": "kian", "env": ENV})
    actor, meta = load_fetch_actor(path)
    assert meta["actor_kwargs"]["normalize"] is True
    assert torch.equal(actor.obs_norm.mean, agent.actor.obs_norm.mean)
    a = evaluate_policy(agent.actor, agent.kset, ENV, 2, seed=5)
    b = evaluate_policy(actor, agent.kset, ENV, 2, seed=5)
    assert np.array_equal(a[0], b[0])
    agent.close()


def test_an_actor_that_normalises_needs_the_flag():
    actor = make_continuous_actor("sac", 13, 4, normalize=True)
    cfg = preset_config("tutorial", ENV, "sac", hidden=(16, 16))
    with pytest.raises(ValueError, match="--sac-normalize"):
        SAC(ENV, actor, knowledge_for(ENV, []), cfg)


@pytest.mark.parametrize("n_envs, gradient_steps, train_every", [(1, 1, 1), (1, 2, 5),
                                                                  (2, 1, 3)])
def test_updates_per_env_step(n_envs, gradient_steps, train_every):
    agent = agent_for("sac", n_envs=n_envs, gradient_steps=gradient_steps,
                      train_every=train_every, learning_starts=0)
    agent.run(300)
    # updates start once a batch of episodes (50 locksteps) is in the buffer
    rounds = sum(1 for k in range(50, agent.steps // n_envs + 1) if k % train_every == 0)
    assert agent.updates == rounds * n_envs * gradient_steps > 0
    agent.close()


# --- the collapse study's two options (hypotheses 7d, 7e) ------------------------------
def test_cosine_weight_logits_are_bounded_and_saved(tmp_path):
    actor = make_continuous_actor("kian", 13, 4, ["a", "b"], hidden=(8,),
                                  weight_logits="cosine", temperature=0.5)
    with torch.no_grad():
        for p in actor.query.parameters():
            p.mul_(100.0)  # huge queries: dot products would saturate the softmax
        w, log_w_hat = actor.attention(torch.randn(64, 13))
    assert w.abs().max() <= 1 / 0.5 + 1e-5
    # the smallest weight is bounded below: e^(-2/c) / (1 + K) of the largest at most
    w_hat = log_w_hat.exp()
    assert (w_hat.min(1).values / w_hat.max(1).values).min() >= np.exp(-4.0) - 1e-6
    assert actor.extra_config()["weight_logits"] == "cosine"
    with pytest.raises(ValueError, match="weight_logits"):
        make_continuous_actor("kian", 13, 4, ["a"], weight_logits="sine")


def test_detached_inner_keeps_the_choice_q_off_the_inner_policy():
    """With the option, Q of the chosen action moves the weights only; the inner policy
    follows its own SAC loss: its gradient is that loss's plus the entropy term's."""
    torch.manual_seed(0)
    agent = agent_for(choice_gradient="detached-inner")
    agent.run(100)  # some updates have run, all finite
    assert agent.updates > 0
    obs = torch.randn(32, 13)
    know = torch.randn(32, 1, 4).clamp(-1, 1)
    actor = agent.actor
    a, logp, ex = actor(obs, know)
    cand = torch.cat([ex["candidates"][:, :1].detach(), ex["candidates"][:, 1:]], 1)
    a_det = (ex["choice_onehot"][..., None] * cand).sum(1)
    q = agent.critic(obs, a_det, detach_params=True).min(0).values.mean()
    grads = torch.autograd.grad(q, list(actor.inner_actor.parameters()) +
                                list(actor.query.parameters()), allow_unused=True)
    n_inner = len(list(actor.inner_actor.parameters()))
    assert all(g is None or not g.abs().any() for g in grads[:n_inner])
    assert any(g is not None and g.abs().any() for g in grads[n_inner:])
    agent.close()


def test_the_options_refuse_actors_they_do_not_fit():
    cfg = preset_config("tutorial", ENV, "sac", hidden=(16, 16),
                        weight_logits="cosine")
    with pytest.raises(ValueError, match="--sac-weight-logits"):
        SAC(ENV, make_continuous_actor("sac", 13, 4), knowledge_for(ENV, []), cfg)
    with pytest.raises(ValueError, match="weight_logits"):
        preset_config("tutorial", ENV, "kian", weight_logits="sine").validate()


def test_random_eps_swaps_in_uniform_actions_and_only_when_asked():
    """``random_eps`` replaces a share of the policy's training actions by uniform ones
    (the HER work's epsilon-random exploration); at 0 the exploration generator is not
    drawn from after warm-up, so runs without it keep their bits."""
    def after_warmup(eps, steps=50):
        agent = agent_for("sac", learning_starts=0, random_eps=eps)
        agent.actor_opt = None  # no updates: only what is acted and stored
        before = agent.rng.bit_generator.state
        seen = []
        for _ in range(steps):
            agent.step()
            seen.append(agent.buffer.act[agent._slots, agent._t - 1].copy())
        return agent, before, np.concatenate(seen)

    agent, before, _ = after_warmup(0.0)
    assert agent.rng.bit_generator.state == before
    _, _, uniform = after_warmup(1.0)
    _, _, policy = after_warmup(0.0)
    assert np.abs(uniform).max() <= 1.0
    assert not np.allclose(uniform, policy)
    # a uniform draw on [-1, 1]^4 has std 1/sqrt(3); the untrained tanh-Gaussian actor's
    # actions are not spread like that
    assert abs(uniform.std() - 1 / np.sqrt(3)) < 0.1
    with pytest.raises(ValueError, match="random_eps must be between 0 and 1"):
        preset_config("tutorial", ENV, "sac", random_eps=1.5).validate()
