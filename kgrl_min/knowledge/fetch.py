"""The paper's Fetch knowledge programs (App. B, "Initial External Knowledge Set"), batched.

Both programs read the goal-conditioned observation ``concat(observation, desired_goal)`` of
:mod:`kgrl_min.fetch_envs`: gripper position ``p_ee = obs[:, 0:3]``, object position
``p_obj = obs[:, 3:6]`` and goal ``g = obs[:, -3:]``, and return Gaussian means ``(B, 4)``
(xyz move, gripper command) with a fixed standard deviation (:data:`KNOWLEDGE_STD`):

* ``move_forward_to_the_object``: if ``||p_ee - p_obj|| >= eps``, move straight to the object
  with the gripper opened; otherwise stay (all zeros).
* ``move_forward_to_the_goal``: if ``||p_ee - p_obj|| < eps``, move straight to the goal with the
  gripper closed; otherwise stay. "Straight to the goal" is the direction ``g - p_obj`` (it is
  the object that must reach the goal; the gripper is within eps of it anyway).

``eps = 0.03`` m for every task (App. B).

Gripper convention: ``action[3] > 0`` opens the fingers, ``< 0`` closes them, ``0`` holds them
(the env adds the command to the finger position). Opened = +1, closed = -1. Reach, Push and
Slide block the gripper (the env ignores ``action[3]``), so there it only documents intent.

Speed: a move is ``clip(gain * delta, -1, 1)`` per axis with ``gain = 10``: the env turns one
action unit into a 0.05 m target shift, so this asks for half the remaining distance per step
and saturates beyond 0.1 m. (The reference divides ``delta`` by ``max(1, max|delta|)`` with no
gain, i.e. 5 % of the distance per step: a program that takes ~25 steps to cover 10 cm.)

Per-task variants:

* **Reach** has no object: the "object" is the gripper itself, so ``move_forward_to_the_object``
  always stays and ``move_forward_to_the_goal`` always moves the gripper to the goal (``g - p_ee``).
* **Slide**: the puck slides on the table and must be *hit* to travel, so ``move_forward_to_the_goal``
  moves in the table plane (z = 0) at full speed (the direction scaled to max-norm 1), and
  ``move_forward_to_the_object`` keeps z = 0 too (the gripper already sits at puck height).
* **Push** and **PickAndPlace** use the rules as written.

Std: the paper gives none; the reference evaluates external policies with a fixed log-std of -1,
so ``std = e^-1`` (about 0.368) per action dimension.
"""
from __future__ import annotations

import math

import numpy as np

from .base import KnowledgeError, KnowledgePolicy, KnowledgeSet

EPS = 0.03
GAIN = 10.0
KNOWLEDGE_STD = math.exp(-1.0)
N_FETCH_ACTIONS = 4
OPEN, CLOSED = 1.0, -1.0
FETCH_TASKS = ("reach", "push", "slide", "pick_and_place")
#: the Gymnasium-Robotics id (its name before the version) -> the program variant it
#: uses
TASK_OF_ID = {
    "FetchReach": "reach",
    "FetchPush": "push",
    "FetchSlide": "slide",
    "FetchPickAndPlace": "pick_and_place",
}
NAMES = ("move_forward_to_the_goal", "move_forward_to_the_object")


def task_of(env_id: str) -> str:
    """``"reach"``, ``"push"``, ``"slide"`` or ``"pick_and_place"`` for a Fetch id."""
    for prefix, task in TASK_OF_ID.items():
        if env_id.startswith(prefix + "-") or env_id == prefix:
            return task
    raise KnowledgeError(
        f"{env_id!r} is not a Fetch task id (known: {', '.join(TASK_OF_ID)})"
    )


class FetchProgram(KnowledgePolicy):
    """One of the two Fetch programs for one task variant (see the module docstring)."""

    kind = "gaussian"

    def __init__(self, name: str, task: str, eps: float = EPS, gain: float = GAIN, std: float = KNOWLEDGE_STD):
        if name not in NAMES:
            raise KnowledgeError(f"unknown Fetch knowledge program {name!r}; known: {list(NAMES)}")
        if task not in FETCH_TASKS:
            raise KnowledgeError(f"unknown Fetch task {task!r}; known: {list(FETCH_TASKS)}")
        self.name, self.task, self.eps, self.gain, self.std = name, task, eps, gain, std

    def _move(self, delta: np.ndarray, full_speed: bool = False) -> np.ndarray:
        if self.task == "slide":
            delta = delta * np.array([1.0, 1.0, 0.0], np.float32)
        if full_speed:
            scale = np.abs(delta).max(axis=1, keepdims=True)
            return delta / np.where(scale > 0, scale, 1.0)
        return np.clip(self.gain * delta, -1.0, 1.0)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, np.float32)
        if obs.ndim != 2 or obs.shape[1] < 9:
            raise KnowledgeError(f"{self.name} expects goal-conditioned Fetch observations (B, d >= 9), got {obs.shape}")
        p_ee, goal = obs[:, 0:3], obs[:, -3:]
        # Reach: nothing to carry, the gripper is its own "object".
        p_obj = p_ee if self.task == "reach" else obs[:, 3:6]
        near = np.linalg.norm(p_ee - p_obj, axis=1) < self.eps
        out = np.zeros((len(obs), N_FETCH_ACTIONS), np.float32)
        if self.name == "move_forward_to_the_object":
            act, gripper = ~near, OPEN
            out[:, :3] = self._move(p_obj - p_ee)
        else:
            act, gripper = near, CLOSED
            out[:, :3] = self._move(goal - p_obj, full_speed=self.task == "slide")
        out[:, 3] = gripper
        out[~act] = 0.0  # "stay unmoved": no move, fingers held
        return out


#: G^init of every Fetch task (App. B); Reach, not in the paper, gets only the program
#: that can act.
FETCH_TASK_KNOWLEDGE = {
    "reach": ("move_forward_to_the_goal",),
    "push": NAMES,
    "slide": NAMES,
    "pick_and_place": NAMES,
}


def fetch_knowledge(task: str, names=None) -> KnowledgeSet:
    """The :class:`KnowledgeSet` of Fetch ``task`` (``names`` or the task's default)."""
    names = FETCH_TASK_KNOWLEDGE[task] if names is None else names
    return KnowledgeSet(FetchProgram(n, task) for n in names)
