"""Episode bookkeeping of PPO: EpisodeLog's running mean and PPO.record, scripted."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from kgrl_min.actors import make_actor
from kgrl_min.knowledge import KnowledgeSet
from kgrl_min.ppo import PPO, EpisodeLog, PPOConfig


def test_running_mean_is_nan_until_window_episodes_ended():
    log = EpisodeLog(window=3)
    log.add(1.0, 10)
    log.add(0.5, 20)
    s = log.summary()
    assert all(math.isnan(s[k]) for k in ("return_mean", "return_std", "episode_len"))
    log.add(0.0, 30)
    assert log.summary()["return_mean"] == pytest.approx(0.5)  # exactly window episodes


def test_running_mean_uses_the_last_window_when_few_ended():
    log = EpisodeLog(window=3)
    for r, n in [(1.0, 1), (2.0, 2), (3.0, 3), (4.0, 4)]:
        log.add(r, n)
    log.summary()
    log.add(10.0, 10)  # one episode since the last summary: the mean is over the last 3
    s = log.summary()
    assert s["return_mean"] == pytest.approx(np.mean([3.0, 4.0, 10.0]))
    assert s["return_std"] == pytest.approx(np.std([3.0, 4.0, 10.0]))
    assert s["episode_len"] == pytest.approx(np.mean([3, 4, 10]))


def test_running_mean_uses_every_episode_of_the_update_when_many_ended():
    log = EpisodeLog(window=2)
    log.add(100.0, 100)
    log.summary()
    for r in [1.0, 2.0, 3.0, 4.0, 5.0]:  # five episodes in this update, window 2
        log.add(r, int(r))
    s = log.summary()
    assert s["return_mean"] == pytest.approx(3.0)
    assert s["episode_len"] == pytest.approx(3.0)
    # the count restarts: the next summary with no new episode falls back to the window
    assert log.summary()["return_mean"] == pytest.approx(4.5)


class ScriptedEnvs:
    """The vector-env interface PPO.collect uses, replaying chosen rewards and ends."""

    def __init__(self, n, rewards, terms, truncs):
        self.slices = [slice(0, n)]
        self.obs = np.zeros((n, 7, 7, 3), np.uint8)
        self.script = list(zip(rewards, terms, truncs))
        self.actions = []

    def step_async(self, g, actions):
        self.actions.append(np.array(actions))

    def step_wait(self, g):
        r, te, tr = self.script.pop(0)
        return self.obs, np.array(r, np.float32), np.array(te, bool), np.array(tr, bool)

    def close(self):
        pass


# 3 envs x 6 steps (two rollouts of 3): env 0 ends twice (term, then trunc), env 1 ends
# once with reward at the end, env 2 never ends within the script
REWARDS = [
    [0.5, 0.0, 0.1],
    [0.25, 0.0, 0.1],
    [0.0, 0.0, 0.1],
    [1.0, 0.0, 0.1],
    [0.0, 0.75, 0.1],
    [0.5, 0.0, 0.1],
]
TERMS = [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 0]]
TRUNCS = [[0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0]]


def expected_episodes():
    """Returns and lengths of the scripted episodes, in the order they end."""
    ret, length, out = [0.0] * 3, [0] * 3, []
    for r, te, tr in zip(REWARDS, TERMS, TRUNCS):
        for i in range(3):
            ret[i] += r[i]
            length[i] += 1
            if te[i] or tr[i]:
                out.append((ret[i], length[i]))
                ret[i], length[i] = 0.0, 0
    return out, ret, length


def test_record_books_episodes_and_resets_at_done():
    torch.manual_seed(0)
    cfg = PPOConfig(n_envs=3, n_steps=3)
    algo = PPO("MiniGrid-Empty-5x5-v0", make_actor("ppo", 7), KnowledgeSet(), cfg)
    algo.close()
    algo.envs = ScriptedEnvs(3, REWARDS, TERMS, TRUNCS)
    algo.obs = algo.envs.obs.copy()
    for half in range(2):
        algo.collect()
        rows = slice(3 * half, 3 * half + 3)
        torch.testing.assert_close(algo.buf.rewards, torch.tensor(REWARDS[rows]))
        done = np.array(TERMS[rows]) | np.array(TRUNCS[rows])  # terminated or truncated
        torch.testing.assert_close(
            algo.buf.dones, torch.tensor(done, dtype=torch.float32)
        )
    episodes, open_ret, open_len = expected_episodes()
    assert algo.episodes.returns == pytest.approx([r for r, _ in episodes])
    assert algo.episodes.lengths == [n for _, n in episodes]
    np.testing.assert_allclose(
        algo.ep_return, open_ret, rtol=1e-6
    )  # episodes still running
    np.testing.assert_array_equal(algo.ep_len, open_len)
    assert algo.frames == 18


def test_collect_stores_what_the_actor_did_and_returns_gae():
    # log pi_old(a|s), V_old(s) and the knowledge of each step land in the rollout
    # buffer
    from kgrl_min.knowledge import knowledge_policy
    from kgrl_min.ppo import gae

    @knowledge_policy("leans_left")
    def leans_left(obs):
        out = np.full((len(obs), 7), 0.1, np.float32)
        out[:, 0] = 0.4
        return out

    torch.manual_seed(0)
    cfg = PPOConfig(n_envs=3, n_steps=3, bc_coef=0.1, gamma=0.9, gae_lambda=0.8)
    actor = make_actor("ppo", 7)
    algo = PPO("MiniGrid-Empty-5x5-v0", actor, KnowledgeSet([leans_left]), cfg)
    algo.close()
    algo.envs = ScriptedEnvs(3, REWARDS, TERMS, TRUNCS)
    algo.envs.obs[1, 2, 3] = (2, 5, 0)  # envs see different views
    algo.obs = algo.envs.obs.copy()
    adv, ret = algo.collect()
    b = algo.buf
    with torch.no_grad():
        probs, value, _ = actor(torch.from_numpy(algo.envs.obs), None)
    for t in range(3):
        assert torch.equal(b.obs[t], torch.from_numpy(algo.envs.obs))
        torch.testing.assert_close(
            b.logprobs[t], probs[torch.arange(3), b.actions[t]].log()
        )
        torch.testing.assert_close(b.values[t], value)
        torch.testing.assert_close(
            b.knowledge[t, :, 0], torch.from_numpy(leans_left(b.obs[t]))
        )
    sent = np.stack(algo.envs.actions)
    np.testing.assert_array_equal(
        sent, b.actions.numpy()
    )  # the sampled actions were stepped
    exp_adv, exp_ret = gae(b.rewards, b.values, b.dones, value, 0.9, 0.8)
    torch.testing.assert_close(adv, exp_adv)
    torch.testing.assert_close(ret, exp_ret)


def test_collect_reports_the_mean_attention_weights():
    # weights_sum is the mean of w_hat over the rollout's frames (the CSV's w_ columns)
    from kgrl_min.knowledge import knowledge_for

    torch.manual_seed(0)
    kset = knowledge_for("MiniGrid-Empty-5x5-v0")
    actor = make_actor("kian", 7, kset.names)
    algo = PPO("MiniGrid-Empty-5x5-v0", actor, kset, PPOConfig(n_envs=3, n_steps=3))
    algo.close()
    algo.envs = ScriptedEnvs(3, REWARDS, TERMS, TRUNCS)
    algo.obs = algo.envs.obs.copy()
    algo.collect()
    obs = algo.envs.obs
    know = torch.from_numpy(kset(obs, 7)).transpose(0, 1)
    with torch.no_grad():
        w_hat = actor(torch.from_numpy(obs), know)[2]["w_hat"]
    torch.testing.assert_close(algo.weights_sum, w_hat.mean(0))  # same view every step
    plain = PPO(
        "MiniGrid-Empty-5x5-v0",
        make_actor("ppo", 7),
        KnowledgeSet(),
        PPOConfig(n_envs=3, n_steps=3),
    )
    plain.close()
    plain.envs = ScriptedEnvs(3, REWARDS, TERMS, TRUNCS)
    plain.collect()
    assert plain.weights_sum is None  # no attention, no weights
