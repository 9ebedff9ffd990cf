"""Environments: the paper's MiniGrid tasks through Gymnasium, seeded and vectorized.

MiniGrid renders a 7x7 egocentric view; :class:`minigrid.wrappers.ImgObsWrapper` keeps only
that image, a ``(7, 7, 3)`` uint8 array of (object, colour, state) codes. Gymnasium's vector
envs batch ``n_envs`` copies so that actors and knowledge programs always see ``(B, 7, 7, 3)``.
``view_size=5`` (App. B.2.1: "a 5x5 grid"; MiniGrid's ``agent_view_size``) gives
``(B, 5, 5, 3)`` views instead; the programs and the encoder read either size.
Every env made here computes that view with :mod:`kgrl_min.minigrid_view` (the same arrays,
about 4x cheaper than MiniGrid's own ``gen_obs``).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import minigrid  # noqa: F401 - registers the MiniGrid-* ids with gymnasium
from minigrid.wrappers import ImgObsWrapper

from .minigrid_view import install as install_fast_view

#: The 12 MiniGrid ids of the paper: the 8 training tasks (App. B) and the zero-shot test grids
#: of Tables 1-2.
MINIGRID_TRAIN_IDS = (
    "MiniGrid-Empty-Random-5x5-v0",
    "MiniGrid-Unlock-v0",
    "MiniGrid-DoorKey-5x5-v0",
    "MiniGrid-DoorKey-8x8-v0",
    "MiniGrid-Dynamic-Obstacles-16x16-v0",
    "MiniGrid-LavaCrossingS9N2-v0",
    "MiniGrid-MultiRoom-N4-S5-v1",  # v1: the paper's 4 rooms (experiments.mg)
    "MiniGrid-KeyCorridorS3R2-v0",
)
MINIGRID_TEST_IDS = (
    "MiniGrid-Empty-Random-6x6-v0",
    "MiniGrid-Empty-8x8-v0",
    "MiniGrid-Empty-16x16-v0",
    "MiniGrid-DoorKey-16x16-v0",
)
MINIGRID_IDS = MINIGRID_TRAIN_IDS + MINIGRID_TEST_IDS

FETCH_IDS = ("FetchReach-v4", "FetchPush-v4", "FetchSlide-v4", "FetchPickAndPlace-v4")


#: the agent views the code supports: MiniGrid's default and the paper's (App. B.2.1)
VIEW_SIZES = (7, 5)
DEFAULT_VIEW = 7


class UnknownEnvError(ValueError):
    """An env id that is not registered with Gymnasium."""


# The legacy 6-room MultiRoom-N4-S5-v0 (experiment multiroom_v0) makes Gymnasium warn on
# every make() that a v1 exists; we know, and the warning would fill sweep logs.
warnings.filterwarnings("ignore", message=r".*MultiRoom-N4-S5-v0 is out of date.*")


def is_minigrid(env_id: str) -> bool:
    return env_id.startswith("MiniGrid-")


def is_fetch(env_id: str) -> bool:
    return env_id.startswith("Fetch")


def _gymnasium_robotics():
    """The gymnasium_robotics module (importing it registers the Fetch ids).

    gymnasium-robotics 1.4.2 prints a notice about its Adroit envs, which this project does
    not use, to stderr on import; it would land in every Fetch chapter's output.
    """
    import contextlib
    import io

    with contextlib.redirect_stderr(io.StringIO()):
        import gymnasium_robotics
    return gymnasium_robotics


def check_env_id(env_id: str) -> None:
    """Raise :class:`UnknownEnvError` with close matches when ``env_id`` is not registered."""
    if is_fetch(env_id):
        gym.register_envs(_gymnasium_robotics())
    if env_id in gym.registry:
        return
    import difflib

    close = difflib.get_close_matches(env_id, list(gym.registry), n=3, cutoff=0.6)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise UnknownEnvError(
        f"unknown env id {env_id!r}{hint} (paper ids: kgrl_min.envs.MINIGRID_IDS)"
    )


#: the agent's action set: MiniGrid's seven, or App. B.2.1's six (left, right, forward,
#: pickup, drop, toggle: MiniGrid's without ``done``, which is its last action, index 6)
ACTION_SETS = ("seven", "six")


def agent_actions(env_actions: int, actions: str = "seven") -> int:
    """How many outputs the agent has on an env with ``env_actions`` actions: all of
    them, or with ``actions="six"`` the first six (``done`` dropped; an env with fewer,
    Dynamic-Obstacles' three, keeps its own)."""
    if actions not in ACTION_SETS:
        raise ValueError(f"actions must be one of {', '.join(ACTION_SETS)}, "
                         f"got {actions!r}")
    return min(env_actions, 6) if actions == "six" else env_actions


def check_view_size(view_size) -> int:
    """``view_size`` if the code supports it (:data:`VIEW_SIZES`), else ValueError."""
    if isinstance(view_size, bool) or view_size not in VIEW_SIZES:
        raise ValueError(f"view size must be one of {', '.join(map(str, VIEW_SIZES))}, "
                         f"got {view_size!r}")
    return int(view_size)


def _view_kwargs(view_size: int) -> dict:
    # the default view passes nothing: gym.make is then called exactly as before
    check_view_size(view_size)
    return {} if view_size == DEFAULT_VIEW else {"agent_view_size": view_size}


def make_env(env_id: str, seed: int | None = None, view_size: int = DEFAULT_VIEW,
             **kwargs) -> gym.Env:
    """One MiniGrid env returning the ``view_size`` x ``view_size`` x 3 view; reset once
    with ``seed`` when given."""
    check_env_id(env_id)
    if not is_minigrid(env_id):
        raise UnknownEnvError(
            f"{env_id!r} is not a MiniGrid id; Fetch envs are built by kgrl_min.fetch_envs"
        )
    env = ImgObsWrapper(gym.make(env_id, **_view_kwargs(view_size), **kwargs))
    install_fast_view(env)
    if seed is not None:
        env.reset(seed=seed)
        env.action_space.seed(seed)
    return env


def make_env_fn(env_id: str, view_size: int = DEFAULT_VIEW):
    """A factory for vector envs: one MiniGrid env with the image view."""
    extra = _view_kwargs(view_size)

    def make():
        env = ImgObsWrapper(gym.make(env_id, **extra))
        install_fast_view(env)
        return env

    return make


class EpisodeRecorder(gym.Wrapper):
    """Remembers how the current episode began and every action taken in it since.

    A MiniGrid env has no state file, but it is deterministic given its random generator: its
    state now is that of "reset from this generator state (or this seed), then these actions".
    :meth:`snapshot` returns that as JSON and :meth:`restore` rebuilds it in a fresh env (in a
    new process: ``--resume``). Costs one list append per step; the list is cleared at each
    reset, so it never holds more than one episode.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.start: dict | None = None
        self.actions: list[int] = []

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.start = {"seed": int(seed)}
        else:  # the generator's state *before* reset draws the new layout from it
            self.start = {"rng": self.unwrapped.np_random.bit_generator.state}
        self.actions = []
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        self.actions.append(int(action))
        return self.env.step(action)

    def snapshot(self) -> dict:
        return {"start": self.start, "actions": list(self.actions)}

    def restore(self, snap: dict):
        """Replay ``snap`` (from :meth:`snapshot`); returns the observation it ends on."""
        start = snap["start"]
        if "seed" in start:
            obs, _ = self.reset(seed=start["seed"])
        else:
            self.unwrapped.np_random.bit_generator.state = start["rng"]
            obs, _ = self.reset()
        for a in snap["actions"]:
            obs, _, term, trunc, _ = self.step(a)
            if term or trunc:
                raise ValueError(
                    "a replayed episode ended early: the env is not deterministic"
                )
        return obs


def make_vec_env(
    env_id: str, n_envs: int, seed: int = 0, asynchronous: bool = False,
    view_size: int = DEFAULT_VIEW,
) -> gym.vector.VectorEnv:
    """``n_envs`` copies of ``env_id`` in a Gymnasium vector env (autoreset: next step).

    Copy ``i`` is seeded with ``seed + i`` at the first ``reset(seed=seed)`` (Gymnasium's
    rule), so a seed fixes the whole stream of episodes. ``SyncVectorEnv`` by default: on two
    cores a process per env costs more than it saves (16 DoorKey-5x5 copies, random actions:
    4.4-4.8K steps/s in sync, 4.1K in async).
    """
    check_env_id(env_id)
    fns = [make_env_fn(env_id, view_size) for _ in range(n_envs)]
    cls = gym.vector.AsyncVectorEnv if asynchronous else gym.vector.SyncVectorEnv
    envs = cls(fns, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    envs.action_space.seed(seed)
    return envs


def n_actions_of(env_id: str, actions: str = "seven") -> int:
    """The agent's action count on ``env_id`` (``actions``: see :func:`agent_actions`)."""
    env = make_vec_env(env_id, 1)
    n = int(env.single_action_space.n)
    env.close()
    return agent_actions(n, actions)
