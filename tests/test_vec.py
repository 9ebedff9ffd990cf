"""kgrl_min.vec's env loop must step exactly like Gymnasium's SyncVectorEnv."""

import numpy as np
import pytest

from kgrl_min.vec import GroupedVectorEnv, make_sync


@pytest.mark.parametrize("groups", [1, 3])
def test_same_stream_as_sync_vector_env(groups):
    env_id, n, seed = "MiniGrid-Empty-Random-5x5-v0", 5, 7
    ref = make_sync(env_id, n)
    ours = GroupedVectorEnv(env_id, n, seed, groups)
    try:
        assert np.array_equal(ref.reset(seed=seed)[0], ours.reset())
        rng = np.random.default_rng(0)
        ends = 0
        for _ in range(250):  # episodes end (goal) and truncate (100 steps) along the way
            a = rng.integers(0, 3, n)
            o, r, te, tr, _ = ref.step(a)
            for g, sl in enumerate(ours.slices):
                ours.step_async(g, a[sl])
            for g, sl in enumerate(ours.slices):
                mine = ours.step_wait(g)
                for x, y in zip((o[sl], r[sl], te[sl], tr[sl]), mine):
                    assert np.array_equal(x, y)
            ends += int((te | tr).sum())
        assert ends > n  # the autoreset path was taken
    finally:
        ref.close()
        ours.close()
