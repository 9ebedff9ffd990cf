"""The command line that trains one agent:
``python -m kgrl_min.train --env ENV_ID --method METHOD --frames N --seed S --out DIR``.

Writes ``DIR/config.json`` (everything needed to rerun or resume; written first,
completed at the end), ``DIR/metrics.csv`` (one row per update: at least
``frames,return_mean``) and the checkpoint ``DIR/model.safetensors``.

* ``--out`` refuses a folder that already holds a run; ``--overwrite`` replaces that
  run's files (and only those) once the new run has saved its first checkpoint (until
  then it trains in ``DIR/.overwrite/`` and the old run stays whole: a new run that
  fails or is killed before that leaves the old one as it was); ``--resume DIR``
  continues it.
* While it writes ``DIR`` the run holds ``DIR/.train.lock`` (``kgrl_min.locks``): a
  second trainer on the same folder is refused (one line naming the holder, exit status
  2), and ``kgrl_min.sweep`` never deletes a folder a trainer holds.
* While it trains, the run writes ``DIR/resume.safetensors`` every
  ``--checkpoint-minutes`` minutes and/or every ``--checkpoint-every`` updates (PPO) or
  batches of episodes (SAC): weights, optimisers, every random generator, the envs'
  positions, the episode log and the metrics so far (the SAC replay buffer too). A run
  killed at any moment, even with SIGKILL, continues with ``python -m kgrl_min.train
  --resume DIR`` and ends exactly as if it had never stopped: the same weights bit for
  bit, the same metrics apart from the ``fps`` column. The file is removed when the run
  completes.
* Ctrl-C or ``kill`` (SIGTERM) stops a run early and still saves the agent trained so
  far (``config.json`` says ``"interrupted": true``); the exit status is then 130.
* ``--knowledge`` takes built-in program names and import paths ``package.module:NAME``
  of your own programs (a program, a list of programs or a factory); see the README.
* ``--knowledge-schedule`` changes the knowledge set while the agent learns (Def. 3.5
  (1); :mod:`kgrl_min.knowledge.schedule`): KIAN adds or drops a key and keeps every
  other parameter and its optimiser state; A2T and KoGuN, whose networks depend on the
  set, rebuild those networks (App. C). ``metrics.csv`` then has a weight column per
  policy that was ever present (empty while absent), the set in use and where it
  changed.
* A bad argument, a folder it cannot write or a full disk is one line on stderr and exit
  status 2, never a traceback; seeds are ``0 <= S < 2**31``.
* Training that diverges (a non-finite loss or weight) stops with one line saying where
  and exit status 1; the last checkpoint on disk, taken before, is kept.
* The last stdout line is a JSON summary, strict JSON: ``null`` where a number is not
  finite (``return_mean`` before enough episodes ended).
"""

from __future__ import annotations

import sys
from dataclasses import asdict

from .. import ppo, sac
from ..actors import CONTINUOUS_METHODS, METHODS, KIANActorCritic
from ..actors.kian import broken_option_rule
from ..checkpoint import (
    MODEL_FILE,
    RESUME_FILE,
    CheckpointError,
    load_actor,
    save_actor,
    save_fetch_agent,
)
from ..configs import (
    PPOConfig,
    SACConfig,
    check_memory,
    memory_bytes,
    preset_config,
    rollout_bytes,
)
from ..envs import UnknownEnvError, check_env_id, is_fetch, is_minigrid, n_actions_of
from ..knowledge import KnowledgeError
from ..metrics import json_line
from ..nets import Diverged
from .arg_types import check_fetch_id
from .errors import UsageError
from .flags import (
    KIAN_OPTIONS,
    MINIGRID_PRESETS,
    PAPER_TEXT_PRESET,
    REFERENCE_PRESET,
    build_parser,
    flag,
    given,
)
from .knowledge_args import (
    check_resumed_knowledge,
    schedule_config,
    training_knowledge,
)
from .run_folder import RunFolder, resume_arguments, train_in_folder

#: the method names, from the actors' own registries
DISCRETE_METHODS = tuple(METHODS)
FETCH_METHODS = tuple(CONTINUOUS_METHODS)
#: actors/kian.py's option rules (broken_option_rule), each as train says it
KIAN_RULES = {
    "multihot": "--knowledge-encoding multihot needs --method kian: eq. 3 (kian_naive) "
                "mixes the rows as they are, and 0/1 rows are not distributions",
    "logits": "--fusion-space logits replaces eqs. 2, 5 and 6: it needs --method kian "
              "and no --temperature (other than 1)",
    "temperature": "{flag} must be a positive number, got {value}",
    "query_gain": "{flag} must be a positive number, got {value}",
}


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _main(args, parser)
    except (UsageError, KnowledgeError, CheckpointError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Diverged as exc:  # not a bad input: the run itself went wrong (exit 1)
        folder = getattr(args, "run_folder", None)
        if folder is not None and folder.replacing and not folder.replaced:
            print(f"error: {exc}; nothing saved; the run already in {args.out} is kept "
                  "as it was", file=sys.stderr)
            return 1
        kept = [args.out / f for f in (RESUME_FILE, MODEL_FILE)
                if (args.out / f).exists()]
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
                f"{args.out} is already complete ({resumed.get('frames_done')} "
                "frames); "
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
            flag(k)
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


def _train_minigrid(args, parser, resumed) -> int:
    if args.method not in DISCRETE_METHODS:
        raise UsageError(
            f"--method {args.method!r} is not a MiniGrid method; choose from "
            f"{', '.join(DISCRETE_METHODS)}"
        )
    fetch_preset = args.preset is not None and args.preset not in MINIGRID_PRESETS
    sac_given = given(args, "sac_") + (["preset"] if fetch_preset else [])
    if sac_given:
        raise UsageError(
            f"Fetch options ({', '.join(flag(k) for k in sac_given)}) do not "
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
            raise UsageError(f"{flag(name)} applies to kian and kian_naive only")
    if args.key_map is not None and args.init_keys is None:
        raise UsageError("--key-map needs --init-keys RUN")
    if kian:  # the actor's own rules on how its options combine, said in flags
        broken = broken_option_rule(
            "modified" if args.method == "kian" else "naive",
            1.0 if args.temperature is None else args.temperature,
            args.knowledge_encoding or "probs",
            1.0 if args.query_gain is None else args.query_gain,
            args.fusion_space or "probs",
        )
        if broken is not None:
            raise UsageError(KIAN_RULES[broken].format(
                flag=flag(broken), value=getattr(args, broken, None)))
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
        cfg.validate(flag=flag)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if cfg.entropy_of == "inner" and not kian:
        raise UsageError("--entropy-of inner needs an inner policy beside the "
                         "knowledge: kian or kian_naive")
    folder = RunFolder(args.out, bool(args.overwrite), resumed is not None)
    uses = args.method != "ppo" or cfg.bc_coef > 0
    conditions = args.knowledge_conditions or "paper"
    n_actions = n_actions_of(args.env, cfg.actions)
    kset, sources = training_knowledge(args, uses, n_actions, conditions)
    check_resumed_knowledge(resumed, kset, uses)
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
                  **schedule_config(args))

    def train_fn(checkpoint, resume, metrics_path):
        actor, history, _ = ppo.train(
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

    return train_in_folder(args, resumed, folder, "minigrid", config, train_fn)


def _key_reuse(args, kset):
    """App. C (MiniGrid): M2's knowledge keys start from the keys M1 learned, mapped by
    name, and stay fixed; everything else is learned from scratch. Returns the hook that
    ``ppo.train`` applies to the new actor (checked here, before training starts)."""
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
    if args.method not in FETCH_METHODS:
        raise UsageError(
            f"--method {args.method!r} is not a Fetch method; choose from "
            f"{', '.join(FETCH_METHODS)}"
        )
    if args.temperature is not None and not args.method.startswith("kian"):
        raise UsageError("--temperature applies to kian and kian_naive only")
    if (args.temperature is not None
            and broken_option_rule(temperature=args.temperature) is not None):
        raise UsageError(KIAN_RULES["temperature"].format(flag="--temperature",
                                                          value=args.temperature))
    mg_only = [k for k in (*KIAN_OPTIONS, "knowledge_conditions", "init_keys",
                           "key_map") if getattr(args, k) is not None]
    if mg_only or args.preset in MINIGRID_PRESETS:
        raise UsageError(
            f"{', '.join(flag(k) for k in mg_only) or f'--preset {args.preset}'} "
            "applies to MiniGrid tasks only (Fetch presets: cpu, paper, tutorial)"
        )
    ppo_given = given(args, "ppo_")
    if ppo_given:
        raise UsageError(
            f"PPO options {', '.join(flag(k) for k in ppo_given)} do not "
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
        cfg.validate(flag=lambda n: flag("sac_" + n))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if cfg.choice_gradient != "straight-through" and not args.method.startswith("kian"):
        raise UsageError(
            f"--sac-choice-gradient applies to KIAN, not to --method {args.method}"
        )
    if cfg.weight_logits != "dot" and not args.method.startswith("kian"):
        raise UsageError(
            f"--sac-weight-logits applies to KIAN, not to --method {args.method}")
    folder = RunFolder(args.out, bool(args.overwrite), resumed is not None)
    uses = args.method != "sac" or cfg.bc_coef > 0
    kset, sources = training_knowledge(args, uses)
    check_resumed_knowledge(resumed, kset, uses)
    try:  # before any env or buffer exists
        check_memory(memory_bytes(cfg),
                     f"--sac-buffer-size {cfg.buffer_size}, --sac-n-envs "
                     f"{cfg.n_envs} and --sac-batch-size {cfg.batch_size}")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    config = _common_config(args, kset, sources)
    config.update(
        knowledge=kset.names if uses else [],
        preset=preset,
        sac={**asdict(cfg), "hidden": list(cfg.hidden)},
        **schedule_config(args),
    )

    def train_fn(checkpoint, resume, metrics_path):
        agent, history, _ = sac.train(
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
            (lambda path, conf: save_fetch_agent(path, agent, conf)),
            history,
            agent.steps,
            agent.interrupted,
            summary,
        )

    return train_in_folder(args, resumed, folder, "fetch", config, train_fn)


if __name__ == "__main__":
    sys.exit(main())
