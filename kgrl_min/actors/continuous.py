"""Actors for continuous actions (Fetch): KIAN (Sec. 4.2, eq. 8, Algorithm 1) and the baselines.

Every actor here has one interface, used by the SAC loop of :mod:`kgrl_min.sac`::

    action, log_prob, extras = actor(obs, knowledge, greedy=False)

``obs`` (B, obs_dim) goal-conditioned observations, ``knowledge`` (B, K, d_a) the knowledge
policies' means (ordered like ``actor.knowledge_names``; their fixed stds were given to the
constructor), ``action`` (B, d_a) in [-1, 1] (reparameterised, so d action / d params exists),
``log_prob`` (B,) the log-probability the entropy term of SAC uses, ``extras`` logging values
(``w_hat``: the attention weights of KIAN and A2T).

* ``sac``: the inner actor alone, a tanh-squashed Gaussian MLP (3 x hidden ReLU).
* ``sac_bc``: the same actor; SAC adds a behaviour-cloning term toward the knowledge (in
  :mod:`kgrl_min.sac`, RL+BC of Nair et al. 2018).
* ``bc``: follows the knowledge set and learns nothing: each step one program is picked
  uniformly and its mean is the action (greedy: the average of the means).
* ``kogun``: the actor reads ``[s, mu_g1(s), ..., mu_gK(s)]`` (KoGuN's fuzzy-rule input replaced by
  the programs' suggested actions; the fixed stds carry no information so they are left out).
  Its first layer's width depends on K and the programs' order.
* ``a2t``: an inner actor plus an attention MLP (2 x 64) -> softmax over 1 + K weights. A2T's
  mixture is adapted to continuous actions as a **weighted sum of actions**,
  ``a = w_in a_in + sum_j w_gj mu_gj`` (differentiable, no sampling of a policy). Given s the
  knowledge part is a constant, so the density follows exactly from a change of variables:
  ``log pi(a|s) = log pi_in(a_in|s) - d_a log w_in``. That is entropy imbalance in its plainest
  form: the entropy bonus alone pushes ``w_in`` toward 1.
* ``kian``: Algorithm 1 for continuous actions. Weights ``w_e = Phi(s) . k_e`` (c = 1, raw dot
  products), ``w_hat = softmax(w)``; one policy ``e`` is chosen by a straight-through hard
  Gumbel-softmax over ``w_hat``; ``e = in`` -> ``a ~ pi_in`` (tanh-Gaussian, reparameterised),
  otherwise ``a = mu_e``. The log-probability is eq. 8,
  ``pi(a|s) = w_in pi_in(a_in|s) + sum_j w_gj pi_gj(mu_gj|s)``, whichever policy was chosen.
* ``kian_naive``: the same sampling, with the exact mixture density of eq. 9 at the action
  taken, ``pi(a|s) = w_in pi_in(a|s) + sum_j w_gj pi_gj(a|s)`` (the ablation).

External policies are plain Gaussians ``N(mu_g, std_g^2)`` whose mean is already inside
[-1, 1]; they are not squashed (so ``pi_g(mu_g|s) = (2 pi std_g^2)^(-d_a/2)``, a constant). The
inner policy's density is the squashed one (the Jacobian of tanh included). The reference does
the same.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from ..nets import BlasLinear, InputNorm
from .kian import INNER, broken_option_rule

LOG_STD_MIN, LOG_STD_MAX = -10.0, 2.0
D_K = 4  # App. B.3 (OpenAI-Robotics)
QUERY_HIDDEN = (64, 64)
ATTENTION_HIDDEN = (64, 64)
LOG_2PI = math.log(2 * math.pi)
ATANH_CLIP = 1 - 1e-6


def mlp(n_in: int, hidden, n_out: int) -> nn.Sequential:
    """Linear-ReLU layers of widths ``hidden``, then a linear output (PyTorch's default init)."""
    layers, d = [], n_in
    for h in hidden:
        layers += [BlasLinear(d, h), nn.ReLU()]
        d = h
    layers.append(BlasLinear(d, n_out))
    return nn.Sequential(*layers)


# --- densities --------------------------------------------------------------------------------
def gaussian_log_prob(x, mu, log_std):
    """log N(x; mu, diag(exp(log_std))^2), summed over the last (action) axis."""
    z = (x - mu) * torch.exp(-log_std)
    return (-0.5 * z * z - log_std - 0.5 * LOG_2PI).sum(-1)


def tanh_log_det(u):
    """log |d tanh(u) / du| = log(1 - tanh(u)^2), summed, in a form stable for large |u|."""
    return (2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))).sum(-1)


def tanh_gaussian_log_prob(a, mu, log_std):
    """Density of ``a = tanh(u)``, ``u ~ N(mu, std^2)``, at an arbitrary ``a`` in (-1, 1)."""
    u = torch.atanh(a.clamp(-ATANH_CLIP, ATANH_CLIP))
    return gaussian_log_prob(u, mu, log_std) - tanh_log_det(u)


def gaussian_log_prob_at_mean(stds: torch.Tensor, act_dim: int) -> torch.Tensor:
    """log N(mu; mu, std^2 I) = -d_a (log std + log(2 pi) / 2) per policy, ``stds`` (K,) -> (K,)."""
    return -act_dim * (torch.log(stds) + 0.5 * LOG_2PI)


def kian_log_prob(log_w_hat, inner_log_prob, external_log_prob):
    """Eq. 8 in log space: log(w_in pi_in(a_in|s) + sum_j w_gj pi_gj(mu_gj|s)).

    ``log_w_hat`` (B, 1+K), ``inner_log_prob`` (B,) at the inner sample, ``external_log_prob``
    (B, K) or (K,) at each policy's own mean.
    """
    ext = external_log_prob.expand(log_w_hat.shape[0], -1)
    return torch.logsumexp(
        log_w_hat + torch.cat([inner_log_prob[:, None], ext], dim=1), dim=1
    )


def mixture_log_prob(log_w_hat, component_log_prob):
    """Eq. 9 in log space: log sum_e w_e pi_e(a|s), ``component_log_prob`` (B, 1+K) at ``a``."""
    return torch.logsumexp(log_w_hat + component_log_prob, dim=1)


def gumbel_choice(log_w_hat, greedy: bool = False, generator=None):
    """One-hot choice of a policy (B, 1+K) drawn with probabilities ``w_hat``.

    Hard Gumbel-softmax with tau = 1 and the straight-through estimator: the forward value is
    one-hot, the gradient is that of the soft sample (Jang et al. 2016). ``log_w_hat`` are
    normalised log-weights, so ``argmax(log_w_hat + Gumbel noise)`` is drawn from ``w_hat``.
    """
    if greedy:
        return F.one_hot(log_w_hat.argmax(-1), log_w_hat.shape[-1]).to(log_w_hat.dtype)
    u = torch.rand(log_w_hat.shape, generator=generator, dtype=log_w_hat.dtype).clamp_(
        1e-10, 1.0
    )
    soft = torch.softmax(log_w_hat - torch.log(-torch.log(u)), dim=-1)
    hard = F.one_hot(soft.argmax(-1), soft.shape[-1]).to(soft.dtype)
    return hard - soft.detach() + soft


class TanhGaussianActor(nn.Module):
    """pi_in(.|s; theta): an MLP to a mean and log-std, squashed by tanh into [-1, 1]."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(256, 256, 256)):
        super().__init__()
        self.trunk = mlp(obs_dim, hidden[:-1], hidden[-1])
        self.head = BlasLinear(hidden[-1], 2 * act_dim)

    def forward(self, x):
        mu, log_std = self.head(F.relu(self.trunk(x))).chunk(2, dim=-1)
        return mu, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def sample(self, x, greedy: bool = False):
        """(action, log_prob, mu, log_std); greedy: tanh(mu) and its density."""
        mu, log_std = self(x)
        u = mu if greedy else mu + torch.randn_like(mu) * log_std.exp()
        a = torch.tanh(u)
        return a, gaussian_log_prob(u, mu, log_std) - tanh_log_det(u), mu, log_std


class ContinuousActor(nn.Module):
    #: does the actor read the knowledge means?
    uses_knowledge = True
    #: does SAC update it? (BC only follows the knowledge)
    learns = True

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        knowledge_names=(),
        knowledge_stds=(),
        hidden=(256, 256, 256),
    ):
        super().__init__()
        self.obs_dim, self.act_dim, self.hidden = obs_dim, act_dim, tuple(hidden)
        self._set_names(knowledge_names, knowledge_stds)
        #: running input normalisation (``--sac-normalize``): the networks read
        #: normalised observations, the knowledge programs the raw ones
        self.obs_norm = None

    def normalize_inputs(self) -> None:
        """Put an :class:`kgrl_min.nets.InputNorm` in front of every network (SAC keeps
        its statistics up to date)."""
        if self.obs_norm is None:
            self.obs_norm = InputNorm(self.obs_dim)

    def net_input(self, obs):
        """What the actor's networks read: ``obs``, normalised if asked for."""
        return obs if self.obs_norm is None else self.obs_norm(obs)

    def check_knowledge(self, knowledge, batch: int) -> None:
        if not self.uses_knowledge:
            return
        k = len(self.knowledge_names)
        if knowledge is None or tuple(knowledge.shape) != (batch, k, self.act_dim):
            got = None if knowledge is None else tuple(knowledge.shape)
            raise ValueError(
                f"{type(self).__name__} expects knowledge means of shape ({batch}, {k}, {self.act_dim}) "
                f"for {self.knowledge_names}, got {got}"
            )

    def set_knowledge(self, names, stds=()) -> list[str]:
        """Change the knowledge set under the actor while it learns (Def. 3.5 (1));
        ``stds`` as the constructor takes them. Returns the submodules it rebuilt
        (drawn afresh from torch's generator). Here: none (SAC's, SAC+BC's, BC's)."""
        self._set_names(names, stds)
        return []

    def _set_names(self, names, stds=()) -> None:
        names = list(names)
        if len(stds) not in (0, len(names)):
            raise ValueError("knowledge_stds needs one std per knowledge policy")
        stds = [float(s) for s in stds] or [math.exp(-1.0)] * len(names)
        # the canonical order of a KnowledgeSet (by name), whatever order they were listed in
        order = sorted(range(len(names)), key=names.__getitem__)
        self.knowledge_names = [names[i] for i in order]
        self.knowledge_stds = [stds[i] for i in order]

    def extra_config(self) -> dict:
        """Constructor arguments besides the dims and the knowledge set (for checkpoints)."""
        return {"hidden": list(self.hidden),
                **({"normalize": True} if self.obs_norm is not None else {})}


class SACActor(ContinuousActor):
    """``sac`` and ``sac_bc``: the inner actor alone."""

    uses_knowledge = False

    def __init__(
        self,
        obs_dim,
        act_dim,
        knowledge_names=(),
        knowledge_stds=(),
        hidden=(256, 256, 256),
    ):
        super().__init__(obs_dim, act_dim, knowledge_names, knowledge_stds, hidden)
        self.inner_actor = TanhGaussianActor(obs_dim, act_dim, hidden)

    def forward(self, obs, knowledge=None, greedy: bool = False):
        a, logp, mu, _ = self.inner_actor.sample(self.net_input(obs), greedy)
        return a, logp, {"mean_action": torch.tanh(mu)}


class BCActor(ContinuousActor):
    """``bc``: one uniformly chosen program's mean per state; nothing to learn."""

    learns = False

    def forward(self, obs, knowledge, greedy: bool = False):
        self.check_knowledge(knowledge, len(obs))
        if not self.knowledge_names:
            raise ValueError("BC needs at least one knowledge policy")
        if greedy:
            a = knowledge.mean(dim=1)
        else:
            pick = torch.randint(len(self.knowledge_names), (len(obs),))
            a = knowledge[torch.arange(len(obs)), pick]
        return a, torch.zeros(len(obs)), {}


class KoGuNActor(ContinuousActor):
    def __init__(
        self,
        obs_dim,
        act_dim,
        knowledge_names=(),
        knowledge_stds=(),
        hidden=(256, 256, 256),
    ):
        super().__init__(obs_dim, act_dim, knowledge_names, knowledge_stds, hidden)
        self.inner_actor = TanhGaussianActor(
            obs_dim + len(self.knowledge_names) * act_dim, act_dim, hidden
        )

    def set_knowledge(self, names, stds=()) -> list[str]:
        """The actor's input width depends on the set: it starts again (App. C)."""
        self._set_names(names, stds)
        self.inner_actor = TanhGaussianActor(
            self.obs_dim + len(self.knowledge_names) * self.act_dim, self.act_dim,
            self.hidden)
        return ["inner_actor"]

    def forward(self, obs, knowledge, greedy: bool = False):
        self.check_knowledge(knowledge, len(obs))
        a, logp, _, _ = self.inner_actor.sample(
            torch.cat([self.net_input(obs), knowledge.flatten(1)], dim=1), greedy
        )
        return a, logp, {}


class A2TActor(ContinuousActor):
    #: w_in never reaches 0 exactly; this floor keeps -d_a log w_in finite
    W_MIN = 1e-6

    def __init__(
        self,
        obs_dim,
        act_dim,
        knowledge_names=(),
        knowledge_stds=(),
        hidden=(256, 256, 256),
        attention_hidden=ATTENTION_HIDDEN,
    ):
        super().__init__(obs_dim, act_dim, knowledge_names, knowledge_stds, hidden)
        self.attention_hidden = tuple(attention_hidden)
        self.inner_actor = TanhGaussianActor(obs_dim, act_dim, hidden)
        self.attention = mlp(
            obs_dim, self.attention_hidden, 1 + len(self.knowledge_names)
        )

    def set_knowledge(self, names, stds=()) -> list[str]:
        """The attention's output rows depend on the set: as App. C does between tasks,
        the inner policy and the attention network start again from scratch."""
        self._set_names(names, stds)
        self.inner_actor = TanhGaussianActor(self.obs_dim, self.act_dim, self.hidden)
        self.attention = mlp(
            self.obs_dim, self.attention_hidden, 1 + len(self.knowledge_names))
        return ["inner_actor", "attention"]

    def forward(self, obs, knowledge, greedy: bool = False):
        self.check_knowledge(knowledge, len(obs))
        x = self.net_input(obs)
        a_in, logp_in, _, _ = self.inner_actor.sample(x, greedy)
        log_w_hat = torch.log_softmax(self.attention(x), dim=-1)
        w_hat = log_w_hat.exp()
        a = w_hat[:, :1] * a_in + (w_hat[:, 1:, None] * knowledge).sum(1)
        logp = logp_in - self.act_dim * log_w_hat[:, 0].clamp_min(math.log(self.W_MIN))
        return a, logp, {"w_hat": w_hat}

    def extra_config(self) -> dict:
        return {
            **super().extra_config(),
            "attention_hidden": list(self.attention_hidden),
        }


class KIANActor(ContinuousActor):
    """KIAN for continuous actions: ``inner_actor`` (theta), ``query`` (phi), ``knowledge_keys``.

    Keys are stored **by policy name** (``"inner"`` reserved), so adding, removing or freezing
    a policy leaves every other key, and its weight logit ``Phi(s) . k``, unchanged.
    """

    def __init__(
        self,
        obs_dim,
        act_dim,
        knowledge_names=(),
        knowledge_stds=(),
        hidden=(256, 256, 256),
        d_k: int = D_K,
        query_hidden=QUERY_HIDDEN,
        fusion: str = "modified",
        temperature: float = 1.0,
        weight_logits: str = "dot",
    ):
        super().__init__(obs_dim, act_dim, knowledge_names, knowledge_stds, hidden)
        if weight_logits not in ("dot", "cosine"):
            raise ValueError(f"weight_logits must be 'dot' or 'cosine', not "
                             f"{weight_logits!r}")
        # "cosine": the logits are cosines, bounded like the discrete KIAN's, so the
        # softmax over the policies cannot saturate (fidelity study, hypothesis 7e)
        self.weight_logits = weight_logits
        if fusion not in ("modified", "naive"):
            raise ValueError(
                f"fusion must be 'modified' (eq. 8) or 'naive' (eq. 9), not {fusion!r}"
            )
        # the weights' temperature obeys the same rule as the discrete KIAN's
        if broken_option_rule(temperature=temperature) is not None:
            raise ValueError(f"temperature must be positive, got {temperature}")
        # c of Algorithm 1: w = Phi(s) . k / c. The paper and the reference use c = 1; a
        # larger c keeps the softmax of raw dot products from saturating (fidelity study).
        self.temperature = float(temperature)
        if INNER in self.knowledge_names:
            raise ValueError(f"{INNER!r} is reserved for the inner policy's key")
        self.d_k, self.fusion, self.query_hidden = d_k, fusion, tuple(query_hidden)
        self.inner_actor = TanhGaussianActor(obs_dim, act_dim, hidden)
        self.query = mlp(obs_dim, self.query_hidden, d_k)
        # N(0, 1) like nn.Embedding (App. B), addressed by name.
        self.knowledge_keys = nn.ParameterDict({INNER: nn.Parameter(torch.randn(d_k))})
        for name in self.knowledge_names:
            self.knowledge_keys[name] = nn.Parameter(torch.randn(d_k))

    # --- the knowledge set can change under a trained actor (Sec. 4.1) ---
    def add_knowledge(
        self, name: str, std: float = math.exp(-1.0), key: torch.Tensor | None = None
    ) -> None:
        if name in self.knowledge_keys:
            raise ValueError(f"knowledge policy {name!r} already has a key")
        self.knowledge_keys[name] = nn.Parameter(
            torch.randn(self.d_k) if key is None else key.detach().clone()
        )
        by_name = dict(zip(self.knowledge_names, self.knowledge_stds)) | {
            name: float(std)
        }
        self.knowledge_names = sorted(by_name)
        self.knowledge_stds = [by_name[n] for n in self.knowledge_names]

    def remove_knowledge(self, name: str) -> None:
        if name not in self.knowledge_names:
            raise ValueError(f"no knowledge policy {name!r} in {self.knowledge_names}")
        del self.knowledge_keys[name]
        keep = [i for i, n in enumerate(self.knowledge_names) if n != name]
        self.knowledge_names = [self.knowledge_names[i] for i in keep]
        self.knowledge_stds = [self.knowledge_stds[i] for i in keep]

    def freeze_knowledge(self, name: str, frozen: bool = True) -> None:
        if name not in self.knowledge_keys:
            raise ValueError(
                f"no knowledge policy {name!r} to freeze; keys: "
                f"{list(self.knowledge_keys)}"
            )
        self.knowledge_keys[name].requires_grad_(not frozen)

    def set_knowledge(self, names, stds=()) -> list[str]:
        """Within one run: drop the keys of policies that left, draw one per newcomer,
        touch nothing else (the keys in a fresh actor's order, for resume)."""
        stds = list(stds) or [math.exp(-1.0)] * len(names)
        want = dict(zip(names, stds))
        if INNER in want:
            raise ValueError(f"{INNER!r} is reserved for the inner policy's key")
        for name in [n for n in self.knowledge_names if n not in want]:
            self.remove_knowledge(name)
        for name in sorted(n for n in want if n not in self.knowledge_keys):
            self.add_knowledge(name, want[name])
        keys = self.knowledge_keys
        # pairs, not a dict: ParameterDict sorts a plain dict's keys
        self.knowledge_keys = nn.ParameterDict(
            [(INNER, keys[INNER]), *((n, keys[n]) for n in self.knowledge_names)])
        return []

    def keys_matrix(self) -> torch.Tensor:
        """(1 + K, d_k): the inner key first, then the knowledge keys in ``knowledge_names`` order."""
        return torch.stack(
            [
                self.knowledge_keys[INNER],
                *(self.knowledge_keys[n] for n in self.knowledge_names),
            ]
        )

    def attention(self, obs):
        """Weight logits ``w = Phi(s) . k_e / c`` (Algorithm 1; c = ``temperature``, 1 by
        default) and ``log w_hat`` (eq. 2), (B, 1+K)."""
        q, k = self.query(obs), self.keys_matrix()
        if self.weight_logits == "cosine":
            q, k = F.normalize(q, dim=-1), F.normalize(k, dim=-1)
        w = q @ k.T
        if self.temperature != 1.0:
            w = w / self.temperature
        return w, torch.log_softmax(w, dim=-1)

    def forward(self, obs, knowledge, greedy: bool = False):
        self.check_knowledge(knowledge, len(obs))
        x = self.net_input(obs)
        a_in, logp_in, mu, log_std = self.inner_actor.sample(x, greedy)
        w, log_w_hat = self.attention(x)
        choice = gumbel_choice(log_w_hat, greedy)  # (B, 1+K) one-hot (ST)
        candidates = torch.cat([a_in[:, None], knowledge], dim=1)  # (B, 1+K, d_a)
        a = (choice[..., None] * candidates).sum(1)
        stds = torch.tensor(self.knowledge_stds, dtype=obs.dtype)
        if self.fusion == "modified":
            logp = kian_log_prob(
                log_w_hat, logp_in, gaussian_log_prob_at_mean(stds, self.act_dim)
            )
        else:
            chose_inner = choice[:, 0].detach() > 0.5
            # pi_in at the action taken; where that action is a_in itself use the exact density
            # of the sample (atanh of a value near +-1 loses precision).
            inner_at_a = torch.where(
                chose_inner, logp_in, tanh_gaussian_log_prob(a, mu, log_std)
            )
            ext_at_a = gaussian_log_prob(
                a[:, None],
                knowledge,
                torch.log(stds)[None, :, None].expand_as(knowledge),
            )
            logp = mixture_log_prob(
                log_w_hat, torch.cat([inner_at_a[:, None], ext_at_a], dim=1)
            )
        return (
            a,
            logp,
            {
                "w_hat": log_w_hat.exp(),
                "w": w,
                "choice": choice.detach().argmax(-1),
                "candidates": candidates,  # a_in and the programs' means, (B, 1+K, d_a)
                "choice_onehot": choice,  # straight-through: gradients reach w_hat
                "inner_log_prob": logp_in,
            },
        )

    def extra_config(self) -> dict:
        return {
            **super().extra_config(),
            "d_k": self.d_k,
            "query_hidden": list(self.query_hidden),
            "fusion": self.fusion,
            **({"temperature": self.temperature} if self.temperature != 1.0 else {}),
            **({"weight_logits": self.weight_logits}
               if self.weight_logits != "dot" else {}),
        }


#: Fetch method name -> (actor class, fixed constructor arguments)
CONTINUOUS_METHODS = {
    "bc": (BCActor, {}),
    "sac": (SACActor, {}),
    "sac_bc": (SACActor, {}),
    "kogun": (KoGuNActor, {}),
    "a2t": (A2TActor, {}),
    "kian": (KIANActor, {"fusion": "modified"}),
    "kian_naive": (KIANActor, {"fusion": "naive"}),
}


def make_continuous_actor(
    method: str,
    obs_dim: int,
    act_dim: int,
    knowledge_names=(),
    knowledge_stds=(),
    **kwargs,
):
    """The continuous actor of ``method`` (one of :data:`CONTINUOUS_METHODS`)."""
    if method not in CONTINUOUS_METHODS:
        raise ValueError(
            f"unknown Fetch method {method!r}; choose from {', '.join(CONTINUOUS_METHODS)}"
        )
    cls, fixed = CONTINUOUS_METHODS[method]
    if method == "sac":
        knowledge_names, knowledge_stds = (), ()
    normalize = kwargs.pop("normalize", False)
    actor = cls(
        obs_dim,
        act_dim,
        list(knowledge_names),
        list(knowledge_stds),
        **{**fixed, **kwargs},
    )
    if normalize:
        actor.normalize_inputs()
    return actor
