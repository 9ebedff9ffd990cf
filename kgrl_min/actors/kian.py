"""KIAN for discrete actions (Sec. 4, eqs. 1-3 and 5-7).

Equation numbers are the paper's (arXiv:2210.03729, Sec. 4): (5) modified fusion,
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

Options of the fidelity study (the paper's reading is each default; ``--preset reference`` in
``kgrl_min.train`` picks what the reference code does, docs/reference_code.md):

* ``inner_key="head"``: the inner policy's key is a state-dependent output layer on the
  shared hidden layer, as in the reference code, instead of one learned vector (Sec. 4.1).
* ``knowledge_encoding="multihot"``: eq. 5 is fed 1[pi_g > 0], the program's allowed actions
  as a 0/1 vector (the reference's programs return such vectors). Two allowed actions then
  stay as sharp under softmax(beta pi_g) as one, where the normalised row halves them; a
  no-opinion (uniform) row becomes all ones, which softmax keeps uniform.
* ``query_gain``: the query layer's initial weights times this. beta = ||Phi|| ||k|| (eq. 7)
  scales with it, so a fresh agent's knowledge enters sharper (gain > 1) or flatter.
* ``fusion_space="logits"``: what the reference code does on its 3-action task
  (Dynamic-Obstacles) instead of eqs. 2, 5 and 6: the raw dot products Phi . k_e (no cosine,
  no softmax over the policies) weight the inner policy's *logits* and the programs' rows,
  and pi = softmax(w_in z_in + sum_j w_gj pi_gj). Unbounded weights: no cap on any policy.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ..nets import HIDDEN, linear
from .base import ActorCritic

INNER = "inner"
D_K = 8  # App. B.3
INNER_KEYS = ("vector", "head")
ENCODINGS = ("probs", "multihot")
FUSION_SPACES = ("probs", "logits")


#: how KIAN's options may combine, each rule by name -> what the actor says when it is
#: broken (kgrl_min.cli.train applies the same rules and says it in terms of its flags)
OPTION_RULES = {
    # eq. 3 mixes the rows as they are: 0/1 vectors are not distributions
    "multihot": "knowledge_encoding='multihot' needs fusion='modified' (eq. 5)",
    # it replaces eqs. 2, 5 and 6 at once: no softmax of weights to divide
    "logits": "fusion_space='logits' replaces eqs. 2, 5 and 6: it needs "
              "fusion='modified' and temperature 1",
    "temperature": "temperature and query_gain must be positive, got {temperature}, "
                   "{query_gain}",
    "query_gain": "temperature and query_gain must be positive, got {temperature}, "
                  "{query_gain}",
}


def broken_option_rule(fusion: str = "modified", temperature: float = 1.0,
                       knowledge_encoding: str = "probs", query_gain: float = 1.0,
                       fusion_space: str = "probs") -> str | None:
    """The first of :data:`OPTION_RULES` these options break, or None (the weights'
    temperature and the query's gain: positive and finite)."""
    if knowledge_encoding == "multihot" and fusion != "modified":
        return "multihot"
    if fusion_space == "logits" and (fusion != "modified" or temperature != 1.0):
        return "logits"
    for name, v in (("temperature", temperature), ("query_gain", query_gain)):
        if not (math.isfinite(v) and v > 0):
            return name
    return None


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
        inner_key: str = "vector",
        knowledge_encoding: str = "probs",
        query_gain: float = 1.0,
        fusion_space: str = "probs",
    ):
        super().__init__(n_actions, knowledge_names)
        if fusion not in ("modified", "naive"):
            raise ValueError(
                f"fusion must be 'modified' (eq. 5) or 'naive' (eq. 3), not {fusion!r}"
            )
        if inner_key not in INNER_KEYS:
            raise ValueError(f"inner_key must be one of {INNER_KEYS}, not {inner_key!r}")
        if knowledge_encoding not in ENCODINGS:
            raise ValueError(
                f"knowledge_encoding must be one of {ENCODINGS}, not "
                f"{knowledge_encoding!r}"
            )
        if fusion_space not in FUSION_SPACES:
            raise ValueError(
                f"fusion_space must be one of {FUSION_SPACES}, not {fusion_space!r}"
            )
        broken = broken_option_rule(fusion, temperature, knowledge_encoding, query_gain,
                                    fusion_space)
        if broken is not None:
            raise ValueError(OPTION_RULES[broken].format(temperature=temperature,
                                                         query_gain=query_gain))
        if INNER in self.knowledge_names:
            raise ValueError(f"{INNER!r} is reserved for the inner policy's key")
        self.d_k, self.fusion, self.temperature = d_k, fusion, temperature
        self.inner_key, self.knowledge_encoding = inner_key, knowledge_encoding
        self.query_gain, self.fusion_space = query_gain, fusion_space
        self.inner_hidden = nn.Sequential(
            linear(self.encoder.out_dim, HIDDEN), nn.Tanh()
        )
        self.inner_logits = linear(HIDDEN, n_actions)
        self.query = linear(HIDDEN, d_k)
        if query_gain != 1.0:
            with torch.no_grad():
                self.query.weight.mul_(query_gain)
        # the reference's inner key: a third head on the shared layer. Drawn only in that
        # mode, so the default actor's initial weights are those it always had; the
        # vector key "inner" stays in knowledge_keys (unused then) so that key reuse and
        # checkpoints keep one layout.
        self.inner_key_head = linear(HIDDEN, d_k) if inner_key == "head" else None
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

    def set_knowledge(self, names) -> list[str]:
        """Within one run (Def. 3.5 (1)): drop the keys of policies that left, draw a key
        for each newcomer, and touch nothing else, since a weight depends only on the
        query and its own key (eq. 1). The keys are kept in the order a fresh actor of
        this set would have them, so its parameters line up with a resumed run's."""
        names = sorted(names)
        if INNER in names:
            raise ValueError(f"{INNER!r} is reserved for the inner policy's key")
        for name in [n for n in self.knowledge_names if n not in names]:
            self.remove_knowledge(name)
        for name in [n for n in names if n not in self.knowledge_keys]:
            self.add_knowledge(name)
        keys = self.knowledge_keys
        # pairs, not a dict: ParameterDict sorts a plain dict's keys
        self.knowledge_keys = nn.ParameterDict(
            [(INNER, keys[INNER]), *((n, keys[n]) for n in self.knowledge_names)])
        return []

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
        query = self.query(hidden)
        w, norms = cosine_weights(query, self.keys_matrix())
        if self.inner_key_head is not None:  # a per-state inner key replaces column 0
            k_in = self.inner_key_head(hidden)  # (B, d_k)
            n_in = query.norm(dim=-1) * k_in.norm(dim=-1)
            w_in = (query * k_in).sum(-1) / n_in.clamp_min(1e-8)
            w = torch.cat([w_in[:, None], w[:, 1:]], dim=1)
        w_hat = torch.softmax(w / self.temperature, dim=-1)
        return w, w_hat, norms[:, 1:]

    def dot_weights(self, hidden: torch.Tensor) -> torch.Tensor:
        """(B, 1+K) raw dot products Phi . k_e, the inner one first (``fusion_space=
        "logits"``; the inner key head, if any, replaces column 0 as in ``attention``)."""
        query = self.query(hidden)
        w = query @ self.keys_matrix().T
        if self.inner_key_head is not None:
            w_in = (query * self.inner_key_head(hidden)).sum(-1)
            w = torch.cat([w_in[:, None], w[:, 1:]], dim=1)
        return w

    def forward(self, obs, knowledge):
        self.check_knowledge(knowledge, len(obs))
        z = self.encoder(obs)
        hidden = self.inner_hidden(z)
        inner_z = self.inner_logits(hidden)
        inner_probs = torch.softmax(inner_z, dim=-1)
        if self.knowledge_encoding == "multihot":
            knowledge = (knowledge > 0).to(knowledge.dtype)
        if self.fusion_space == "logits":
            w = self.dot_weights(hidden)
            logits = w[:, :1] * inner_z + (w[:, 1:, None] * knowledge).sum(dim=1)
            probs = torch.softmax(logits, dim=-1)
            # logged as shares only (metrics' w_*): the fusion uses the raw w above
            w_hat = torch.softmax(w, dim=-1)
        else:
            w, w_hat, beta = self.attention(hidden)
            probs = fuse_discrete(
                inner_probs, knowledge, w_hat,
                beta if self.fusion == "modified" else None,
            )
        return (
            probs,
            self.critic(z).squeeze(-1),
            {"w": w, "w_hat": w_hat, "inner_probs": inner_probs},
        )

    def extra_config(self) -> dict:
        cfg = {"d_k": self.d_k, "fusion": self.fusion, "temperature": self.temperature}
        # the study's options only when set: older checkpoints and configs stay as they were
        for name, default in (("inner_key", "vector"), ("knowledge_encoding", "probs"),
                              ("query_gain", 1.0), ("fusion_space", "probs")):
            if getattr(self, name) != default:
                cfg[name] = getattr(self, name)
        return cfg
