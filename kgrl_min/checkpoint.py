"""Checkpoints: tensors in safetensors, the configuration and knowledge-set names as JSON metadata.

Writing is atomic (a temporary file in the same folder, flushed to disk, then renamed over the
target), so a crash never leaves half a checkpoint under the real name. Loading never unpickles:
safetensors holds only tensors and strings. A truncated or foreign file, and a checkpoint whose
knowledge set does not match the one asked for, raise :class:`CheckpointError`.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

FORMAT = "kgrl_min-checkpoint-1"
MODEL_FILE = "model.safetensors"


class CheckpointError(ValueError):
    """A checkpoint that cannot be read, or does not fit what the caller asked for."""


def atomic_write(path: str | os.PathLike, write) -> None:
    """Call ``write(tmp_path)`` then rename ``tmp_path`` over ``path`` (same filesystem)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path, text: str) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def write_tensors(path, tensors: dict[str, torch.Tensor], meta: dict) -> None:
    """Save ``tensors`` with ``meta`` (JSON-serialisable) atomically."""
    tensors = {k: v.detach().cpu().contiguous().clone() for k, v in tensors.items()}
    metadata = {"format": FORMAT, "meta": json.dumps(meta, sort_keys=True)}
    atomic_write(path, lambda tmp: save_file(tensors, tmp, metadata=metadata))


def read_tensors(path) -> tuple[dict[str, torch.Tensor], dict]:
    """Load ``(tensors, meta)`` from a file written by :func:`write_tensors`."""
    path = Path(path)
    if path.is_dir():
        path = path / MODEL_FILE
    if not path.exists():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        tensors = load_file(path)
        from safetensors import safe_open

        with safe_open(path, framework="pt") as fh:
            metadata = fh.metadata() or {}
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"checkpoint {path} is unreadable (truncated or not a safetensors file): {exc}") from exc
    if metadata.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a kgrl_min checkpoint (format {metadata.get('format')!r})")
    try:
        meta = json.loads(metadata["meta"])
    except (KeyError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"checkpoint {path} has broken metadata: {exc}") from exc
    return tensors, meta


def check_knowledge(meta: dict, expected, path="checkpoint") -> None:
    """Raise unless the checkpoint's knowledge-set names equal ``expected`` (as sets)."""
    saved = list(meta.get("knowledge", []))
    if expected is not None and sorted(saved) != sorted(expected):
        missing = sorted(set(saved) - set(expected))
        extra = sorted(set(expected) - set(saved))
        raise CheckpointError(
            f"{path} was trained with knowledge set {sorted(saved)}, asked for {sorted(expected)}"
            + (f"; missing {missing}" if missing else "")
            + (f"; not in checkpoint {extra}" if extra else "")
        )


def read_model(path, family: str, methods, knowledge=None) -> tuple[dict, dict]:
    """``(tensors, meta)`` of a checkpoint that must hold a ``family`` model of one of ``methods``
    (and, with ``knowledge``, that knowledge set)."""
    tensors, meta = read_tensors(path)
    check_knowledge(meta, knowledge, path)
    if meta.get("family") != family or meta.get("method") not in methods:
        raise CheckpointError(f"{path} holds a {meta.get('family')}/{meta.get('method')} model, not a {family} actor")
    return tensors, meta


def load_state(path, module, state: dict, method: str) -> None:
    """``module.load_state_dict(state)``, a mismatch reported as :class:`CheckpointError`."""
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path} does not fit a {method} actor: {exc}") from exc


def save_actor(path, actor, config: dict) -> None:
    """Save a MiniGrid actor-critic: its weights, its constructor arguments and ``config``."""
    from .actors import ActorCritic

    assert isinstance(actor, ActorCritic)
    meta = {
        "family": "minigrid",
        "method": config["method"],
        "n_actions": actor.n_actions,
        "knowledge": list(actor.knowledge_names),
        "actor_kwargs": actor.extra_config(),
        "config": config,
    }
    write_tensors(path, actor.state_dict(), meta)


def load_actor(path, knowledge=None):
    """Load ``(actor, meta)``; with ``knowledge`` (names), check it matches the checkpoint's."""
    from .actors import METHODS, make_actor

    tensors, meta = read_model(path, "minigrid", METHODS, knowledge)
    actor = make_actor(meta["method"], meta["n_actions"], meta["knowledge"], **meta.get("actor_kwargs", {}))
    load_state(path, actor, tensors, meta["method"])
    return actor, meta
