"""The units of a sweep: an :class:`Experiment` of :class:`Task` s, each trained per
method and seed as one :class:`Cell` (one training run) and evaluated by its
:class:`Eval` s; the rules that say whether a stored run is a cell's (:func:`mismatch`)
and which seeds a folder or a command line names.

The experiments themselves are :mod:`kgrl_min.lab.experiments`; the paper's numbers are
:mod:`kgrl_min.lab.paper`.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..cli.arg_types import SEED_LIMIT  # the command line owns the seed range

#: evaluation env seeds start here (training envs use seeds seed .. seed + n_envs - 1)
EVAL_SEED_OFFSET = 10_000
EVAL_EPISODES = 100
PAPER_SEEDS = tuple(range(10))


@dataclass(frozen=True)
class Eval:
    """One zero-shot evaluation of a trained agent: ``eval_<name>.json`` in its run."""

    name: str
    env: str
    episodes: int = EVAL_EPISODES
    greedy: bool = False
    #: why our CLI cannot run it yet (None: runnable)
    blocked: str | None = None
    #: kgrl_min.evaluate --protocol ("quota": a fixed share per parallel env)
    protocol: str = "quota"
    #: only the runs of these methods get it (None: every method's)
    methods: tuple[str, ...] | None = None
    #: only the runs of these seeds (None: every seed's), e.g. where weights are on disk
    seeds: tuple[int, ...] | None = None


@dataclass(frozen=True)
class Task:
    label: str  # folder name, e.g. "DoorKey-5x5"
    env: str
    frames: int
    train_args: tuple[str, ...] = ()
    evals: tuple[Eval, ...] = ()
    methods: tuple[str, ...] | None = None  # None: the experiment's
    blocked: str | None = None  # why training cannot run with our CLI yet
    home: str | None = None  # None: the experiment's


@dataclass(frozen=True)
class Cell:
    """One training run (and the evaluations of it that ``experiment`` asks for)."""

    experiment: str
    home: str
    task: str
    env: str
    method: str
    seed: int
    frames: int
    train_args: tuple[str, ...] = ()
    evals: tuple[Eval, ...] = ()
    blocked: str | None = None
    #: the trainer's --method when ``method`` names a variant (see Experiment.variants)
    cli_method: str | None = None

    @property
    def rel_dir(self) -> str:
        return f"{self.home}/{self.task}/{self.method}/seed_{self.seed}"

    @property
    def key(self) -> tuple:
        """What makes two cells the same training run."""
        return (self.home, self.task, self.method, self.seed)

    def train_argv(self, out: str, results: str = "results") -> list[str]:
        """The trainer's arguments; ``{results}`` and ``{seed}`` in the task's own
        arguments become the sweep's results folder and this cell's seed."""
        extra = [a.replace("{results}", results).replace("{seed}", str(self.seed))
                 for a in self.train_args]
        return ["--env", self.env, "--method", self.cli_method or self.method,
                "--frames", str(self.frames), "--seed", str(self.seed),
                "--out", out, "--no-progress", *extra]

    def eval_argv(self, ev: Eval, run_dir: str) -> list[str]:
        argv = [run_dir, "--env", ev.env, "--episodes", str(ev.episodes),
                "--seed", str(EVAL_SEED_OFFSET + self.seed)]
        if ev.protocol != "quota":
            argv += ["--protocol", ev.protocol]
        return argv + (["--greedy"] if ev.greedy else [])

    def runnable_evals(self) -> tuple[Eval, ...]:
        return tuple(e for e in self.evals if e.blocked is None
                     and (e.methods is None or self.method in e.methods)
                     and (e.seeds is None or self.seed in e.seeds))


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    tasks: tuple[Task, ...]
    methods: tuple[str, ...]
    seeds: tuple[int, ...] = PAPER_SEEDS
    home: str | None = None  # None: the experiment's own name
    notes: tuple[str, ...] = field(default=())
    #: method label -> (the trainer's --method, extra train flags): e.g. a fidelity
    #: option, ``"kian_t0.5": ("kian", ("--temperature", "0.5"))``. Variant runs live
    #: in the experiment's own folder, beside the plain methods' (shared) runs.
    variants: dict = field(default_factory=dict)

    def task(self, label: str) -> Task:
        for t in self.tasks:
            if t.label == label:
                return t
        raise KeyError(label)


#: the fields of a cell that fix what its training is (the seed is in the folder name)
RUN_IDENTITY = ("env", "method", "cli_method", "frames", "train_args")


def mismatch(cell: Cell, stored: dict | None) -> str | None:
    """How the training recorded in ``stored`` (a run's provenance ``"cell"``) differs
    from the one ``cell`` asks for, e.g. ``"env 'X-v0', not 'X-v1'"``; None when it is
    the same training or nothing was recorded. A grid that changes under stored runs
    (an env id, a budget, an option) must not pass their results off as the new cell's."""
    if not stored:
        return None
    want = asdict(cell)
    for key in RUN_IDENTITY:
        if key not in stored:
            continue
        have, need = stored[key], want[key]
        if key == "train_args":
            have, need = list(have or ()), list(need or ())
        if have != need:
            return f"{key} {have!r}, not {need!r}"
    return None


#: the most seeds one sweep lists: a slip like 0-1000000000 is refused before it is expanded
MAX_SWEEP_SEEDS = 1000


def seed_of(folder) -> int | None:
    """The seed of a run folder named ``seed_<S>``; None for any other name (a folder the
    user made beside the runs, ``seed_x``)."""
    prefix, _, digits = Path(folder).name.partition("_")
    ok = prefix == "seed" and digits.isascii() and digits.isdigit()
    return int(digits) if ok else None


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-9"``, ``"0,3,5-7"`` -> sorted unique seeds; ValueError names a bad part."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        try:
            lo, hi = (int(x) for x in part.split("-")) if "-" in part else (int(part),) * 2
            if hi < lo:
                raise ValueError
        except ValueError:
            raise ValueError(f"bad seed range {part!r} (use e.g. 0-9 or 0,2,5-7)") \
                from None
        if hi >= SEED_LIMIT or hi - lo + 1 + len(seeds) > MAX_SWEEP_SEEDS:
            raise ValueError(f"seed range {part!r} is too large: a sweep takes at most "
                             f"{MAX_SWEEP_SEEDS} seeds, each below 2**31")
        seeds.update(range(lo, hi + 1))
    if not seeds or min(seeds) < 0:
        raise ValueError(f"bad seeds {text!r}")
    return tuple(sorted(seeds))
