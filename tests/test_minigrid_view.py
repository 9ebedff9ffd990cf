"""kgrl_min.minigrid_view must give MiniGrid's own observations, step for step."""

import gymnasium as gym
import numpy as np
import pytest

from kgrl_min import minigrid_view
from kgrl_min.envs import MINIGRID_IDS, make_env


def _pair(env_id):
    stock, fast = gym.make(env_id).unwrapped, gym.make(env_id).unwrapped
    assert minigrid_view.install(fast)
    return stock, fast


@pytest.mark.parametrize("env_id", MINIGRID_IDS)
def test_same_observations_as_minigrid(env_id):
    stock, fast = _pair(env_id)
    rng = np.random.default_rng(0)
    for ep in range(2):
        a, b = stock.reset(seed=ep)[0], fast.reset(seed=ep)[0]
        for t in range(150):
            assert np.array_equal(a["image"], b["image"]), (ep, t)
            assert a["direction"] == b["direction"] and a["mission"] == b["mission"]
            act = int(rng.integers(stock.action_space.n))
            a, *rest_a = stock.step(act)
            b, *rest_b = fast.step(act)
            assert rest_a[:3] == rest_b[:3]
            if rest_a[1] or rest_a[2]:
                break


def test_carried_objects_and_open_doors_are_drawn_alike():
    # random walks seldom pick up the key and open the door: steer to both on purpose
    stock, fast = _pair("MiniGrid-DoorKey-5x5-v0")
    seen = {"carrying": 0, "open door": 0}
    for seed in range(40):
        a, b = stock.reset(seed=seed)[0], fast.reset(seed=seed)[0]
        rng = np.random.default_rng(seed)
        for _ in range(60):
            front = a["image"][3, 5, 0]
            # pickup or toggle when a key or door is in front, else wander
            act = 3 if front == 5 else 5 if front == 4 else int(rng.integers(3))
            a, *_ = stock.step(act)
            b, *_ = fast.step(act)
            assert np.array_equal(a["image"], b["image"])
            seen["carrying"] += stock.carrying is not None
            img = a["image"]
            seen["open door"] += bool(((img[..., 0] == 4) & (img[..., 2] == 0)).any())
    assert min(seen.values()) > 0, seen


def test_envs_of_this_package_use_it():
    env = make_env("MiniGrid-DoorKey-5x5-v0", seed=0)
    assert env.unwrapped.gen_obs.__func__ is minigrid_view.gen_obs
