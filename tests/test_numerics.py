"""The numeric pins (kgrl_min.numerics): set before torch's first operation, kept where the
user set a variable, recorded in every run."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from kgrl_min import numerics

ROOT = Path(__file__).resolve().parent.parent


def py(code: str, **env):
    base = {k: v for k, v in os.environ.items()
            if k not in numerics.PINS and k != "KGRL_NUMERICS"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**base, "PYTHONPATH": str(ROOT), **env}, cwd=ROOT)
    return r


STATE = "import kgrl_min, json; from kgrl_min import numerics; print(json.dumps(numerics.state()))"


def test_import_pins_every_library_before_torch_runs():
    r = py(STATE)
    s = json.loads(r.stdout)
    assert r.stderr == "" and s["mode"] == "portable" and s["portable"]
    assert s["pins"] == numerics.PINS
    assert s["torch_cpu_capability"] == "AVX2"
    assert not any(f.startswith(("X86_V4", "AVX512")) for f in s["numpy_simd"])
    assert s["cpu"]["model"] and s["cpu"]["avx2"] is True


def test_pins_set_after_import_torch_still_take_effect():
    # torch reads the variables at its first operation, not at import
    r = py("import torch, kgrl_min; print(torch.backends.cpu.get_cpu_capability())")
    assert r.stdout.strip() == "AVX2"


def test_a_variable_the_user_set_is_kept_with_a_one_line_note():
    r = py(STATE, MKL_CBWR="AUTO")
    s = json.loads(r.stdout)
    assert s["pins"]["MKL_CBWR"] == "AUTO" and s["user_set"] == {"MKL_CBWR": "AUTO"}
    assert not s["portable"]
    (line,) = r.stderr.strip().splitlines()
    assert "MKL_CBWR=AUTO" in line and "COMPATIBLE" in line


def test_fast_and_avx2_modes_are_recorded():
    fast = json.loads(py(STATE, KGRL_NUMERICS="fast").stdout)
    assert fast["mode"] == "fast" and not fast["portable"]
    assert fast["pins"]["MKL_CBWR"] is None
    avx2 = json.loads(py(STATE, KGRL_NUMERICS="avx2").stdout)
    assert avx2["mode"] == "avx2" and avx2["pins"]["MKL_CBWR"] == "AVX2,STRICT"


def test_an_unknown_mode_falls_back_to_portable_in_one_line():
    r = py(STATE, KGRL_NUMERICS="bogus")
    assert json.loads(r.stdout)["mode"] == "portable"
    (line,) = r.stderr.strip().splitlines()
    assert "KGRL_NUMERICS='bogus'" in line


def test_numpy_imported_first_is_said():
    r = py("import numpy, kgrl_min")
    (line,) = r.stderr.strip().splitlines()
    assert "numpy was imported before kgrl_min" in line


def test_every_run_records_its_numerics(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "kgrl_min.train", "--env",
                        "MiniGrid-Empty-5x5-v0", "--method", "ppo", "--frames", "256",
                        "--n-envs", "4", "--n-steps", "64", "--out", str(out),
                        "--no-progress"], capture_output=True, text=True, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["numerics"]["portable"] and cfg["numerics"]["cpu"]["model"]
    from kgrl_min.checkpoint import read_tensors

    _, meta = read_tensors(out / "model.safetensors")
    assert meta["config"]["numerics"] == cfg["numerics"]
