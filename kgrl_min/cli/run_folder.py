"""The run folder ``--out``: refusing an existing run, ``--overwrite``, ``--resume``,
the folder's lock, and the one sequence every run follows (config.json first, training
with resume checkpoints, the model, config.json completed).

A run folder holds exactly :data:`kgrl_min.checkpoint.RUN_FILES`; a trainer removes only
those, so a folder is data the trainer never loses by accident.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import sys
from dataclasses import fields
from pathlib import Path

from ..checkpoint import (
    CONFIG_FILE,
    METRICS_FILE,
    MODEL_FILE,
    RESUME_FILE,
    RUN_FILES,
    ResumeCheckpointer,
    read_resume,
)
from ..configs import PPOConfig, SACConfig
from ..envs import is_fetch
from ..files import atomic_write_text
from ..knowledge import recorded_import_paths, repeat_argument
from ..locks import TRAIN_LOCK, Busy, FolderLock, describe
from ..metrics import json_line
from ..numerics import state as numerics_state
from . import flags
from .arg_types import SEED_LIMIT
from .errors import UsageError

#: ``--overwrite`` trains here, inside ``--out``, until the new run's first checkpoint
STAGING = ".overwrite"
#: in STAGING: the names of the files that replace the old run's (written before moving)
COMMIT = "COMMIT"


class RunFolder:
    """``--out``: refuse an existing run unless asked to replace it; after a failed
    start, leave nothing behind (no half-written files, no empty folder).

    While a run writes the folder (:meth:`open` to :meth:`close`) it holds the folder's
    ``.train.lock`` (:mod:`kgrl_min.locks`; the kernel frees it if the trainer dies): a
    second trainer on the folder (``--out``, ``--overwrite``, ``--resume``) is refused
    with one line, and a sweep never deletes it. ``--overwrite`` of an existing run
    trains in ``DIR/.overwrite/`` until the new run's first checkpoint is on disk (its
    first ``resume.safetensors``, or its model at the end); only then do its files
    replace the old run's (:meth:`commit`). A new run that fails or is killed before
    that leaves the old run as it was (what it wrote in ``.overwrite/`` goes at the next
    start)."""

    def __init__(self, path: Path, overwrite: bool = False, resume: bool = False):
        self.path = path
        if path.exists() and not path.is_dir():
            raise UsageError(f"--out {path} is a file, not a folder")
        # the folder, or the nearest one above it that exists, must take new files: else
        # the run would fail at its first write
        base = next(p for p in (path, *path.absolute().parents) if p.exists())
        if not base.is_dir():
            raise UsageError(f"--out {path}: {base} is a file, not a folder")
        if not os.access(base, os.W_OK | os.X_OK):
            raise UsageError(
                f"--out {path}: cannot write in {base} (permission denied)")
        self.created = not path.exists()
        self.overwrite, self.resume = overwrite, resume
        self.lock = None
        self.work = path  # where the run writes: path, or its staging folder
        self.staged = False  # writing in the staging folder: the old run untouched
        self.replacing = self.replaced = False  # an old run to replace; replaced it
        self._refuse_existing()

    @property
    def staging(self) -> Path:
        return self.path / STAGING

    def _refuse_existing(self) -> None:
        path = self.path
        self.existing = (
            [f for f in RUN_FILES if (path / f).exists()] if path.is_dir() else []
        )
        if self.existing and not (self.overwrite or self.resume):
            raise UsageError(
                f"--out {path} already holds a run ({', '.join(self.existing)}); "
                f"continue it with --resume {path}, or replace it with --overwrite"
            )

    def open(self) -> None:
        """Make the folder and take its lock; settle what a killed ``--overwrite`` left;
        with ``--overwrite`` of an existing run, write into the staging folder."""
        self.path.mkdir(parents=True, exist_ok=True)
        try:
            self.lock = FolderLock(self.path / TRAIN_LOCK).acquire()
        except Busy as exc:
            self._remove_if_empty()
            raise UsageError(
                f"{self.path} is in use by a running training "
                f"({describe(exc.holder)}); "
                "wait for it to end"
            ) from None
        try:
            if (self.staging / COMMIT).exists():  # killed while committing: finish
                self._move_staged()
            elif self.staging.exists():  # killed before its first checkpoint: drop it
                shutil.rmtree(self.staging)
            self._refuse_existing()  # (what the line above finished may be a run)
            self.remove_temporaries()
            if self.overwrite and self.existing and not self.resume:
                self.staging.mkdir()
                self.work, self.staged, self.replacing = self.staging, True, True
        except BaseException:
            self.close()
            raise

    def commit(self) -> None:
        """The new run's first checkpoint is on disk: its files replace the old run's (a
        no-op unless it writes in the staging folder)."""
        if not self.staged:
            return
        names = [f for f in RUN_FILES if (self.staging / f).exists()]
        atomic_write_text(self.staging / COMMIT, "\n".join(names) + "\n")
        self._move_staged()
        self.work, self.staged, self.replaced = self.path, False, True

    def _move_staged(self) -> None:
        """Replace the old run's files with those COMMIT names (again after a kill: each
        step can be repeated). config.json first: from then on the folder's config is
        the new run's, whose resume state (if any) follows."""
        listed = (self.staging / COMMIT).read_text().split()
        names = [f for f in RUN_FILES if f in listed]  # the folder is data: only these
        for f in sorted(names, key=lambda f: f != CONFIG_FILE):
            if (self.staging / f).exists():
                os.replace(self.staging / f, self.path / f)
            if f == CONFIG_FILE:
                for old in RUN_FILES:
                    if old not in names:
                        (self.path / old).unlink(missing_ok=True)
        shutil.rmtree(self.staging)

    def remove_temporaries(self) -> None:
        """Half-written files of a process killed while writing (never read: they are
        renamed into place only once complete)."""
        for f in RUN_FILES:
            for tmp in self.path.glob(f".{f}.*.tmp"):
                tmp.unlink(missing_ok=True)

    def discard(self) -> None:
        """A run that failed before its first checkpoint: remove what it wrote (with
        ``--overwrite``, the staging folder: the old run stays as it was)."""
        if self.staged:
            shutil.rmtree(self.staging, ignore_errors=True)
        else:
            for f in RUN_FILES:
                (self.path / f).unlink(missing_ok=True)
            self.remove_temporaries()
        self.close()
        self._remove_if_empty()

    def _remove_if_empty(self) -> None:
        if self.created and self.path.is_dir() and not any(self.path.iterdir()):
            self.path.rmdir()

    def close(self) -> None:
        """Release the folder's lock (and remove the lock file)."""
        if self.lock is not None:
            self.lock.release()
            self.lock = None


#: what a resume accepts in a run's config.json: key -> its JSON types (None: null);
#: a key not listed here is refused (a hand-edited or foreign file)
NUMBER, TEXT = (int, float), (str,)
CONFIG_TYPES = {
    "env": TEXT, "method": TEXT, "frames": (int,), "seed": (int,),
    "frames_done": (int,),
    "interrupted": (bool,), "complete": (bool,), "knowledge": (list,),
    "knowledge_arg": (list, None), "knowledge_sources": (dict, None),
    "temperature": (*NUMBER, None), "query_gain": (*NUMBER, None),
    "preset": (*TEXT, None), "knowledge_conditions": (*TEXT, None),
    "inner_key": (*TEXT, None), "knowledge_encoding": (*TEXT, None),
    "fusion_space": (*TEXT, None), "init_keys": (*TEXT, None), "key_map": (dict, None),
    "ppo": (dict,), "sac": (dict,), "numerics": (dict,), "resumed_under": (list,),
    "knowledge_schedule": (*TEXT, None), "knowledge_pool": (list, None),
}


def _of_type(value, types) -> bool:
    if value is None:
        return None in types
    if isinstance(value, bool):  # JSON's true is no number
        return bool in types
    return isinstance(value, tuple(t for t in types if t is not None))


def _settings_problem(cls, block) -> str | None:
    """What is wrong with a run's ``ppo``/``sac`` block (ranges: ``cls.validate``
    later)."""
    defaults = {f.name: f.default for f in fields(cls)}
    unknown = sorted(set(block) - set(defaults))
    if unknown:
        return f"unknown setting {unknown[0]!r}"
    for k, v in block.items():
        d = defaults[k]
        want = ((bool,) if isinstance(d, bool) else NUMBER if isinstance(d, float)
                else (int,) if isinstance(d, int) else TEXT if isinstance(d, str)
                else (list,))
        if not _of_type(v, want):
            return f"{k} {json.dumps(v)[:40]}"
    return None


def load_run_config(folder: Path) -> dict:
    """The run's config.json, checked key by key: a broken file is one line, not a
    traceback somewhere inside the trainer."""
    path = folder / CONFIG_FILE
    if not folder.is_dir():
        raise UsageError(f"--resume {folder}: no such folder")
    if not path.exists():
        raise UsageError(f"--resume {folder}: not a kgrl_min run (no {CONFIG_FILE})")
    try:
        cfg = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UsageError(
            f"--resume {folder}: {CONFIG_FILE} is unreadable ({exc})"
        ) from None
    need = {"env", "method", "frames", "seed"}
    if not isinstance(cfg, dict) or not need <= set(cfg):
        raise UsageError(f"--resume {folder}: {CONFIG_FILE} lacks {sorted(need)}")
    bad = [k for k in cfg if k not in CONFIG_TYPES]
    bad = [f"unknown key {bad[0]!r}"] if bad else []
    bad += [f"{k} {json.dumps(v)[:40]}" for k, v in cfg.items()
            if k in CONFIG_TYPES and not _of_type(v, CONFIG_TYPES[k])]
    if not bad:
        if cfg["frames"] < 1:
            bad.append(f"frames {cfg['frames']}")
        if not 0 <= cfg["seed"] < SEED_LIMIT:
            bad.append(f"seed {cfg['seed']} (0 <= S < 2**31)")
        if not all(isinstance(n, str) for n in cfg.get("knowledge", [])):
            bad.append("knowledge (not a list of names)")
        # the trainer's settings: the block of the env's family, every key known
        block, cls = ("sac", SACConfig) if is_fetch(cfg["env"]) else ("ppo", PPOConfig)
        if block not in cfg:
            bad.append(f"no {block!r} settings")
        elif problem := _settings_problem(cls, cfg[block]):
            bad.append(f"{block}: {problem}")
    if bad:
        raise UsageError(
            f"--resume {folder}: {CONFIG_FILE} is broken ({', '.join(bad)})")
    return cfg


def resume_arguments(args, parser):
    """Fill ``args`` from the run's own config.json; refuse flags that would change the
    run."""
    given = [k for k in flags.RUN_FLAGS if getattr(args, k) is not None]
    given += flags.given(args, "ppo_") + flags.given(args, "sac_")
    if given:
        raise UsageError(
            f"--resume continues {args.resume} with its own config; drop "
            f"{', '.join(flags.flag(k) for k in given)}"
        )
    cfg = load_run_config(args.resume)
    args.env, args.method, args.frames, args.seed = (
        cfg["env"],
        cfg["method"],
        int(cfg["frames"]),
        int(cfg["seed"]),
    )
    args.out, args.temperature = args.resume, cfg.get("temperature")
    args.preset = cfg.get("preset")
    for name in (*flags.KIAN_OPTIONS, "knowledge_conditions", "key_map"):
        setattr(args, name, cfg.get(name))
    args.init_keys = Path(cfg["init_keys"]) if cfg.get("init_keys") else None
    for action in parser._actions:  # a value the flag limits to choices, as if typed
        v = getattr(args, action.dest, None)
        if action.choices and v is not None and v not in action.choices:
            raise UsageError(f"--resume {args.resume}: config.json is broken "
                             f"({action.dest} {v!r})")
    sources, recorded = cfg.get("knowledge_sources") or {}, cfg.get("knowledge_arg")
    user = recorded_import_paths(sources, recorded)
    schedule = cfg.get("knowledge_schedule")
    if args.knowledge_schedule is not None and args.knowledge_schedule != schedule:
        raise UsageError(
            f"--resume {args.resume}: " + ("the run has no knowledge schedule; drop "
                                           "--knowledge-schedule" if schedule is None
                                           else "--knowledge-schedule differs from the "
                                           f"run's own ({schedule!r})"))
    if schedule is not None:
        again = (f"--resume {args.resume} --knowledge-schedule {schedule!r}"
                 + (f" --knowledge {repeat_argument({}, recorded)}" if recorded
                    else ""))
        if args.knowledge_schedule is None:
            if user:
                raise UsageError(
                    f"{args.resume} was trained with your own knowledge "
                    f"({', '.join(user)}); kgrl_min never imports code named in a run "
                    f"folder, so say it again: {again}")
            # built-in programs only: read as data (training_knowledge, recorded=True)
            args.knowledge_schedule, args.schedule_from_run = schedule, True
            args.knowledge = recorded
        elif args.knowledge is None:
            # the user repeated the schedule, naming their code
            if recorded_import_paths({}, recorded):
                raise UsageError(
                    f"{args.resume}: say the initial set again too: {again}")
            args.knowledge = recorded  # built-in names: nothing to import
        return cfg
    if args.knowledge is None:
        if user:
            raise UsageError(
                f"{args.resume} was trained with your own knowledge "
                f"({', '.join(user)}); "
                "kgrl_min never imports code named in a run folder, so say it again: "
                f"--resume {args.resume} --knowledge "
                f"{repeat_argument(sources, recorded)}"
            )
        # names read from the run folder are data: built-in programs only
        # (knowledge_args.training_knowledge)
        args.knowledge, args.knowledge_from_run = recorded, True
    return cfg


# --- one run, start to end
# ---------------------------------------------------------------
def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Inside: ``kill`` (SIGTERM) stops a run the way Ctrl-C does, so the agent is
    saved."""
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def report_interrupt(frames_done: int, frames: int, out) -> None:
    print(
        f"interrupted after {frames_done} of {frames} frames; saved the agent to {out} "
        f"(continue with --resume {out})",
        file=sys.stderr,
    )


def train_in_folder(args, resumed, folder: RunFolder, family: str, config: dict,
                    train_fn) -> int:
    """Shared by both stacks: write config.json, train with checkpoints, save the model.

    ``train_fn(checkpoint, resume, metrics_path)`` returns ``(actor, history,
    frames_done, interrupted, summary)``.
    """
    folder.open()  # the folder's lock, from here until the run ends (a finally below)
    args.run_folder = folder  # for main's message when the run diverges
    try:
        return _train_open(args, resumed, folder, family, config, train_fn)
    finally:
        folder.close()


def _train_open(args, resumed, folder: RunFolder, family: str, config: dict, train_fn):
    out = args.out
    resume = read_resume(out, family) if resumed is not None else None
    config.update(frames_done=0, interrupted=False, complete=False)
    # the numeric pins, the CPU and torch's kernel level this run trained under
    # (kgrl_min.numerics); a resumed run keeps its start's and adds one entry per resume
    numerics = numerics_state()
    if resumed is not None and resumed.get("numerics"):
        config["numerics"] = resumed["numerics"]
        config["resumed_under"] = [*resumed.get("resumed_under", []), numerics]
    else:
        config["numerics"] = numerics

    def first_checkpoint():  # --overwrite: the new run now replaces the old one
        folder.commit()
        checkpointer.path, checkpointer.after_save = out / RESUME_FILE, None

    checkpointer = ResumeCheckpointer(
        folder.work, args.checkpoint_every, args.checkpoint_minutes,
        after_save=first_checkpoint if folder.staged else None,
    )
    try:
        if resumed is None or not (out / CONFIG_FILE).exists():
            atomic_write_text(folder.work / CONFIG_FILE,
                              json.dumps(config, indent=2) + "\n")
        with sigterm_as_interrupt():
            actor_save, history, frames_done, interrupted, summary = train_fn(
                checkpointer, resume, folder.work / METRICS_FILE
            )
    except BaseException:
        if resumed is None and (folder.staged or not (out / RESUME_FILE).exists()):
            with contextlib.suppress(OSError):  # report the first error, not this one
                folder.discard()
        raise
    if not history:
        if resumed is None:
            folder.discard()
        print(
            "error: stopped before the first update ended; nothing saved"
            + (f"; the run already in {out} is kept as it was" if folder.replacing
               else ""),
            file=sys.stderr,
        )
        return 130
    config.update(
        frames_done=frames_done, interrupted=interrupted, complete=not interrupted
    )
    actor_save(folder.work / MODEL_FILE, config)
    atomic_write_text(folder.work / CONFIG_FILE, json.dumps(config, indent=2) + "\n")
    # --overwrite without a resume checkpoint yet: the model is the first
    folder.commit()
    if interrupted:
        report_interrupt(frames_done, args.frames, out)
    else:
        # a complete run needs no resume state
        (out / RESUME_FILE).unlink(missing_ok=True)
    print(json_line({"out": str(out), **summary, "interrupted": interrupted}))
    return 130 if interrupted else 0
