"""The settings of both trainers, their ranges, and what they cost in memory.

:class:`PPOConfig` (MiniGrid) and :class:`SACConfig` (Fetch) are plain dataclasses: a
library user passes one to ``ppo.train`` / ``sac.train``, and the command line generates
its flags from their fields (:mod:`kgrl_min.cli.flags`: ``--n-envs``,
``--sac-batch-size``, ...), so a new setting is written once, here. A field's
``metadata["help"]`` is its flag's help where the default alone says too little. Each
config names its ranges in a table of rules (setting -> test, what it must be) that
:func:`validate_fields` applies; a run that would not fit in memory is refused up front
(:func:`check_memory`) instead of being killed by the kernel an hour in.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields

from .envs import ACTION_SETS, VIEW_SIZES
from .knowledge.fetch import task_of


def validate_fields(cfg, rules: dict, flag=lambda name: name) -> None:
    """Check each dataclass field of ``cfg`` named in ``rules``: finite, and passing its
    test."""
    for f in fields(cfg):
        if f.name not in rules:
            continue
        v = getattr(cfg, f.name)
        test, what = rules[f.name]
        # True is an int to Python, never a count or a rate to a trainer
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{flag(f.name)} must be {what}, got {v!r}")
        if not math.isfinite(v) or not test(v):
            raise ValueError(f"{flag(f.name)} must be {what}, got {v!r}")


def available_memory() -> int | None:
    """Bytes this machine can still give (Linux's MemAvailable, else its RAM), or
    None."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):
        return None


def check_memory(need: int, what: str) -> None:
    """ValueError, before anything is allocated, when ``need`` bytes cannot be had."""
    have = available_memory()
    if have is not None and need > have:
        raise ValueError(f"{what} would take {need / 2**30:,.1f} GiB of memory; this "
                         f"machine has {have / 2**30:,.1f} GiB free")


# --- PPO (MiniGrid) ---
@dataclass
class PPOConfig:
    """PPO settings (MiniGrid); the defaults are rl-starter-files', as in the paper."""

    n_envs: int = 16
    n_steps: int = 128
    epochs: int = 4
    batch_size: int = 256
    lr: float = 1e-3
    adam_eps: float = 1e-8
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    ent_coef: float = field(default=0.01, metadata={
        "help": "entropy coefficient alpha (App. B.2.4 searches 0 and 0.01); "
                "default 0.01"})
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    bc_coef: float = 0.0
    #: torch threads; one is ~100x faster than two for these small nets on 2 cores (a
    #: small conv batch measured 0.4 ms on one thread, 56-79 ms on two)
    threads: int = 1
    #: step the envs in a worker process, overlapped with acting, in ``env_groups``
    #: groups (the same rollout either way; vec.py). Off by default: measured slower on
    #: a busy 2-core machine, where no core is free for the worker.
    pipeline: bool = False
    env_groups: int = 1
    #: fidelity options: whose entropy the bonus rewards ("fused": pi of eq. 5, as the
    #: paper and the reference; "inner": pi_in alone, KIAN only), and per-minibatch
    #: advantage normalisation (off in rl-starter-files and the reference; on in
    #: CleanRL)
    entropy_of: str = "fused"
    norm_adv: bool = False
    #: App. B.2's settings, for every method: the agent's view (MiniGrid's
    #: agent_view_size; the paper: 5) and its action set ("six": no ``done``)
    view_size: int = field(default=7, metadata={
        "help": "the agent's view: 7 (MiniGrid's default) or 5 (App. B.2.1); every "
                "method; default 7"})
    actions: str = field(default="seven", metadata={
        "help": "the agent's action set: seven (MiniGrid's) or six (App. B.2.1: left, "
                "right, forward, pickup, drop, toggle; never done); default seven"})

    def validate(self, flag=lambda name: name) -> None:
        """Raise ValueError naming the first setting out of range (``flag`` spells its
        name, e.g. as the CLI option ``--n-envs``)."""
        validate_fields(self, PPO_RULES, flag)
        if self.entropy_of not in ENTROPY_OF:
            raise ValueError(
                f"{flag('entropy_of')} must be one of {', '.join(ENTROPY_OF)}, "
                f"got {self.entropy_of!r}"
            )
        if self.actions not in ACTION_SETS:
            raise ValueError(
                f"{flag('actions')} must be one of {', '.join(ACTION_SETS)}, "
                f"got {self.actions!r}"
            )


ENTROPY_OF = ("fused", "inner")


#: setting -> (test, what it must be)
PPO_RULES = {
    **{
        n: (lambda v: v >= 1, "a positive integer")
        for n in ("n_envs", "n_steps", "epochs", "batch_size", "threads", "env_groups")
    },
    **{
        n: (lambda v: v > 0, "a positive number")
        for n in ("lr", "adam_eps", "clip", "max_grad_norm")
    },
    **{n: (lambda v: 0 <= v <= 1, "between 0 and 1") for n in ("gamma", "gae_lambda")},
    **{
        n: (lambda v: v >= 0, "zero or positive")
        for n in ("ent_coef", "vf_coef", "bc_coef")
    },
    "view_size": (lambda v: isinstance(v, int) and v in VIEW_SIZES,
                  f"an integer, {' or '.join(map(str, sorted(VIEW_SIZES)))}"),
}


#: memory one MiniGrid env holds (measured: 14 KiB on DoorKey-8x8; bigger maps hold
#: more)
MINIGRID_ENV_BYTES = 64 * 1024


def rollout_bytes(cfg: PPOConfig, n_knowledge: int, n_actions: int) -> int:
    """Memory of one update's buffers (a 7x7x3 or 5x5x3 view, the knowledge rows and 8
    numbers per frame) and of the envs: what PPO allocates up front."""
    per_frame = cfg.view_size**2 * 3 + 4 * n_knowledge * n_actions + 8 * 8
    return cfg.n_steps * cfg.n_envs * per_frame + cfg.n_envs * MINIGRID_ENV_BYTES


# --- SAC + HER (Fetch) ---
@dataclass
class SACConfig:
    """SAC + HER settings; the defaults are the paper's (App. B, OpenAI-Robotics)."""

    hidden: tuple = field(default=(512, 512, 512),
                          metadata={"help": "hidden widths, e.g. 256,256,256"})
    batch_size: int = 2048
    lr: float = 5e-4
    gamma: float = 0.95
    tau: float = 0.05
    buffer_size: int = 1_000_000
    learning_starts: int = 1000
    n_sampled_goal: int = 4
    #: envs stepped in lockstep; after every ``train_every``-th lockstep come
    #: ``n_envs * gradient_steps`` updates, so ``gradient_steps / train_every`` updates per
    #: env step (the HER work's 40 per 100 env steps: 2 and 5)
    n_envs: int = 1
    gradient_steps: int = 1
    train_every: int = field(default=1, metadata={
        "help": "locksteps between two rounds of updates"})
    init_alpha: float = 1.0
    bc_coef: float = 0.0
    #: greedy evaluation every this many env steps (0: only at the end), on
    #: ``eval_episodes``
    eval_every: int = 2000
    eval_episodes: int = 10
    threads: int = 1
    #: how the actor loss reaches KIAN's choice of policy (fidelity study, hypothesis
    #: 7): "straight-through" (the paper's Gumbel-softmax: Q's gradient at the chosen
    #: action, a linearisation) or "expected" (the exact sum_e w_hat_e Q(s, a_e) over
    #: the 1 + K candidate actions, which scores each program by its own Q value)
    #: ... or "detached-inner" (the inner action a constant in the choice's Q, and the
    #: inner policy trained by its own SAC loss: the critic that judges the choice does
    #: not also pull the inner action toward winning it; hypothesis 7d)
    choice_gradient: str = "straight-through"
    #: KIAN's weight logits: "dot" (Algorithm 1: Phi(s) . k_e / c) or "cosine" (bounded
    #: in [-1/c, 1/c], as the discrete KIAN; hypothesis 7e)
    weight_logits: str = field(default="dot", metadata={
        "help": "KIAN's weight logits: dot (Algorithm 1) or cosine (bounded)"})
    #: running normalisation of what the networks read (:mod:`kgrl_min.normalizer`, the
    #: HER work's, clip 200 / std floor 0.01 / clip 5); the programs read raw values
    normalize: bool = field(default=False, metadata={
        "help": "normalise the networks' inputs by running statistics"})
    #: the HER work's epsilon-random exploration (its random_eps 0.3): in training
    #: rollouts each env's action is, with this probability, replaced by a uniform one
    #: (off-policy, so the replay buffer may hold it); greedy evaluation never is
    random_eps: float = field(default=0.0, metadata={
        "help": "probability of a uniform random action in training rollouts"})

    def validate(self, flag=lambda name: name) -> None:
        """Raise ValueError naming the first setting out of range (``flag`` spells its
        name, e.g. as the CLI option ``--sac-batch-size``)."""
        validate_fields(self, SAC_RULES, flag)
        if self.choice_gradient not in CHOICE_GRADIENTS:
            raise ValueError(
                f"{flag('choice_gradient')} must be one of "
                f"{', '.join(CHOICE_GRADIENTS)}, got {self.choice_gradient!r}"
            )
        if self.weight_logits not in WEIGHT_LOGITS:
            raise ValueError(
                f"{flag('weight_logits')} must be one of {', '.join(WEIGHT_LOGITS)}, "
                f"got {self.weight_logits!r}"
            )
        if not self.hidden or any(
            isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in self.hidden
        ):
            raise ValueError(
                f"{flag('hidden')} must be positive widths, got {self.hidden!r}"
            )


CHOICE_GRADIENTS = ("straight-through", "expected", "detached-inner")
WEIGHT_LOGITS = ("dot", "cosine")

SAC_RULES = {
    **{
        n: (lambda v: v >= 1, "a positive integer")
        for n in (
            "batch_size",
            "buffer_size",
            "n_envs",
            "gradient_steps",
            "train_every",
            "eval_episodes",
            "threads",
        )
    },
    **{
        n: (lambda v: v >= 0, "zero or a positive integer")
        for n in ("learning_starts", "n_sampled_goal", "eval_every")
    },
    **{n: (lambda v: v > 0, "a positive number") for n in ("lr", "init_alpha")},
    "gamma": (lambda v: 0 <= v <= 1, "between 0 and 1"),
    "tau": (lambda v: 0 < v <= 1, "in (0, 1]"),
    "bc_coef": (lambda v: v >= 0, "zero or positive"),
    "random_eps": (lambda v: 0 <= v <= 1, "between 0 and 1"),
}


#: memory of one Fetch env (measured: 9.5 MiB, FetchPush) and of one step in the replay
#: buffer (observation, goals, action: at most 25 + 3 + 3 + 4 float32s)
FETCH_ENV_BYTES, STEP_BYTES = 10 * 2**20, 4 * 35


def memory_bytes(cfg: SACConfig) -> int:
    """What SAC allocates up front: the replay buffer (mapped whole, filled as it goes),
    the training and evaluation envs, and a batch through the widest layers."""
    return (cfg.buffer_size * STEP_BYTES + (cfg.n_envs + 10) * FETCH_ENV_BYTES
            + cfg.batch_size * 64 * max(cfg.hidden))


PRESETS = {
    "paper": {},
    "tutorial": {"hidden": (256, 256, 256), "batch_size": 256, "lr": 1e-3},
    # one core: the tutorial's nets with the HER work's CPU levers, running input
    # normalisation and 2 updates per 5 env steps (its 40 per cycle of 2 x 50 steps);
    # measured on FetchPush in benchmarks/fetch_cpu_budget.py and results/fetch_cpu
    "cpu": {"hidden": (256, 256, 256), "batch_size": 256, "lr": 1e-3,
            "normalize": True, "gradient_steps": 2, "train_every": 5},
}
#: App. B: FetchSlide uses lr 4e-4 (and 1.2M steps) at the paper's settings
PAPER_LR = {"slide": 4e-4}
#: SAC+BC's weight on its BC term (the paper gives none for Fetch; the reference has no
#: SAC+BC)
BC_COEF = 1.0


def preset_config(preset: str, env_id: str, method: str, **overrides) -> SACConfig:
    """The settings of ``preset`` for ``method`` on ``env_id``; ``overrides`` (not None)
    win."""
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose from {sorted(PRESETS)}")
    base = dict(PRESETS[preset])
    if preset == "paper" and task_of(env_id) in PAPER_LR:
        base["lr"] = PAPER_LR[task_of(env_id)]
    if method == "sac_bc":
        base["bc_coef"] = BC_COEF
    base.update({k: v for k, v in overrides.items() if v is not None})
    base["hidden"] = tuple(base.get("hidden", SACConfig.hidden))
    return SACConfig(**base)
