"""Kill a run with SIGKILL, resume it, and get exactly the uninterrupted run.

Each killed run is a fresh interpreter that SIGKILLs itself at a chosen point (the n-th env
step, the n-th minibatch or gradient step, or between writing a checkpoint's temporary file
and renaming it), so no cleanup code runs: as with the out-of-memory killer or a sweep's
time limit. The chain kill -> resume -> kill -> resume -> finish must end with the same
weights (bit for bit), the same metrics.csv (apart from its timing column ``fps``) and the
same config.json as one run that was never stopped, checkpointing at another rate.
"""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from kgrl_min.cli import train

ROOT = Path(__file__).resolve().parents[1]

#: runs ``kgrl_min.train`` with a SIGKILL planted at the ``n``-th call of one function
KILLER = r"""
import os, signal, sys
import kgrl_min, torch, kgrl_min.checkpoint as ck, kgrl_min.ppo as ppo, kgrl_min.sac as sac
where, n = sys.argv[1].split(":")
n, calls = int(n), [0]

def hit():
    calls[0] += 1
    if calls[0] == n:
        os.kill(os.getpid(), signal.SIGKILL)

def wrap(owner, name):
    real = getattr(owner, name)
    def f(*a, **k):
        hit()
        return real(*a, **k)
    setattr(owner, name, f)

if where == "replace":  # the checkpoint's temporary file is written, not yet renamed
    real_replace = os.replace
    def replace(src, dst):
        if str(dst).endswith(ck.RESUME_FILE):
            hit()
        return real_replace(src, dst)
    os.replace = replace
elif where == "step":
    wrap(ppo.PPO, "act")
    wrap(sac.SAC, "step")
elif where == "minibatch":
    wrap(torch.nn.utils, "clip_grad_norm_")
elif where == "update":
    wrap(sac.SAC, "update")
from kgrl_min.cli.train import main
sys.exit(main(sys.argv[2:]))
"""


def killed(point, argv):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run(
        [sys.executable, "-c", KILLER, point, *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=300,
    )
    assert r.returncode == -9, (
        f"not killed at {point} (exit {r.returncode}): {r.stderr[-800:]}"
    )


def rows(path):
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k != "fps"} for r in csv.DictReader(fh)]


def same_run(a: Path, b: Path):
    ta, tb = load_file(a / "model.safetensors"), load_file(b / "model.safetensors")
    assert ta.keys() == tb.keys()
    for k in ta:
        assert torch.equal(ta[k], tb[k]), f"{k} differs"
    assert rows(a / "metrics.csv") == rows(b / "metrics.csv")
    ca, cb = (json.loads((d / "config.json").read_text()) for d in (a, b))
    # a resumed run records the numerics of each resume beside its start's
    assert cb.pop("resumed_under") and "resumed_under" not in ca
    assert ca == cb
    assert not (b / "resume.safetensors").exists(), (
        "a complete run keeps no resume state"
    )
    assert not list(b.glob(".*.tmp")), "a temporary file outlived the resume"


def chain(tmp_path, argv, kills):
    """The uninterrupted run, then the killed-and-resumed one; compare."""
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert train.main([*argv, "--out", str(ref)]) == 0
    killed(kills[0], [*argv, "--out", str(cut), "--checkpoint-every", "1"])
    for point in kills[1:]:
        killed(
            point, ["--resume", str(cut), "--checkpoint-every", "1", "--no-progress"]
        )
    assert train.main(["--resume", str(cut), "--no-progress"]) == 0
    same_run(ref, cut)
    return ref, cut


# Dynamic-Obstacles: its obstacles move at random in every step, so the envs' generators are
# used mid-episode, not only at reset; episodes are short, so many resets fall in a run.
PPO_ARGS = [
    "--env",
    "MiniGrid-Dynamic-Obstacles-5x5-v0",
    "--method",
    "kian",
    "--seed",
    "3",
    "--frames",
    "256",
    "--n-envs",
    "2",
    "--n-steps",
    "16",
    "--batch-size",
    "16",
    "--epochs",
    "2",
    "--no-progress",
]


def test_ppo_killed_three_times_ends_as_if_never_stopped(tmp_path):
    # 8 updates of 16 steps and 4 minibatches: killed in the 3rd update's rollout, then while
    # the 4th checkpoint is being written, then in a minibatch of the 7th update
    chain(tmp_path, PPO_ARGS, ["step:40", "replace:2", "minibatch:11"])


def test_ppo_killed_before_its_first_checkpoint_starts_again(tmp_path):
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    assert train.main([*PPO_ARGS, "--out", str(ref)]) == 0
    killed(
        "step:5", [*PPO_ARGS, "--out", str(cut)]
    )  # default: checkpoints by time only
    assert not (cut / "resume.safetensors").exists() and (cut / "config.json").exists()
    assert train.main(["--resume", str(cut), "--no-progress"]) == 0
    same_run(ref, cut)


SAC_ARGS = [
    "--env",
    "FetchReach-v4",
    "--method",
    "kian",
    "--seed",
    "2",
    "--frames",
    "200",
    "--sac-hidden",
    "16,16",
    "--sac-batch-size",
    "16",
    "--sac-learning-starts",
    "60",
    "--sac-eval-every",
    "100",
    "--sac-eval-episodes",
    "2",
    "--no-progress",
]


def test_sac_killed_twice_ends_as_if_never_stopped(tmp_path):
    # 4 episodes of 50 steps, gradient steps from step 60: killed at the 40th gradient step
    # (step 99, in the 2nd episode; resumed from step 50), then at the 60th step of the
    # resumed run (step 110, in the 3rd episode; resumed from step 100)
    _, cut = chain(tmp_path, SAC_ARGS, ["update:40", "step:60"])
    cfg = json.loads((cut / "config.json").read_text())
    assert cfg["complete"] is True and cfg["frames_done"] == 200


def test_sac_with_the_cpu_levers_killed_twice_ends_as_if_never_stopped(tmp_path):
    # input normalisation (its statistics travel in the actor's buffers), updates
    # every 3rd lockstep of 2 envs and epsilon-random actions (drawn from the saved
    # exploration generator): 4 batches of episodes, killed at the 10th gradient
    # step and then at the 30th step of the resumed run
    argv = [*SAC_ARGS, "--sac-normalize", "--sac-train-every", "3", "--sac-n-envs", "2",
            "--sac-random-eps", "0.3", "--frames", "400"]
    _, cut = chain(tmp_path, argv, ["update:10", "step:30"])
    cfg = json.loads((cut / "config.json").read_text())
    assert cfg["sac"]["normalize"] is True and cfg["sac"]["train_every"] == 3


def test_resume_of_a_complete_run_does_nothing(tmp_path, capsys):
    out = tmp_path / "done"
    assert train.main([*PPO_ARGS, "--frames", "32", "--out", str(out)]) == 0
    before = (out / "model.safetensors").read_bytes()
    capsys.readouterr()
    assert train.main(["--resume", str(out)]) == 0
    assert "already complete" in capsys.readouterr().err
    assert (out / "model.safetensors").read_bytes() == before


def test_resume_refuses_flags_that_would_change_the_run(tmp_path, capsys):
    out = tmp_path / "r"
    assert train.main([*PPO_ARGS, "--frames", "32", "--out", str(out)]) == 0
    capsys.readouterr()
    code = train.main(["--resume", str(out), "--lr", "0.1", "--seed", "4"])
    err = capsys.readouterr().err
    assert code == 2 and "--lr" in err and "--seed" in err and "own config" in err
    assert train.main(["--resume", str(tmp_path / "nothing")]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert train.main(["--resume", str(tmp_path / "empty")]) == 2
    assert "not a kgrl_min run" in capsys.readouterr().err


@pytest.mark.parametrize("pipeline", [False, True])
def test_env_snapshot_replays_to_the_same_state(pipeline):
    """Mid-episode snapshot -> fresh vector env -> restore: both then step identically."""
    import numpy as np

    from kgrl_min.vec import GroupedVectorEnv

    a = GroupedVectorEnv(
        "MiniGrid-Dynamic-Obstacles-5x5-v0", 4, seed=5, n_groups=2, pipeline=pipeline
    )
    b = GroupedVectorEnv(
        "MiniGrid-Dynamic-Obstacles-5x5-v0", 4, seed=5, n_groups=2, pipeline=pipeline
    )
    rng = np.random.default_rng(0)
    try:
        a.reset()
        for _ in range(13):
            for g in range(2):
                a.step_async(g, rng.integers(0, 3, 2))
                a.step_wait(g)
        snap = a.snapshot()
        assert sum(len(s["actions"]) for s in snap) > 0
        json.dumps(snap)  # plain JSON: no pickle needed to store it
        b.reset()
        np.testing.assert_array_equal(b.restore(snap), a.obs)
        for _ in range(30):
            for g in range(2):
                act = rng.integers(0, 3, 2)
                a.step_async(g, act)
                b.step_async(g, act)
                for x, y in zip(
                    a.step_wait(g), b.step_wait(g)
                ):  # obs, reward, term, trunc
                    np.testing.assert_array_equal(x, y)
    finally:
        a.close()
        b.close()


def test_checkpoints_do_not_change_the_run(tmp_path):
    """Saving the state (every update here) draws from no generator: same run as without."""
    from kgrl_min.checkpoint import ResumeCheckpointer
    from kgrl_min.ppo import PPOConfig
    from kgrl_min.ppo import train as ppo_train

    cfg = PPOConfig(n_envs=2, n_steps=16, batch_size=16, epochs=1)
    env = "MiniGrid-DoorKey-5x5-v0"
    a, ha, _ = ppo_train(env, "kian", 96, 1, None, cfg, progress=False)
    ck = ResumeCheckpointer(tmp_path, every=1)
    b, hb, _ = ppo_train(env, "kian", 96, 1, None, cfg, progress=False, checkpoint=ck)
    assert (tmp_path / "resume.safetensors").exists()
    for k, v in a.state_dict().items():
        assert torch.equal(v, b.state_dict()[k])

    def strip(h):  # JSON: NaN (no return yet) compares equal to NaN
        return json.dumps([{k: v for k, v in r.items() if k != "fps"} for r in h])

    assert strip(ha) == strip(hb)
