"""Checkpoints: tensors in safetensors, the configuration and knowledge-set names as JSON metadata.

Writing is atomic (a temporary file in the same folder, flushed to disk, then renamed over the
target), so a crash never leaves half a checkpoint under the real name; files get the mode the
user's umask allows, like any other file they write. Loading never unpickles: safetensors holds
only tensors and strings. A truncated or foreign file, and a checkpoint whose knowledge set does
not match the one asked for, raise :class:`CheckpointError`.

Resume state (``resume.safetensors`` in a run folder, see :class:`ResumeCheckpointer`): the same
format, holding everything a run needs to continue bit for bit: weights, optimiser states,
every random generator (torch, numpy, Python's ``random``, each env's), the episode log, the
metrics rows so far and the algorithm's position. Generator states and counters are JSON in
the metadata; arrays are tensors. The algorithms decide what goes in; this module only writes,
reads and times it.
"""

from __future__ import annotations

import json
import random
import time
from pathlib import Path

import numpy as np

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file

from .actors import (
    CONTINUOUS_METHODS,
    METHODS,
    ActorCritic,
    make_actor,
    make_continuous_actor,
)
from .files import atomic_write

FORMAT = "kgrl_min-checkpoint-1"
MODEL_FILE = "model.safetensors"
RESUME_FILE = "resume.safetensors"
CONFIG_FILE = "config.json"
METRICS_FILE = "metrics.csv"
#: what ``kgrl_min.train`` writes into a run folder (``--overwrite`` removes exactly these)
RUN_FILES = (CONFIG_FILE, METRICS_FILE, MODEL_FILE, RESUME_FILE)


class CheckpointError(ValueError):
    """A checkpoint that cannot be read, or does not fit what the caller asked for."""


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
        with safe_open(path, framework="pt") as fh:
            metadata = fh.metadata() or {}
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(
            f"checkpoint {path} is unreadable (truncated or not a "
            f"safetensors file): {exc}"
        ) from exc
    if metadata.get("format") != FORMAT:
        raise CheckpointError(
            f"{path} is not a kgrl_min checkpoint (format {metadata.get('format')!r})"
        )
    try:
        meta = json.loads(metadata["meta"])
    except (KeyError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"checkpoint {path} has broken metadata: {exc}") from exc
    if not isinstance(meta, dict):
        raise CheckpointError(f"checkpoint {path} has broken metadata (not an object)")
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
    """``(tensors, meta)`` of a checkpoint that must hold a ``family`` model of one of
    ``methods`` (and, with ``knowledge``, that knowledge set)."""
    tensors, meta = read_tensors(path)
    check_knowledge(meta, knowledge, path)
    if meta.get("family") != family or meta.get("method") not in methods:
        raise CheckpointError(
            f"{path} holds a {meta.get('family')}/{meta.get('method')} "
            f"model, not a {family} actor"
        )
    return tensors, meta


def load_state(path, module, state: dict, method: str) -> None:
    """``module.load_state_dict(state)``, a mismatch reported as :class:`CheckpointError`."""
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()
        detail = " ".join(line.strip() for line in first[:3])
        raise CheckpointError(
            f"{path}: its weights do not fit the {method} actor its "
            f"metadata describes ({detail})"
        ) from exc


#: no task has more actions or observation numbers than this: a larger size is a crafted file
MAX_DIM = 4096


def meta_dims(path, meta: dict, *keys) -> list[int]:
    """The sizes ``meta`` gives under ``keys``, each a whole number from 1 to ``MAX_DIM``
    (checked before a layer of that size is built), else CheckpointError."""
    for k in keys:
        v = meta.get(k)
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_DIM:
            raise CheckpointError(f"{path}: its metadata gives {k} = {v!r}, not a whole "
                                  f"number from 1 to {MAX_DIM}")
    return [meta[k] for k in keys]


def build_from_meta(path, build):
    """``build()``, with metadata that cannot make an actor reported as CheckpointError."""
    try:
        return build()
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{path}: its metadata does not describe an actor this "
            f"kgrl_min can build ({type(exc).__name__}: {exc})"
        ) from exc


def save_actor(path, actor, config: dict) -> None:
    """Save a MiniGrid actor-critic: its weights, its constructor arguments and ``config``."""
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
    tensors, meta = read_model(path, "minigrid", METHODS, knowledge)
    (n_actions,) = meta_dims(path, meta, "n_actions")
    actor = build_from_meta(
        path,
        lambda: make_actor(
            meta["method"],
            n_actions,
            meta["knowledge"],
            **meta.get("actor_kwargs", {}),
        ),
    )
    load_state(path, actor, tensors, meta["method"])
    return actor, meta


def save_fetch_agent(path, agent, config: dict) -> None:
    """Save a Fetch agent (a :class:`kgrl_min.sac.SAC`): its actor's constructor arguments
    and ``config`` as metadata, the actor's and critics' weights and alpha as tensors."""
    actor = agent.actor
    meta = {
        "family": "fetch",
        "method": config["method"],
        "env": config["env"],
        "obs_dim": actor.obs_dim,
        "act_dim": actor.act_dim,
        "knowledge": list(actor.knowledge_names),
        "knowledge_stds": list(actor.knowledge_stds),
        "actor_kwargs": actor.extra_config(),
        "config": config,
    }
    write_tensors(path, agent.state_tensors(), meta)


def load_fetch_actor(path, knowledge=None):
    """``(actor, meta)`` from a Fetch checkpoint; with ``knowledge`` (names) check it matches."""
    tensors, meta = read_model(path, "fetch", CONTINUOUS_METHODS, knowledge)
    obs_dim, act_dim = meta_dims(path, meta, "obs_dim", "act_dim")

    def build():
        kw = dict(meta.get("actor_kwargs", {}))
        for k in ("hidden", "query_hidden", "attention_hidden"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return make_continuous_actor(
            meta["method"],
            obs_dim,
            act_dim,
            meta["knowledge"],
            meta.get("knowledge_stds", ()),
            **kw,
        )

    actor = build_from_meta(path, build)
    state = {
        k[len("actor.") :]: v for k, v in tensors.items() if k.startswith("actor.")
    }
    load_state(path, actor, state, meta["method"])
    return actor, meta


# --- resume state -------------------------------------------------------------------------
def rng_state() -> tuple[dict[str, torch.Tensor], dict]:
    """Torch's, numpy's global and Python's ``random`` generator states: (tensors, JSON)."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    version, py_state, py_gauss = random.getstate()
    tensors = {
        "rng.torch": torch.get_rng_state(),
        "rng.numpy": torch.from_numpy(keys.astype(np.int64)),
    }
    meta = {
        "numpy": [kind, int(pos), int(has_gauss), float(cached)],
        "python": [version, list(py_state), py_gauss],
    }
    return tensors, meta


def set_rng_state(tensors: dict, meta: dict) -> None:
    torch.set_rng_state(tensors["rng.torch"])
    kind, pos, has_gauss, cached = meta["numpy"]
    keys = tensors["rng.numpy"].numpy().astype(np.uint32)
    np.random.set_state((kind, keys, pos, has_gauss, cached))
    version, py_state, py_gauss = meta["python"]
    random.setstate((version, tuple(py_state), py_gauss))


def generator_state(gen: np.random.Generator) -> dict:
    """A numpy Generator's bit-generator state as JSON (its 128-bit ints are plain ints)."""
    return gen.bit_generator.state


def set_generator_state(gen: np.random.Generator, state: dict) -> None:
    gen.bit_generator.state = state


def optimizer_state(prefix: str, opt) -> tuple[dict[str, torch.Tensor], dict]:
    """An optimiser's ``state_dict`` split into tensors and JSON (no pickle)."""
    sd = opt.state_dict()
    tensors, state_meta = {}, {}
    for pid, st in sd["state"].items():
        names = []
        for name, v in st.items():
            if not isinstance(v, torch.Tensor):
                raise TypeError(f"optimiser state {name!r} is not a tensor")
            tensors[f"{prefix}.{pid}.{name}"] = v
            names.append(name)
        state_meta[str(pid)] = names
    return tensors, {"state": state_meta, "param_groups": sd["param_groups"]}


def load_optimizer_state(prefix: str, opt, tensors: dict, meta: dict) -> None:
    state = {
        int(pid): {n: tensors[f"{prefix}.{pid}.{n}"] for n in names}
        for pid, names in meta["state"].items()
    }
    opt.load_state_dict({"state": state, "param_groups": meta["param_groups"]})


class ResumeCheckpointer:
    """Writes a run's resume state every ``every`` updates and/or every ``minutes`` minutes.

    The algorithm calls :meth:`maybe_save` at each point where its state is whole (after a
    PPO update, after a batch of SAC episodes) with a function that builds the state; the
    state is built only when a checkpoint is due. ``every=0`` and ``minutes=0`` switch that
    trigger off. A write is atomic: a kill during it leaves the previous checkpoint intact.
    """

    def __init__(self, folder, every: int = 0, minutes: float = 0.0, after_save=None):
        self.path = Path(folder) / RESUME_FILE
        self.every, self.minutes = int(every), float(minutes)
        #: called after each write (``kgrl_min.train``: the first one commits --overwrite)
        self.after_save = after_save
        self._since = 0
        self._last = time.monotonic()

    def due(self) -> bool:
        self._since += 1
        if self.every > 0 and self._since >= self.every:
            return True
        return self.minutes > 0 and time.monotonic() - self._last >= 60.0 * self.minutes

    def save(self, tensors: dict, meta: dict) -> None:
        rng_t, rng_m = rng_state()
        write_tensors(self.path, {**tensors, **rng_t}, {**meta, "global_rng": rng_m})
        self._since = 0
        self._last = time.monotonic()
        if self.after_save is not None:
            self.after_save()

    def maybe_save(self, build) -> bool:
        if not self.due():
            return False
        self.save(*build())
        return True


def read_resume(folder, family: str):
    """``(tensors, meta)`` of a run folder's resume state, or None when it has none."""
    path = Path(folder) / RESUME_FILE
    if not path.exists():
        return None
    tensors, meta = read_tensors(path)
    if meta.get("resume_family") != family:
        raise CheckpointError(
            f"{path} holds resume state of a {meta.get('resume_family')!r} "
            f"run, not a {family!r} one"
        )
    return tensors, meta


def restore_rng(tensors: dict, meta: dict, path="resume state") -> None:
    try:
        set_rng_state(tensors, meta["global_rng"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path} has broken generator states: {exc}") from exc
