"""The knowledge interface of KGRL (Sec. 3): a knowledge policy pi_g maps a batch of states to a
batch of action distributions.

* Discrete actions (MiniGrid): ``pi_g: S -> simplex(d_a)``; a policy returns ``(B, d_a)`` rows
  that are non-negative and sum to one.
* Continuous actions (Fetch): ``pi_g(.|s) = N(mu_g(s), std_g^2)``; a policy returns the means
  ``(B, d_a)`` and carries a fixed ``std``.

Anyone can write a policy: subclass :class:`KnowledgePolicy` or wrap a plain function with
:func:`knowledge_policy`. Outputs are checked by :class:`KnowledgeSet` on every call, and a bad
output raises :class:`KnowledgeError` naming the policy and what is wrong with it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

SIMPLEX_ATOL = 1e-5


class KnowledgeError(ValueError):
    """A knowledge policy produced an invalid output, or a knowledge set is inconsistent."""


class KnowledgePolicy:
    """One external knowledge policy pi_g.

    Subclasses set ``name``, ``kind`` (``"discrete"`` or ``"gaussian"``) and implement
    :meth:`__call__` over a whole batch of observations (no Python loop per env is needed:
    the programs of this package are written with numpy over the batch axis).
    """

    name: str
    kind: str = "discrete"
    #: fixed standard deviation of a ``"gaussian"`` policy (ignored for discrete ones)
    std: float = 1.0

    def __call__(self, obs: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


@dataclass(frozen=True, repr=False)
class FunctionPolicy(KnowledgePolicy):
    """A knowledge policy made from a function ``fn(obs_batch) -> (B, d_a)``."""

    name: str
    fn: Callable[[np.ndarray], np.ndarray]
    kind: str = "discrete"
    std: float = 1.0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.fn(obs)


def knowledge_policy(name: str | None = None, kind: str = "discrete", std: float = 1.0):
    """Decorator: turn ``fn(obs_batch) -> (B, d_a)`` into a :class:`KnowledgePolicy`."""

    def wrap(fn):
        return FunctionPolicy(name or fn.__name__, fn, kind, std)

    return wrap


def _as_array(policy: KnowledgePolicy, out, batch: int, action_dim: int) -> np.ndarray:
    """Shape and dtype checks of one policy's output (cheap; done for every policy)."""
    who = f"knowledge policy {policy.name!r}"
    if out is None:
        raise KnowledgeError(
            f"{who} returned None, not a ({batch}, {action_dim}) array "
            "(a missing return statement?)"
        )
    if not isinstance(out, np.ndarray):
        try:
            out = np.asarray(out)
        except Exception as exc:  # noqa: BLE001 - re-raised with the culprit's name
            raise KnowledgeError(
                f"{who} returned {type(out).__name__}, not an array"
            ) from exc
    if out.shape != (batch, action_dim):
        raise KnowledgeError(
            f"{who} returned shape {tuple(out.shape)}, expected ({batch}, {action_dim}) "
            f"(batch of {batch} observations, {action_dim} actions)"
        )
    kind = out.dtype.kind
    if (
        kind not in "biuf" or kind == "b"
    ):  # bool, complex, text, objects, dates: not numbers
        raise KnowledgeError(f"{who} returned dtype {out.dtype}, expected real numbers")
    return out


def _call(policy: KnowledgePolicy, obs: np.ndarray):
    """``policy(obs)``; an exception inside the user's program is re-raised naming it."""
    try:
        return policy(obs)
    except KnowledgeError:
        raise
    except SystemExit as exc:  # sys.exit() in a program would end the run without a word
        raise KnowledgeError(
            f"knowledge policy {policy.name!r} called sys.exit({exc.code!r})"
        ) from None
    except Exception as exc:  # noqa: BLE001 - a bug in a knowledge program: name the program
        raise KnowledgeError(
            f"knowledge policy {policy.name!r} raised {type(exc).__name__}: {exc}"
        ) from exc


def _value_problems(out: np.ndarray, kind: str, action_dim: int):
    """Masks of bad rows in ``(..., B, A)``: non-finite, negative, not summing to 1."""
    nonfinite = ~np.isfinite(out).all(-1)
    if kind != "discrete":
        return nonfinite, None, None
    negative = (out < 0).any(-1)
    off = np.abs(out.sum(-1) - 1.0) > SIMPLEX_ATOL * action_dim
    return nonfinite, negative, off


def _raise_for(policy: KnowledgePolicy, out: np.ndarray, action_dim: int) -> None:
    who = f"knowledge policy {policy.name!r}"
    nonfinite, negative, off = _value_problems(out, policy.kind, action_dim)
    if nonfinite.any():
        row = int(np.argmax(nonfinite))
        raise KnowledgeError(
            f"{who} returned NaN or inf (first in row {row}: {out[row].tolist()})"
        )
    if negative is not None and negative.any():
        row = int(np.argmax(negative))
        raise KnowledgeError(
            f"{who} returned negative probabilities (row {row}: {out[row].tolist()}); "
            "a discrete knowledge policy must return rows of the probability simplex"
        )
    if off is not None and off.any():
        row = int(np.argmax(off))
        raise KnowledgeError(
            f"{who} returned a row that sums to {out[row].sum():.6g}, not 1 (row {row}: "
            f"{out[row].tolist()}); return uniform rows where the program has no opinion"
        )


def validate_output(
    policy: KnowledgePolicy, out, batch: int, action_dim: int
) -> np.ndarray:
    """Check one policy's output for a batch; return it as float32 ``(batch, action_dim)``.

    Discrete policies must return rows of the simplex; gaussian ones finite means.
    """
    if policy.kind not in ("discrete", "gaussian"):
        raise KnowledgeError(
            f"knowledge policy {policy.name!r} has unknown kind "
            f"{policy.kind!r} (use 'discrete' or 'gaussian')"
        )
    out = _as_array(policy, out, batch, action_dim).astype(np.float32, copy=False)
    _raise_for(policy, out, action_dim)
    return out


class KnowledgeSet:
    """An external knowledge set G, ordered by policy name.

    The order is canonical (sorted by name) so that the stacked output ``(K, B, d_a)`` never
    depends on the order a user listed the policies in; actors look policies up by name.
    """

    def __init__(self, policies: Iterable[KnowledgePolicy] = ()):
        policies = list(policies)
        for p in policies:
            if not isinstance(p, KnowledgePolicy):
                raise KnowledgeError(
                    f"a knowledge set holds KnowledgePolicy objects, not "
                    f"{type(p).__name__} ({p!r:.60})"
                )
            if not isinstance(getattr(p, "name", None), str) or not p.name:
                raise KnowledgeError(
                    f"knowledge policy of type {type(p).__name__} has no name "
                    f"(got {getattr(p, 'name', None)!r:.60})"
                )
            # actors name a parameter after each policy, and torch's names are dotted paths
            if "." in p.name:
                raise KnowledgeError(
                    f"knowledge policy name {p.name!r:.60} holds a '.', which a torch "
                    "parameter name cannot; rename it (e.g. with '_')"
                )
        names = [p.name for p in policies]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise KnowledgeError(f"knowledge set lists {dup} more than once")
        kinds = {p.kind for p in policies}
        unknown = kinds - {"discrete", "gaussian"}
        if unknown:
            raise KnowledgeError(
                f"unknown policy kind(s) {sorted(unknown)} (use 'discrete' or 'gaussian')"
            )
        if len(kinds) > 1:
            raise KnowledgeError(f"knowledge set mixes policy kinds {sorted(kinds)}")
        self._by_name = {p.name: p for p in sorted(policies, key=lambda p: p.name)}

    @property
    def names(self) -> list[str]:
        return list(self._by_name)

    @property
    def kind(self) -> str | None:
        return next(iter(self._by_name.values())).kind if self._by_name else None

    def __len__(self) -> int:
        return len(self._by_name)

    def __iter__(self):
        return iter(self._by_name.values())

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> KnowledgePolicy:
        try:
            return self._by_name[name]
        except KeyError:
            raise KnowledgeError(
                f"no knowledge policy named {name!r} in {self.names}"
            ) from None

    def __repr__(self) -> str:
        return f"KnowledgeSet({self.names})"

    def add(self, policy: KnowledgePolicy) -> "KnowledgeSet":
        """A new set with ``policy`` added (sets are immutable)."""
        return KnowledgeSet([*self, policy])

    def remove(self, name: str) -> "KnowledgeSet":
        """A new set without the policy called ``name``."""
        self[name]
        return KnowledgeSet(p for p in self if p.name != name)

    def __call__(self, obs: np.ndarray, action_dim: int) -> np.ndarray:
        """Every policy on the batch, validated: float32 array ``(K, B, action_dim)``."""
        batch = len(obs)
        if not self._by_name:
            return np.zeros((0, batch, action_dim), np.float32)
        out = np.stack([_as_array(p, _call(p, obs), batch, action_dim) for p in self])
        out = out.astype(np.float32, copy=False)
        # the value checks run once over the stacked (K, B, A) array; only when something is
        # wrong do we go policy by policy to name the culprit
        if any(
            m.any()
            for m in _value_problems(out, self.kind, action_dim)
            if m is not None
        ):
            for p, o in zip(self, out):
                _raise_for(p, o, action_dim)
        return out

    @property
    def stds(self) -> np.ndarray:
        """Fixed standard deviations of gaussian policies, ``(K,)``."""
        return np.array([p.std for p in self], np.float32)
