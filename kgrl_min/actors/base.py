"""The actor-critic interface that the PPO loop uses, shared by KIAN and every baseline.

``actor(obs, knowledge)`` takes a batch of uint8 views ``(B, 7, 7, 3)`` and the knowledge
set's distributions ``(B, K, A)`` (ordered like ``actor.knowledge_names``) and returns the
policy's action probabilities ``(B, A)`` (the *fused* distribution, on the simplex), the state
values ``(B,)`` and a dict of extras (KIAN: the attention weights).
"""
from __future__ import annotations

import torch
from torch import nn

from ..nets import MiniGridEncoder, mlp_head


class ActorCritic(nn.Module):
    #: does the actor look at the knowledge set?
    uses_knowledge = True
    #: does PPO update this actor? (BC only follows the knowledge)
    learns = True

    def __init__(self, n_actions: int, knowledge_names=()):
        super().__init__()
        self.n_actions = n_actions
        self.knowledge_names = list(knowledge_names)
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

    def extra_config(self) -> dict:
        """Constructor arguments beyond ``n_actions`` and ``knowledge_names`` (for checkpoints)."""
        return {}
