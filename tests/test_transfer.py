"""The seeds-that-fail analysis (kgrl_min.lab.transfer): the cut fitted on some seeds and
scored on held-out ones, and the probe on the training room (seeded, so repeatable)."""

from __future__ import annotations

import math

import pytest
import torch

from kgrl_min.actors import make_actor
from kgrl_min.checkpoint import save_actor
from kgrl_min.knowledge import knowledge_for
from kgrl_min.lab import transfer as T


def test_fit_threshold_picks_the_best_cut():
    assert T.fit_threshold([0.1, 0.2, 0.3, 0.4], [False, False, True, True]) == (0.3, 1.0)
    # no cut separates them: the best one gets 3 of 4 right
    cut, acc = T.fit_threshold([0.1, 0.2, 0.3, 0.4], [False, True, False, True])
    assert acc == 0.75 and cut in (0.2, 0.4)
    # nothing transfers: the cut above every value is right everywhere
    assert T.fit_threshold([0.1, 0.2], [False, False]) == (math.inf, 1.0)


def rows(pairs):
    return [{"method": "kian", "seed": s, "p_forward": x, "p_forward_inner": x,
             "p_forward_open": x, "p_forward_open_inner": x, "test_return": y,
             "train_return": 0.9}
            for s, (x, y) in enumerate(pairs)]


def test_prediction_scores_the_held_out_half():
    # seeds 0-3 fit (cut 0.3), seeds 4-7 held out: two of those four against the cut
    data = rows([(0.1, 0.0), (0.2, 0.1), (0.3, 0.9), (0.4, 0.8),
                 (0.5, 0.0), (0.05, 0.9), (0.35, 0.9), (0.1, 0.1)])
    p = T.prediction(data)
    assert p["fit_seeds"] == [0, 1, 2, 3] and p["held_seeds"] == [4, 5, 6, 7]
    assert p["cut"] == 0.3 and p["fit_accuracy"] == 1.0
    assert p["held_accuracy"] == 0.5 and p["held_majority"] == 0.5
    assert -1.0 <= p["spearman"] <= 1.0


def test_a_fit_half_without_transfers_cannot_cut():
    # a perfect ranking, but seeds 0-3 all fail: the fitted cut says "fails" always,
    # and the held-out half (3 of 4 transfer) is then mostly wrong
    data = rows([(x / 10, x / 10) for x in range(8)])
    p = T.prediction(data)
    assert p["spearman"] == pytest.approx(1.0)
    assert p["cut"] == math.inf and p["fit_accuracy"] == 1.0
    assert p["held_accuracy"] == 0.25 and p["held_majority"] == 0.75


def test_probe_is_seeded_and_counts_views(tmp_path):
    env = "MiniGrid-Empty-Random-5x5-v0"
    torch.manual_seed(0)
    names = list(knowledge_for(env, n_actions=7).names)
    actor = make_actor("kian", 7, names)
    path = tmp_path / "model.safetensors"
    save_actor(path, actor, {"method": "kian", "env": env})
    a = T.probe(path, steps=20, n_envs=4)
    assert a == T.probe(path, steps=20, n_envs=4)
    assert a["views"] == round(a["share"] * 20 * 4) and a["views"] > 0
    for k in ("p_forward", "p_forward_inner", "w_in"):
        assert 0.0 <= a[k] <= 1.0, (k, a)


def test_reading_names_the_probe_that_predicts():
    # seeds 0-5 fit, 6-11 held out; open floor goes with the return, the room's probe
    # is one value for all
    opened = [(0.1, 0.0), (0.2, 0.1), (0.3, 0.2), (0.6, 0.9), (0.7, 0.8), (0.8, 0.95),
              (0.15, 0.1), (0.65, 0.85), (0.25, 0.2), (0.75, 0.9), (0.05, 0.0),
              (0.9, 0.97)]
    data = rows(opened)
    for r in data:
        r["p_forward"] = r["p_forward_inner"] = 0.1
    pred = T.prediction(data, "p_forward_open")
    assert pred["held_spearman"] == pytest.approx(1.0) and pred["held_p"] < 0.05
    assert T.orders(pred) and T.classifies(pred)
    text = T.reading(data)
    assert "it predicts transfer on held-out seeds, by rank and by a cut" in text
    assert "it does not predict transfer on held-out seeds" in text  # the room probe
    assert "a property of the seed's weights" in text
    for r in data:
        r["p_forward_open"] = r["p_forward_open_inner"] = 0.1
    assert T.reading(data).count("it does not predict transfer on held-out seeds") == 2
    assert T.reading(data[:3]).startswith("Fewer than four")


def test_open_views_are_what_the_small_room_never_shows():
    v = T.open_views()
    assert v.shape == (28, 7, 7, 3) and not (v[..., 0] == T.GOAL).any()
    front = v[:, 3, 5, 0]
    assert (front == T.EMPTY).all()  # the way ahead is free in every view
    # at least 3 free cells straight ahead: the 5x5 room shows at most 2
    assert (v[:, 3, 3:6, 0] == T.EMPTY).all()
