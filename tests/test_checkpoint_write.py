"""Checkpoint writing and the checks on reading: a crash half-way through a write, fsync
before the rename, and the format, family, method and knowledge checks."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch
from safetensors.torch import save_file

import kgrl_min.checkpoint as ck
import kgrl_min.files as files
from kgrl_min.actors import make_actor
from kgrl_min.checkpoint import (
    CheckpointError,
    check_knowledge,
    load_actor,
    read_model,
    read_tensors,
    save_actor,
    write_tensors,
)
from kgrl_min.files import atomic_write, atomic_write_text

NAMES = ["go_to_the_goal", "pick_up_the_key"]


def test_crash_in_the_middle_of_a_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "model.safetensors"
    path.write_bytes(b"the old checkpoint")

    def half_then_crash(tmp):
        with open(tmp, "wb") as fh:
            fh.write(b"half a new")
            fh.flush()
        raise KeyboardInterrupt  # Ctrl-C (or a kill) half-way through the write

    with pytest.raises(KeyboardInterrupt):
        atomic_write(path, half_then_crash)
    assert path.read_bytes() == b"the old checkpoint"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "model.safetensors"
    ]  # no temp file


def test_write_goes_to_a_temporary_file_beside_the_target(tmp_path):
    path = tmp_path / "sub" / "config.json"  # a missing folder is created
    seen = []

    def writer(tmp):
        seen.append(Path(tmp))
        assert not path.exists()  # nothing under the real name while writing
        Path(tmp).write_text("new")

    atomic_write(path, writer)
    assert path.read_text() == "new"
    assert (
        seen[0] != path and seen[0].parent == path.parent
    )  # same folder: rename is atomic
    assert sorted(p.name for p in path.parent.iterdir()) == ["config.json"]
    atomic_write_text(path, "newer")
    assert path.read_text() == "newer"


def test_data_is_flushed_to_disk_before_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src)))
        real_replace(src, dst)

    monkeypatch.setattr(files.os, "fsync", fsync)
    monkeypatch.setattr(files.os, "replace", replace)
    atomic_write_text(tmp_path / "a.txt", "x")
    assert [e[0] for e in events] == ["fsync", "replace"]
    assert events[0][1] == events[1][1]  # the file flushed is the file renamed


def foreign(path, metadata):
    save_file({"w": torch.zeros(2)}, str(path), metadata=metadata)
    return path


def test_format_check_rejects_other_safetensors_files(tmp_path):
    with pytest.raises(CheckpointError, match="not a kgrl_min checkpoint"):
        read_tensors(foreign(tmp_path / "a.safetensors", {"format": "someone-else-1"}))
    with pytest.raises(CheckpointError, match="not a kgrl_min checkpoint"):
        read_tensors(foreign(tmp_path / "b.safetensors", None))
    with pytest.raises(CheckpointError, match="broken metadata"):
        read_tensors(
            foreign(tmp_path / "c.safetensors", {"format": ck.FORMAT, "meta": "{oops"})
        )


def test_tensors_and_metadata_round_trip(tmp_path):
    t = torch.arange(6.0).reshape(2, 3)
    write_tensors(
        tmp_path / ck.MODEL_FILE, {"t": t.T}, {"b": [1, 2], "a": "x"}
    )  # non-contiguous
    tensors, meta = read_tensors(tmp_path)  # a folder means its model file
    assert torch.equal(tensors["t"], t.T) and meta == {"a": "x", "b": [1, 2]}


@pytest.fixture
def minigrid_ckpt(tmp_path):
    path = tmp_path / "model.safetensors"
    save_actor(path, make_actor("kian", 7, NAMES), {"method": "kian"})
    return path


def test_family_check(minigrid_ckpt):
    from kgrl_min.checkpoint import load_fetch_actor

    with pytest.raises(CheckpointError, match="minigrid/kian model, not a fetch actor"):
        read_model(minigrid_ckpt, "fetch", ["kian"])
    with pytest.raises(CheckpointError, match="not a fetch actor"):
        load_fetch_actor(minigrid_ckpt)
    tensors, meta = read_tensors(minigrid_ckpt)
    meta["family"] = "fetch"
    write_tensors(minigrid_ckpt, tensors, meta)
    with pytest.raises(CheckpointError, match="fetch/kian model, not a minigrid actor"):
        load_actor(minigrid_ckpt)


def test_method_check(minigrid_ckpt):
    with pytest.raises(CheckpointError, match="minigrid/kian model"):
        read_model(minigrid_ckpt, "minigrid", ["ppo", "a2t"])
    tensors, meta = read_model(minigrid_ckpt, "minigrid", ["kian"])
    assert meta["method"] == "kian" and meta["knowledge"] == NAMES


def test_weights_that_do_not_fit_are_a_checkpoint_error(minigrid_ckpt):
    tensors, meta = read_tensors(minigrid_ckpt)
    meta["n_actions"] = 3  # the saved heads have 7 outputs
    write_tensors(minigrid_ckpt, tensors, meta)
    with pytest.raises(CheckpointError, match="do not fit the kian actor"):
        load_actor(minigrid_ckpt)


def test_a_missing_tensor_is_a_checkpoint_error(minigrid_ckpt):
    tensors, meta = read_tensors(minigrid_ckpt)
    del tensors[sorted(tensors)[0]]
    write_tensors(minigrid_ckpt, tensors, meta)
    with pytest.raises(CheckpointError, match="do not fit the kian actor"):
        load_actor(minigrid_ckpt)


def test_knowledge_check_compares_as_sets_and_names_both_sides():
    meta = {"knowledge": ["a", "b"]}
    check_knowledge(meta, ["b", "a"])  # order does not matter
    check_knowledge(meta, None)  # nothing asked for, nothing checked
    with pytest.raises(CheckpointError, match=r"missing \['b'\]$"):
        check_knowledge(meta, ["a"])
    with pytest.raises(
        CheckpointError,
        match=r"asked for \['a', 'b', 'c'\]; not in checkpoint \['c'\]$",
    ):
        check_knowledge(meta, ["a", "b", "c"])
    with pytest.raises(CheckpointError, match="trained with knowledge set"):
        check_knowledge({}, ["a"])


def test_saved_metadata_describes_the_actor(minigrid_ckpt):
    _, meta = read_tensors(minigrid_ckpt)
    assert (meta["family"], meta["method"], meta["n_actions"]) == (
        "minigrid",
        "kian",
        7,
    )
    assert meta["actor_kwargs"] == {"d_k": 8, "fusion": "modified", "temperature": 1.0}
    assert json.loads(json.dumps(meta)) == meta
