"""The plain RL actor (the paper's "RL" row, PPO): encoder -> 64 tanh -> action logits.

It ignores the knowledge; with ``method="ppo_bc"`` PPO adds a behaviour-cloning term toward the
knowledge set (the paper's RL+BC), the actor itself is the same.
"""
from __future__ import annotations

import torch

from ..nets import mlp_head
from .base import ActorCritic


class PlainActorCritic(ActorCritic):
    uses_knowledge = False

    def __init__(self, n_actions: int, knowledge_names=()):
        super().__init__(n_actions, knowledge_names)
        self.actor = mlp_head(self.encoder.out_dim, n_actions)

    def forward(self, obs, knowledge=None):
        z = self.encoder(obs)
        probs = torch.softmax(self.actor(z), dim=-1)
        return probs, self.critic(z).squeeze(-1), {}
