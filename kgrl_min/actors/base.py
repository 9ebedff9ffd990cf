"""The actor-critic interface that the PPO loop uses, shared by KIAN and every baseline.

``actor(obs, knowledge)`` takes a batch of uint8 views ``(B, 7, 7, 3)`` and the knowledge
set's distributions ``(B, K, A)`` (ordered like ``actor.knowledge_names``, which is always
sorted by name: the order of a :class:`~kgrl_min.knowledge.KnowledgeSet`, whatever order the
names were given in, so an actor and a set of the same names always agree) and returns the
policy's action probabilities ``(B, A)`` (the *fused* distribution, on the simplex), the state
values ``(B,)`` and a dict of extras (KIAN: the attention weights).
"""

from __future__ import annotations

import torch
from torch import nn

from ..nets import MiniGridEncoder, mlp_head


def knowledge_tensor(kset, obs_np, size: int) -> torch.Tensor:
    """A knowledge set on a numpy batch, as the tensor every actor takes: the one place
    numpy knowledge meets torch (PPO, SAC and the evaluations all call it).

    ``kset(obs_np, size)`` gives ``(K, B, A)`` probabilities (MiniGrid, ``size`` = the
    number of actions) or ``(K, B, d_a)`` means (Fetch, ``size`` = d_a); actors take
    ``(B, K, .)``. ``from_numpy`` shares the memory: a view, no copy."""
    return torch.from_numpy(kset(obs_np, size)).transpose(0, 1)


class ActorCritic(nn.Module):
    #: does the actor look at the knowledge set?
    uses_knowledge = True
    #: does PPO update this actor? (BC only follows the knowledge)
    learns = True

    def __init__(self, n_actions: int, knowledge_names=()):
        super().__init__()
        self.n_actions = n_actions
        names = list(knowledge_names)
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"knowledge names {dup} are listed more than once")
        # the canonical order of a KnowledgeSet (by name), whatever order they were listed in
        self.knowledge_names = sorted(names)
        self.encoder = MiniGridEncoder()
        self.critic = mlp_head(self.encoder.out_dim, 1)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self.encoder(obs)).squeeze(-1)

    def forward(self, obs: torch.Tensor, knowledge: torch.Tensor | None):
        raise NotImplementedError

    def check_knowledge(self, knowledge: torch.Tensor | None, batch: int) -> None:
        k = len(self.knowledge_names)
        if not self.uses_knowledge:
            return
        if knowledge is None or tuple(knowledge.shape) != (batch, k, self.n_actions):
            got = None if knowledge is None else tuple(knowledge.shape)
            raise ValueError(
                f"{type(self).__name__} expects knowledge of shape ({batch}, {k}, {self.n_actions}) "
                f"for {self.knowledge_names}, got {got}"
            )

    def check_knowledge_set(self, names) -> None:
        """Refuse a knowledge set whose names are not this actor's (the columns of its
        output would be fed to the wrong policies' weights)."""
        if self.uses_knowledge and sorted(names) != self.knowledge_names:
            missing = sorted(set(self.knowledge_names) - set(names))
            extra = sorted(set(names) - set(self.knowledge_names))
            raise ValueError(
                f"knowledge set {sorted(names)} does not match the actor's "
                f"{self.knowledge_names}"
                + (f"; missing {missing}" if missing else "")
                + (f"; unknown to the actor {extra}" if extra else "")
            )

    def set_knowledge(self, names) -> list[str]:
        """Change the knowledge set under the actor while it learns (Def. 3.5 (1),
        ``kgrl_min.knowledge.schedule``). Returns the submodules it rebuilt (drawn afresh
        from torch's generator: the caller decides which one). Here: none, for actors
        whose parameters do not depend on the set (PPO's, PPO+BC's and BC's)."""
        self.knowledge_names = sorted(names)
        return []

    def extra_config(self) -> dict:
        """Constructor arguments beyond ``n_actions`` and ``knowledge_names`` (for checkpoints)."""
        return {}


def change_knowledge(actor, names, seed: int, **kwargs) -> list[str]:
    """``actor.set_knowledge(names, **kwargs)``, whatever it draws afresh (a new key, a
    rebuilt network) taken from a generator seeded with ``seed``, and torch's global
    generator left where it was: a change in the knowledge set does not shift the random
    stream of the rest of the run, and a resumed run draws the same new weights."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return actor.set_knowledge(names, **kwargs)
