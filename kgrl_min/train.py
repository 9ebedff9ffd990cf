"""``python -m kgrl_min.train --env ENV_ID --method METHOD --frames N --seed S --out DIR``

Writes ``DIR/config.json`` (everything needed to rerun or resume; written first, completed at
the end), ``DIR/metrics.csv`` (one row per update: at least ``frames,return_mean``) and the
checkpoint ``DIR/model.safetensors``.

* ``--out`` refuses a folder that already holds a run; ``--overwrite`` replaces that run's
  files (and only those) once the new run has saved its first checkpoint (until then it
  trains in ``DIR/.overwrite/`` and the old run stays whole: a new run that fails or is
  killed before that leaves the old one as it was); ``--resume DIR`` continues it.
* While it writes ``DIR`` the run holds ``DIR/.train.lock`` (``kgrl_min.locks``): a second
  trainer on the same folder is refused (one line naming the holder, exit status 2), and
  ``kgrl_min.sweep`` never deletes a folder a trainer holds.
* While it trains, the run writes ``DIR/resume.safetensors`` every ``--checkpoint-minutes``
  minutes and/or every ``--checkpoint-every`` updates (PPO) or batches of episodes (SAC):
  weights, optimisers, every random generator, the envs' positions, the episode log and the
  metrics so far (the SAC replay buffer too). A run killed at any moment, even with SIGKILL,
  continues with ``python -m kgrl_min.train --resume DIR`` and ends exactly as if it had never
  stopped: the same weights bit for bit, the same metrics apart from the ``fps`` column.
  The file is removed when the run completes.
* Ctrl-C or ``kill`` (SIGTERM) stops a run early and still saves the agent trained so far
  (``config.json`` says ``"interrupted": true``); the exit status is then 130.
* ``--knowledge`` takes built-in program names and import paths ``package.module:NAME`` of
  your own programs (a program, a list of programs or a factory); see the README.
* ``--knowledge-schedule`` changes the knowledge set while the agent learns (Def. 3.5 (1);
  :mod:`kgrl_min.knowledge.schedule`): KIAN adds or drops a key and keeps every other
  parameter and its optimiser state; A2T and KoGuN, whose networks depend on the set,
  rebuild those networks (App. C). ``metrics.csv`` then has a weight column per policy
  that was ever present (empty while absent), the set in use and where it changed.
* A bad argument, a folder it cannot write or a full disk is one line on stderr and exit
  status 2, never a traceback; seeds are ``0 <= S < 2**31``.
* Training that diverges (a non-finite loss or weight) stops with one line saying where and
  exit status 1; the last checkpoint on disk, taken before, is kept.
* The last stdout line is a JSON summary, strict JSON: ``null`` where a number is not
  finite (``return_mean`` before enough episodes ended).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import sys
from dataclasses import asdict, fields
from pathlib import Path

from .envs import UnknownEnvError, check_env_id, is_fetch, is_minigrid
from .experiments import SEED_LIMIT
from .knowledge import KnowledgeError
from .metrics import json_line
from .nets import Diverged

DISCRETE_METHODS = ("bc", "ppo", "ppo_bc", "kogun", "a2t", "kian", "kian_naive")
CHECKPOINT_MINUTES = 5.0


class UsageError(ValueError):
    """A bad command line: reported as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse, but an error is one line (the usage of ``train`` is 60 lines long)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")

    def _get_values(self, action, arg_strings):
        # Python 3.11's argparse drops the value of ``--seeds=--`` and stores [] without
        # its type or choices check (a traceback later): take "--" as the value it is
        if action.option_strings and arg_strings == ["--"]:
            value = self._get_value(action, "--")
            self._check_value(action, value)
            return value if action.nargs in (None, argparse.OPTIONAL) else [value]
        return super()._get_values(action, arg_strings)


def parse_knowledge(text):
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError("--knowledge needs at least one name")
    return names


def parse_key_map(text):
    """``"new=old,name"`` -> ``{"new": "old", "name": "name"}`` (a bare name maps to itself)."""
    out = {}
    for item in (i.strip() for i in text.split(",")):
        new, _, old = item.partition("=")
        new, old = new.strip(), (old or new).strip()
        if not new or not old or new in out:
            raise argparse.ArgumentTypeError(
                f"bad key map entry {item!r} (use NEW=OLD,NAME,...)")
        out[new] = old
    return out


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer, got {text!r}"
        ) from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _count(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 0 or a positive integer, got {text!r}"
        ) from None
    if v < 0:
        raise argparse.ArgumentTypeError(
            f"expected 0 or a positive integer, got {text!r}"
        )
    return v


def _minutes(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected minutes (a number >= 0), got {text!r}"
        ) from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(
            f"expected minutes (a number >= 0), got {text!r}"
        )
    return v


def _seed(text):
    try:
        v = int(text)
    except ValueError:
        v = None
    if v is None or not 0 <= v < SEED_LIMIT:
        raise argparse.ArgumentTypeError(f"expected an integer 0 <= S < 2**31, got {text!r}")
    return v


def _folder(text):
    # Path("") is Path("."): an empty --out would write a run into the current folder
    if not text.strip():
        raise argparse.ArgumentTypeError(f"expected a folder, got {text!r}")
    return Path(text)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt():
    """Inside: ``kill`` (SIGTERM) stops a run the way Ctrl-C does, so the agent is saved."""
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


#: flags that define a run: with --resume they come from the run's config.json instead
RUN_FLAGS = (
    "env",
    "method",
    "frames",
    "seed",
    "out",
    "temperature",
    "inner_key",
    "knowledge_encoding",
    "query_gain",
    "fusion_space",
    "knowledge_conditions",
    "init_keys",
    "key_map",
    "preset",
    "overwrite",
)
#: MiniGrid KIAN options of the fidelity study (actors/kian.py), the paper's reading first
KIAN_OPTIONS = {"inner_key": "vector", "knowledge_encoding": "probs", "query_gain": 1.0,
                "fusion_space": "probs"}
#: ``--preset reference`` on MiniGrid: what the reference code does where it and the paper's
#: text differ (docs/reference_code.md); knowledge conditions apply to every method
REFERENCE_PRESET = {"inner_key": "head", "knowledge_encoding": "multihot",
                    "knowledge_conditions": "reference"}
#: and, for kian on a task with at most 3 actions, ``fusion_space="logits"``
#: ``--preset paper-text`` on MiniGrid, for every method: App. B.2.1's 5x5 view and six
#: actions, and the entropy coefficient at 0.01, the default of the paper's search over
#: 0 and 0.01 (App. B.2.4; the search's other half is ``--preset paper-text
#: --ent-coef 0``, and experiments.ENT_COEF_SELECTION says how the better is chosen)
PAPER_TEXT_PRESET = {"view_size": 5, "actions": "six", "ent_coef": 0.01}
MINIGRID_PRESETS = ("reference", "paper-text")
#: the PPOConfig fields whose CLI help says more than their default
PPO_HELP = {
    "view_size": "the agent's view: 7 (MiniGrid's default) or 5 (App. B.2.1); every "
                 "method; default 7",
    "actions": "the agent's action set: seven (MiniGrid's) or six (App. B.2.1: left, "
               "right, forward, pickup, drop, toggle; never done); default seven",
    "ent_coef": "entropy coefficient alpha (App. B.2.4 searches 0 and 0.01); "
                "default 0.01",
}


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(
        prog="python -m kgrl_min.train", description=__doc__.split("\n\n")[0].strip("`")
    )
    p.add_argument(
        "--env", help="Gymnasium id, e.g. MiniGrid-DoorKey-5x5-v0 or FetchReach-v4"
    )
    p.add_argument(
        "--method",
        help="bc, ppo, ppo_bc, kogun, a2t, kian, kian_naive (Fetch: sac, sac_bc, ...)",
    )
    p.add_argument(
        "--frames",
        type=_positive_int,
        help="env frames (Fetch: env steps) to train for",
    )
    p.add_argument("--seed", type=_seed, default=None, help="default 0; 0 <= S < 2**31")
    p.add_argument("--out", type=_folder, help="output folder (must not hold a run yet)")
    p.add_argument(
        "--overwrite",
        action="store_true",
        default=None,
        help="replace the run in --out (its config, metrics, model, resume state)",
    )
    p.add_argument(
        "--resume",
        type=_folder,
        metavar="DIR",
        help="continue the run in DIR with its own config (no other run flags)",
    )
    p.add_argument(
        "--knowledge",
        type=parse_knowledge,
        default=None,
        help="comma-separated program names and/or import paths "
        "package.module:NAME (default: the paper's set for the task)",
    )
    p.add_argument(
        "--knowledge-schedule",
        metavar="F:ITEMS;...",
        default=None,
        help="a knowledge set that changes while the agent learns, e.g. "
        "'0:pick_up_the_key,open_the_door;40000:+go_to_the_goal;120000:-open_the_door' "
        "(items as --knowledge takes them; +X adds, -X removes, plain items name the "
        "whole set; a change takes effect at the next update boundary)",
    )
    p.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="tqdm bar",
    )
    p.add_argument(
        "--temperature",
        type=float,
        default=None,
        help="KIAN: divide the weight logits by this before the softmax (MiniGrid: "
        "the cosines; Fetch: the dot products, c of Algorithm 1; paper: 1)",
    )
    f = p.add_argument_group(
        "fidelity options (MiniGrid; defaults: the paper's text; --preset reference: "
        "the reference code's inner key, multi-hot encoding and program conditions, "
        "and on a 3-action task its logit fusion)"
    )
    f.add_argument("--inner-key", choices=("vector", "head"), default=None,
                   help="KIAN's inner key: a learned vector (paper) or a "
                   "state-dependent head (reference code)")
    f.add_argument("--knowledge-encoding", choices=("probs", "multihot"), default=None,
                   help="KIAN eq. 5 input: the programs' distributions (default) or "
                   "1[pi_g > 0] (the reference's multi-hot vectors)")
    f.add_argument("--query-gain", type=float, default=None,
                   help="KIAN: initial query weights times this (beta grows with it; "
                   "default 1)")
    f.add_argument("--fusion-space", choices=("probs", "logits"), default=None,
                   help="KIAN: fuse distributions with cosine weights (eqs. 2, 5, 6; "
                   "paper) or logits with raw dot-product weights (the reference "
                   "code's 3-action path)")
    f.add_argument("--knowledge-conditions", choices=("paper", "reference"),
                   default=None,
                   help="the programs' if-conditions: App. B.2 as we read it, or the "
                   "reference code's (every visible target, any door, beside-cells)")
    r = p.add_argument_group(
        "reuse learned keys (App. C, Fig. 4: compositional and incremental learning)"
    )
    r.add_argument("--init-keys", type=Path, metavar="RUN",
                   help="KIAN: start this run's knowledge keys from those a trained "
                   "KIAN run learned, and keep them fixed")
    r.add_argument("--key-map", type=parse_key_map, metavar="NEW=OLD,...",
                   help="with --init-keys: which key of RUN each of this run's keys "
                   "takes (default: every name both have)")
    c = p.add_argument_group("resume checkpoints (DIR/resume.safetensors)")
    c.add_argument(
        "--checkpoint-every",
        type=_count,
        default=0,
        metavar="N",
        help="every N PPO updates / SAC batches of episodes (default 0: off)",
    )
    c.add_argument(
        "--checkpoint-minutes",
        type=_minutes,
        default=CHECKPOINT_MINUTES,
        metavar="M",
        help=f"every M minutes (default {CHECKPOINT_MINUTES:g}; 0: off)",
    )
    g = p.add_argument_group(
        "PPO settings (MiniGrid; defaults: rl-starter-files as in the paper)"
    )
    from .ppo import PPOConfig

    for f in fields(PPOConfig):
        flag, dest = f"--{f.name.replace('_', '-')}", f"ppo_{f.name}"
        if isinstance(f.default, bool):
            g.add_argument(
                flag,
                action=argparse.BooleanOptionalAction,
                default=None,
                dest=dest,
                help=f"default {'on' if f.default else 'off'}",
            )
        else:
            g.add_argument(
                flag,
                type=type(f.default),
                default=None,
                dest=dest,
                help=PPO_HELP.get(f.name, f"default {f.default}"),
            )
    from .sac import (
        add_sac_arguments,
    )  # the Fetch group: --preset and --sac-* overrides

    add_sac_arguments(p)
    return p


def _flag(dest: str) -> str:
    """The option that sets ``args.<dest>``: ``ppo_n_envs`` -> ``--n-envs``."""
    if dest.startswith("ppo_"):
        dest = dest[4:]
    return "--" + dest.replace("_", "-")


def _given(args, prefix: str) -> list[str]:
    return sorted(
        k for k, v in vars(args).items() if k.startswith(prefix) and v is not None
    )


# --- the run folder -------------------------------------------------------------------------
#: ``--overwrite`` trains here, inside ``--out``, until the new run's first checkpoint
STAGING = ".overwrite"
#: in STAGING: the names of the files that replace the old run's (written before moving)
COMMIT = "COMMIT"


class RunFolder:
    """``--out``: refuse an existing run unless asked to replace it; after a failed start,
    leave nothing behind (no half-written files, no empty folder).

    While a run writes the folder (:meth:`open` to :meth:`close`) it holds the folder's
    ``.train.lock`` (:mod:`kgrl_min.locks`; the kernel frees it if the trainer dies): a
    second trainer on the folder (``--out``, ``--overwrite``, ``--resume``) is refused with
    one line, and a sweep never deletes it. ``--overwrite`` of an existing run trains in
    ``DIR/.overwrite/`` until the new run's first checkpoint is on disk (its first
    ``resume.safetensors``, or its model at the end); only then do its files replace the
    old run's (:meth:`commit`). A new run that fails or is killed before that leaves the
    old run as it was (what it wrote in ``.overwrite/`` goes at the next start)."""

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
            raise UsageError(f"--out {path}: cannot write in {base} (permission denied)")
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
        from .checkpoint import RUN_FILES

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
        from .locks import TRAIN_LOCK, Busy, FolderLock, describe

        self.path.mkdir(parents=True, exist_ok=True)
        try:
            self.lock = FolderLock(self.path / TRAIN_LOCK).acquire()
        except Busy as exc:
            self._remove_if_empty()
            raise UsageError(
                f"{self.path} is in use by a running training ({describe(exc.holder)}); "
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
        from .checkpoint import RUN_FILES, atomic_write_text

        if not self.staged:
            return
        names = [f for f in RUN_FILES if (self.staging / f).exists()]
        atomic_write_text(self.staging / COMMIT, "\n".join(names) + "\n")
        self._move_staged()
        self.work, self.staged, self.replaced = self.path, False, True

    def _move_staged(self) -> None:
        """Replace the old run's files with those COMMIT names (again after a kill: each
        step can be repeated). config.json first: from then on the folder's config is the
        new run's, whose resume state (if any) follows."""
        from .checkpoint import CONFIG_FILE, RUN_FILES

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
        from .checkpoint import RUN_FILES

        for f in RUN_FILES:
            for tmp in self.path.glob(f".{f}.*.tmp"):
                tmp.unlink(missing_ok=True)

    def discard(self) -> None:
        """A run that failed before its first checkpoint: remove what it wrote (with
        ``--overwrite``, the staging folder: the old run stays as it was)."""
        from .checkpoint import RUN_FILES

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
    "env": TEXT, "method": TEXT, "frames": (int,), "seed": (int,), "frames_done": (int,),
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
    """What is wrong with a run's ``ppo``/``sac`` block (ranges: ``cls.validate`` later)."""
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
    from .checkpoint import CONFIG_FILE
    from .ppo import PPOConfig
    from .sac import SACConfig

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
    """Fill ``args`` from the run's own config.json; refuse flags that would change the run."""
    given = [k for k in RUN_FLAGS if getattr(args, k) is not None]
    given += _given(args, "ppo_") + _given(args, "sac_")
    if given:
        raise UsageError(
            f"--resume continues {args.resume} with its own config; drop "
            f"{', '.join(_flag(k) for k in given)}"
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
    for name in (*KIAN_OPTIONS, "knowledge_conditions", "key_map"):
        setattr(args, name, cfg.get(name))
    args.init_keys = Path(cfg["init_keys"]) if cfg.get("init_keys") else None
    for action in parser._actions:  # a value the flag limits to choices, as if typed
        v = getattr(args, action.dest, None)
        if action.choices and v is not None and v not in action.choices:
            raise UsageError(f"--resume {args.resume}: config.json is broken "
                             f"({action.dest} {v!r})")
    from .knowledge import recorded_import_paths, repeat_argument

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
                 + (f" --knowledge {repeat_argument({}, recorded)}" if recorded else ""))
        if args.knowledge_schedule is None:
            if user:
                raise UsageError(
                    f"{args.resume} was trained with your own knowledge "
                    f"({', '.join(user)}); kgrl_min never imports code named in a run "
                    f"folder, so say it again: {again}")
            # built-in programs only: read as data (_knowledge, recorded=True)
            args.knowledge_schedule, args.schedule_from_run = schedule, True
            args.knowledge = recorded
        elif args.knowledge is None:  # the user repeated the schedule, naming their code
            if recorded_import_paths({}, recorded):
                raise UsageError(f"{args.resume}: say the initial set again too: {again}")
            args.knowledge = recorded  # built-in names: nothing to import
        return cfg
    if args.knowledge is None:
        if user:
            raise UsageError(
                f"{args.resume} was trained with your own knowledge ({', '.join(user)}); "
                "kgrl_min never imports code named in a run folder, so say it again: "
                f"--resume {args.resume} --knowledge {repeat_argument(sources, recorded)}"
            )
        # names read from the run folder are data: built-in programs only (_knowledge)
        args.knowledge, args.knowledge_from_run = recorded, True
    return cfg


# --- main -----------------------------------------------------------------------------------
def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .checkpoint import CheckpointError

    try:
        return _main(args, parser)
    except (UsageError, KnowledgeError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Diverged as exc:  # not a bad input: the run itself went wrong (exit 1)
        from .checkpoint import MODEL_FILE, RESUME_FILE

        folder = getattr(args, "run_folder", None)
        if folder is not None and folder.replacing and not folder.replaced:
            print(f"error: {exc}; nothing saved; the run already in {args.out} is kept "
                  "as it was", file=sys.stderr)
            return 1
        kept = [args.out / f for f in (RESUME_FILE, MODEL_FILE) if (args.out / f).exists()]
        print(f"error: {exc}; " + (f"kept the last checkpoint, {kept[0]}" if kept
                                   else "nothing saved"), file=sys.stderr)
        return 1
    except OSError as exc:  # a folder it cannot write, a full disk: name the path
        where = exc.filename or args.out
        print(f"error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return 2


def _main(args, parser) -> int:
    resumed = None
    if args.resume is not None:
        resumed = resume_arguments(args, parser)
        done = int(resumed.get("frames_done", 0)) >= int(resumed["frames"])
        if resumed.get("complete", done and not resumed.get("interrupted", True)):
            print(
                f"{args.out} is already complete ({resumed.get('frames_done')} frames); "
                "nothing to do",
                file=sys.stderr,
            )
            print(
                json_line(
                    {
                        "out": str(args.out),
                        "frames": resumed.get("frames_done"),
                        "complete": True,
                    }
                )
            )
            return 0
    else:
        missing = [
            _flag(k)
            for k in ("env", "method", "frames", "out")
            if getattr(args, k) is None
        ]
        if missing:
            parser.error(
                f"the following arguments are required: {', '.join(missing)} "
                "(or --resume DIR)"
            )
    if args.seed is None:
        args.seed = 0
    try:
        check_env_id(args.env)
    except UnknownEnvError as exc:
        raise UsageError(str(exc)) from None
    if not (is_minigrid(args.env) or is_fetch(args.env)):
        raise UsageError(
            f"--env {args.env} is neither a MiniGrid (MiniGrid-*) nor a Fetch "
            "(Fetch*) task; kgrl_min trains only those"
        )
    if is_fetch(args.env):
        check_fetch_id(args.env)
        return _train_fetch(args, parser, resumed)
    return _train_minigrid(args, parser, resumed)


def check_fetch_id(env_id: str) -> None:
    """Of the registered Fetch ids, the agents run the four sparse-reward v4 tasks (the
    ``Dense`` variants have other rewards; v1 needs the old mujoco_py bindings)."""
    from .envs import FETCH_IDS

    if env_id not in FETCH_IDS:
        raise UsageError(f"--env {env_id}: kgrl_min's Fetch agents run the paper's tasks "
                         f"{', '.join(FETCH_IDS)} only")


def _common_config(args, kset, sources) -> dict:
    return {
        "env": args.env,
        "method": args.method,
        "frames": args.frames,
        "seed": args.seed,
        "knowledge_arg": args.knowledge,
        "knowledge_sources": sources,
        "temperature": args.temperature,
    }


def _run(args, resumed, folder: RunFolder, family: str, config: dict, train_fn):
    """Shared by both stacks: write config.json, train with checkpoints, save the model.

    ``train_fn(checkpoint, resume, metrics_path)`` returns ``(actor, history, frames_done,
    interrupted, summary)``.
    """
    folder.open()  # the folder's lock, from here until the run ends (a finally below)
    args.run_folder = folder  # for main's message when the run diverges
    try:
        return _run_open(args, resumed, folder, family, config, train_fn)
    finally:
        folder.close()


def _run_open(args, resumed, folder: RunFolder, family: str, config: dict, train_fn):
    from .checkpoint import (
        CONFIG_FILE,
        METRICS_FILE,
        MODEL_FILE,
        RESUME_FILE,
        ResumeCheckpointer,
        atomic_write_text,
        read_resume,
    )
    from .numerics import state as numerics_state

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
            + (f"; the run already in {out} is kept as it was" if folder.replacing else ""),
            file=sys.stderr,
        )
        return 130
    config.update(
        frames_done=frames_done, interrupted=interrupted, complete=not interrupted
    )
    actor_save(folder.work / MODEL_FILE, config)
    atomic_write_text(folder.work / CONFIG_FILE, json.dumps(config, indent=2) + "\n")
    folder.commit()  # --overwrite without a resume checkpoint yet: the model is the first
    if interrupted:
        report_interrupt(frames_done, args.frames, out)
    else:
        (out / RESUME_FILE).unlink(
            missing_ok=True
        )  # a complete run needs no resume state
    print(json_line({"out": str(out), **summary, "interrupted": interrupted}))
    return 130 if interrupted else 0


def _knowledge(args, uses: bool, n_actions=None, conditions: str = "paper"):
    """The knowledge set the command line names (imports user code it names, only then);
    with ``--resume`` and no ``--knowledge``, the built-in programs the run folder names
    (never an import: what a run folder says is data, not code)."""
    from .knowledge import KnowledgeSet, recorded_knowledge, resolve_knowledge

    args.schedule = None
    if args.knowledge_schedule is not None:
        if not uses:
            raise UsageError(f"--knowledge-schedule: --method {args.method} never reads "
                             "the knowledge set")
        if args.init_keys is not None:
            # a reused key is frozen for the whole run; which keys exist changes here
            raise UsageError("--knowledge-schedule and --init-keys cannot be combined "
                             "(yet): keys reused from another run are fixed for a "
                             "whole run, and a schedule changes which keys exist")
        from .knowledge.schedule import resolve_schedule, subset

        from_run = getattr(args, "schedule_from_run", False)
        args.schedule, sources = resolve_schedule(
            args.env, args.knowledge_schedule, args.knowledge, n_actions, conditions,
            recorded=from_run, where=f"{args.resume}/config.json")
        kset = subset(args.schedule.pool, args.schedule.initial)
        _check_names(args.schedule.pool)
        return kset, sources
    if not uses and args.knowledge is None:
        return (
            KnowledgeSet(),
            {},
        )  # a method that ignores knowledge needs no default set
    more = () if n_actions is None else (n_actions, conditions)
    if getattr(args, "knowledge_from_run", False):
        kset = recorded_knowledge(args.env, args.knowledge, *more,
                                  where=f"{args.resume}/config.json",
                                  flag=f"--resume {args.resume} --knowledge")
        sources = {} if args.knowledge is None else {n: None for n in kset.names}
    else:
        kset, sources = resolve_knowledge(args.env, args.knowledge, *more)
    _check_names(kset)
    return kset, sources


def _check_names(kset) -> None:
    """Names no knowledge policy may have (KIAN's inner key, torch's own attributes)."""
    from .actors.kian import INNER

    if INNER in kset.names:
        raise UsageError(
            f"a knowledge policy may not be called {INNER!r}: KIAN's inner "
            "policy has that name"
        )
    # KIAN keeps a key per policy in a torch ParameterDict, whose own attributes
    # (keys, update, forward, ...) no key may shadow
    from torch import nn

    taken = [n for n in kset.names if hasattr(nn.ParameterDict(), n)]
    if taken:
        raise UsageError(f"a knowledge policy may not be called {taken[0]!r}: torch "
                         "keeps that name for itself; rename it")


def _schedule_config(args) -> dict:
    """config.json's record of a schedule: its text (what --resume reads again) and the
    pool of every policy it may hold; nothing for a run without one."""
    if args.schedule is None:
        return {}
    return {"knowledge_schedule": args.knowledge_schedule,
            "knowledge_pool": args.schedule.pool.names}


def _check_resumed_knowledge(resumed, kset, uses) -> None:
    if resumed is None or not uses:
        return
    saved = sorted(resumed.get("knowledge", []))
    if saved and sorted(kset.names) != saved:
        raise UsageError(
            f"--knowledge names {sorted(kset.names)}, but the run was trained "
            f"with {saved}"
        )


def _train_minigrid(args, parser, resumed) -> int:
    if args.method not in DISCRETE_METHODS:
        raise UsageError(
            f"--method {args.method!r} is not a MiniGrid method; choose from "
            f"{', '.join(DISCRETE_METHODS)}"
        )
    fetch_preset = args.preset is not None and args.preset not in MINIGRID_PRESETS
    sac_given = _given(args, "sac_") + (["preset"] if fetch_preset else [])
    if sac_given:
        raise UsageError(
            f"Fetch options ({', '.join(_flag(k) for k in sac_given)}) do not "
            "apply to MiniGrid tasks"
            + (" (MiniGrid's presets: --preset reference, paper-text)"
               if fetch_preset else "")
        )
    kian = args.method.startswith("kian")
    if args.preset == "reference" and resumed is None:
        # explicit flags win over the preset; the actor's options only where they apply
        for name, value in REFERENCE_PRESET.items():
            applies = name == "knowledge_conditions" or (
                kian and (name != "knowledge_encoding" or args.method == "kian"))
            if applies and getattr(args, name) is None:
                setattr(args, name, value)
        # on a 3-action task (Dynamic-Obstacles) the reference's KIAN fuses logits
        from .ppo import n_actions_of

        if (args.method == "kian" and args.fusion_space is None
                and args.temperature is None and n_actions_of(args.env) <= 3):
            args.fusion_space = "logits"
    if args.preset == "paper-text" and resumed is None:
        # explicit flags win; a resumed run reads its settings from config.json
        for name, value in PAPER_TEXT_PRESET.items():
            if getattr(args, f"ppo_{name}") is None:
                setattr(args, f"ppo_{name}", value)
    for name in ("temperature", *KIAN_OPTIONS, "init_keys"):
        if getattr(args, name) is not None and not kian:
            raise UsageError(f"{_flag(name)} applies to kian and kian_naive only")
    if args.key_map is not None and args.init_keys is None:
        raise UsageError("--key-map needs --init-keys RUN")
    if args.knowledge_encoding == "multihot" and args.method != "kian":
        raise UsageError("--knowledge-encoding multihot needs --method kian: eq. 3 "
                         "(kian_naive) mixes the rows as they are, and 0/1 rows are not "
                         "distributions")
    if args.fusion_space == "logits" and (args.method != "kian"
                                          or args.temperature not in (None, 1.0)):
        raise UsageError("--fusion-space logits replaces eqs. 2, 5 and 6: it needs "
                         "--method kian and no --temperature (other than 1)")
    for name in ("temperature", "query_gain"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise UsageError(f"{_flag(name)} must be a positive number, got {v}")
    from .checkpoint import save_actor
    from .ppo import PPOConfig, check_memory, n_actions_of, rollout_bytes, train

    if resumed is not None:
        cfg = PPOConfig(**resumed["ppo"])
    else:
        overrides = {
            k[4:]: v
            for k, v in vars(args).items()
            if k.startswith("ppo_") and v is not None
        }
        cfg = PPOConfig(
            **{"bc_coef": 0.001 if args.method == "ppo_bc" else 0.0, **overrides}
        )
    try:
        cfg.validate(flag=_flag)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if cfg.entropy_of == "inner" and not kian:
        raise UsageError("--entropy-of inner needs an inner policy beside the "
                         "knowledge: kian or kian_naive")
    folder = RunFolder(args.out, bool(args.overwrite), resumed is not None)
    uses = args.method != "ppo" or cfg.bc_coef > 0
    conditions = args.knowledge_conditions or "paper"
    n_actions = n_actions_of(args.env, cfg.actions)
    kset, sources = _knowledge(args, uses, n_actions, conditions)
    _check_resumed_knowledge(resumed, kset, uses)
    try:  # before any env or buffer exists
        most = len(args.schedule.pool) if args.schedule is not None else len(kset)
        check_memory(rollout_bytes(cfg, most, n_actions),
                     f"--n-envs {cfg.n_envs} x --n-steps {cfg.n_steps}")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    actor_kwargs = {
        k: getattr(args, k)
        for k in ("temperature", *KIAN_OPTIONS)
        if getattr(args, k) is not None
    }
    prepare = _key_reuse(args, kset) if args.init_keys is not None else None
    config = _common_config(args, kset, sources)
    config.update(knowledge=kset.names if uses else [], ppo=asdict(cfg),
                  knowledge_conditions=conditions, preset=args.preset,
                  init_keys=None if args.init_keys is None else str(args.init_keys),
                  key_map=args.key_map,
                  **{k: getattr(args, k) for k in KIAN_OPTIONS},
                  **_schedule_config(args))

    def train_fn(checkpoint, resume, metrics_path):
        actor, history, _ = train(
            args.env,
            args.method,
            args.frames,
            args.seed,
            kset,
            cfg,
            metrics_path=metrics_path,
            progress=args.progress,
            actor_kwargs=actor_kwargs,
            prepare_actor=prepare,
            stop_on_interrupt=True,
            checkpoint=checkpoint,
            resume=resume,
            schedule=args.schedule,
        )
        if not history:
            return None, history, 0, True, {}
        last = history[-1]
        interrupted = (
            last["frames"] < args.frames
        )  # whole updates reach at least --frames
        summary = {
            "frames": last["frames"],
            "return_mean": last["return_mean"],
            "fps": round(last["fps"]),
        }
        return (
            (lambda path, conf: save_actor(path, actor, conf)),
            history,
            last["frames"],
            interrupted,
            summary,
        )

    return _run(args, resumed, folder, "minigrid", config, train_fn)


def _key_reuse(args, kset):
    """App. C (MiniGrid): M2's knowledge keys start from the keys M1 learned, mapped by
    name, and stay fixed; everything else is learned from scratch. Returns the hook that
    ``ppo.train`` applies to the new actor (checked here, before training starts)."""
    from .actors import KIANActorCritic
    from .checkpoint import load_actor

    source, _ = load_actor(args.init_keys)
    if not isinstance(source, KIANActorCritic):
        raise UsageError(f"--init-keys {args.init_keys}: not a MiniGrid KIAN run")
    mapping = args.key_map or {n: n for n in kset.names if n in source.knowledge_keys}
    if not mapping:
        raise UsageError(
            f"--init-keys {args.init_keys}: no knowledge policy of this run "
            f"({', '.join(kset.names)}) has a key there "
            f"({', '.join(source.knowledge_names)}); name them with --key-map")
    for new, old in mapping.items():
        if new not in kset.names:
            raise UsageError(f"--key-map: {new!r} is not in this run's knowledge set "
                             f"({', '.join(kset.names)})")
        if old not in source.knowledge_names:
            raise UsageError(f"--key-map: {args.init_keys} has no key {old!r} "
                             f"(it has {', '.join(source.knowledge_names)})")
    args.key_map = mapping

    def prepare(actor):
        try:
            actor.reuse_keys(source, mapping, freeze=True)
        except ValueError as exc:  # e.g. keys of another d_k
            raise UsageError(f"--init-keys {args.init_keys}: {exc}") from None

    return prepare


def _train_fetch(args, parser, resumed) -> int:
    from .ppo import check_memory
    from .sac import FETCH_METHODS, SACConfig, memory_bytes, preset_config, save_agent, train

    if args.method not in FETCH_METHODS:
        raise UsageError(
            f"--method {args.method!r} is not a Fetch method; choose from "
            f"{', '.join(FETCH_METHODS)}"
        )
    if args.temperature is not None and not args.method.startswith("kian"):
        raise UsageError("--temperature applies to kian and kian_naive only")
    if args.temperature is not None and not (
        math.isfinite(args.temperature) and args.temperature > 0
    ):
        raise UsageError(
            f"--temperature must be a positive number, got {args.temperature}"
        )
    mg_only = [k for k in (*KIAN_OPTIONS, "knowledge_conditions", "init_keys", "key_map")
               if getattr(args, k) is not None]
    if mg_only or args.preset in MINIGRID_PRESETS:
        raise UsageError(
            f"{', '.join(_flag(k) for k in mg_only) or f'--preset {args.preset}'} "
            "applies to MiniGrid tasks only (Fetch presets: paper, tutorial)"
        )
    ppo_given = _given(args, "ppo_")
    if ppo_given:
        raise UsageError(
            f"PPO options {', '.join(_flag(k) for k in ppo_given)} do not "
            "apply to Fetch; use --preset and --sac-* options"
        )
    preset = args.preset or "tutorial"
    if resumed is not None:
        hidden = tuple(resumed["sac"].get("hidden", SACConfig.hidden))
        cfg = SACConfig(**{**resumed["sac"], "hidden": hidden})
    else:
        overrides = {
            k[4:]: v
            for k, v in vars(args).items()
            if k.startswith("sac_") and v is not None
        }
        try:
            cfg = preset_config(preset, args.env, args.method, **overrides)
        except (TypeError, ValueError) as exc:
            raise UsageError(str(exc)) from None
    try:
        cfg.validate(flag=lambda n: _flag("sac_" + n))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if cfg.choice_gradient != "straight-through" and not args.method.startswith("kian"):
        raise UsageError(
            f"--sac-choice-gradient applies to KIAN, not to --method {args.method}"
        )
    folder = RunFolder(args.out, bool(args.overwrite), resumed is not None)
    uses = args.method != "sac" or cfg.bc_coef > 0
    kset, sources = _knowledge(args, uses)
    _check_resumed_knowledge(resumed, kset, uses)
    try:  # before any env or buffer exists
        check_memory(memory_bytes(cfg), f"--sac-buffer-size {cfg.buffer_size}, --sac-n-envs "
                     f"{cfg.n_envs} and --sac-batch-size {cfg.batch_size}")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    config = _common_config(args, kset, sources)
    config.update(
        knowledge=kset.names if uses else [],
        preset=preset,
        sac={**asdict(cfg), "hidden": list(cfg.hidden)},
        **_schedule_config(args),
    )

    def train_fn(checkpoint, resume, metrics_path):
        agent, history, _ = train(
            args.env,
            args.method,
            args.frames,
            args.seed,
            kset,
            cfg,
            metrics_path=metrics_path,
            progress=args.progress,
            stop_on_interrupt=True,
            checkpoint=checkpoint,
            resume=resume,
            actor_kwargs=(None if args.temperature is None
                          else {"temperature": args.temperature}),
            schedule=args.schedule,
        )
        if not history:
            return None, history, 0, True, {}
        last = history[-1]
        summary = {
            "frames": last["frames"],
            "return_mean": last["return_mean"],
            "success_rate": last["success_rate"],
            "eval_success_rate": last.get("eval_success_rate"),
            "fps": round(last["fps"], 1),
        }
        return (
            (lambda path, conf: save_agent(path, agent, conf)),
            history,
            agent.steps,
            agent.interrupted,
            summary,
        )

    return _run(args, resumed, folder, "fetch", config, train_fn)


if __name__ == "__main__":
    sys.exit(main())
