"""BC, the paper's "knowledge only" row: the agent follows the knowledge set and learns nothing.

With several programs it samples from their uniform mixture: each state, each program is
equally trusted. (A value head exists only so that the PPO loop can run it unchanged; it is
never trained.)
"""
from __future__ import annotations

from .base import ActorCritic


class BCActorCritic(ActorCritic):
    learns = False

    def forward(self, obs, knowledge):
        self.check_knowledge(knowledge, len(obs))
        if not self.knowledge_names:
            raise ValueError("BC needs at least one knowledge policy")
        return knowledge.mean(dim=1), self.value(obs), {}
