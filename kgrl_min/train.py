"""``python -m kgrl_min.train --env ENV_ID --method METHOD --frames N --seed S --out DIR``

Writes ``DIR/config.json`` (everything needed to rerun), ``DIR/metrics.csv`` (one row per
update: at least ``frames,return_mean``) and the checkpoint ``DIR/model.safetensors``.
Ctrl-C or ``kill`` (SIGTERM) stops a run early and still saves the agent trained so far
(``config.json`` says ``"interrupted": true``); the exit status is then 130.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
from dataclasses import asdict, fields
from pathlib import Path

from .envs import UnknownEnvError, check_env_id, is_fetch
from .knowledge import KnowledgeError

DISCRETE_METHODS = ("bc", "ppo", "ppo_bc", "kogun", "a2t", "kian", "kian_naive")


def parse_knowledge(text):
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError("--knowledge needs at least one name")
    return names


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
    print(f"interrupted after {frames_done} of {frames} frames; saved the agent to {out}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m kgrl_min.train", description=__doc__.split("\n\n")[0].strip("`"))
    p.add_argument("--env", required=True, help="Gymnasium id, e.g. MiniGrid-DoorKey-5x5-v0 or FetchReach-v4")
    p.add_argument("--method", required=True, help="bc, ppo, ppo_bc, kogun, a2t, kian, kian_naive (Fetch: sac, sac_bc, ...)")
    p.add_argument("--frames", type=int, required=True, help="env frames (Fetch: env steps) to train for")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--knowledge", type=parse_knowledge, default=None,
                   help="comma-separated knowledge-program names (default: the paper's set for the task)")
    p.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    p.add_argument("--temperature", type=float, default=None,
                   help="KIAN: divide the cosine weight logits by this before the softmax (paper: 1)")
    g = p.add_argument_group("PPO settings (MiniGrid; defaults: rl-starter-files as in the paper)")
    from .ppo import PPOConfig

    for f in fields(PPOConfig):
        g.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default), default=None, dest=f"ppo_{f.name}")
    from .sac import add_sac_arguments  # the Fetch group: --preset and --sac-* overrides

    add_sac_arguments(p)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        check_env_id(args.env)
    except UnknownEnvError as exc:
        parser.error(str(exc))
    if args.frames <= 0:
        parser.error("--frames must be positive")
    if is_fetch(args.env):
        from .sac import train_cli  # the continuous stack: SAC + HER on Fetch

        return train_cli(args, parser)
    if args.method not in DISCRETE_METHODS:
        parser.error(f"--method {args.method!r} is not a MiniGrid method; choose from {', '.join(DISCRETE_METHODS)}")

    from .checkpoint import MODEL_FILE, atomic_write_text, save_actor
    from .ppo import PPOConfig, train

    overrides = {k[4:]: v for k, v in vars(args).items() if k.startswith("ppo_") and v is not None}
    cfg = PPOConfig(**{"bc_coef": 0.001 if args.method == "ppo_bc" else 0.0, **overrides})
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        actor_kwargs = {}
        if args.temperature is not None:
            if not args.method.startswith("kian"):
                parser.error("--temperature applies to kian and kian_naive only")
            actor_kwargs["temperature"] = args.temperature
        with sigterm_as_interrupt():
            actor, history, kset = train(args.env, args.method, args.frames, args.seed, args.knowledge, cfg,
                                         metrics_path=args.out / "metrics.csv", progress=not args.no_progress,
                                         actor_kwargs=actor_kwargs, stop_on_interrupt=True)
    except KnowledgeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not history:
        print("error: stopped before the first update ended; nothing saved", file=sys.stderr)
        return 130
    last = history[-1]
    interrupted = last["frames"] < args.frames  # whole updates reach at least --frames
    config = {"env": args.env, "method": args.method, "frames": args.frames, "seed": args.seed,
              "knowledge": kset.names if actor.uses_knowledge or cfg.bc_coef > 0 else [],
              "ppo": asdict(cfg), "frames_done": last["frames"], "interrupted": interrupted}
    save_actor(args.out / MODEL_FILE, actor, config)
    atomic_write_text(args.out / "config.json", json.dumps(config, indent=2) + "\n")
    if interrupted:
        report_interrupt(last["frames"], args.frames, args.out)
    print(json.dumps({"out": str(args.out), "frames": last["frames"], "return_mean": last["return_mean"],
                      "fps": round(last["fps"]), "interrupted": interrupted}))
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
