"""KoGuN (Zhang et al., 2020) as the paper uses it: the actor reads the state embedding together
with every knowledge policy's suggestion, [z, pi_g1(.|s), ..., pi_gK(.|s)] -> 64 tanh -> logits.

The paper replaces KoGuN's fuzzy rules by the same if-else programs as every other method, so
the "knowledge" input is the flattened K x A matrix of their distributions; the first layer's
width depends on K and on the order of the policies.
"""
from __future__ import annotations

import torch

from ..nets import mlp_head
from .base import ActorCritic


class KoGuNActorCritic(ActorCritic):
    def __init__(self, n_actions: int, knowledge_names=()):
        super().__init__(n_actions, knowledge_names)
        self.actor = mlp_head(self.encoder.out_dim + len(self.knowledge_names) * n_actions, n_actions)

    def set_knowledge(self, names) -> list[str]:
        """A new knowledge set changes the actor's input width and what each input column
        means, so, as App. C does between tasks, the actor starts again from scratch; the
        encoder and the critic are kept."""
        self.knowledge_names = sorted(names)
        width = self.encoder.out_dim + len(self.knowledge_names) * self.n_actions
        self.actor = mlp_head(width, self.n_actions)
        return ["actor"]

    def forward(self, obs, knowledge):
        self.check_knowledge(knowledge, len(obs))
        z = self.encoder(obs)
        logits = self.actor(torch.cat([z, knowledge.flatten(1)], dim=-1))
        return torch.softmax(logits, dim=-1), self.critic(z).squeeze(-1), {}
