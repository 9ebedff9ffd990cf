import numpy as np
import pytest
import torch

from kgrl_min.ppo import PPO, PPOConfig, gae, train
from kgrl_min.actors import make_actor
from kgrl_min.knowledge import knowledge_for


def test_gae_matches_direct_sum():
    g = torch.Generator().manual_seed(0)
    T, N, gamma, lam = 9, 3, 0.9, 0.8
    rewards = torch.rand(T, N, generator=g)
    values = torch.rand(T, N, generator=g)
    dones = (torch.rand(T, N, generator=g) < 0.25).float()
    last = torch.rand(N, generator=g)
    adv, ret = gae(rewards, values, dones, last, gamma, lam)
    vals = torch.cat([values, last[None]])
    for n in range(N):
        for t in range(T):
            # A_t = sum_l (gamma lam)^l delta_{t+l}, stopped after the step that ends the episode
            total, coef = 0.0, 1.0
            for s in range(t, T):
                delta = rewards[s, n] + gamma * vals[s + 1, n] * (1 - dones[s, n]) - values[s, n]
                total += coef * delta
                if dones[s, n]:
                    break
                coef *= gamma * lam
            assert abs(adv[t, n].item() - float(total)) < 1e-5
    torch.testing.assert_close(ret, adv + values)


def first_update(seed):
    cfg = PPOConfig(n_envs=4, n_steps=32, batch_size=64)
    torch.manual_seed(seed)
    kset = knowledge_for("MiniGrid-DoorKey-5x5-v0")
    actor = make_actor("kian", 7, kset.names)
    algo = PPO("MiniGrid-DoorKey-5x5-v0", actor, kset, cfg, seed)
    adv, ret = algo.collect()
    stats = algo.update(adv, ret)
    algo.close()
    return algo.buf.actions.clone(), stats, {k: v.clone() for k, v in actor.state_dict().items()}


def test_same_seed_same_first_update():
    a1, s1, w1 = first_update(3)
    a2, s2, w2 = first_update(3)
    a3, _, _ = first_update(4)
    assert torch.equal(a1, a2) and s1 == s2
    for k in w1:
        assert torch.equal(w1[k], w2[k]), k
    assert not torch.equal(a1, a3)


def test_update_changes_weights_and_bc_does_not_learn(tmp_path):
    cfg = PPOConfig(n_envs=4, n_steps=32, batch_size=64)
    for method, changes in [("ppo", True), ("bc", False)]:
        torch.manual_seed(0)
        actor = make_actor(method, 7, knowledge_for("MiniGrid-DoorKey-5x5-v0").names)
        before = {k: v.clone() for k, v in actor.state_dict().items()}
        _, hist, _ = train("MiniGrid-DoorKey-5x5-v0", method, 128, 0, cfg=cfg, progress=False, actor=actor,
                           metrics_path=tmp_path / f"{method}.csv")
        changed = any(not torch.equal(before[k], v) for k, v in actor.state_dict().items())
        assert changed == changes
        assert (tmp_path / f"{method}.csv").read_text().splitlines()[0].startswith("update,frames")


def test_kian_learns_empty_5x5_quickly():
    # a real learning check, small enough for CI: the goal program makes Empty-Random easy
    _, hist, _ = train("MiniGrid-Empty-Random-5x5-v0", "kian", 8192, seed=0, progress=False)
    assert np.isfinite(hist[-1]["return_mean"]) and hist[-1]["return_mean"] > 0.6


def test_pipelined_envs_give_the_same_rollout_as_in_process():
    rollouts = []
    for pipeline in (False, True):
        cfg = PPOConfig(n_envs=6, n_steps=40, pipeline=pipeline, env_groups=2)
        torch.manual_seed(5)
        kset = knowledge_for("MiniGrid-DoorKey-5x5-v0")
        actor = make_actor("kian", 7, kset.names)
        algo = PPO("MiniGrid-DoorKey-5x5-v0", actor, kset, cfg, seed=5)
        adv, _ = algo.collect()
        algo.close()
        rollouts.append((algo.buf.obs.clone(), algo.buf.actions.clone(), algo.buf.rewards.clone(), algo.buf.dones.clone(), adv))
    for a, b in zip(*rollouts):
        assert torch.equal(a, b)


@pytest.mark.parametrize("pipeline", [False, True])
def test_gymnasium_sync_vector_env_matches_grouped_envs(pipeline):
    # the lean stepping reproduces Gymnasium's seeding (copy i gets seed + i) and same-step autoreset
    from kgrl_min.envs import make_vec_env
    from kgrl_min.vec import GroupedVectorEnv

    ref = make_vec_env("MiniGrid-DoorKey-5x5-v0", 5, seed=11)
    obs_ref, _ = ref.reset(seed=11)
    grouped = GroupedVectorEnv("MiniGrid-DoorKey-5x5-v0", 5, seed=11, n_groups=2, pipeline=pipeline)
    obs = grouped.reset().copy()
    assert np.array_equal(obs_ref, obs)
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(400):  # long enough for episodes to end and reset (truncation at 250 steps)
        a = rng.integers(0, 7, 5)
        o_ref, r_ref, te_ref, tr_ref, _ = ref.step(a)
        for g, sl in enumerate(grouped.slices):
            grouped.step_async(g, a[sl])
        parts = [grouped.step_wait(g) for g in range(2)]
        assert np.array_equal(np.concatenate([p[0] for p in parts]), o_ref)
        assert np.array_equal(np.concatenate([p[1] for p in parts]), r_ref)
        assert np.array_equal(np.concatenate([p[2] for p in parts]), te_ref)
        assert np.array_equal(np.concatenate([p[3] for p in parts]), tr_ref)
        dones += int((te_ref | tr_ref).sum())
    assert dones >= 5
    grouped.close()
    ref.close()


def test_sample_follows_the_distribution():
    from kgrl_min.ppo import sample

    torch.manual_seed(0)
    probs = torch.tensor([[0.0, 0.2, 0.0, 0.5, 0.3, 0.0, 0.0]]).repeat(40_000, 1)
    freq = torch.bincount(sample(probs), minlength=7).float() / len(probs)
    torch.testing.assert_close(freq, probs[0], atol=0.01, rtol=0)
    assert freq[[0, 2, 5, 6]].sum() == 0


def test_knowledge_memo_gives_the_sets_arrays():
    from kgrl_min.knowledge import KnowledgeSet, knowledge_policy
    from kgrl_min.knowledge.minigrid import KnowledgeMemo
    from kgrl_min.vec import GroupedVectorEnv

    kset = knowledge_for("MiniGrid-KeyCorridorS3R2-v0", None, 7)
    memo = KnowledgeMemo(kset, 7, max_views=300)  # small: the reset path is taken too
    envs = GroupedVectorEnv("MiniGrid-KeyCorridorS3R2-v0", 8, 0)
    obs, rng = envs.reset(), np.random.default_rng(0)
    try:
        for _ in range(400):  # obs is the env's buffer, overwritten in place every step
            got = memo(obs)
            want = kset(obs, 7)
            assert got.dtype == want.dtype and np.array_equal(got, want)
            envs.step_async(0, rng.integers(0, 7, 8))
            obs = envs.step_wait(0)[0]
    finally:
        envs.close()
    assert 0 < len(memo.rows) <= 300

    calls = []

    @knowledge_policy("counts_calls")
    def counts_calls(obs):  # not a MiniGrid program: may keep state, never remembered
        calls.append(len(obs))
        return np.full((len(obs), 7), 1 / 7, np.float32)

    plain = KnowledgeMemo(KnowledgeSet([counts_calls]), 7)
    view = np.zeros((4, 7, 7, 3), np.uint8)
    plain(view), plain(view)
    assert calls == [4, 4]
