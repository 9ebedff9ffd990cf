"""The size migration of results/ (``scripts/round_prepin_metrics.py``): only runs made
before the numeric pins are rounded, integer and text cells are left as written, the
file's line endings are kept, and the run's provenance names where the full file is."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location(
    "round_prepin_metrics", ROOT / "scripts" / "round_prepin_metrics.py")
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)

HEAD = "update,frames,return_mean,entropy,knowledge\r\n"
ROW = "1,2048,0.123456789,nan,go_to_the_goal\r\n2,4096,1.5e-05,1.944031074643135,a.b\r\n"


def _run(root: Path, name: str, config: dict) -> Path:
    run = root / name
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps(config))
    (run / "provenance.json").write_text(json.dumps({"experiment": "x"}))
    with open(run / "metrics.csv", "w", newline="") as fh:
        fh.write(HEAD + ROW)
    return run


def test_rounding_keeps_integers_text_nan_and_line_endings():
    out = mod.rounded(HEAD + ROW)
    assert out == (HEAD + "1,2048,0.1235,nan,go_to_the_goal\r\n"
                   "2,4096,1.5e-05,1.944,a.b\r\n")
    assert mod.rounded("a\n0.333333\n") == "a\n0.3333\n"


def test_only_runs_before_the_pins_are_rewritten(tmp_path, capsys):
    old = _run(tmp_path, "old", {"seed": 0})
    pinned = _run(tmp_path, "pinned", {"seed": 0, "numerics": {"portable": True}})
    assert mod.main([str(tmp_path), "--files-at", "abc123"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 1
    with open(pinned / "metrics.csv", newline="") as fh:
        assert fh.read() == HEAD + ROW
    assert "rewrites" not in json.loads((pinned / "provenance.json").read_text())
    with open(old / "metrics.csv", newline="") as fh:
        assert "0.1235" in fh.read()
    (entry,) = json.loads((old / "provenance.json").read_text())["rewrites"]
    assert entry["files_at"] == "abc123" and "4 significant digits" in entry["what"]
    # a second pass finds nothing left to round and adds no second record
    assert mod.main([str(tmp_path), "--files-at", "abc123"]) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 0
    assert len(json.loads((old / "provenance.json").read_text())["rewrites"]) == 1
