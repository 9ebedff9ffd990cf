"""App. B.2's settings (issue 29): a 5x5 view, six actions, the entropy search, and
``--preset paper-text`` that sets them together; each reaches the env, the programs,
the encoder, the checkpoint and the evaluation, and a 7x7 run is what it was."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from helpers import TINY_KIAN_RUN
from kgrl_min.cli import evaluate, train
from kgrl_min.lab import experiments as E
from kgrl_min.actors import make_actor
from kgrl_min.envs import agent_actions, make_env, make_vec_env
from kgrl_min.knowledge import knowledge_for
from kgrl_min.knowledge.minigrid import DISTRACTORS, PROGRAMS, REFERENCE_PROGRAMS
from kgrl_min.minigrid_view import gen_obs
from kgrl_min.nets import MiniGridEncoder
from kgrl_min.ppo import PPO, PPOConfig
from kgrl_min.vec import GroupedVectorEnv

ROOT = Path(__file__).resolve().parents[1]
DK5 = "MiniGrid-DoorKey-5x5-v0"


def views(env_id, view_size, n=200, seed=0):
    """Views from a random walk (every object of the task shows up in some)."""
    env = make_env(env_id, seed=seed, view_size=view_size)
    rng = np.random.default_rng(seed)
    out = [env.reset(seed=seed)[0]]
    for _ in range(n - 1):
        obs, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        out.append(env.reset()[0] if term or trunc else obs)
    return np.stack(out)


# --- the env and its view -------------------------------------------------------------
@pytest.mark.parametrize("view_size", [5, 7])
def test_view_size_reaches_the_observation(view_size):
    env = make_env(DK5, seed=1, view_size=view_size)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (view_size, view_size, 3)
    assert env.unwrapped.agent_view_size == view_size
    # the fast view is MiniGrid's own at 5x5 too
    base = env.unwrapped
    for a in [2, 1, 2, 0, 2, 3, 5, 2]:
        env.step(a)
        assert np.array_equal(gen_obs(base)["image"], type(base).gen_obs(base)["image"])
    vec = make_vec_env(DK5, 2, view_size=view_size)
    assert vec.single_observation_space.shape == (view_size, view_size, 3)
    vec.close()
    grouped = GroupedVectorEnv(DK5, 2, 0, view_size=view_size)
    assert grouped.reset().shape == (2, view_size, view_size, 3)
    grouped.close()


def test_bad_view_size_is_refused():
    with pytest.raises(ValueError, match="view size"):
        make_env(DK5, view_size=6)


# --- the encoder ----------------------------------------------------------------------
def test_encoder_reads_5x5_and_7x7_with_the_same_weights():
    torch.manual_seed(0)
    enc = MiniGridEncoder()
    for n in (5, 7):
        x = torch.from_numpy(views(DK5, n, n=8))
        out = enc(x)
        assert out.shape == (8, MiniGridEncoder.out_dim) and torch.isfinite(out).all()
    with pytest.raises(ValueError, match="7x7 or 5x5"):
        enc(torch.zeros(2, 6, 6, 3, dtype=torch.uint8))


def test_encoder_at_7x7_is_the_one_before():
    """The 7x7 path is the Sequential as it was (the golden runs pin it too)."""
    torch.manual_seed(0)
    enc = MiniGridEncoder()
    x = torch.from_numpy(views(DK5, 7, n=8))
    want = enc.conv(x.permute(0, 3, 1, 2).float()).flatten(1)
    assert torch.equal(enc(x), want)


# --- six actions ----------------------------------------------------------------------
def test_six_actions_drop_done_and_keep_small_action_sets():
    assert agent_actions(7, "six") == 6 and agent_actions(7, "seven") == 7
    assert agent_actions(3, "six") == 3  # Dynamic-Obstacles has no done to drop
    with pytest.raises(ValueError, match="actions"):
        agent_actions(7, "five")


@pytest.mark.parametrize("view_size", [5, 7])
@pytest.mark.parametrize("conditions", ["paper", "reference"])
def test_program_rows_for_six_actions_are_distributions(view_size, conditions):
    obs = np.concatenate([views(e, view_size, n=150) for e in (
        DK5, "MiniGrid-KeyCorridorS3R2-v0", "MiniGrid-MultiRoom-N4-S5-v1",
        "MiniGrid-LavaCrossingS9N2-v0", "MiniGrid-Dynamic-Obstacles-5x5-v0")])
    table = REFERENCE_PROGRAMS if conditions == "reference" else PROGRAMS
    for name, program in {**table, **DISTRACTORS}.items():
        rows = program.with_actions(6)(obs)
        assert rows.shape == (len(obs), 6), name
        assert (rows >= 0).all() and np.allclose(rows.sum(1), 1.0), name
    # a program that spoke about done (none does) would lose only that mass
    kset = knowledge_for(DK5, None, 6, conditions)
    assert kset(obs, 6).shape == (len(kset), len(obs), 6)


def test_5x5_programs_see_the_cell_in_front():
    # a 5x5 view with a key right in front of the agent (2, 3): pick it up
    view = np.zeros((1, 5, 5, 3), np.uint8)
    view[..., 0] = 1  # empty
    view[0, 2, 3, 0] = 5  # key
    row = PROGRAMS["pick_up_the_key"].with_actions(6)(view)[0]
    assert row.argmax() == 3 and row[3] == 1.0  # pickup
    view[0, 2, 3, 0], view[0, 4, 0, 0] = 1, 5  # a key ahead on the right
    row = PROGRAMS["pick_up_the_key"](view)[0]
    assert row[1] == row[2] == 0.5  # right and forward


@pytest.mark.parametrize("method", ["kian", "ppo", "a2t"])
def test_a_six_action_agent_never_sends_done(method):
    cfg = PPOConfig(n_envs=4, n_steps=64, actions="six", view_size=5)
    kset = knowledge_for(DK5, None, 6)
    torch.manual_seed(0)
    actor = make_actor(method, 6, kset.names)
    algo = PPO(DK5, actor, kset, cfg, seed=0)
    try:
        for _ in range(3):
            algo.collect()
            acts = algo.buf.actions
            assert acts.max() <= 5 and acts.min() >= 0
            assert algo.buf.obs.shape[2:] == (5, 5, 3)
    finally:
        algo.close()
    with pytest.raises(ValueError, match="6 actions"):
        PPO(DK5, make_actor(method, 6, kset.names), kset, PPOConfig(n_envs=2))


# --- the CLI --------------------------------------------------------------------------
def run_cli(module, argv):
    r = subprocess.run([sys.executable, "-m", f"kgrl_min.{module}", *argv],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    return r.returncode, r.stdout, r.stderr


def config_of(folder: Path) -> dict:
    return json.loads((folder / "config.json").read_text())


def test_preset_paper_text_sets_the_three_and_flags_win(tmp_path, capsys):
    base = ["--env", DK5, *TINY_KIAN_RUN]
    assert train.main([*base, "--preset", "paper-text",
                       "--out", str(tmp_path / "a")]) == 0
    ppo = config_of(tmp_path / "a")["ppo"]
    assert (ppo["view_size"], ppo["actions"], ppo["ent_coef"]) == (5, "six", 0.01)
    assert config_of(tmp_path / "a")["preset"] == "paper-text"
    assert train.main([*base, "--preset", "paper-text", "--ent-coef", "0",
                       "--view-size", "7", "--out", str(tmp_path / "b")]) == 0
    ppo = config_of(tmp_path / "b")["ppo"]
    assert (ppo["view_size"], ppo["actions"], ppo["ent_coef"]) == (7, "six", 0.0)
    # a baseline gets the same settings
    assert train.main(["--env", DK5, "--method", "ppo", "--frames", "32", "--n-envs",
                       "2", "--n-steps", "16", "--batch-size", "16", "--epochs", "1",
                       "--no-progress", "--preset", "paper-text",
                       "--out", str(tmp_path / "c")]) == 0
    assert config_of(tmp_path / "c")["ppo"]["actions"] == "six"
    # no preset: the defaults, as before
    assert train.main([*base, "--out", str(tmp_path / "d")]) == 0
    ppo = config_of(tmp_path / "d")["ppo"]
    assert (ppo["view_size"], ppo["actions"], ppo["ent_coef"]) == (7, "seven", 0.01)


@pytest.mark.parametrize("argv,flag", [
    (["--view-size", "6"], "--view-size"),
    (["--view-size", "five"], "--view-size"),
    (["--view-size", "5.0"], "--view-size"),
    (["--actions", "five"], "--actions"),
    (["--actions", ""], "--actions"),
    (["--ent-coef", "-0.01"], "--ent-coef"),
    (["--preset", "paper_text"], "--preset"),
])
def test_bad_values_are_one_line(tmp_path, argv, flag):
    out = tmp_path / "run"
    code, _, err = run_cli("train", ["--env", DK5, *TINY_KIAN_RUN, *argv,
                                     "--out", str(out)])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and flag in lines[0], err
    assert not out.exists()


def test_preset_paper_text_is_minigrid_only(tmp_path):
    code, _, err = run_cli("train", ["--env", "FetchReach-v4", "--method", "sac",
                                     "--frames", "10", "--preset", "paper-text",
                                     "--out", str(tmp_path / "f")])
    assert code == 2 and err.count("\n") == 1 and "--preset paper-text" in err


# --- checkpoints: evaluate and resume rebuild the same env and actor ------------------
def test_a_5x5_six_action_run_evaluates_and_resumes_bit_identically(tmp_path):
    from test_resume import chain

    argv = ["--env", DK5, "--method", "kian", "--seed", "2", "--frames", "128",
            "--n-envs", "2", "--n-steps", "16", "--batch-size", "16", "--epochs", "1",
            "--no-progress", "--preset", "paper-text"]
    ref, cut = chain(tmp_path, argv, ["step:40"])
    assert config_of(cut)["ppo"]["view_size"] == 5
    results = []
    for run in (ref, cut):
        code, out, err = run_cli("evaluate", [str(run), "--env",
                                              "MiniGrid-DoorKey-8x8-v0",
                                              "--episodes", "3", "--seed", "4"])
        assert code == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    assert results[0] == results[1]


def test_a_stored_7x7_run_evaluates_as_before(tmp_path):
    """A checkpoint from before these options (no view_size/actions in its settings)
    is a 7x7, seven-action agent."""
    assert evaluate.agent_settings("r", {"config": {"ppo": {"n_envs": 16}}}) == \
        (7, "seven")
    assert evaluate.agent_settings("r", {}) == (7, "seven")
    with pytest.raises(evaluate.UsageError, match="view_size"):
        evaluate.agent_settings("r", {"config": {"ppo": {"view_size": 9}}})
    with pytest.raises(evaluate.UsageError, match="actions"):
        evaluate.agent_settings("r", {"config": {"ppo": {"actions": "six "}}})


def test_old_config_json_resumes_with_the_defaults():
    cfg = PPOConfig(**{k: v for k, v in PPOConfig().__dict__.items()
                       if k not in ("view_size", "actions")})
    assert (cfg.view_size, cfg.actions) == (7, "seven")


# --- the fidelity cells and the entropy search ----------------------------------------
def test_fidelity_cells_for_each_setting_and_together():
    exp = E.get("fidelity")
    by = {(c.task, c.method): c for c in E.cells(exp, seeds=(0,))}
    for m in ("kian", "ppo"):
        for k, flags in E.APPENDIX_B_SETTINGS.items():
            for task in ("DoorKey-5x5", "Empty-Random-5x5", "Unlock"):
                c = by[(task, f"{m}_{k}")]
                assert c.cli_method == m and c.home == "fidelity"
                assert tuple(c.train_argv("o")[-len(flags):]) == flags
    assert ("DoorKey-5x5", "a2t_paper_text_ent0") in by
    assert ("Unlock", "a2t_paper_text") not in by
    assert {c.seed for c in E.cells(exp, methods=["ppo_view5"])} == set(range(10))
    zs = by[("Empty-Random-5x5", "kian_paper_text")]
    assert {e.name for e in zs.runnable_evals()} == {
        "Empty-Random-6x6", "Empty-8x8", "Empty-16x16"}
    assert set(exp.variants) <= set(E.FIDELITY_HYPOTHESES)
    assert all(b in exp.variants for b in E.ENT_COEF_PAIRS.values())


def test_entropy_search_keeps_the_higher_training_auc():
    assert E.better_ent_coef([0.5, 0.6], [0.7, 0.8]) == 0.0
    assert E.better_ent_coef([0.5, 0.6], [0.5, 0.6]) == 0.01  # a tie: the default
    assert E.better_ent_coef([0.5], []) == 0.01


# --- the oracle bound -----------------------------------------------------------------
def test_oracle_bound_runs_and_records_its_provenance(tmp_path):
    out = tmp_path / "oracle.json"
    code, stdout, err = run_cli_script(["--episodes", "2", "--out", str(out)])
    assert code == 0, err
    assert stdout.strip().count("\n") == 0 and "MultiRoom" in stdout
    data = json.loads(out.read_text())
    assert {"commit", "command", "versions", "date"} <= set(data["provenance"])
    for row in data["rows"]:
        assert row["episodes"] == 2 and 0 <= row["success_rate"] <= 1


def run_cli_script(argv):
    r = subprocess.run([sys.executable, "scripts/oracle_bound.py", *argv],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    return r.returncode, r.stdout, r.stderr


def test_a_run_from_before_these_options_resumes_as_it_was(tmp_path):
    """A config.json without view_size/actions (every stored run's) resumes as the 7x7,
    seven-action run it was, ending where the uninterrupted run ends."""
    from test_resume import killed, same_run

    argv = ["--env", DK5, "--method", "kian", "--seed", "1", "--frames", "96",
            "--n-envs", "2", "--n-steps", "16", "--batch-size", "16", "--epochs", "1",
            "--no-progress"]
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert train.main([*argv, "--out", str(ref)]) == 0
    killed("step:40", [*argv, "--out", str(cut), "--checkpoint-every", "1"])
    for folder in (ref, cut):  # as a run written before these options were
        cfg = config_of(folder)
        for k in ("view_size", "actions"):
            del cfg["ppo"][k]
        (folder / "config.json").write_text(json.dumps(cfg, indent=2))
    assert train.main(["--resume", str(cut), "--no-progress"]) == 0
    cfg = config_of(cut)
    assert cfg["ppo"].get("view_size", 7) == 7
    assert cfg["ppo"].get("actions", "seven") == "seven"
    for k in ("view_size", "actions"):  # compare what both runs computed
        cfg["ppo"].pop(k, None)
    (cut / "config.json").write_text(json.dumps(cfg, indent=2))
    same_run(ref, cut)
