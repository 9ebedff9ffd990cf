"""Golden runs: a few short trainings whose bits are committed and recomputed by CI.

Each run goes through the command line a user types (``python -m kgrl_min.train``) under the
portable numeric pins (``kgrl_min.numerics``) and is reduced to two digests: the SHA-256 of
every tensor of ``model.safetensors`` (names sorted, raw bytes) and of ``metrics.csv`` with
its timing column ``fps`` dropped. Equal digests mean the same weights and the same learning
curve, bit for bit.

    python scripts/golden_runs.py            # recompute and compare with the stored file
    python scripts/golden_runs.py --write    # recompute and store (after a deliberate change)
    python scripts/golden_runs.py --only ppo,kian
    python scripts/golden_runs.py --wrap "qemu-x86_64 -cpu Haswell"   # another CPU, emulated

The stored file (``tests/golden/golden_runs.json``) also records the CPU and the numeric state
it was made under, and a few readable numbers of each run to help find what drifted.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden" / "golden_runs.json"
MINIGRID = ["--env", "MiniGrid-DoorKey-5x5-v0", "--frames", "4096", "--seed", "3"]
FETCH = ["--env", "FetchReach-v4", "--frames", "300", "--seed", "3",
         "--preset", "tutorial", "--sac-learning-starts", "100", "--sac-eval-every", "0",
         "--sac-eval-episodes", "2", "--sac-batch-size", "64", "--sac-hidden", "64,64"]

#: name -> train arguments (besides --out); two PPO updates, or 200 SAC updates (100
#: with the levers)
RUNS = {
    "ppo": [*MINIGRID, "--method", "ppo"],
    "kian": [*MINIGRID, "--method", "kian"],
    "a2t": [*MINIGRID, "--method", "a2t"],
    "sac": [*FETCH, "--method", "sac"],
    "kian_fetch": [*FETCH, "--method", "kian"],
    # --preset cpu's levers: input normalisation, updates every other step
    "sac_levers": [*FETCH, "--method", "sac", "--sac-normalize", "--sac-train-every", "2"],
}
#: readable numbers kept beside the digests (the last metrics row's)
SHOWN = ("frames", "return_mean", "policy_loss", "value_loss", "critic_loss", "actor_loss",
         "success_rate")


def tensor_digest(path: Path) -> str:
    from safetensors.numpy import load_file

    tensors = load_file(str(path))
    h = hashlib.sha256()
    for name in sorted(tensors):
        arr = tensors[name]
        h.update(name.encode() + b"\0" + str(arr.dtype).encode() + str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def metrics_digest(path: Path) -> tuple[str, dict]:
    """SHA-256 of metrics.csv without its wall-clock column, and the last row's numbers."""
    rows = list(csv.DictReader(path.open()))
    keep = [c for c in rows[0] if c != "fps"] if rows else []
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(keep)
    for r in rows:
        writer.writerow([r[c] for c in keep])
    last = {c: rows[-1][c] for c in SHOWN if rows and c in rows[-1]}
    return hashlib.sha256(buf.getvalue().encode()).hexdigest(), last


def run_one(name: str, scratch: Path, wrap: list[str] | None = None) -> dict:
    out = scratch / name
    path = [str(ROOT), os.environ.get("PYTHONPATH", "")]
    if wrap:  # an emulator runs the interpreter's binary: tell it where the packages are
        import site

        path += site.getsitepackages()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, path))}
    start = time.perf_counter()
    r = subprocess.run([*(wrap or []), sys.executable, "-m", "kgrl_min.train", *RUNS[name],
                        "--out", str(out), "--no-progress"], cwd=ROOT, env=env,
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"golden run {name} failed (exit {r.returncode}): "
                         f"{r.stderr.strip()[-500:]}")
    digest, last = metrics_digest(out / "metrics.csv")
    config = json.loads((out / "config.json").read_text())
    return {"argv": RUNS[name], "weights_sha256": tensor_digest(out / "model.safetensors"),
            "metrics_sha256": digest, "last_row": last,
            "numerics": config.get("numerics"),
            "wall_s": round(time.perf_counter() - start, 1)}


def compute(names, wrap=None) -> dict:
    with tempfile.TemporaryDirectory(prefix="kgrl-golden-") as tmp:
        return {n: run_one(n, Path(tmp), wrap) for n in names}


def compare(stored: dict, fresh: dict) -> list[str]:
    """One line per run whose bits differ (empty: all equal)."""
    bad = []
    for name, got in fresh.items():
        want = stored.get(name)
        if want is None:
            bad.append(f"{name}: no stored golden run (python scripts/golden_runs.py --write)")
            continue
        if want["argv"] != got["argv"]:
            bad.append(f"{name}: its command changed; regenerate with --write")
            continue
        for key in ("weights_sha256", "metrics_sha256"):
            if want[key] != got[key]:
                bad.append(f"{name}: {key} {got[key][:12]} != stored {want[key][:12]} "
                           f"(last row now {got['last_row']}, stored {want['last_row']}; "
                           f"stored on {want['numerics']['cpu']['model']}, now on "
                           f"{got['numerics']['cpu']['model']})")
    return bad


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--write", action="store_true", help="store the recomputed digests")
    p.add_argument("--only", default=",".join(RUNS), help="comma-separated run names")
    p.add_argument("--record", metavar="PATH", help="also write the comparison, with "
                   "its commit, command and machine, as JSON to PATH")
    p.add_argument("--wrap", default="", metavar="COMMAND",
                   help="run each training under this command, e.g. an emulated CPU: "
                        "'qemu-x86_64 -cpu Haswell' (compare only)")
    args = p.parse_args(argv)
    names = [n for n in args.only.split(",") if n]
    unknown = sorted(set(names) - set(RUNS))
    if unknown:
        p.error(f"--only: unknown run {', '.join(unknown)} (have {', '.join(RUNS)})")
    wrap = args.wrap.split() or None
    if wrap and args.write:
        p.error("--wrap compares with the stored runs; it never writes them")
    fresh = compute(names, wrap)
    if args.write:
        stored = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        stored.update(fresh)
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(json.dumps(stored, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(fresh)} golden runs to {GOLDEN.relative_to(ROOT)}")
        return 0
    bad = compare(json.loads(GOLDEN.read_text()), fresh)
    for line in bad:
        print(line, file=sys.stderr)
    summary = {n: {"same_bits": not any(b.startswith(n + ":") for b in bad),
                   "wall_s": r["wall_s"]} for n, r in fresh.items()}
    if args.record:
        record(Path(args.record), summary, bad, fresh, wrap)
    print(json.dumps(summary))
    return 1 if bad else 0


def record(path: Path, summary: dict, bad: list[str], fresh: dict, wrap) -> None:
    """Keep a comparison as data with its provenance (results/numerics/)."""
    import datetime as dt
    import platform

    def out(*cmd):
        r = subprocess.run(cmd, capture_output=True, text=True)
        return r.stdout.strip().splitlines()[0] if r.returncode == 0 and r.stdout else None

    any_run = next(iter(fresh.values()))
    data = {"command": " ".join(["python", "scripts/golden_runs.py", *sys.argv[1:]]),
            "commit": out("git", "-C", str(ROOT), "rev-parse", "HEAD"),
            "dirty": bool(out("git", "-C", str(ROOT), "status", "--porcelain", "--",
                              "kgrl_min", "scripts")),
            "finished": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "host_cpu": json.loads(GOLDEN.read_text())["ppo"]["numerics"]["cpu"],
            "wrap": wrap, "wrap_version": out(wrap[0], "--version") if wrap else None,
            "seen_by_the_runs": {"torch_cpu_capability":
                                 any_run["numerics"]["torch_cpu_capability"],
                                 "numpy_simd": any_run["numerics"]["numpy_simd"]},
            "platform": platform.platform(), "runs": summary, "differences": bad}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main())
