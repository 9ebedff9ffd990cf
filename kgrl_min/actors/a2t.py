"""A2T (Rajendran et al., 2017) as the paper uses it: an inner actor plus an attention network
that maps the state to 1 + K weights mixing the policies' distributions (eq. 3).

Unlike KIAN's keys, the attention network's output layer has one row per policy *position*, so
its weights depend on how many policies there are and in which order: changing the knowledge
set means retraining it (Sec. 5.2). (The reference code mixes in logit space; we mix
distributions, as A2T and the paper describe.)
"""
from __future__ import annotations

import torch

from ..nets import mlp_head
from .base import ActorCritic
from .kian import fuse_discrete


class A2TActorCritic(ActorCritic):
    def __init__(self, n_actions: int, knowledge_names=()):
        super().__init__(n_actions, knowledge_names)
        self.inner_actor = mlp_head(self.encoder.out_dim, n_actions)
        self.attention = mlp_head(self.encoder.out_dim, 1 + len(self.knowledge_names))

    def set_knowledge(self, names) -> list[str]:
        """A new knowledge set changes the attention network's output size and the meaning
        of its rows, so, as App. C does between tasks, the inner policy and the attention
        network start again from scratch; the encoder and the critic are kept."""
        self.knowledge_names = sorted(names)
        self.inner_actor = mlp_head(self.encoder.out_dim, self.n_actions)
        self.attention = mlp_head(self.encoder.out_dim, 1 + len(self.knowledge_names))
        return ["inner_actor", "attention"]

    def forward(self, obs, knowledge):
        self.check_knowledge(knowledge, len(obs))
        z = self.encoder(obs)
        inner_probs = torch.softmax(self.inner_actor(z), dim=-1)
        w_hat = torch.softmax(self.attention(z), dim=-1)
        probs = fuse_discrete(inner_probs, knowledge, w_hat, None)
        return probs, self.critic(z).squeeze(-1), {"w_hat": w_hat}
