"""``python -m kgrl_min.train``'s flags: the run's own, and every trainer setting
generated from the config dataclasses.

Each field of :class:`kgrl_min.configs.PPOConfig` becomes ``--<name>``
(``args.ppo_<name>``) and each of :class:`kgrl_min.configs.SACConfig` ``--sac-<name>``
(``args.sac_<name>``), with the field's type, ``default None`` (so that a flag given can
be told from a default, for ``--resume`` and the presets) and its ``metadata["help"]``,
else ``default <value>``. A new setting is written once, in the dataclass, and is on the
command line with its help; the help text lives in the field's metadata rather than in a
table here so that a reader of the dataclass (a library user, who never sees this
module) reads it too.
"""

from __future__ import annotations

import argparse
from dataclasses import fields
from pathlib import Path

from ..actors import METHODS
from ..actors.kian import ENCODINGS, FUSION_SPACES, INNER_KEYS
from ..configs import PRESETS, PPOConfig, SACConfig
from ..knowledge.minigrid import CONDITIONS
from .arg_types import count, folder, minutes, positive_int, seed
from .errors import OneLineParser
from .knowledge_args import SCHEDULE_HELP, parse_key_map, parse_knowledge

#: the first line of train's --help
TRAIN_USAGE = ("python -m kgrl_min.train --env ENV_ID --method METHOD --frames N "
               "--seed S --out DIR")
CHECKPOINT_MINUTES = 5.0

#: flags that define a run: with --resume they come from the run's config.json instead
RUN_FLAGS = (
    "env", "method", "frames", "seed", "out", "temperature", "inner_key",
    "knowledge_encoding", "query_gain", "fusion_space", "knowledge_conditions",
    "init_keys", "key_map", "preset", "overwrite",
)
#: MiniGrid KIAN options of the fidelity study (actors/kian.py), the paper's reading
#: first
KIAN_OPTIONS = {"inner_key": "vector", "knowledge_encoding": "probs", "query_gain": 1.0,
                "fusion_space": "probs"}
#: ``--preset reference`` on MiniGrid: what the reference code does where it and the
#: paper's text differ (docs/reference_code.md); knowledge conditions apply to every
#: method
REFERENCE_PRESET = {"inner_key": "head", "knowledge_encoding": "multihot",
                    "knowledge_conditions": "reference"}
#: and, for kian on a task with at most 3 actions, ``fusion_space="logits"``
#: ``--preset paper-text`` on MiniGrid, for every method: App. B.2.1's 5x5 view and six
#: actions, and the entropy coefficient at 0.01, the default of the paper's search over
#: 0 and 0.01 (App. B.2.4; the search's other half is ``--preset paper-text
#: --ent-coef 0``, and experiments.ENT_COEF_SELECTION says how the better is chosen)
PAPER_TEXT_PRESET = {"view_size": 5, "actions": "six", "ent_coef": 0.01}
MINIGRID_PRESETS = ("reference", "paper-text")


def flag(dest: str) -> str:
    """The option that sets ``args.<dest>``: ``ppo_n_envs`` -> ``--n-envs``."""
    if dest.startswith("ppo_"):
        dest = dest[4:]
    return "--" + dest.replace("_", "-")


def given(args, prefix: str) -> list[str]:
    """The ``args`` attributes starting with ``prefix`` that a flag set (not None)."""
    return sorted(
        k for k, v in vars(args).items() if k.startswith(prefix) and v is not None
    )


def int_tuple(text: str) -> tuple:
    """``"256,256"`` -> ``(256, 256)``: a tuple setting (SAC's hidden widths)."""
    try:
        out = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated widths like 256,256,256, got {text!r}"
        ) from None
    if not out or min(out) <= 0:
        raise argparse.ArgumentTypeError(f"expected positive widths, got {text!r}")
    return out


def add_config_flags(group, cls, prefix: str, dest_prefix: str, say_default: bool):
    """One flag per field of the dataclass ``cls``: ``--<prefix><name>``.

    ``say_default``: a field without ``metadata["help"]`` gets ``default <value>`` as
    its help (PPO's flags; SAC's carry none, their defaults depend on --preset)."""
    for f in fields(cls):
        name, dest = f"--{prefix}{f.name.replace('_', '-')}", f"{dest_prefix}{f.name}"
        text = f.metadata.get("help")
        if isinstance(f.default, bool):
            group.add_argument(
                name, action=argparse.BooleanOptionalAction, default=None, dest=dest,
                help=text or f"default {'on' if f.default else 'off'}",
            )
            continue
        kind = int_tuple if isinstance(f.default, tuple) else type(f.default)
        if text is None and say_default:
            text = f"default {f.default}"
        group.add_argument(name, type=kind, default=None, dest=dest, help=text)


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m kgrl_min.train", description=TRAIN_USAGE)
    p.add_argument(
        "--env", help="Gymnasium id, e.g. MiniGrid-DoorKey-5x5-v0 or FetchReach-v4"
    )
    p.add_argument("--method",
                   help=f"{', '.join(METHODS)} (Fetch: sac, sac_bc, ...)")
    p.add_argument("--frames", type=positive_int,
                   help="env frames (Fetch: env steps) to train for")
    p.add_argument("--seed", type=seed, default=None, help="default 0; 0 <= S < 2**31")
    p.add_argument("--out", type=folder, help="output folder (must not hold a run yet)")
    p.add_argument("--overwrite", action="store_true", default=None,
                   help="replace the run in --out (its config, metrics, model, resume "
                   "state)")
    p.add_argument("--resume", type=folder, metavar="DIR",
                   help="continue the run in DIR with its own config (no other run "
                   "flags)")
    p.add_argument("--knowledge", type=parse_knowledge, default=None,
                   help="comma-separated program names and/or import paths "
                   "package.module:NAME (default: the paper's set for the task)")
    p.add_argument("--knowledge-schedule", metavar="F:ITEMS;...", default=None,
                   help=SCHEDULE_HELP)
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help="tqdm bar")
    p.add_argument("--temperature", type=float, default=None,
                   help="KIAN: divide the weight logits by this before the softmax "
                   "(MiniGrid: the cosines; Fetch: the dot products, c of Algorithm 1; "
                   "paper: 1)")
    _fidelity_flags(p)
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
    c.add_argument("--checkpoint-every", type=count, default=0, metavar="N",
                   help="every N PPO updates / SAC batches of episodes (default 0: "
                   "off)")
    c.add_argument("--checkpoint-minutes", type=minutes, default=CHECKPOINT_MINUTES,
                   metavar="M",
                   help=f"every M minutes (default {CHECKPOINT_MINUTES:g}; 0: off)")
    g = p.add_argument_group(
        "PPO settings (MiniGrid; defaults: rl-starter-files as in the paper)"
    )
    add_config_flags(g, PPOConfig, "", "ppo_", say_default=True)
    s = p.add_argument_group(
        "SAC + HER settings (Fetch only; --frames counts env steps)")
    s.add_argument(
        "--preset",
        choices=[*sorted(PRESETS), *MINIGRID_PRESETS],
        default=None,
        help="tutorial: 3x256 nets, batch 256, lr 1e-3 (CPU, the default); cpu: "
        "the tutorial's nets with input normalisation and 0.4 updates per env step; "
        "paper: App. B, 3x512, batch 2048, lr 5e-4 (Slide 4e-4); reference: "
        "MiniGrid only, the reference code's KIAN (see the fidelity options); "
        "paper-text: MiniGrid only, App. B.2.1's 5x5 view, six actions and entropy "
        "coefficient 0.01 for every method (flags given win)",
    )
    add_config_flags(s, SACConfig, "sac-", "sac_", say_default=False)
    return p


def _fidelity_flags(p) -> None:
    # the choices are the actor's and the programs' own option lists
    f = p.add_argument_group(
        "fidelity options (MiniGrid; defaults: the paper's text; --preset reference: "
        "the reference code's inner key, multi-hot encoding and program conditions, "
        "and on a 3-action task its logit fusion)"
    )
    f.add_argument("--inner-key", choices=INNER_KEYS, default=None,
                   help="KIAN's inner key: a learned vector (paper) or a "
                   "state-dependent head (reference code)")
    f.add_argument("--knowledge-encoding", choices=ENCODINGS, default=None,
                   help="KIAN eq. 5 input: the programs' distributions (default) or "
                   "1[pi_g > 0] (the reference's multi-hot vectors)")
    f.add_argument("--query-gain", type=float, default=None,
                   help="KIAN: initial query weights times this (beta grows with it; "
                   "default 1)")
    f.add_argument("--fusion-space", choices=FUSION_SPACES, default=None,
                   help="KIAN: fuse distributions with cosine weights (eqs. 2, 5, 6; "
                   "paper) or logits with raw dot-product weights (the reference "
                   "code's 3-action path)")
    f.add_argument("--knowledge-conditions", choices=tuple(CONDITIONS), default=None,
                   help="the programs' if-conditions: App. B.2 as we read it, or the "
                   "reference code's (every visible target, any door, beside-cells)")
