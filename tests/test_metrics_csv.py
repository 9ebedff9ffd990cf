"""The metrics CSV: what a row looks like on disk, and that it reads back as written."""

from __future__ import annotations

import csv

import numpy as np

from kgrl_min.metrics import MetricsCSV


def test_floats_keep_six_significant_digits_and_the_rest_is_unchanged(tmp_path):
    path = tmp_path / "metrics.csv"
    log = MetricsCSV(path, ["update", "frames", "loss", "w", "return_mean", "note"])
    log.write({"update": 3, "frames": 6144, "loss": 1 / 3, "w": np.float32(0.125),
               "return_mean": float("nan")})
    log.write({"update": 4, "frames": 8192, "loss": -2.5e-9, "w": 12345678.9,
               "return_mean": 0.957})
    log.close()
    lines = path.read_text().splitlines()
    assert lines[0] == "update,frames,loss,w,return_mean,note"
    assert lines[1] == "3,6144,0.333333,0.125,nan,"  # a missing key is an empty cell
    assert lines[2] == "4,8192,-2.5e-09,1.23457e+07,0.957,"
    rows = list(csv.DictReader(path.open()))
    assert [float(r["loss"]) for r in rows] == [0.333333, -2.5e-9]
    assert np.isnan(float(rows[0]["return_mean"]))


def test_a_metrics_csv_without_a_path_writes_nothing(tmp_path):
    log = MetricsCSV(None, ["update"])
    log.write({"update": 1})
    log.close()
    assert list(tmp_path.iterdir()) == []
