"""Golden runs: six short trainings (PPO, KIAN, A2T on MiniGrid; SAC, KIAN and SAC with
--preset cpu's levers on FetchReach) recomputed through the command line must equal the committed digests bit for bit
(``scripts/golden_runs.py``; ``tests/golden/golden_runs.json``). The numeric pins
(``kgrl_min.numerics``) make that hold on any x86-64 CPU with AVX2, not only on the one that
wrote the file."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("golden_runs", ROOT / "scripts" / "golden_runs.py")
golden = importlib.util.module_from_spec(spec)
spec.loader.exec_module(golden)
STORED = json.loads(golden.GOLDEN.read_text())


def test_every_golden_run_is_stored_with_its_numerics():
    assert set(STORED) == set(golden.RUNS)
    for name, run in STORED.items():
        assert run["argv"] == golden.RUNS[name], f"{name}: command changed, not regenerated"
        assert run["numerics"]["portable"], f"{name} was stored without the portable pins"
        assert run["numerics"]["torch_cpu_capability"] == "AVX2"


@pytest.mark.parametrize("name", sorted(golden.RUNS))
def test_golden_run_is_bit_identical(name, tmp_path):
    fresh = {name: golden.run_one(name, tmp_path)}
    assert fresh[name]["numerics"]["portable"]
    assert golden.compare(STORED, fresh) == []


def test_compare_reports_a_changed_bit():
    run = dict(STORED["ppo"])
    run["weights_sha256"] = "0" * 64
    (line,) = golden.compare(STORED, {"ppo": run})
    assert line.startswith("ppo: weights_sha256")
