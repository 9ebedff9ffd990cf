"""The running normaliser of Fetch network inputs (kgrl_min.normalizer)."""
import numpy as np
import pytest

from kgrl_min.normalizer import NORM_CLIP, RunningNormalizer


def test_mean_and_std_are_those_of_the_rows_seen():
    rng = np.random.default_rng(0)
    rows = rng.normal([1.0, -3.0, 0.0], [0.5, 2.0, 1e-4], size=(1000, 3))
    n = RunningNormalizer(3)
    for chunk in np.array_split(rows, 7):
        n.update(chunk)
    assert n.count == 1000
    np.testing.assert_allclose(n.mean, rows.mean(0), rtol=1e-12, atol=1e-12)
    # the third column varies by 1e-4: the floor eps = 0.01 is divided by instead
    np.testing.assert_allclose(n.std[:2], rows.std(0)[:2], rtol=1e-9)
    assert n.std[2] == pytest.approx(0.01)
    z = n(rows)
    assert z.dtype == np.float32 and z.shape == rows.shape
    np.testing.assert_allclose(z[:, :2].mean(0), 0.0, atol=1e-6)
    np.testing.assert_allclose(z[:, :2].std(0), 1.0, rtol=1e-5)


def test_clips_raw_values_and_normalised_values():
    n = RunningNormalizer(2)
    n.update(np.array([[0.0, 1e6], [0.0, -1e6]]))
    # raw values are clipped to +-200 before entering the statistics
    assert n.mean.tolist() == [0.0, 0.0] and n.std[1] == pytest.approx(200.0)
    z = n(np.array([[100.0, 1e9]]))
    assert z[0, 0] == NORM_CLIP          # 100 / 0.01, clipped to 5
    assert z[0, 1] == pytest.approx(1.0)  # 1e9 clipped to 200, over a std of 200


def test_same_rows_in_the_same_order_give_the_same_bits_and_state_round_trips():
    rng = np.random.default_rng(1)
    rows = rng.normal(size=(50, 4))
    a, b = RunningNormalizer(4), RunningNormalizer(4)
    for r in np.array_split(rows, 5):
        a.update(r)
    b.load_state(a.state())
    x = rng.normal(size=(3, 4))
    assert a(x).tobytes() == b(x).tobytes()
    a.update(rows[:2])
    b.update(rows[:2])
    assert a(x).tobytes() == b(x).tobytes()
    assert a.state()["count"][0] == 52


def test_an_untouched_normaliser_only_rescales_by_eps():
    n = RunningNormalizer(2)
    np.testing.assert_array_equal(n(np.array([[0.01, -0.02]])), [[1.0, -2.0]])


@pytest.mark.parametrize("bad, match", [
    (lambda: RunningNormalizer(0), "positive column count"),
    (lambda: RunningNormalizer(2).update(np.zeros((3, 5))), r"shape \(n, 2\)"),
    (lambda: RunningNormalizer(2).update(np.array([[np.nan, 0.0]])), "NaN or inf"),
    (lambda: RunningNormalizer(2).load_state(RunningNormalizer(3).state()), "expected"),
    (lambda: RunningNormalizer(2, eps=0.0), "positive"),
])
def test_bad_input_is_one_clear_error(bad, match):
    with pytest.raises(ValueError, match=match):
        bad()
