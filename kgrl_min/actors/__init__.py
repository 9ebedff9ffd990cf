"""Actors behind one actor-critic interface (see :mod:`.base`): KIAN and the paper's
baselines, and the one place numpy knowledge becomes their input (:func:`knowledge_tensor`).

The method names are defined here once: :data:`METHODS` (MiniGrid, discrete actions) and
:data:`CONTINUOUS_METHODS` (Fetch; :mod:`.continuous`). The command line and the lab
derive their lists from these two.
"""
from __future__ import annotations

from .a2t import A2TActorCritic
from .base import ActorCritic, change_knowledge, knowledge_tensor
from .bc import BCActorCritic
# continuous actions (Fetch): a separate registry, used by kgrl_min.sac
from .continuous import (
    CONTINUOUS_METHODS,
    ContinuousActor,
    KIANActor,
    make_continuous_actor,
)
from .kian import KIANActorCritic, cosine_weights, fuse_discrete
from .kogun import KoGuNActorCritic
from .plain import PlainActorCritic

#: method name -> (actor class, fixed constructor arguments)
METHODS = {
    "bc": (BCActorCritic, {}),
    "ppo": (PlainActorCritic, {}),
    "ppo_bc": (PlainActorCritic, {}),
    "kogun": (KoGuNActorCritic, {}),
    "a2t": (A2TActorCritic, {}),
    "kian": (KIANActorCritic, {"fusion": "modified"}),
    "kian_naive": (KIANActorCritic, {"fusion": "naive"}),
}


def make_actor(method: str, n_actions: int, knowledge_names=(),
               **kwargs) -> ActorCritic:
    """The actor-critic of ``method`` (one of :data:`METHODS`) for ``knowledge_names``."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {sorted(METHODS)}")
    cls, fixed = METHODS[method]
    if method == "ppo":
        knowledge_names = ()
    return cls(n_actions, list(knowledge_names), **{**fixed, **kwargs})


__all__ = [
    "METHODS", "A2TActorCritic", "ActorCritic", "BCActorCritic", "KIANActorCritic",
    "KoGuNActorCritic", "PlainActorCritic", "change_knowledge", "knowledge_tensor",
    "cosine_weights", "fuse_discrete", "make_actor", "CONTINUOUS_METHODS",
    "ContinuousActor", "KIANActor", "make_continuous_actor",
]
