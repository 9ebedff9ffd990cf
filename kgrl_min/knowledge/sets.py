"""Which knowledge programs each paper task gets (G^init, App. B.2).

The reference code's choice per task family, with the paper's program names.
"""
from __future__ import annotations

from .base import KnowledgeError, KnowledgeSet
from .minigrid import N_MINIGRID_ACTIONS, PROGRAMS

TASK_KNOWLEDGE = {
    "MiniGrid-Empty": ("go_to_the_goal",),
    "MiniGrid-Unlock": ("pick_up_the_key", "open_the_door"),
    "MiniGrid-DoorKey": ("pick_up_the_key", "open_the_door", "go_to_the_goal"),
    "MiniGrid-Dynamic-Obstacles": ("go_to_the_goal", "do_not_hit_balls"),
    "MiniGrid-LavaCrossing": ("go_to_the_goal", "do_not_hit_walls", "do_not_hit_lava"),
    "MiniGrid-KeyCorridor": ("open_the_unlocked_door", "open_the_locked_door", "pick_up_the_key", "pick_up_the_ball"),
    "MiniGrid-MultiRoom": ("open_the_unlocked_door", "go_to_the_goal", "do_not_hit_walls"),
}


def default_knowledge_names(env_id: str) -> tuple[str, ...]:
    """The paper's knowledge-program names for ``env_id`` (longest matching family prefix)."""
    fams = [f for f in TASK_KNOWLEDGE if env_id.startswith(f)]
    if not fams:
        raise KnowledgeError(f"no default knowledge set for {env_id!r}; pass --knowledge NAME,NAME,...")
    return TASK_KNOWLEDGE[max(fams, key=len)]


def minigrid_knowledge(names, n_actions: int = N_MINIGRID_ACTIONS) -> KnowledgeSet:
    """A :class:`KnowledgeSet` of the named MiniGrid programs for an env with ``n_actions`` actions."""
    unknown = [n for n in names if n not in PROGRAMS]
    if unknown:
        raise KnowledgeError(f"unknown knowledge program(s) {unknown}; known: {sorted(PROGRAMS)}")
    return KnowledgeSet(PROGRAMS[n].with_actions(n_actions) for n in names)


def knowledge_for(env_id: str, names=None, n_actions: int = N_MINIGRID_ACTIONS) -> KnowledgeSet:
    """The knowledge set of a task: ``names`` if given, else the paper's default for ``env_id``.

    Fetch ids get the Gaussian programs of :mod:`.fetch` (``n_actions`` is then always 4)."""
    if env_id.startswith("Fetch"):
        from ..fetch_envs import task_of
        from .fetch import fetch_knowledge

        return fetch_knowledge(task_of(env_id), names)
    return minigrid_knowledge(default_knowledge_names(env_id) if names is None else names, n_actions)
