"""The fidelity study's options (issue: why our KIAN trails the paper's), each against
what it claims to change: KIAN's inner key, knowledge encoding and query init, the
reference code's program conditions, PPO's entropy target and advantage normalisation,
the evaluation protocol, the ``--preset reference`` bundle and the ``fidelity`` grid.
Each default must stay the paper's reading, so each test also checks the default."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from minigrid.core.actions import Actions

from helpers import TINY_KIAN_RUN, view_with
from kgrl_min.lab import experiments as E
from kgrl_min.lab import grid as G
from kgrl_min.lab import fidelity as F
from kgrl_min.actors import make_actor
from kgrl_min.actors.kian import cosine_weights, fuse_discrete
from kgrl_min.knowledge.sets import knowledge_for, minigrid_knowledge
from kgrl_min.ppo import PPO, PPOConfig, log_prob_entropy
from kgrl_min.cli.train import main as train_main

DOORKEY = "MiniGrid-DoorKey-5x5-v0"
NAMES = ["go_to_the_goal", "open_the_door", "pick_up_the_key"]


def views(n=6, seed=0):
    g = np.random.default_rng(seed)
    return torch.from_numpy(g.integers(0, 11, size=(n, 7, 7, 3), dtype=np.uint8))


def knowledge(n=6, seed=0):
    """(n, 3, 7) rows with 1, 2 or 7 (no opinion) allowed actions."""
    g = np.random.default_rng(seed)
    k = np.zeros((n, 3, 7), np.float32)
    for i in range(n):
        for j in range(3):
            m = [1, 2, 7][(i + j) % 3]
            k[i, j, g.choice(7, m, replace=False)] = 1.0 / m
    return torch.from_numpy(k)


# --- KIAN options -------------------------------------------------------------------
def test_inner_key_head_gives_a_per_state_inner_weight_logit():
    torch.manual_seed(0)
    actor = make_actor("kian", 7, NAMES, inner_key="head")
    obs, k = views(), knowledge()
    _, _, ex = actor(obs, k)
    hidden = actor.inner_hidden(actor.encoder(obs))
    q, k_in = actor.query(hidden), actor.inner_key_head(hidden)
    want = torch.nn.functional.cosine_similarity(q, k_in, dim=-1)
    assert torch.allclose(ex["w"][:, 0], want, atol=1e-6)
    assert ex["w"][:, 0].std() > 1e-3  # state-dependent, unlike a vector key's
    # the knowledge policies' logits stay eq. 6 with their own vector keys
    w, _ = cosine_weights(q, actor.keys_matrix())
    assert torch.allclose(ex["w"][:, 1:], w[:, 1:], atol=1e-6)
    ex["w_hat"][:, 0].sum().backward()
    assert actor.inner_key_head.weight.grad.abs().sum() > 0
    g = actor.knowledge_keys["inner"].grad  # the vector key is unused: no gradient
    assert g is None or not g.any()


def test_default_inner_key_is_one_vector_and_draws_the_same_init():
    torch.manual_seed(0)
    a = make_actor("kian", 7, NAMES)
    torch.manual_seed(0)
    b = make_actor("kian", 7, NAMES, inner_key="vector", knowledge_encoding="probs")
    assert a.inner_key_head is None
    for (n, p), (m, q) in zip(a.state_dict().items(), b.state_dict().items()):
        assert n == m and torch.equal(p, q)
    assert a.extra_config() == {"d_k": 8, "fusion": "modified", "temperature": 1.0}


def test_multihot_feeds_eq5_the_support_of_each_program():
    torch.manual_seed(0)
    actor = make_actor("kian", 7, NAMES, knowledge_encoding="multihot")
    obs, k = views(), knowledge()
    probs, _, ex = actor(obs, k)
    hidden = actor.inner_hidden(actor.encoder(obs))
    _, _, beta = actor.attention(hidden)
    support = (k > 0).float()
    want = fuse_discrete(ex["inner_probs"], support, ex["w_hat"], beta)
    assert torch.allclose(probs, want, atol=1e-6)
    # two allowed actions: as sharp as one under multi-hot, flatter under probs
    sharp = torch.softmax(beta[:, :, None] * support, -1)
    flat = torch.softmax(beta[:, :, None] * k, -1)
    two = (support.sum(-1) == 2)
    assert (sharp.max(-1).values[two] > flat.max(-1).values[two]).all()
    # no opinion (all allowed) stays uniform
    seven = support.sum(-1) == 7
    assert torch.allclose(sharp[seven], torch.full_like(sharp[seven], 1 / 7))
    assert torch.allclose(probs.sum(-1), torch.ones(len(obs)), atol=1e-6)


def test_multihot_refuses_the_naive_fusion():
    with pytest.raises(ValueError, match="multihot.*modified"):
        make_actor("kian_naive", 7, NAMES, knowledge_encoding="multihot")


def test_query_gain_scales_beta_and_leaves_the_cosines():
    torch.manual_seed(0)
    a = make_actor("kian", 7, NAMES)
    torch.manual_seed(0)
    b = make_actor("kian", 7, NAMES, query_gain=4.0)
    obs = views()
    ha = a.inner_hidden(a.encoder(obs))
    hb = b.inner_hidden(b.encoder(obs))
    wa, _, beta_a = a.attention(ha)
    wb, _, beta_b = b.attention(hb)
    assert torch.allclose(beta_b, 4 * beta_a, rtol=1e-5)
    assert torch.allclose(wa, wb, atol=1e-6)


# --- the reference's logit-space fusion (its 3-action path) -----------------------------
def test_logit_fusion_weights_logits_by_raw_dot_products():
    torch.manual_seed(0)
    a = make_actor("kian", 7, NAMES, fusion_space="logits")
    obs, k = views(), knowledge()
    probs, _, info = a(obs, k)
    h = a.inner_hidden(a.encoder(obs))
    q = a.query(h)
    w = q @ a.keys_matrix().T  # raw dot products: no cosine, no softmax
    want = torch.softmax(w[:, :1] * a.inner_logits(h)
                         + (w[:, 1:, None] * k).sum(1), -1)
    assert torch.allclose(probs, want, atol=1e-6)
    assert torch.allclose(info["w"], w, atol=1e-6)
    # a silent program (uniform row) only shifts every logit: the policy is that of the
    # other programs alone (the probability-space fusion keeps its weight on a uniform
    # distribution instead)
    silent = k.clone()
    silent[:, 0] = 1 / 7
    without = torch.softmax(w[:, :1] * a.inner_logits(h)
                            + (w[:, 2:, None] * k[:, 1:]).sum(1), -1)
    assert torch.allclose(a(obs, silent)[0], without, atol=1e-6)
    # no cap: scaling the query scales every coefficient (cosines would not move)
    with torch.no_grad():
        a.query.weight.mul_(10.0)
        a.query.bias.mul_(10.0)
    assert torch.allclose(a(obs, k)[2]["w"], 10 * w, rtol=1e-4, atol=1e-5)


def test_logit_fusion_is_stored_and_reloaded(tmp_path):
    from kgrl_min.checkpoint import load_actor

    out = tmp_path / "run"
    assert train_main(["--env", DOORKEY, "--out", str(out), *TINY_KIAN_RUN,
                       "--fusion-space", "logits"]) == 0
    assert json.loads((out / "config.json").read_text())["fusion_space"] == "logits"
    actor, _ = load_actor(out)
    assert actor.fusion_space == "logits"
    assert make_actor("kian", 7, NAMES).fusion_space == "probs"  # the paper's default


# --- the reference's program conditions -----------------------------------------------
def test_reference_move_to_heads_for_every_target_not_the_nearest():
    # keys left-ahead (near) and right-ahead (far): ours picks the nearest only
    v = view_with((2, 5, "key"), (6, 1, "key"))[None]
    ours = minigrid_knowledge(["pick_up_the_key"])(v, 7)[0, 0]
    ref = minigrid_knowledge(["pick_up_the_key"], conditions="reference")(v, 7)[0, 0]
    assert ours[Actions.left] > 0 and ours[Actions.right] == 0
    assert ref[Actions.left] > 0 and ref[Actions.right] > 0 and ref[Actions.forward] > 0
    assert ref.sum() == pytest.approx(1.0)


def test_reference_open_the_door_also_targets_an_open_door():
    v = view_with((3, 5, "door", "open"))[None]
    ours = minigrid_knowledge(["open_the_door"])(v, 7)[0, 0]
    ref = minigrid_knowledge(["open_the_door"], conditions="reference")(v, 7)[0, 0]
    assert np.allclose(ours, 1 / 7)  # no opinion: the door needs no opening
    assert ref[Actions.toggle] == pytest.approx(1.0)  # toggles it shut


def test_reference_do_not_hit_is_an_opinion_even_with_nothing_near():
    empty = view_with()[None]
    wall_right = view_with((4, 6, "wall"))[None]
    ours = minigrid_knowledge(["do_not_hit_walls"])
    ref = minigrid_knowledge(["do_not_hit_walls"], conditions="reference")
    assert np.allclose(ours(empty, 7)[0, 0], 1 / 7)
    r = ref(empty, 7)[0, 0]
    assert np.allclose(r[[Actions.left, Actions.right, Actions.forward]], 1 / 3)
    r = ref(wall_right, 7)[0, 0]
    assert r[Actions.right] == 0 and r[Actions.left] == pytest.approx(0.5)
    assert np.allclose(ours(wall_right, 7)[0, 0], 1 / 7)  # turning never collides


def test_unknown_conditions_are_refused_by_name():
    with pytest.raises(ValueError, match="conditions 'bogus'"):
        knowledge_for(DOORKEY, None, 7, "bogus")


# --- PPO options --------------------------------------------------------------------
class InnerTable(torch.nn.Module):
    """A KIAN-shaped table actor: fused and inner distributions differ per state."""

    uses_knowledge, learns, n_actions, knowledge_names = False, True, 7, []

    def __init__(self):
        super().__init__()
        g = torch.Generator().manual_seed(0)
        self.logits = torch.nn.Parameter(torch.randn(8, 7, generator=g))
        self.inner = torch.nn.Parameter(3 * torch.randn(8, 7, generator=g))
        self.v = torch.nn.Parameter(torch.zeros(8))

    def check_knowledge_set(self, names):
        pass

    def value(self, obs):
        return self.v[obs[:, 0, 0, 0].long()]

    def forward(self, obs, knowledge=None):
        s = obs[:, 0, 0, 0].long()
        return (torch.softmax(self.logits[s], -1), self.v[s],
                {"inner_probs": torch.softmax(self.inner[s], -1)})


def one_update(**cfg_kw):
    from kgrl_min.knowledge import KnowledgeSet

    cfg = PPOConfig(n_envs=2, n_steps=4, epochs=1, batch_size=8, **cfg_kw)
    algo = PPO("MiniGrid-Empty-5x5-v0", InnerTable(), KnowledgeSet(), cfg)
    algo.close()
    b = algo.buf
    b.obs.zero_()
    b.obs[..., 0, 0, 0] = torch.arange(8, dtype=torch.uint8).reshape(4, 2)
    acts = torch.tensor([0, 1, 2, 3, 4, 5, 6, 0])
    b.actions.copy_(acts.reshape(4, 2))
    with torch.no_grad():
        logp, _ = log_prob_entropy(torch.softmax(algo.actor.logits, -1), acts)
    b.logprobs.copy_(logp.reshape(4, 2))  # ratio 1 at the first minibatch
    adv = torch.tensor([1.0, 0.5, -0.2, 2.0, 0.3, -1.0, 0.8, 0.1])
    torch.manual_seed(0)
    return algo, algo.update(adv.reshape(4, 2), torch.zeros(4, 2)), adv


def test_entropy_of_inner_rewards_the_inner_policy():
    before = InnerTable()  # the same init: the entropies before the one step
    h_inner = -(torch.softmax(before.inner, -1)
                * torch.log_softmax(before.inner, -1)).sum(-1)
    h_fused = -(torch.softmax(before.logits, -1)
                * torch.log_softmax(before.logits, -1)).sum(-1)
    algo, stats, _ = one_update(entropy_of="inner")
    assert stats["entropy"] == pytest.approx(h_inner.mean().item(), abs=1e-5)
    assert algo.actor.inner.grad.abs().sum() > 0  # the bonus reaches pi_in
    algo, stats, _ = one_update()  # default: the fused policy's entropy
    assert algo.actor.inner.grad is None
    assert abs(stats["entropy"] - h_inner.mean().item()) > 0.1
    assert stats["entropy"] == pytest.approx(h_fused.mean().item(), abs=1e-5)


def test_norm_adv_normalises_each_minibatch():
    _, stats, adv = one_update(norm_adv=True)
    assert stats["policy_loss"] == pytest.approx(0.0, abs=1e-6)  # ratio 1: -mean(z)
    _, stats, adv = one_update()
    assert stats["policy_loss"] == pytest.approx(-adv.mean().item(), abs=1e-6)


def test_bad_entropy_target_is_named():
    with pytest.raises(ValueError, match="entropy_of must be one of fused, inner"):
        PPOConfig(entropy_of="both").validate()


# --- the CLI: preset, config, resume, evaluation ----------------------------------------
def test_preset_reference_is_stored_and_reloaded(tmp_path, capsys):
    from kgrl_min.checkpoint import load_actor
    from kgrl_min.cli.knowledge_args import agent_knowledge

    out = tmp_path / "run"
    assert train_main(["--env", DOORKEY, "--out", str(out), *TINY_KIAN_RUN,
                       "--preset", "reference"]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["inner_key"], cfg["knowledge_encoding"], cfg["knowledge_conditions"]) \
        == ("head", "multihot", "reference")
    actor, meta = load_actor(out)
    assert actor.inner_key_head is not None and actor.knowledge_encoding == "multihot"

    class Args:
        env, knowledge, run_dir = "MiniGrid-DoorKey-8x8-v0", None, out

    kset = agent_knowledge(Args, meta, 7)
    assert kset["open_the_door"].rule == "move_to_all"  # the run's own conditions


def test_preset_reference_fuses_logits_on_a_three_action_task(tmp_path):
    do = "MiniGrid-Dynamic-Obstacles-16x16-v0"
    for env, want in ((do, "logits"), (DOORKEY, None)):
        out = tmp_path / env
        assert train_main(["--env", env, "--out", str(out), *TINY_KIAN_RUN,
                           "--preset", "reference"]) == 0
        assert json.loads((out / "config.json").read_text())["fusion_space"] == want
    out = tmp_path / "explicit"  # an explicit flag wins
    assert train_main(["--env", do, "--out", str(out), *TINY_KIAN_RUN, "--preset",
                       "reference", "--fusion-space", "probs"]) == 0
    assert json.loads((out / "config.json").read_text())["fusion_space"] == "probs"


def test_explicit_flag_beats_the_preset(tmp_path):
    out = tmp_path / "run"
    assert train_main(["--env", DOORKEY, "--out", str(out), *TINY_KIAN_RUN,
                       "--preset", "reference", "--inner-key", "vector"]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["inner_key"] == "vector" and cfg["knowledge_encoding"] == "multihot"


@pytest.mark.parametrize("argv, message", [
    (["--method", "ppo", "--inner-key", "head"], "--inner-key applies to kian"),
    (["--method", "kian_naive", "--knowledge-encoding", "multihot"], "needs --method"),
    (["--method", "a2t", "--entropy-of", "inner"], "--entropy-of inner needs"),
    (["--method", "kian", "--query-gain", "0"], "--query-gain must be a positive"),
    (["--method", "kian_naive", "--fusion-space", "logits"], "needs --method kian"),
    (["--method", "kian", "--fusion-space", "logits", "--temperature", "0.5"],
     "and no --temperature"),
    (["--method", "a2t", "--fusion-space", "logits"], "--fusion-space applies to kian"),
])
def test_misapplied_options_get_one_line_errors(tmp_path, capsys, argv, message):
    base = [a for a in TINY_KIAN_RUN if a not in ("--method", "kian")]
    rc = train_main(["--env", DOORKEY, "--out", str(tmp_path / "r"), *base, *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and len(err.splitlines()) == 1


def test_first_finished_protocol_takes_the_first_episodes(tmp_path):
    from kgrl_min.evaluation import evaluate_actor

    torch.manual_seed(0)
    actor = make_actor("ppo", 7)
    kw = dict(env_id="MiniGrid-Empty-5x5-v0", episodes=5, seed=3, kset=None)
    r_q, _ = evaluate_actor(actor, **kw)
    r_f, _ = evaluate_actor(actor, protocol="first-finished", **kw)
    assert len(r_q) == len(r_f) == 5
    # 16 envs race and the 5 shortest episodes win: higher returns than 5 envs' first
    assert r_f.mean() > r_q.mean()
    with pytest.raises(ValueError, match="unknown protocol"):
        evaluate_actor(actor, protocol="last", **kw)


# --- the fidelity grid ----------------------------------------------------------------
def test_fidelity_grid_shares_the_plain_runs_and_varies_one_thing():
    exp = E.get("fidelity")
    cells = E.cells(exp, seeds=(5,))
    by = {(c.task, c.method): c for c in cells}
    # protocol evaluations on every seed whose weights are kept (all of fig3's kian)
    seed0 = next(c for c in E.cells(exp, seeds=(0,)) if c.method == "kian")
    assert any(e.greedy for e in seed0.runnable_evals())
    seed10 = E.cells(exp, seeds=(10,), methods=["kian"])[0]  # no stored agent there
    assert not any(e.greedy for e in seed10.runnable_evals())
    assert by[("DoorKey-5x5", "kian")].home == "fig3"  # the fig3 run itself
    v = by[("DoorKey-5x5", "kian_multihot")]
    assert v.home == "fidelity" and v.cli_method == "kian"
    assert v.train_argv("o")[-2:] == ["--knowledge-encoding", "multihot"]
    protocol = {e.name for e in by[("DoorKey-5x5", "kian")].runnable_evals()}
    assert {"DoorKey-8x8-greedy", "DoorKey-8x8-first"} <= protocol
    assert all(e.protocol == "quota" and not e.greedy for e in v.runnable_evals())
    assert {e.episodes for e in v.runnable_evals()} == {E.FIDELITY_VARIANT_EPISODES}
    assert {e.name for e in v.runnable_evals()} == {"DoorKey-8x8", "DoorKey-16x16"}
    base = by[("DoorKey-5x5", "kian")]
    assert {e.episodes for e in base.runnable_evals()} == {G.EVAL_EPISODES}
    naive = by[("DoorKey-5x5", "kian_naive")]
    assert {e.episodes for e in naive.runnable_evals()} == {E.FIDELITY_VARIANT_EPISODES}
    first = next(e for e in by[("DoorKey-5x5", "kian")].runnable_evals()
                 if e.name == "DoorKey-8x8-first")
    assert by[("DoorKey-5x5", "kian")].eval_argv(first, "r")[-2:] == \
        ["--protocol", "first-finished"]
    assert len(by[("DoorKey-5x5", "ppo")].runnable_evals()) == 2  # no protocol extras
    assert set(exp.variants) <= set(E.FIDELITY_HYPOTHESES)
    assert {c.seed for c in E.cells(exp)} == set(range(10))
    fair = by[("DoorKey-5x5", "a2t_norm_adv")]  # a baseline with a variant's PPO change
    assert fair.cli_method == "a2t" and fair.train_argv("o")[-1] == "--norm-adv"
    assert "a2t_norm_adv" not in F.methods()  # not a row of the study
    assert {c.task for c in E.cells(exp) if c.method == "a2t_norm_adv"} == \
        {"DoorKey-5x5", "Empty-Random-5x5", "Dynamic-Obstacles-16x16"}
    # Dynamic-Obstacles: the fig3 runs for the plain methods, a few options beside them
    obst = {c.method: c for c in cells if c.task == "Dynamic-Obstacles-16x16"}
    assert obst["kian"].home == "fig3" and obst["kian_query_gain4"].home == "fidelity"
    assert set(obst) == {*E.FIDELITY_BASE, *E.FIDELITY_OBSTACLE_VARIANTS}
    # a follow-up of Dynamic-Obstacles trains there only
    assert {c.task for c in E.cells(exp) if c.method in E.FIDELITY_OBSTACLE_ONLY} == \
        {"Dynamic-Obstacles-16x16"}
    assert "kian_temp0.25_norm_adv" not in {e for c in cells for ev in c.evals
                                            for e in (ev.methods or ())}
    assert obst["kian_gain4_norm_adv"].frames == E.MINIGRID_FRAMES[
        "Dynamic-Obstacles-16x16"]
    # MultiRoom: the paper's 4-room task, the fig3 runs and two options, a group of its own
    room = {c.method: c for c in cells if c.task == "MultiRoom-N4-S5"}
    assert set(room) == {*E.FIDELITY_BASE, *E.FIDELITY_MULTIROOM_VARIANTS}
    assert room["kian"].home == "fig3" and room["kian_query_gain8"].home == "fidelity"
    assert {c.env for c in room.values()} == {E.mg("MultiRoom-N4-S5")}
    assert room["kian_logit_fusion"].train_argv("o")[-2:] == ["--fusion-space", "logits"]
    assert F.GROUPS["multiroom"] == [("MultiRoom-N4-S5 AUC", "MultiRoom-N4-S5", None)]
    assert {c.task for c in E.cells(exp) if c.method in E.FIDELITY_SPARSE_ONLY} == \
        {"MultiRoom-N4-S5", "KeyCorridorS3R2"}
    corridor = {c.method for c in cells if c.task == "KeyCorridorS3R2"}
    assert corridor == {*E.FIDELITY_BASE, *E.FIDELITY_KEYCORRIDOR_VARIANTS}
    naive = room["kian_naive_inner_entropy"]  # eq. 3 with the bonus on pi_in
    assert naive.cli_method == "kian_naive"
    assert naive.train_argv("o")[-2:] == ["--entropy-of", "inner"]


def test_continuous_temperature_divides_the_dot_products():
    from kgrl_min.actors import make_continuous_actor

    torch.manual_seed(0)
    a = make_continuous_actor("kian", 10, 4, ["p", "q"], [0.3, 0.3], hidden=(8,))
    torch.manual_seed(0)
    b = make_continuous_actor("kian", 10, 4, ["p", "q"], [0.3, 0.3], hidden=(8,),
                              temperature=4.0)
    obs = torch.randn(5, 10)
    w_a, _ = a.attention(obs)
    w_b, log_w_hat = b.attention(obs)
    assert torch.allclose(w_b, w_a / 4, atol=1e-6)
    assert torch.allclose(log_w_hat, torch.log_softmax(w_a / 4, -1), atol=1e-6)
    assert b.extra_config()["temperature"] == 4.0
    assert "temperature" not in a.extra_config()  # old checkpoints keep their layout


def test_fetch_temperature_is_for_kian_only(tmp_path, capsys):
    rc = train_main(["--env", "FetchReach-v4", "--method", "sac", "--frames", "50",
                     "--out", str(tmp_path / "r"), "--temperature", "4", "--no-progress"])
    assert rc == 2 and "--temperature applies to kian" in capsys.readouterr().err


# --- Fig. 4 (App. C): knowledge keys reused from another run, kept fixed -----------------
def test_init_keys_copies_the_mapped_keys_and_keeps_them_fixed(tmp_path):
    from kgrl_min.checkpoint import load_actor

    m1, m2 = tmp_path / "m1", tmp_path / "m2"
    assert train_main(["--env", "MiniGrid-Unlock-v0", "--out", str(m1),
                       *TINY_KIAN_RUN]) == 0
    assert train_main(["--env", DOORKEY, "--out", str(m2), *TINY_KIAN_RUN,
                       "--frames", "64", "--init-keys", str(m1), "--key-map",
                       "pick_up_the_key,open_the_door=open_the_door"]) == 0
    a1, _ = load_actor(m1)
    a2, meta = load_actor(m2)
    for name in ("pick_up_the_key", "open_the_door"):
        assert torch.equal(a2.knowledge_keys[name], a1.knowledge_keys[name])
    # the others learn from scratch: two updates moved them off their initial draw
    torch.manual_seed(0)
    fresh = make_actor("kian", 7, NAMES)
    assert not torch.equal(a2.knowledge_keys["go_to_the_goal"],
                           fresh.knowledge_keys["go_to_the_goal"])
    assert meta["config"]["key_map"] == {"pick_up_the_key": "pick_up_the_key",
                                         "open_the_door": "open_the_door"}


@pytest.mark.parametrize("extra, message", [
    (["--key-map", "go_to_the_goal=nope"], "has no key 'nope'"),
    (["--key-map", "nope=open_the_door"], "'nope' is not in this run's knowledge set"),
])
def test_init_keys_errors_name_the_culprit(tmp_path, capsys, extra, message):
    m1 = tmp_path / "m1"
    assert train_main(["--env", "MiniGrid-Unlock-v0", "--out", str(m1),
                       *TINY_KIAN_RUN]) == 0
    capsys.readouterr()
    rc = train_main(["--env", DOORKEY, "--out", str(tmp_path / "m2"), *TINY_KIAN_RUN,
                     "--init-keys", str(m1), *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and len(err.splitlines()) == 1


def test_fig4_kian_cells_start_from_the_same_seed_fig3_kian_run():
    cells = [c for c in E.cells(E.get("fig4"), seeds=(4,)) if c.blocked is None]
    kian = [c for c in cells if c.method == "kian"]
    assert len(kian) == 6 and all(c.home == "fig4" for c in kian)
    s2 = next(c for c in kian if c.task.startswith("S2-"))
    argv = s2.train_argv("out", "/res")
    i = argv.index("--init-keys")
    assert argv[i + 1] == "/res/fig3/Unlock/kian/seed_4"
    assert argv[i + 3] == "pick_up_the_key=pick_up_the_key,open_the_door=open_the_door"
    # RL, KoGuN and A2T learn M2 from scratch (App. C): the fig3 runs of M2 themselves
    scratch = {(c.home, c.task) for c in cells if c.method != "kian"}
    assert scratch == {("fig3", t) for t in ("LavaCrossingS9N2", "DoorKey-8x8",
                                             "MultiRoom-N4-S5", "KeyCorridorS3R2")}


def test_log_prob_is_the_references_categorical_of_log_pi():
    """Hypothesis 6's log-probability: the reference samples Categorical(logits=log pi);
    ours takes log pi(a|s) of the same fused rows. Identical, so not a cause."""
    from torch.distributions import Categorical

    torch.manual_seed(0)
    actor = make_actor("kian", 7, NAMES)
    with torch.no_grad():
        probs, _, _ = actor(views(32), knowledge(32))
    acts = torch.randint(0, 7, (32,))
    logp, ent = log_prob_entropy(probs, acts)
    ref = Categorical(logits=probs.log())
    assert torch.allclose(logp, ref.log_prob(acts), atol=1e-6)
    assert torch.allclose(ent, ref.entropy(), atol=1e-6)
