"""A knowledge set that changes while the agent learns (Def. 3.5 (1), *incremental*).

The paper calls an agent incremental if it can solve one task while its knowledge set
changes during learning, G_1, ..., G_T. A schedule says which set holds when:

    0:pick_up_the_key,open_the_door;40000:+go_to_the_goal;120000:-open_the_door

Entries are ``FRAMES:ITEMS`` separated by ``;``, with strictly increasing frame counts.
``ITEMS`` are comma-separated, each a program name or an import path
``package.module:NAME`` (as ``--knowledge`` takes them), written as

* ``X`` (every item plain): the set becomes exactly these policies;
* ``+X`` / ``-X`` (every item signed): add ``X`` to / remove ``X`` from the set.

The first entry at frame 0 must be plain (it is the initial set); a schedule without one
starts from the set ``--knowledge`` names (or the task's default). A change takes effect
at the first update boundary at or after its frame count (PPO: between two rollouts;
SAC: between two batches of episodes), never inside an update.

Two kinds of schedule share one interface, :meth:`decide`: :class:`KnowledgeSchedule`
(fixed in advance: the command line's) and :class:`KnowledgeCallback` (a function of the
metrics so far, e.g. add a program when the return stalls; library only). Both draw from
a *pool*, the knowledge set of every policy that may ever be present: its programs are
imported once, when the run starts, and the metrics CSV has a weight column for each.
Both are stateless: the set they want depends only on the frames and the history, so a
resumed run takes the same decisions as an uninterrupted one.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable

from .base import KnowledgeError, KnowledgeSet
from .sets import is_import_path, knowledge_for, recorded_knowledge, resolve_knowledge

_ENTRY = re.compile(r"\s*([0-9][0-9_]*)\s*:(.*)\Z", re.S)


@dataclass(frozen=True)
class Entry:
    """One ``FRAMES:ITEMS`` of a schedule, as typed (items are not resolved yet)."""

    frames: int
    #: "set" (plain items: the set becomes exactly ``add``) or "change" (+/- items)
    op: str
    add: tuple[str, ...] = ()
    remove: tuple[str, ...] = ()


def parse_schedule(text: str) -> tuple[Entry, ...]:
    """The entries of a schedule string; a one-line :class:`KnowledgeError` names what is
    wrong and where."""
    if not isinstance(text, str) or not text.strip():
        raise KnowledgeError("--knowledge-schedule is empty; write e.g. "
                             "'0:pick_up_the_key;40000:+go_to_the_goal'")
    entries: list[Entry] = []
    for part in text.split(";"):
        if not part.strip():
            raise KnowledgeError(f"--knowledge-schedule {text!r}: an empty entry "
                                 "(two ';' in a row, or one at the end)")
        m = _ENTRY.match(part)
        if not m:
            raise KnowledgeError(f"--knowledge-schedule entry {part.strip()!r} is not "
                                 "FRAMES:ITEMS (e.g. 40000:+go_to_the_goal)")
        frames = int(m.group(1).replace("_", ""))
        items = [i.strip() for i in m.group(2).split(",")]
        if any(not i or i in "+-" for i in items):
            raise KnowledgeError(f"--knowledge-schedule entry {part.strip()!r} has an "
                                 "empty item")
        signed = [i[0] in "+-" for i in items]
        if any(signed) and not all(signed):
            raise KnowledgeError(
                f"--knowledge-schedule entry {part.strip()!r} mixes plain and +/- "
                "items: plain items name the whole set, +X/-X change it")
        if entries and frames <= entries[-1].frames:
            raise KnowledgeError(
                f"--knowledge-schedule: frame counts must increase ({frames} comes "
                f"after {entries[-1].frames})")
        if all(signed):
            add = tuple(i[1:].strip() for i in items if i[0] == "+")
            remove = tuple(i[1:].strip() for i in items if i[0] == "-")
            both = sorted(set(add) & set(remove))
            if both:
                raise KnowledgeError(f"--knowledge-schedule entry {part.strip()!r} "
                                     f"adds and removes {both[0]!r}")
            entries.append(Entry(frames, "change", add, remove))
        else:
            entries.append(Entry(frames, "set", tuple(items)))
    if entries[0].frames == 0 and entries[0].op != "set":
        raise KnowledgeError("--knowledge-schedule: the entry at frame 0 is the initial "
                             f"set, so its items are plain names, not +/- "
                             f"({text.split(';')[0].strip()!r})")
    return tuple(entries)


def schedule_items(entries, initial_items=None) -> list[str]:
    """Every item a schedule (and the initial ``--knowledge`` items) mentions, once each,
    in the order first met: what the pool must hold."""
    seen: list[str] = []
    for item in [*(initial_items or ()), *(i for e in entries for i in e.add + e.remove)]:
        if item not in seen:
            seen.append(item)
    return seen


class KnowledgeSchedule:
    """A schedule fixed in advance: ``sets`` is ``[(frames, names), ...]`` from frame 0,
    each entry the whole set from that frame count on (names are policy names of
    ``pool``)."""

    def __init__(self, pool: KnowledgeSet, sets, text: str | None = None):
        self.pool, self.text = pool, text
        self.sets = [(int(f), tuple(sorted(names))) for f, names in sets]
        if not self.sets or self.sets[0][0] != 0:
            raise KnowledgeError("a knowledge schedule starts with the set at frame 0")
        for f, names in self.sets:
            check_names(pool, names, f"the set at frame {f}")

    @property
    def initial(self) -> tuple[str, ...]:
        return self.sets[0][1]

    def names_at(self, frames: int) -> tuple[str, ...]:
        """The set that holds once ``frames`` env frames are done."""
        names = self.initial
        for f, later in self.sets:
            if f <= frames:
                names = later
        return names

    def decide(self, frames: int, history, current) -> tuple[str, ...]:
        return self.names_at(frames)

    def describe(self) -> str:
        return self.text or ";".join(f"{f}:{','.join(n)}" for f, n in self.sets)


class KnowledgeCallback:
    """A schedule decided as the run goes: ``fn(frames, history, current)`` returns the
    names of the set to use from now on (or None: keep ``current``). ``history`` is the
    list of metrics rows so far (the CSV's rows as dicts), ``current`` the names in use.
    ``fn`` must be a pure function of its arguments (no hidden state), or a resumed run
    would decide otherwise than the uninterrupted one."""

    def __init__(self, pool: KnowledgeSet, initial, fn: Callable):
        self.pool, self.fn = pool, fn
        self.initial = tuple(sorted(initial))
        check_names(pool, self.initial, "the initial set")

    def decide(self, frames: int, history, current) -> tuple[str, ...]:
        want = self.fn(frames, list(history), tuple(current))
        if want is None:
            return tuple(current)
        if isinstance(want, str) or not all(isinstance(n, str) for n in want):
            raise KnowledgeError(f"the knowledge callback returned {want!r:.80}, not "
                                 "a list of policy names")
        want = tuple(sorted(want))
        check_names(self.pool, want, f"the set the callback chose at frame {frames}")
        return want

    def describe(self) -> str:
        return f"callback {getattr(self.fn, '__qualname__', repr(self.fn))}"


def check_names(pool: KnowledgeSet, names, what: str) -> None:
    unknown = [n for n in names if n not in pool]
    if unknown:
        raise KnowledgeError(f"{what} names {unknown[0]!r}, which is not in the "
                             f"schedule's pool ({', '.join(pool.names)})")
    if len(set(names)) != len(names):
        raise KnowledgeError(f"{what} lists a policy twice ({', '.join(names)})")
    if not names:
        raise KnowledgeError(f"{what} is empty: a knowledge method needs at least "
                             "one policy at every frame")


def subset(pool: KnowledgeSet, names) -> KnowledgeSet:
    """The policies of ``pool`` named ``names`` (the set in use at some frame)."""
    return KnowledgeSet(pool[n] for n in names)


def build_schedule(entries, pool: KnowledgeSet, item_names: dict,
                   initial: tuple[str, ...] | None, text: str | None = None):
    """A :class:`KnowledgeSchedule` from parsed ``entries``; ``item_names`` maps each item
    (a name or an import path) to the policy names it stands for; ``initial`` is the set
    before the first entry (None: the first entry must be at frame 0)."""
    sets, names = [], None
    if entries[0].frames != 0:
        if initial is None:
            raise KnowledgeError("--knowledge-schedule has no entry at frame 0 and no "
                                 "initial set")
        names = tuple(sorted(initial))
        sets.append((0, names))

    def expand(items):
        return [n for i in items for n in item_names[i]]

    for e in entries:
        if e.op == "set":
            new = expand(e.add)
        else:
            new = list(names)
            for n in expand(e.add):
                if n in new:
                    raise KnowledgeError(f"--knowledge-schedule at frame {e.frames}: "
                                         f"{n!r} is already in the set")
                new.append(n)
            for n in expand(e.remove):
                if n not in new:
                    raise KnowledgeError(f"--knowledge-schedule at frame {e.frames}: "
                                         f"{n!r} is not in the set ({', '.join(new)})")
                new.remove(n)
        names = tuple(sorted(new))
        check_names(pool, names, f"the set at frame {e.frames}")
        sets.append((e.frames, names))
    return KnowledgeSchedule(pool, sets, text)


def change_text(before, after) -> str:
    """``+a;-b``: what changed between two sets (empty when nothing did)."""
    added = [f"+{n}" for n in after if n not in before]
    removed = [f"-{n}" for n in before if n not in after]
    return ";".join(added + removed)


def resolve_schedule(env_id: str, text: str, knowledge_items=None, n_actions=None,
                     conditions: str = "paper", recorded: bool = False,
                     where: str = "the run folder"):
    """The :class:`KnowledgeSchedule` a command line's ``--knowledge-schedule`` names, and
    where each policy of its pool came from (as :func:`.sets.resolve_knowledge`).

    ``knowledge_items`` (``--knowledge``) is the initial set of a schedule without an
    entry at frame 0. ``recorded=True``: the text was read from a run folder, so only
    built-in programs are looked up and nothing is imported (:func:`.sets.recorded_knowledge`).
    """
    entries = parse_schedule(text)
    initial_items = None
    if entries[0].frames != 0:
        initial_items = (list(knowledge_items) if knowledge_items is not None else
                         knowledge_for(env_id, None, *_more(n_actions, conditions)).names)
    elif knowledge_items is not None:
        raise KnowledgeError("--knowledge and an entry at frame 0 of --knowledge-schedule "
                             "both name the initial set; give it once")
    items = schedule_items(entries, initial_items)
    if recorded:
        pool = recorded_knowledge(env_id, items, *_more(n_actions, conditions),
                                  where=where, flag="--knowledge-schedule")
        sources = {n: None for n in pool.names}
    else:
        pool, sources = resolve_knowledge(env_id, items, *_more(n_actions, conditions))
    item_names = {i: ([n for n, s in sources.items() if s == i] if is_import_path(i)
                      else [i]) for i in items}
    initial = (None if initial_items is None else
               tuple(n for i in initial_items for n in item_names[i]))
    return build_schedule(entries, pool, item_names, initial, text), sources


def _more(n_actions, conditions):
    return () if n_actions is None else (n_actions, conditions)


def change_seed(seed: int, boundary: int) -> int:
    """The seed of what a change draws afresh at update boundary ``boundary`` of the run
    with ``seed``: fixed by the two, so a resumed run draws the same."""
    return (int(seed) * 1_000_003 + int(boundary) + 1) % 2**63
