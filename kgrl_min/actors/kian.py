"""KIAN for discrete actions (Sec. 4, eqs. 1-3 and 5-7).

Equation numbers are those of the paper's source (shared/paper): (5) modified fusion,
(6) cosine weights, (7) beta; (4) is the two-Gaussian mixture inside Prop. 4.2.

Three parts (Sec. 4.1):

* ``inner_actor`` pi_in(.|s; theta): the encoder's embedding -> 64 tanh units -> logits.
* ``query`` Phi(s; phi) in R^{d_k}: an extra output layer on the inner actor's first layer
  (App. B.3), so the query and the inner policy share their hidden features.
* ``knowledge_keys``: one learnable d_k vector per policy, the inner one included, stored **by
  policy name**. A weight depends only on the query and its own key (eq. 1), so adding,
  removing, reordering or freezing a policy leaves every other key and weight logit unchanged.

Weights (eq. 6): w_e = cos(Phi(s), k_e); w_hat = softmax(w) (eq. 2).
Fusion (eq. 5, modified): pi = w_in pi_in + sum_j w_gj softmax(beta_gj pi_gj), with
beta_gj = ||Phi(s)|| ||k_gj|| (eq. 7): the softmax gives each external policy an entropy the
query and key can tune, against entropy imbalance (Prop. 4.1).
``fusion="naive"`` (``kian_naive``) uses eq. 3, pi = w_in pi_in + sum_j w_gj pi_gj, for the
ablation of Fig. 5.

Cosine weights lie in [-1, 1], so with K external policies the inner weight can never exceed
e^2 / (e^2 + K) (0.71 for K = 3): the agent never fully ignores its knowledge. ``temperature``
(default 1, the paper) divides the cosines before the softmax for those who want to lift that cap.
"""

from __future__ import annotations

import torch
from torch import nn

from ..nets import HIDDEN, linear
from .base import ActorCritic

INNER = "inner"
D_K = 8  # App. B.3


def cosine_weights(query: torch.Tensor, keys: torch.Tensor, eps: float = 1e-8):
    """Eq. 6: w_e = Phi . k_e / (||Phi|| ||k_e||) for ``query`` (B, d_k), ``keys`` (E, d_k).

    Returns the cosines (B, E) and the normalisers ||Phi|| ||k_e|| (B, E), which are the betas
    of eq. 7.
    """
    norms = query.norm(dim=-1, keepdim=True) * keys.norm(dim=-1)  # (B, E)
    return (query @ keys.T) / norms.clamp_min(eps), norms


def fuse_discrete(inner_probs, knowledge_probs, w_hat, beta=None):
    """Fuse discrete policies.

    ``inner_probs`` (B, A), ``knowledge_probs`` (B, K, A), ``w_hat`` (B, 1 + K) with the inner
    weight first. With ``beta`` (B, K): eq. 5, each pi_g replaced by softmax(beta_g pi_g).
    With ``beta=None``: eq. 3, the plain mixture.
    """
    if beta is not None:
        knowledge_probs = torch.softmax(beta.unsqueeze(-1) * knowledge_probs, dim=-1)
    return w_hat[:, :1] * inner_probs + (w_hat[:, 1:, None] * knowledge_probs).sum(
        dim=1
    )


class KIANActorCritic(ActorCritic):
    def __init__(
        self,
        n_actions: int,
        knowledge_names=(),
        d_k: int = D_K,
        fusion: str = "modified",
        temperature: float = 1.0,
    ):
        super().__init__(n_actions, knowledge_names)
        if fusion not in ("modified", "naive"):
            raise ValueError(
                f"fusion must be 'modified' (eq. 5) or 'naive' (eq. 3), not {fusion!r}"
            )
        if INNER in self.knowledge_names:
            raise ValueError(f"{INNER!r} is reserved for the inner policy's key")
        self.d_k, self.fusion, self.temperature = d_k, fusion, temperature
        self.inner_hidden = nn.Sequential(
            linear(self.encoder.out_dim, HIDDEN), nn.Tanh()
        )
        self.inner_logits = linear(HIDDEN, n_actions)
        self.query = linear(HIDDEN, d_k)
        # N(0, 1) like nn.Embedding (App. B.3), but addressed by name, not by position.
        self.knowledge_keys = nn.ParameterDict({INNER: nn.Parameter(torch.randn(d_k))})
        for name in self.knowledge_names:
            self.knowledge_keys[name] = nn.Parameter(torch.randn(d_k))

    # --- the knowledge set can change under a trained actor (Sec. 4.1, "incremental") ---
    def add_knowledge(self, name: str, key: torch.Tensor | None = None) -> None:
        if name in self.knowledge_keys:
            raise ValueError(f"knowledge policy {name!r} already has a key")
        self.knowledge_keys[name] = nn.Parameter(
            torch.randn(self.d_k) if key is None else key.detach().clone()
        )
        self.knowledge_names = sorted([*self.knowledge_names, name])

    def remove_knowledge(self, name: str) -> None:
        if name not in self.knowledge_names:
            raise ValueError(f"no knowledge policy {name!r} in {self.knowledge_names}")
        del self.knowledge_keys[name]
        self.knowledge_names = [n for n in self.knowledge_names if n != name]

    def freeze_knowledge(self, name: str, frozen: bool = True) -> None:
        if name not in self.knowledge_keys:
            raise ValueError(
                f"no knowledge policy {name!r} to freeze; keys: "
                f"{list(self.knowledge_keys)}"
            )
        self.knowledge_keys[name].requires_grad_(not frozen)

    def reuse_keys(
        self, source: "KIANActorCritic", mapping=None, freeze: bool = True
    ) -> None:
        """Copy learned knowledge keys from a trained ``source`` (App. C, compositional and
        incremental learning): ``mapping`` is ``{name_here: name_in_source}`` (default: every
        shared name); the copied keys are frozen unless ``freeze=False``."""
        mapping = mapping or {
            n: n for n in self.knowledge_names if n in source.knowledge_keys
        }
        for mine, theirs in mapping.items():
            if mine not in self.knowledge_keys or theirs not in source.knowledge_keys:
                raise ValueError(
                    f"cannot map {theirs!r} of the source onto {mine!r} here"
                )
            there, here = source.knowledge_keys[theirs], self.knowledge_keys[mine]
            if there.shape != here.shape:
                raise ValueError(
                    f"key {theirs!r} of the source has d_k = {there.shape[-1]}, "
                    f"key {mine!r} here d_k = {here.shape[-1]}: keys of "
                    "different sizes cannot be reused"
                )
            with torch.no_grad():
                self.knowledge_keys[mine].copy_(source.knowledge_keys[theirs])
            self.freeze_knowledge(mine, freeze)

    def keys_matrix(self) -> torch.Tensor:
        """(1 + K, d_k): the inner key first, then the knowledge keys in ``knowledge_names`` order."""
        return torch.stack(
            [
                self.knowledge_keys[INNER],
                *(self.knowledge_keys[n] for n in self.knowledge_names),
            ]
        )

    def attention(self, hidden: torch.Tensor):
        """Weight logits w (B, 1+K, eq. 6), weights w_hat (eq. 2) and betas (B, K, eq. 7)."""
        w, norms = cosine_weights(self.query(hidden), self.keys_matrix())
        w_hat = torch.softmax(w / self.temperature, dim=-1)
        return w, w_hat, norms[:, 1:]

    def forward(self, obs, knowledge):
        self.check_knowledge(knowledge, len(obs))
        z = self.encoder(obs)
        hidden = self.inner_hidden(z)
        inner_probs = torch.softmax(self.inner_logits(hidden), dim=-1)
        w, w_hat, beta = self.attention(hidden)
        probs = fuse_discrete(
            inner_probs, knowledge, w_hat, beta if self.fusion == "modified" else None
        )
        return (
            probs,
            self.critic(z).squeeze(-1),
            {"w": w, "w_hat": w_hat, "inner_probs": inner_probs},
        )

    def extra_config(self) -> dict:
        return {"d_k": self.d_k, "fusion": self.fusion, "temperature": self.temperature}
