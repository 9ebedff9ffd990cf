"""A finished run's metrics.csv is stored gzipped (kgrl_min.lab.runs.pack_metrics): the
same bytes come back, packing twice gives the same file, every reader takes either
form, and scripts/pack_metrics.py packs only finished runs."""
from __future__ import annotations

import gzip
import importlib.util
import json
from pathlib import Path

import numpy as np

from helpers import fake_run
from kgrl_min.lab import runs as R

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("pack_metrics",
                                              ROOT / "scripts" / "pack_metrics.py")
script = importlib.util.module_from_spec(spec)
spec.loader.exec_module(script)


def test_packing_is_lossless_reproducible_and_read_alike(tmp_path):
    fake_run(tmp_path, "fig3", "Unlock", "kian", 0, 0.7)
    run = tmp_path / "fig3/Unlock/kian/seed_0"
    raw = (run / R.METRICS).read_bytes()
    plain = R.read_metrics(run / R.METRICS)
    assert R.training_done(run)
    assert R.pack_metrics(run) is True
    assert not (run / R.METRICS).exists()
    packed = (run / R.METRICS_GZ).read_bytes()
    assert gzip.decompress(packed) == raw
    # the header holds no time or name: packing the same bytes again is the same file
    assert packed == gzip.compress(raw, compresslevel=9, mtime=0)
    assert R.metrics_file(run / R.METRICS) == run / R.METRICS_GZ
    again = R.read_metrics(run / R.METRICS)  # the old path still finds the log
    assert again.keys() == plain.keys()
    for k in plain:
        np.testing.assert_array_equal(again[k], plain[k])
    assert R.training_done(run) and R.load_run(run, "Unlock", "kian")["metrics"]
    assert R.pack_metrics(run) is False  # nothing plain left to pack


def test_the_script_packs_only_finished_runs(tmp_path, capsys):
    for s in (0, 1):
        fake_run(tmp_path, "fig3", "Unlock", "kian", s, 0.7)
    done, busy = (tmp_path / f"fig3/Unlock/kian/seed_{s}" for s in (0, 1))
    (done / "status.json").write_text(json.dumps({"state": "done"}))
    (busy / "status.json").write_text(json.dumps({"state": "running"}))
    raw = (done / R.METRICS).read_bytes()
    assert script.main([str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["packed"] == 1 and out["bytes_before"] == len(raw)
    assert gzip.decompress((done / R.METRICS_GZ).read_bytes()) == raw
    assert (busy / R.METRICS).exists() and not (busy / R.METRICS_GZ).exists()
