import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from kgrl_min.actors import make_actor
from kgrl_min.checkpoint import CheckpointError, load_actor, read_tensors, save_actor
from kgrl_min.envs import UnknownEnvError, check_env_id

ROOT = Path(__file__).resolve().parents[1]
NAMES = ["go_to_the_goal", "open_the_door", "pick_up_the_key"]


def saved(tmp_path, method="kian"):
    torch.manual_seed(0)
    actor = make_actor(method, 7, NAMES)
    path = tmp_path / "model.safetensors"
    save_actor(path, actor, {"method": method, "env": "MiniGrid-DoorKey-5x5-v0"})
    return actor, path


def test_round_trip_is_exact(tmp_path):
    actor, path = saved(tmp_path)
    loaded, meta = load_actor(path, knowledge=list(reversed(NAMES)))  # order does not matter
    assert meta["knowledge"] == NAMES and meta["actor_kwargs"]["fusion"] == "modified"
    for k, v in actor.state_dict().items():
        assert torch.equal(loaded.state_dict()[k], v)
    assert not list(tmp_path.glob(".*.tmp")), "temporary file left behind"


def test_loads_with_weights_only_semantics(tmp_path):
    # safetensors files contain no pickle at all: the header is JSON
    _, path = saved(tmp_path)
    head = path.read_bytes()[:8]
    n = int.from_bytes(head, "little")
    json.loads(path.read_bytes()[8 : 8 + n])


def test_truncated_file_is_a_clear_error(tmp_path):
    _, path = saved(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="unreadable"):
        load_actor(path)


def test_foreign_file_is_a_clear_error(tmp_path):
    p = tmp_path / "model.safetensors"
    p.write_bytes(b"\x80\x04not a checkpoint")
    with pytest.raises(CheckpointError):
        read_tensors(p)
    with pytest.raises(CheckpointError, match="no checkpoint"):
        read_tensors(tmp_path / "missing.safetensors")


def test_knowledge_mismatch_is_a_clear_error(tmp_path):
    _, path = saved(tmp_path)
    with pytest.raises(CheckpointError, match=r"missing \['open_the_door'\].*not in checkpoint \['do_not_hit_walls'\]"):
        load_actor(path, knowledge=["go_to_the_goal", "pick_up_the_key", "do_not_hit_walls"])


def test_failed_write_keeps_the_old_checkpoint(tmp_path, monkeypatch):
    actor, path = saved(tmp_path)
    before = path.read_bytes()
    import kgrl_min.checkpoint as ck

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(ck, "save_file", boom)
    with pytest.raises(OSError):
        save_actor(path, actor, {"method": "kian"})
    assert path.read_bytes() == before
    assert not list(tmp_path.glob(".*.tmp"))


def test_unknown_env_id_names_it():
    with pytest.raises(UnknownEnvError, match="MiniGrid-DoorKey-5x6-v0.*did you mean"):
        check_env_id("MiniGrid-DoorKey-5x6-v0")


def run(*args):
    """The real command line, in a fresh interpreter."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)


def call(module, argv, capsys):
    """The same entry point in this process (no interpreter start-up): (exit code, stdout, stderr)."""
    import importlib

    try:
        code = importlib.import_module(module).main(argv)
    except SystemExit as exc:  # argparse errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


TINY = ["--frames", "256", "--n-envs", "4", "--n-steps", "64", "--batch-size", "64", "--no-progress"]


def check_run_folder(out, method, seed):
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["method"] == method and cfg["seed"] == seed
    header = (out / "metrics.csv").read_text().splitlines()[0].split(",")
    assert {"frames", "return_mean"} <= set(header)
    assert (out / "model.safetensors").exists()


def check_result(stdout, env, episodes):
    result = json.loads(stdout.strip().splitlines()[-1])
    assert {"env", "episodes", "return_mean", "return_std", "success_rate"} <= set(result)
    assert result["env"] == env and result["episodes"] == episodes
    assert 0.0 <= result["success_rate"] <= 1.0
    return result


def test_cli_round_trip_in_a_fresh_interpreter(tmp_path):
    out = tmp_path / "kian"
    r = run("-m", "kgrl_min.train", "--env", "MiniGrid-DoorKey-5x5-v0", "--method", "kian", "--seed", "1",
            "--out", str(out), *TINY)
    assert r.returncode == 0, r.stderr
    check_run_folder(out, "kian", 1)
    r = run("-m", "kgrl_min.evaluate", str(out), "--env", "MiniGrid-Empty-Random-6x6-v0", "--episodes", "5", "--seed", "2")
    assert r.returncode == 0, r.stderr
    check_result(r.stdout, "MiniGrid-Empty-Random-6x6-v0", 5)


@pytest.mark.parametrize("method", ["bc", "ppo", "ppo_bc", "kogun", "a2t", "kian", "kian_naive"])
def test_cli_train_then_evaluate(tmp_path, method, capsys):
    out = tmp_path / method
    code, _, err = call("kgrl_min.train", ["--env", "MiniGrid-DoorKey-5x5-v0", "--method", method, "--seed", "1",
                                           "--out", str(out), *TINY], capsys)
    assert code == 0, err
    check_run_folder(out, method, 1)
    code, stdout, err = call("kgrl_min.evaluate", [str(out), "--env", "MiniGrid-Empty-Random-6x6-v0",
                                                   "--episodes", "5", "--seed", "2"], capsys)
    assert code == 0, err
    check_result(stdout, "MiniGrid-Empty-Random-6x6-v0", 5)


def test_evaluate_is_reproducible(tmp_path, capsys):
    out = tmp_path / "kian"
    assert call("kgrl_min.train", ["--env", "MiniGrid-DoorKey-5x5-v0", "--method", "kian", "--seed", "0",
                                   "--out", str(out), *TINY], capsys)[0] == 0
    args = [str(out), "--env", "MiniGrid-DoorKey-5x5-v0", "--episodes", "7", "--seed", "3"]
    a = check_result(call("kgrl_min.evaluate", args, capsys)[1], "MiniGrid-DoorKey-5x5-v0", 7)
    b = check_result(call("kgrl_min.evaluate", args, capsys)[1], "MiniGrid-DoorKey-5x5-v0", 7)
    assert a == b


def test_cli_custom_knowledge_and_errors(tmp_path, capsys):
    out = tmp_path / "k"
    code, _, err = call("kgrl_min.train", ["--env", "MiniGrid-DoorKey-5x5-v0", "--method", "kian", "--seed", "0",
                                           "--out", str(out), "--knowledge", "pick_up_the_key,go_to_the_goal", *TINY], capsys)
    assert code == 0, err
    assert json.loads((out / "config.json").read_text())["knowledge"] == ["go_to_the_goal", "pick_up_the_key"]
    bad = tmp_path / "bad"  # each bad command below would write here; none may leave it behind
    code, _, err = call("kgrl_min.train", ["--env", "MiniGrid-Nope-v0", "--method", "kian", "--frames", "10",
                                           "--out", str(bad)], capsys)
    assert code != 0 and "unknown env id 'MiniGrid-Nope-v0'" in err
    code, _, err = call("kgrl_min.train", ["--env", "MiniGrid-DoorKey-5x5-v0", "--method", "kian", "--frames", "10",
                                           "--out", str(bad), "--knowledge", "pick_up_the_kee"], capsys)
    assert code != 0 and "pick_up_the_kee" in err
    code, _, err = call("kgrl_min.train", ["--env", "MiniGrid-DoorKey-5x5-v0", "--method", "kain", "--frames", "10",
                                           "--out", str(bad)], capsys)
    assert code != 0 and "kain" in err
    assert not bad.exists()
    # Dynamic-Obstacles has 3 actions: a 7-action agent cannot be evaluated there
    code, _, err = call("kgrl_min.evaluate", [str(out), "--env", "MiniGrid-Dynamic-Obstacles-16x16-v0", "--episodes", "2"], capsys)
    assert code != 0 and "not transferable" in err
    # a broken checkpoint is a clear error, not a traceback
    (out / "model.safetensors").write_bytes(b"garbage")
    code, _, err = call("kgrl_min.evaluate", [str(out), "--env", "MiniGrid-DoorKey-5x5-v0", "--episodes", "2"], capsys)
    assert code == 2 and "unreadable" in err


def test_cli_interrupt_saves_the_actor(tmp_path, capsys, monkeypatch):
    """Ctrl-C during the third update: the first two are kept, saved and marked interrupted."""
    from kgrl_min.ppo import PPO

    real_update, calls = PPO.update, []

    def update(self, adv, ret):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_update(self, adv, ret)

    monkeypatch.setattr(PPO, "update", update)
    out = tmp_path / "stopped"
    code, stdout, err = call("kgrl_min.train", ["--env", "MiniGrid-DoorKey-5x5-v0", "--method", "kian", "--seed", "0",
                                                "--out", str(out), *TINY[:1], "100000", *TINY[2:]], capsys)
    assert code == 130 and "interrupted after 512 of 100000 frames" in err
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["interrupted"] is True and cfg["frames_done"] == 512
    assert json.loads(stdout.strip().splitlines()[-1])["interrupted"] is True
    actor, meta = load_actor(out / "model.safetensors")
    assert meta["config"]["frames_done"] == 512
    # a run that reaches --frames is not marked
    code, _, err = call("kgrl_min.train", ["--env", "MiniGrid-DoorKey-5x5-v0", "--method", "ppo", "--seed", "0",
                                           "--out", str(tmp_path / "full"), *TINY], capsys)
    assert code == 0, err
    assert json.loads((tmp_path / "full" / "config.json").read_text())["interrupted"] is False
