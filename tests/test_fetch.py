"""The continuous stack: Fetch knowledge programs, KIAN's eq. 8 / eq. 9, Gumbel choice, HER, CLI."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from kgrl_min.actors.continuous import (
    CONTINUOUS_METHODS, KIANActor, kian_log_prob, gaussian_log_prob, gaussian_log_prob_at_mean, gumbel_choice,
    make_continuous_actor, mixture_log_prob, tanh_gaussian_log_prob,
)
from kgrl_min.fetch_envs import FetchBatch, goal_obs
from kgrl_min.knowledge import KnowledgeError, knowledge_for
from kgrl_min.knowledge.fetch import EPS, KNOWLEDGE_STD, FetchProgram
from kgrl_min.her import HerReplayBuffer
from kgrl_min.nets import TwinQ

torch.set_num_threads(1)


# --- knowledge programs ------------------------------------------------------------------------
def push_obs(gripper, obj, goal):
    """Goal-conditioned Push observations (B, 28) with only the fields the programs read."""
    gripper, obj, goal = (np.atleast_2d(np.asarray(x, np.float32)) for x in (gripper, obj, goal))
    obs = np.zeros((len(gripper), 28), np.float32)
    obs[:, 0:3], obs[:, 3:6], obs[:, 6:9], obs[:, -3:] = gripper, obj, obj - gripper, goal
    return obs


def test_fetch_programs_on_constructed_observations():
    kset = knowledge_for("FetchPush-v4")
    assert kset.names == ["move_forward_to_the_goal", "move_forward_to_the_object"]
    assert kset.kind == "gaussian" and np.allclose(kset.stds, KNOWLEDGE_STD)
    g = [1.3, 0.75, 0.42]
    far = push_obs([1.0, 0.7, 0.42], [1.2, 0.7, 0.42], g)        # object 20 cm ahead in x
    near = push_obs([1.2, 0.7, 0.42], [1.21, 0.7, 0.42], g)      # 1 cm < eps
    out = kset(np.concatenate([far, near]), 4)                   # (K, B, 4), validated
    to_goal, to_obj = out[0], out[1]
    # far: approach the object (+x, saturated) with the gripper open; the goal program stays
    assert np.allclose(to_obj[0], [1, 0, 0, 1]) and np.allclose(to_goal[0], 0)
    # near: push toward the goal (direction goal - object) with the gripper closed
    assert np.allclose(to_goal[1, :3], np.clip(10 * (np.array(g) - [1.21, 0.7, 0.42]), -1, 1), atol=1e-6)
    assert to_goal[1, 3] == -1 and np.allclose(to_obj[1], 0)
    # exactly at eps counts as "not near" (>= eps moves to the object)
    edge = push_obs([1.0, 0.7, 0.42], [1.0 + EPS + 1e-4, 0.7, 0.42], g)
    assert kset(edge, 4)[1, 0, 0] > 0


def test_fetch_program_variants():
    slide = FetchProgram("move_forward_to_the_goal", "slide")
    a = slide(push_obs([1.0, 0.7, 0.42], [1.01, 0.7, 0.42], [1.6, 0.9, 0.5]))[0]
    assert a[2] == 0 and np.isclose(np.abs(a[:3]).max(), 1.0)     # planar, full speed
    reach = knowledge_for("FetchReach-v4")
    assert reach.names == ["move_forward_to_the_goal"]
    obs = np.zeros((1, 13), np.float32)
    obs[0, :3], obs[0, -3:] = [1.3, 0.7, 0.5], [1.32, 0.7, 0.5]
    assert np.allclose(reach(obs, 4)[0, 0, :3], [0.2, 0, 0], atol=1e-6)
    with pytest.raises(KnowledgeError):
        FetchProgram("fly_to_the_moon", "push")
    # MiniGrid sets are unchanged
    assert knowledge_for("MiniGrid-DoorKey-5x5-v0").names == ["go_to_the_goal", "open_the_door", "pick_up_the_key"]


def test_programs_read_real_env_layout():
    envs = FetchBatch("FetchPush-v4", 2, seed=3)
    obs = envs.reset()
    flat = goal_obs(obs)
    assert flat.shape == (2, 28)
    assert np.allclose(flat[:, 6:9], flat[:, 3:6] - flat[:, 0:3], atol=1e-5)  # documented layout
    assert np.allclose(flat[:, -3:], obs["desired_goal"]) and np.allclose(flat[:, 3:6], obs["achieved_goal"])
    envs.close()


# --- eq. 8, eq. 9 and Proposition 4.4 ---------------------------------------------------------
def _random_case(gen, B=64, K=3, d=4):
    w = torch.randn(B, 1 + K, generator=gen) * 2
    log_w_hat = torch.log_softmax(w, -1)
    mu_in = torch.randn(B, d, generator=gen)
    log_std_in = torch.randn(B, d, generator=gen) * 0.5 - 0.5
    mu_g = torch.rand(B, K, d, generator=gen) * 2 - 1
    std_g = torch.rand(K, generator=gen) * 0.9 + 0.1
    return log_w_hat, mu_in, log_std_in, mu_g, std_g


def test_eq8_matches_direct_computation_and_prop44_bound():
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        log_w_hat, mu_in, log_std_in, mu_g, std_g = _random_case(gen)
        B, K, d = mu_g.shape
        w_hat = log_w_hat.exp()
        # Gaussian inner policy (Prop. 4.4 is stated for normal distributions)
        inner = torch.distributions.Normal(mu_in, log_std_in.exp())
        a_in = inner.sample()
        p_in = inner.log_prob(a_in).sum(-1).exp()
        p_g_at_mean = torch.stack([torch.distributions.Normal(mu_g[:, j], std_g[j]).log_prob(mu_g[:, j]).sum(-1).exp()
                                   for j in range(K)], 1)
        direct = w_hat[:, 0] * p_in + (w_hat[:, 1:] * p_g_at_mean).sum(1)
        ours = kian_log_prob(log_w_hat, inner.log_prob(a_in).sum(-1), gaussian_log_prob_at_mean(std_g, d)).exp()
        assert torch.allclose(ours, direct, rtol=1e-5)
        # eq. 10 at KIAN's actions = w_in pi_in(mu_in) + sum_j w_gj pi_gj(mu_gj), and eq. 8 <= it
        p_in_at_mean = inner.log_prob(mu_in).sum(-1).exp()
        bound = w_hat[:, 0] * p_in_at_mean + (w_hat[:, 1:] * p_g_at_mean).sum(1)
        assert (ours <= bound * (1 + 1e-6)).all()
        # ... with equality when the inner sample is its mean
        at_mean = kian_log_prob(log_w_hat, inner.log_prob(mu_in).sum(-1), gaussian_log_prob_at_mean(std_g, d)).exp()
        assert torch.allclose(at_mean, bound, rtol=1e-5)


def test_prop44_uniform_kl_constant():
    """App. A: KL(U(mu +- gamma) || N(mu, sigma^2)) with gamma = 1 / (2 N(mu; mu, sigma^2)) is pi / 12."""
    for sigma in (0.1, 0.5, 2.0):
        gamma = math.sqrt(2 * math.pi) * sigma / 2
        x = torch.linspace(-gamma, gamma, 200001, dtype=torch.float64)
        log_q = torch.distributions.Normal(0.0, sigma).log_prob(x)
        kl = torch.trapezoid(-math.log(2 * gamma) - log_q, x) / (2 * gamma)
        assert abs(kl.item() - math.pi / 12) < 1e-6


def test_kian_actor_log_probs_match_formulas():
    torch.manual_seed(1)
    names, stds = ["g1", "g2"], [0.3, 0.6]
    obs = torch.randn(256, 28)
    know = torch.rand(256, 2, 4) * 2 - 1
    for fusion in ("modified", "naive"):
        actor = KIANActor(28, 4, names, stds, hidden=(32, 32), fusion=fusion)
        torch.manual_seed(2)
        a, logp, ex = actor(obs, know)
        torch.manual_seed(2)  # same noise: rebuild a_in and the choice by hand
        mu, log_std = actor.inner_actor(obs)
        u = mu + torch.randn_like(mu) * log_std.exp()
        a_in = torch.tanh(u)
        _, log_w_hat = actor.attention(obs)
        choice = ex["choice"]
        expect_a = torch.where((choice == 0)[:, None], a_in, know[torch.arange(256), (choice - 1).clamp_min(0)])
        assert torch.allclose(a, expect_a, atol=1e-6)
        w_hat = log_w_hat.exp()
        inner = torch.distributions.TransformedDistribution(
            torch.distributions.Normal(mu, log_std.exp()), [torch.distributions.TanhTransform()])
        if fusion == "modified":   # eq. 8
            p_in = inner.log_prob(a_in.clamp(-1 + 1e-6, 1 - 1e-6)).sum(-1).exp()
            p_g = torch.tensor([(2 * math.pi * s * s) ** -2 for s in stds])
            direct = w_hat[:, 0] * p_in + (w_hat[:, 1:] * p_g).sum(1)
            ok = a_in.abs().max(-1).values < 0.999  # TanhTransform's inverse is imprecise near +-1
        else:                      # eq. 9 at the action taken
            p_in = inner.log_prob(a.clamp(-1 + 1e-6, 1 - 1e-6)).sum(-1).exp()
            p_g = torch.stack([torch.distributions.Normal(know[:, j], stds[j]).log_prob(a).sum(-1).exp() for j in range(2)], 1)
            direct = w_hat[:, 0] * p_in + (w_hat[:, 1:] * p_g).sum(1)
            ok = a.abs().max(-1).values < 0.999
        assert ok.sum() > 100
        assert torch.allclose(logp.exp()[ok], direct[ok], rtol=1e-3)


def test_density_helpers():
    gen = torch.Generator().manual_seed(3)
    mu, log_std = torch.randn(10, 4, generator=gen), torch.randn(10, 4, generator=gen) * 0.3
    x = torch.randn(10, 4, generator=gen)
    assert torch.allclose(gaussian_log_prob(x, mu, log_std), torch.distributions.Normal(mu, log_std.exp()).log_prob(x).sum(-1), atol=1e-5)
    a = torch.tanh(x)
    ref = torch.distributions.TransformedDistribution(torch.distributions.Normal(mu, log_std.exp()),
                                                      [torch.distributions.TanhTransform()]).log_prob(a).sum(-1)
    assert torch.allclose(tanh_gaussian_log_prob(a, mu, log_std), ref, atol=1e-3)
    lw = torch.log_softmax(torch.randn(10, 3, generator=gen), -1)
    comp = torch.randn(10, 3, generator=gen)
    assert torch.allclose(mixture_log_prob(lw, comp), (lw.exp() * comp.exp()).sum(-1).log(), atol=1e-5)


# --- Gumbel-softmax choice ----------------------------------------------------------------------
def test_gumbel_choice_frequencies_match_weights():
    w_hat = torch.tensor([0.6, 0.25, 0.1, 0.05])
    n = 40000
    log_w = torch.log(w_hat).expand(n, -1)
    gen = torch.Generator().manual_seed(0)
    choice = gumbel_choice(log_w, generator=gen)
    assert torch.all(choice.sum(-1) == 1) and torch.all((choice == 0) | (choice == 1))   # one-hot forward
    freq = choice.mean(0)
    assert torch.allclose(freq, w_hat, atol=4 * math.sqrt(0.25 / n))
    # straight-through: gradients reach the weights although the forward value is one-hot
    logits = torch.zeros(8, 3, requires_grad=True)
    (gumbel_choice(torch.log_softmax(logits, -1), generator=gen) * torch.arange(3.0)).sum().backward()
    assert logits.grad.abs().sum() > 0
    assert torch.equal(gumbel_choice(torch.log(w_hat)[None], greedy=True), torch.tensor([[1.0, 0, 0, 0]]))


def test_kian_keys_by_name():
    actor = KIANActor(13, 4, ["b", "a"], [0.3, 0.4], hidden=(16, 16))
    w_before = actor.attention(torch.ones(2, 13))[0]
    actor.add_knowledge("c", 0.5)
    w_after = actor.attention(torch.ones(2, 13))[0]
    assert torch.allclose(w_before, w_after[:, :3]) and actor.knowledge_names == ["a", "b", "c"]
    actor.remove_knowledge("a")
    assert actor.knowledge_names == ["b", "c"] and actor.knowledge_stds == [0.3, 0.5]  # b was listed with 0.3
    with pytest.raises(ValueError):
        KIANActor(13, 4, ["inner"])


@pytest.mark.parametrize("method", sorted(CONTINUOUS_METHODS))
def test_every_method_acts_in_bounds(method):
    actor = make_continuous_actor(method, 28, 4, ["g1", "g2"], [0.3, 0.3], hidden=(16, 16))
    obs, know = torch.randn(32, 28), torch.rand(32, 2, 4) * 2 - 1
    for greedy in (False, True):
        a, logp, _ = actor(obs, know, greedy)
        assert a.shape == (32, 4) and logp.shape == (32,) and torch.isfinite(logp).all()
        assert a.abs().max() <= 1.0


def test_twin_q_detached_params():
    q = TwinQ(28, 4, (16, 16))
    obs, act = torch.randn(5, 28), torch.randn(5, 4, requires_grad=True)
    out = q(obs, act, detach_params=True)
    assert out.shape == (2, 5)
    out.sum().backward()
    assert act.grad is not None and all(p.grad is None for p in q.parameters())


# --- HER ----------------------------------------------------------------------------------------
def test_her_relabelling_recomputes_rewards():
    envs = FetchBatch("FetchPush-v4", 2, seed=0)
    buf = HerReplayBuffer(10 * 50, 50, 25, 3, 4, envs.compute_reward, n_sampled_goal=4, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(2):
        obs = envs.reset()
        slots = buf.start_episodes(2)
        for t in range(50):
            # push the gripper around so that achieved goals (the object) sometimes move
            a = rng.uniform(-1, 1, (2, 4)).astype(np.float32)
            buf.store(slots, t, obs, a)
            obs, *_ = envs.step(a)
        buf.finish(slots, obs)
    b = buf.sample(4000)
    rel = b["relabelled"]
    assert abs(rel.mean() - 0.8) < 0.03                                     # k = 4: p = 4/5
    expect = envs.compute_reward(b["next_achieved_goal"], b["goal"], {})
    assert np.array_equal(b["reward"], expect)
    # relabelled goals are achieved goals of a later step of the same episode
    assert np.all(b["future_t"][rel] > b["t"][rel])
    assert np.allclose(b["goal"][rel], buf.ag[b["episode"][rel], b["future_t"][rel]])
    assert np.allclose(b["goal"][~rel], buf.goal[b["episode"][~rel], b["t"][~rel]])
    assert np.allclose(b["obs"][:, -3:], b["goal"]) and np.allclose(b["next_obs"][:, -3:], b["goal"])
    assert (b["reward"][rel] == 0).mean() > (b["reward"][~rel] == 0).mean()  # HER makes successes
    envs.close()


# --- CLI round trip -----------------------------------------------------------------------------
def test_cli_train_evaluate_round_trip(tmp_path, capsys):
    from kgrl_min.cli import evaluate, train

    out = tmp_path / "kian"
    rc = train.main(["--env", "FetchReach-v4", "--method", "kian", "--frames", "200", "--seed", "1", "--out", str(out),
                     "--no-progress", "--sac-hidden", "32,32", "--sac-batch-size", "32", "--sac-learning-starts", "100",
                     "--sac-eval-every", "100", "--sac-eval-episodes", "2"])
    assert rc == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["method"] == "kian" and cfg["knowledge"] == ["move_forward_to_the_goal"] and cfg["sac"]["hidden"] == [32, 32]
    header = (out / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"frames", "return_mean", "success_rate", "eval_success_rate", "w_inner"} <= set(header)
    capsys.readouterr()
    assert evaluate.main([str(out), "--env", "FetchReach-v4", "--episodes", "3", "--seed", "0"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert res["env"] == "FetchReach-v4" and res["episodes"] == 3 and 0.0 <= res["success_rate"] <= 1.0
    assert {"return_mean", "return_std", "method"} <= set(res)
    # a Reach agent cannot act in Push (different observation size): a clean error, not a crash
    assert evaluate.main([str(out), "--env", "FetchPush-v4", "--episodes", "1"]) == 2
    # a MiniGrid method name is refused for Fetch: one line, exit 2, no folder left behind
    assert train.main(["--env", "FetchReach-v4", "--method", "ppo", "--frames", "10",
                       "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()


def test_cli_kill_saves_the_agent(tmp_path):
    """A long run stopped with SIGTERM (as with Ctrl-C) saves what it learned and says so."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "long"
    proc = subprocess.Popen(
        [sys.executable, "-m", "kgrl_min.train", "--env", "FetchReach-v4", "--method", "kian", "--frames", "1000000",
         "--out", str(out), "--no-progress", "--sac-hidden", "32,32", "--sac-batch-size", "32",
         "--sac-learning-starts", "100", "--sac-eval-every", "0"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + 120
    try:
        # wait for two finished episodes (two metrics rows after the header)
        while not ((out / "metrics.csv").exists() and len((out / "metrics.csv").read_text().splitlines()) >= 3):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline, "no episode finished in 120 s"
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "interrupted after" in stderr
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["interrupted"] is True and 100 <= cfg["frames_done"] < 1_000_000
    assert json.loads(stdout.strip().splitlines()[-1])["interrupted"] is True
    from kgrl_min.checkpoint import load_fetch_actor

    actor, meta = load_fetch_actor(out / "model.safetensors")
    assert meta["config"]["frames_done"] == cfg["frames_done"] and meta["method"] == "kian"
