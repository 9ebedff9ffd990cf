"""Which knowledge programs each paper task gets (G^init, App. B.2), and how a command line
names a knowledge set: built-in program names and import paths of the user's own programs.

The reference code's choice per task family, with the paper's program names.
"""

from __future__ import annotations

import importlib

from .base import KnowledgeError, KnowledgePolicy, KnowledgeSet
from .fetch import NAMES as FETCH_NAMES
from .fetch import fetch_knowledge, task_of
from .minigrid import CONDITIONS, DISTRACTORS, N_MINIGRID_ACTIONS, PROGRAMS

TASK_KNOWLEDGE = {
    "MiniGrid-Empty": ("go_to_the_goal",),
    "MiniGrid-Unlock": ("pick_up_the_key", "open_the_door"),
    "MiniGrid-DoorKey": ("pick_up_the_key", "open_the_door", "go_to_the_goal"),
    "MiniGrid-Dynamic-Obstacles": ("go_to_the_goal", "do_not_hit_balls"),
    "MiniGrid-LavaCrossing": ("go_to_the_goal", "do_not_hit_walls", "do_not_hit_lava"),
    "MiniGrid-KeyCorridor": (
        "open_the_unlocked_door",
        "open_the_locked_door",
        "pick_up_the_key",
        "pick_up_the_ball",
    ),
    "MiniGrid-MultiRoom": (
        "open_the_unlocked_door",
        "go_to_the_goal",
        "do_not_hit_walls",
    ),
}


def default_knowledge_names(env_id: str) -> tuple[str, ...]:
    """The paper's knowledge-program names for ``env_id`` (longest matching family prefix)."""
    fams = [f for f in TASK_KNOWLEDGE if env_id.startswith(f)]
    if not fams:
        raise KnowledgeError(
            f"no default knowledge set for {env_id!r}; pass --knowledge NAME,NAME,..."
        )
    return TASK_KNOWLEDGE[max(fams, key=len)]


def for_actions(policy: KnowledgePolicy, n_actions: int) -> KnowledgePolicy:
    """``policy`` for an env with ``n_actions`` actions: the paper's programs (and any policy
    with a ``with_actions`` method) adapt; any other policy is used as written, and the
    knowledge set's validation refuses it if its rows have the wrong length."""
    adapt = getattr(policy, "with_actions", None)
    return adapt(n_actions) if callable(adapt) else policy


def minigrid_knowledge(
    names, n_actions: int = N_MINIGRID_ACTIONS, conditions: str = "paper"
) -> KnowledgeSet:
    """A :class:`KnowledgeSet` of the named MiniGrid programs for an env with ``n_actions``
    actions; ``conditions="reference"``: the reference code's if-conditions (.minigrid)."""
    if not isinstance(conditions, str) or conditions not in CONDITIONS:
        raise KnowledgeError(
            f"unknown knowledge conditions {conditions!r}; choose from "
            f"{', '.join(CONDITIONS)}"
        )
    programs = {**CONDITIONS[conditions], **DISTRACTORS}
    unknown = [n for n in names if n not in programs]
    if unknown:
        raise KnowledgeError(
            f"unknown knowledge program(s) {unknown}; known: "
            f"{sorted(PROGRAMS) + sorted(DISTRACTORS)}"
            "; your own: --knowledge package.module:NAME"
        )
    return KnowledgeSet(for_actions(programs[n], n_actions) for n in names)


def knowledge_for(
    env_id: str, names=None, n_actions: int = N_MINIGRID_ACTIONS,
    conditions: str = "paper",
) -> KnowledgeSet:
    """The knowledge set of a task: ``names`` if given, else the paper's default for ``env_id``.

    Fetch ids get the Gaussian programs of :mod:`.fetch` (``n_actions`` is then always 4)."""
    if env_id.startswith("Fetch"):
        return fetch_knowledge(task_of(env_id), names)
    if names is None:
        names = default_knowledge_names(env_id)
    return minigrid_knowledge(names, n_actions, conditions)


# --- your own knowledge on the command line -----------------------------------------------
def is_import_path(item: str) -> bool:
    return ":" in item


def import_object(spec: str):
    """The object named by ``package.module:NAME`` (``NAME`` may be dotted)."""
    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr or ":" in attr:
        raise KnowledgeError(
            f"--knowledge item {spec!r} is not an import path of the form "
            "package.module:NAME"
        )
    try:
        obj = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise KnowledgeError(
            f"cannot import {module!r} for --knowledge {spec} ({exc}); is "
            "its folder the current directory or on PYTHONPATH?"
        ) from None
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's module failed
        # (sys.exit() in a module would otherwise end the run, exit 0 and not a word)
        raise KnowledgeError(
            f"importing {module!r} for --knowledge {spec} failed: {raised(exc)}"
        ) from None
    for part in attr.split("."):
        try:
            found, obj = hasattr(obj, part), getattr(obj, part, None)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a module __getattr__
            raise KnowledgeError(
                f"looking up {attr!r} in {module!r} (--knowledge {spec}) failed: "
                f"{raised(exc)}"
            ) from None
        if not found:
            raise KnowledgeError(f"{module!r} has no {attr!r} (--knowledge {spec})")
    return obj


def raised(exc: BaseException) -> str:
    """``ValueError: bad``, or ``it called sys.exit(0)`` for a SystemExit."""
    if isinstance(exc, SystemExit):
        return f"it called sys.exit({exc.code!r})"
    return f"{type(exc).__name__}: {exc}"


def policies_from(obj, spec: str) -> list[KnowledgePolicy]:
    """A program, a list (tuple, KnowledgeSet) of programs, or a factory (called with no
    arguments) that returns one of those."""
    if isinstance(obj, KnowledgePolicy):
        return [obj]
    if isinstance(obj, (KnowledgeSet, list, tuple)):
        items = list(obj)
        bad = [type(p).__name__ for p in items if not isinstance(p, KnowledgePolicy)]
        if bad or not items:
            what = f"holds {bad[0]}" if bad else "is empty"
            raise KnowledgeError(
                f"--knowledge {spec} {what}; it must name knowledge policies "
                "(@knowledge_policy functions or KnowledgePolicy objects)"
            )
        return items
    if callable(obj):
        try:
            made = obj()
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's factory failed
            raise KnowledgeError(
                f"--knowledge {spec} is a callable but not a knowledge policy, and calling it "
                f"as a factory with no arguments failed ({raised(exc)}); a "
                "program needs the @knowledge_policy decorator"
            ) from None
        if isinstance(made, (KnowledgePolicy, KnowledgeSet, list, tuple)):
            return policies_from(made, f"{spec} (its result)")
        raise KnowledgeError(
            f"--knowledge {spec}: the factory returned "
            f"{type(made).__name__}, not knowledge policies"
        )
    raise KnowledgeError(
        f"--knowledge {spec} is a {type(obj).__name__}, not a knowledge "
        "policy, a list of them or a factory"
    )


def resolve_knowledge(
    env_id: str, items=None, n_actions: int = N_MINIGRID_ACTIONS,
    conditions: str = "paper",
):
    """The knowledge set a command line names, and where each policy came from.

    ``items``: None (the paper's set for the task) or strings, each a built-in program name
    or an import path ``package.module:NAME``. Importing runs the user's module: only call
    this with items the user typed now, never with names read from a run folder (those go
    to :func:`recorded_knowledge`, which never imports). Returns ``(kset, sources)`` with
    ``sources`` mapping each policy name to its import path (None for built-in programs).
    """
    if items is None:
        return knowledge_for(env_id, None, n_actions, conditions), {}
    fetch = env_id.startswith("Fetch")
    builtin = [i for i in items if not is_import_path(i)]
    base = (knowledge_for(env_id, builtin, n_actions, conditions) if builtin
            else KnowledgeSet())
    sources = {n: None for n in base.names}
    policies = list(base)
    for spec in (i for i in items if is_import_path(i)):
        for p in policies_from(import_object(spec), spec):
            want = "gaussian" if fetch else "discrete"
            if getattr(p, "kind", None) != want:
                raise KnowledgeError(
                    f"knowledge policy {getattr(p, 'name', '?')!r} "
                    f"({spec}) is {getattr(p, 'kind', None)!r}; "
                    f"{env_id} needs {want} policies"
                )
            name = getattr(p, "name", None)
            if not isinstance(name, str) or not name:
                raise KnowledgeError(
                    f"a knowledge policy from {spec} has no name (got {name!r})"
                )
            if name in sources:
                raise KnowledgeError(
                    f"knowledge policy name {name!r} ({spec}) is taken by "
                    f"{sources[name] or 'a built-in program'}"
                )
            sources[name] = spec
            policies.append(p if fetch else for_actions(p, n_actions))
    return KnowledgeSet(policies), sources


def knowledge_argument(sources: dict) -> str:
    """The ``--knowledge`` value that names a set with these sources again."""
    items = []
    for name, spec in sorted(sources.items(), key=lambda kv: str(kv[0])):
        item = _shown(spec or name)
        if item not in items:
            items.append(item)
    return ",".join(items)


# --- names read from a run folder: data, never code ---------------------------------------
def _shown(item) -> str:
    """``item`` as a message may print it on one line (a run folder may hold anything)."""
    text = item if isinstance(item, str) else repr(item)
    return text if text.isprintable() else repr(text)


def builtin_program_names(env_id: str, conditions: str = "paper") -> list[str]:
    """The names :func:`knowledge_for` knows for ``env_id``: the built-in registry."""
    if env_id.startswith("Fetch"):
        return sorted(FETCH_NAMES)
    if not isinstance(conditions, str) or conditions not in CONDITIONS:
        raise KnowledgeError(
            f"unknown knowledge conditions {_shown(conditions)}; choose from "
            f"{', '.join(CONDITIONS)}"
        )
    return sorted({**CONDITIONS[conditions], **DISTRACTORS})


def recorded_import_paths(sources, knowledge_arg=None, names=None) -> list[str]:
    """The import paths of user programs a run folder records (``knowledge_sources``
    values, for ``names`` only when given, and import paths in ``knowledge_arg``): what
    the user must repeat on the command line, since kgrl_min never imports them itself."""
    found = []
    if isinstance(sources, dict):
        for name, spec in sources.items():
            if spec and (names is None or name in names):
                found.append(_shown(spec))
    if isinstance(knowledge_arg, (list, tuple)):
        found += [_shown(i) for i in knowledge_arg if not isinstance(i, str)
                  or is_import_path(i)]
    return sorted(set(found))


def repeat_argument(sources, knowledge_arg=None) -> str:
    """The ``--knowledge`` value a run folder says its knowledge set was named by: from
    its ``knowledge_sources`` (a run kgrl_min.train wrote), else its ``knowledge_arg``."""
    if isinstance(sources, dict) and any(sources.values()):
        return knowledge_argument(sources)
    if isinstance(knowledge_arg, (list, tuple)) and knowledge_arg:
        return ",".join(_shown(i) for i in knowledge_arg)
    return "NAME,...,package.module:NAME"


def recorded_knowledge(
    env_id: str, names=None, n_actions: int = N_MINIGRID_ACTIONS,
    conditions: str = "paper", where: str = "the run folder",
    flag: str = "--knowledge",
) -> KnowledgeSet:
    """The knowledge set named by ``names`` read from a run folder (a checkpoint's
    metadata, ``config.json``, ``resume.safetensors``): built-in programs only.

    A run folder is data, never code: a name in it is looked up in the built-in registry
    and nothing else, whatever it looks like (``package.module:NAME`` included); a name
    that is not there raises a one-line :class:`KnowledgeError` naming it and the option
    (``flag``, then a value) that names the user's own programs on the command line, and
    nothing is imported. ``names=None``: the paper's set for ``env_id``.
    """
    if names is None:
        return knowledge_for(env_id, None, n_actions, conditions)
    if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
        raise KnowledgeError(
            f"{where} holds no list of knowledge names (got {_shown(names)[:120]})"
        )
    known = builtin_program_names(env_id, conditions)
    unknown = [n for n in names if n not in known]
    if unknown:
        value = ",".join([n for n in names if n in known] + ["package.module:NAME"])
        raise KnowledgeError(
            f"{where} names knowledge {', '.join(repr(n) for n in unknown)}, which is "
            "no built-in program; kgrl_min never imports code named in a run folder, "
            f"so name your own programs on the command line: {flag} {value}"
        )
    return knowledge_for(env_id, list(names), n_actions, conditions)
