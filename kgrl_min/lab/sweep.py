"""Run the paper's experiments: ``python -m kgrl_min.sweep run|status|report``.

``run EXPERIMENT --out DIR [--seeds 0-9] [--methods ...] [--tasks ...]
[--backend local|ray] [--jobs N] [--address ADDR] [--wait]`` runs every cell of an
experiment of :mod:`kgrl_min.lab.experiments` that is not done yet. One cell = one training
(``python -m kgrl_min.train``) plus the evaluations that reuse its agent
(``python -m kgrl_min.evaluate``), each in its own process with one torch thread,
written to ``DIR/<home>/<task>/<method>/seed_<s>/``:

* ``config.json``, ``metrics.csv``, ``model.safetensors``: the trainer's files (a
  finished run's ``metrics.csv`` stored as ``metrics.csv.gz``);
* ``eval_<name>.json``: the evaluation's JSON (its last stdout line);
* ``provenance.json``: git commit, every command, package versions, machine, wall
  times, frames/s; the top level names the training's commit, command and machine and
  is never overwritten, and each step records its own;
* ``status.json``: the runner's state of the run (done / running / failed /
  interrupted) and, for a failure, the error.

It is idempotent: finished runs are skipped, and a rerun runs only what is missing
(evaluations another experiment added included). While training, the trainer writes to
``seed_<s>/_train/``; an interrupted run resumes from its saved agent when the trainer
has ``--resume`` and restarts from scratch otherwise. A failed run is recorded with its
error and does not stop the others. SIGTERM or Ctrl-C stops the sweep: running trainings
save their agent and are marked interrupted.

One sweep at a time per results folder: ``run`` holds ``DIR/.sweep.lock`` (an ``flock``,
freed by the kernel when the sweep ends or dies) and a second ``run`` on the same folder is
refused with one line naming the holder (pid, host, start, command), exit status 2, or with
``--wait`` waits for it. A cell's ``_train`` folder is deleted (to restart it from scratch)
only while no trainer holds its ``.train.lock`` (:mod:`kgrl_min.locks`). ``status`` and
``report`` take no lock: every file a sweep writes is replaced atomically, so they read a
consistent snapshot while a sweep runs (``report`` writes only ``REPORT.md`` and figures).

Backends: ``local`` keeps ``--jobs`` runs going at once (default: the core count);
``ray`` submits every run as a Ray task with ``num_cpus=1`` to the cluster at
``--address`` (or to a new local Ray instance), and the files come back to ``DIR``.
Ray is optional (``pip install -r requirements-ray.txt``).

``verify DIR [--sample N | --cells ...]`` re-runs stored runs at HEAD in a scratch folder
and compares them with what is stored (:mod:`kgrl_min.lab.verify`).

``status DIR`` counts done / running / failed / interrupted / missing / blocked runs per
experiment; ``report DIR`` writes ``DIR/REPORT.md`` and figures
(:mod:`kgrl_min.lab.report`).

A bad argument is one line on stderr and exit status 2. Each command's last stdout line is
strict JSON (``null`` where a number is not finite), as are the JSON files it writes.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
from dataclasses import asdict
from pathlib import Path

from ..cli.arg_types import folder
from ..cli.errors import OneLineParser
from ..locks import TRAIN_LOCK, SWEEP_LOCK, Busy, FolderLock, describe
from ..metrics import json_line
from ..files import read_json
from . import experiments as E
from . import grid as G
from . import readme_blocks, report, weights
from . import verify as V
from .runs import (STATES, TRAIN_DIR, cell_state, pack_metrics, stale_reason, status,
                   training_done, write_json)
from .steps import (REPO, STOPPER, child_env, git_info, last_json, machine_info, now,
                    package_versions, short)


# --- running one cell (in any process: the driver's pool or a Ray worker) ------------
_HELP_CACHE: dict[str, str] = {}


def train_help(python: str, code_dir: str, env) -> str:
    if python not in _HELP_CACHE:
        r = subprocess.run([python, "-m", "kgrl_min.train", "--help"], cwd=code_dir,
                           env=env, capture_output=True, text=True)
        _HELP_CACHE[python] = r.stdout
    return _HELP_CACHE[python]


#: train options a resume may repeat (the run's other flags come from its config.json)
RESUME_KEEPS = ("--knowledge", "--knowledge-schedule", "--checkpoint-every",
               "--checkpoint-minutes")


def resume_argv(python: str, argv: list[str], tdir) -> list[str]:
    """The command that continues the training ``argv`` started in ``tdir``: ``--resume``
    with no run flag (the trainer refuses those: they come from the run's config.json)."""
    out = [python, "-m", "kgrl_min.train", "--resume", str(tdir), "--no-progress"]
    for flag, value in zip(argv, argv[1:]):
        if flag in RESUME_KEEPS:
            out += [flag, value]
    return out


def remove_training(tdir: Path) -> str | None:
    """Delete a cell's ``_train`` folder unless a trainer is writing it (it holds the folder's
    ``.train.lock``, :mod:`kgrl_min.locks`); returns why it was left, or None. The lock is
    held while deleting, so no trainer starts writing there halfway."""
    if not tdir.exists():
        return None
    try:
        with FolderLock(tdir / TRAIN_LOCK, command="kgrl_min.sweep (removing it)"):
            shutil.rmtree(tdir)
    except Busy as exc:
        return (f"{tdir} is in use by a running training ({describe(exc.holder)}); "
                "left as it is")
    return None


def _tail(text: str, n: int = 2000) -> str:
    return text[-n:].strip()


def run_cell(cell: dict, run_dir: str, info: dict, code_dir: str | None = None,
             python: str | None = None) -> dict:
    """Train (unless done) and evaluate one cell into ``run_dir``; returns status.json.

    ``cell``: :class:`kgrl_min.lab.grid.Cell` as a dict (``asdict``); ``info``: what
    the driver recorded once (git commit, package versions, the sweep's command)."""
    c = G.Cell(**{**cell, "evals": tuple(G.Eval(**e) for e in cell["evals"])})
    if STOPPER.stopping.is_set():  # stopped before this run began: leave no trace
        return {"state": "interrupted", "error": "stopped before it started"}
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    python = python or sys.executable
    code_dir = code_dir or str(REPO)
    env = child_env(code_dir)
    prov = read_json(run / "provenance.json") or {
        "experiment": c.home, "cell": {k: v for k, v in cell.items() if k != "evals"},
        "steps": []}
    prov.setdefault("requested_by", [])
    if c.experiment not in prov["requested_by"]:
        prov["requested_by"].append(c.experiment)
    # who made this step: each step keeps its own; the top level names the training's
    # and is written only when this call trains (a later evaluation leaves it as it is)
    here = {**{k: info[k] for k in ("commit", "dirty", "versions", "sweep_command")
               if k in info}, "machine": machine_info()}
    if not training_done(run) or "commit" not in prov:
        prov.update(here)
    status = {"state": "running", "pid": os.getpid(), "host": socket.gethostname(),
              "started": now(), "error": None}
    write_json(run / "status.json", status)

    def step(kind, argv):
        started = now()
        rc, out, err, wall = STOPPER.run(argv, code_dir, env)
        prov["steps"].append({"kind": kind, "command": short(argv, python), "rc": rc,
                              "started": started, "wall_s": round(wall, 2), **here})
        return rc, out, err, wall

    def finish(state, error=None):
        status.update(state=state, error=error, finished=now())
        prov["finished"] = status["finished"]
        write_json(run / "provenance.json", prov)
        write_json(run / "status.json", status)
        return status

    if not training_done(run):
        tdir = run / TRAIN_DIR
        # a run stopped by SIGTERM saved its model; one killed outright (SIGKILL, the OOM
        # killer, a reclaimed machine) left only its last resume.safetensors: both resume
        resumable = ((tdir / "config.json").exists()
                     and any((tdir / f).exists()
                             for f in ("model.safetensors", "resume.safetensors")))
        # the results folder: run_dir is <results>/<home>/<task>/<method>/seed_<s> (a
        # Ray worker runs in a temporary folder of its own: then that folder's parent)
        rel = Path(c.rel_dir).parts
        root = (run.parents[len(rel) - 1] if run.parts[-len(rel):] == rel
                else run.parent)
        argv = [python, "-m", "kgrl_min.train", *c.train_argv(str(tdir), str(root))]
        rc = None
        if resumable and "--resume" in train_help(python, code_dir, env):
            rc, out, err, wall = step("train-resume", resume_argv(python, argv, tdir))
        if rc not in (0, 130):
            busy = remove_training(tdir)  # nothing to resume from: start from scratch
            if busy:
                return finish("failed", busy)
            rc, out, err, wall = step("train", argv)
        if rc == 130 or STOPPER.stopping.is_set():
            return finish("interrupted", "stopped; rerun to continue")
        if rc != 0:
            return finish("failed", f"train exited {rc}: {_tail(err)}")
        for f in tdir.iterdir():
            os.replace(f, run / f.name)
        tdir.rmdir()
        result = last_json(out) or {}
        frames = int(result.get("frames", c.frames))
        prov["train"] = {"frames": frames, "wall_s": round(wall, 2),
                         "frames_per_s": round(frames / wall, 1) if wall else None,
                         "result": result}
    errors = []
    for ev in c.runnable_evals():
        path = run / f"eval_{ev.name}.json"
        if path.exists():
            continue
        argv = [python, "-m", "kgrl_min.evaluate", *c.eval_argv(ev, str(run))]
        rc, out, err, _ = step(f"eval_{ev.name}", argv)
        if STOPPER.stopping.is_set():
            return finish("interrupted", "stopped; rerun to continue")
        data = last_json(out) if rc == 0 else None
        if data is None:
            errors.append(f"eval {ev.name} exited {rc}: {_tail(err, 600)}")
            continue
        write_json(path, data)
    if errors:
        return finish("failed", "; ".join(errors))
    pack_metrics(run)  # finished: stored gzipped (the same bytes, a third of the disk)
    return finish("done")


def _ray_task(cell, files, info):
    """Ray worker side: the run in a temporary folder, its files sent back as bytes."""
    code_dir = str(REPO) if (REPO / "kgrl_min").is_dir() else os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / "run"
        for rel, data in files.items():
            (run / rel).parent.mkdir(parents=True, exist_ok=True)
            (run / rel).write_bytes(data)
        try:
            status = run_cell(cell, str(run), info, code_dir=code_dir)
        except KeyboardInterrupt:  # ray.cancel: stop the trainer too (it saves, exits)
            STOPPER.stop()
            raise
        back = {str(p.relative_to(run)): p.read_bytes()
                for p in run.rglob("*") if p.is_file()}
    return status, back


# --- the driver ----------------------------------------------------------------------
def _cell_dict(cell: G.Cell) -> dict:
    return asdict(cell)


def run_cells(cells: list[G.Cell], out: Path, backend: str = "local",
              jobs: int | None = None, address: str | None = None,
              command: str | None = None, log=print, wait: bool = False) -> dict[str, int]:
    """Run every cell that is not done; returns counts of the final states.

    Holds ``out/.sweep.lock`` throughout: raises :class:`kgrl_min.locks.Busy` when another
    sweep holds it, or with ``wait`` waits for it."""
    out.mkdir(parents=True, exist_ok=True)

    def waiting(holder):
        log(f"waiting for the sweep that holds {out} ({describe(holder)})")

    with FolderLock(out / SWEEP_LOCK, command, wait=wait, on_wait=waiting):
        return _run_cells(cells, out, backend, jobs, address, command, log)


def _run_cells(cells, out, backend, jobs, address, command, log) -> dict[str, int]:
    info = {**git_info(), "versions": package_versions(), "sweep_command": command}
    todo, counts = [], {s: 0 for s in STATES}
    seen = set()
    for c in cells:
        if c.key in seen:
            continue
        seen.add(c.key)
        state = cell_state(out, c)
        if state in ("done", "blocked", "running", "stale"):
            counts[state] += 1
            if state == "running":
                log(f"skip {c.rel_dir}: running elsewhere")
            if state == "stale":  # never overwrite a stored run: the user decides
                log(f"stale {c.rel_dir}: its run has {stale_reason(out, c)}; "
                    "move or delete it to rerun this cell")
        else:
            todo.append(c)
    log(f"{len(todo)} runs to do, {counts['done']} done, {counts['blocked']} blocked")
    if not todo:
        return counts
    STOPPER.stopping.clear()
    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    if threading.current_thread() is threading.main_thread():
        for s in previous:
            signal.signal(s, lambda *_: STOPPER.stop())
    try:
        if backend == "ray":
            results = _run_ray(todo, out, info, address, jobs, log)
        else:
            results = _run_local(todo, out, info, jobs or os.cpu_count() or 1, log)
    finally:
        if threading.current_thread() is threading.main_thread():
            for s, h in previous.items():
                signal.signal(s, h)
    for c, st in results:
        counts[st["state"]] += 1
    return counts


def _report_one(log, c: G.Cell, st: dict) -> None:
    msg = f"{st['state']:11s} {c.rel_dir}"
    if st.get("error"):
        msg += f": {st['error'].splitlines()[-1][:200]}"
    log(msg)


def _run_local(todo, out, info, jobs, log):
    results = []
    with cf.ThreadPoolExecutor(max_workers=jobs) as pool:
        futs = {pool.submit(run_cell, _cell_dict(c), str(out / c.rel_dir), info): c
                for c in todo}
        for f in cf.as_completed(futs):
            c = futs[f]
            try:
                st = f.result()
            except Exception as exc:  # a bug of the runner itself: record, go on
                st = {"state": "failed", "error": f"runner: {exc!r}"}
                write_json(out / c.rel_dir / "status.json", st)
            results.append((c, st))
            _report_one(log, c, st)
    return results


def _run_ray(todo, out, info, address, jobs, log):
    try:
        # Ray is optional and slow to import: only a --backend ray sweep loads it
        import ray
    except ImportError:
        raise SystemExit("error: --backend ray needs Ray: "
                         "pip install -r requirements-ray.txt") from None
    init = {"include_dashboard": False, "log_to_driver": False}
    if address:
        # a remote cluster gets this checkout as its working dir (results stay here)
        init["runtime_env"] = {"working_dir": str(REPO), "excludes": [
            ".git", ".venv", "node_modules", "build", "results", "runs"]}
        ray.init(address=address, **init)
    else:
        ray.init(num_cpus=jobs or os.cpu_count(), **init)  # --jobs: the local CPUs
    task = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
    pending, results = {}, []
    try:
        for c in todo:
            run = out / c.rel_dir
            files = {str(p.relative_to(run)): p.read_bytes()
                     for p in run.rglob("*") if p.is_file()} if run.exists() else {}
            run.mkdir(parents=True, exist_ok=True)
            write_json(run / "status.json", {"state": "running", "pid": os.getpid(),
                                             "host": socket.gethostname(),
                                             "backend": "ray", "started": now()})
            pending[task.remote(_cell_dict(c), files, info)] = c
        while pending:
            if STOPPER.stopping.is_set():
                for ref in pending:
                    ray.cancel(ref)  # KeyboardInterrupt in the worker (_ray_task)
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                c = pending.pop(ref)
                run = out / c.rel_dir
                try:
                    st, back = ray.get(ref)
                    for rel, data in back.items():
                        (run / rel).parent.mkdir(parents=True, exist_ok=True)
                        (run / rel).write_bytes(data)
                    stale = run / TRAIN_DIR  # the worker moved its training files up
                    if stale.exists() and not any(k.startswith(TRAIN_DIR)
                                                  for k in back):
                        remove_training(stale)
                except Exception as exc:  # the task died (or was cancelled)
                    state = "interrupted" if STOPPER.stopping.is_set() else "failed"
                    st = {"state": state, "error": f"ray: {exc!r}"[:2000]}
                    write_json(run / "status.json", st)
                results.append((c, st))
                _report_one(log, c, st)
    finally:
        ray.shutdown()
    return results


# --- status --------------------------------------------------------------------------
def print_status(out: Path) -> dict:
    table = status(out)
    print(f"{'experiment':10s} " + " ".join(f"{s:>11s}" for s in STATES))
    for name, row in table.items():
        print(f"{name:10s} " + " ".join(f"{row['counts'][s]:>11d}" for s in STATES))
        for f in row["failed"]:
            print(f"  failed: {f}")
    print(json_line({k: v["counts"] for k, v in table.items()}))
    return table


# --- CLI -----------------------------------------------------------------------------
def _names(values):
    """``--methods a b`` and ``--methods a,b`` alike."""
    if not values:
        return None
    return [n for v in values for n in v.split(",") if n]


def build_parser() -> argparse.ArgumentParser:
    # the subcommands' parsers are OneLineParsers too (argparse makes them of this class)
    p = OneLineParser(prog="python -m kgrl_min.sweep",
                      description="Run, track and report the paper's experiments.")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run the cells of an experiment that are not done")
    r.add_argument("experiment", help=f"one of {', '.join(E.EXPERIMENTS)}")
    r.add_argument("--out", required=True, type=folder,
                   help="results folder, e.g. results")
    r.add_argument("--seeds", default=None, help="e.g. 0-9 or 0,2,5-7 (default: the "
                                                 "experiment's, the paper's 0-9)")
    r.add_argument("--methods", nargs="+", default=None)
    r.add_argument("--tasks", nargs="+", default=None)
    r.add_argument("--backend", choices=("local", "ray"), default="local")
    r.add_argument("--jobs", type=int, default=None,
                   help="runs at once (default: the core count); with ray, the CPUs "
                        "of a new local instance")
    r.add_argument("--address", default=None,
                   help="ray backend: a running cluster's address (default: a new "
                        "local instance)")
    r.add_argument("--wait", action="store_true",
                   help="if another sweep is running on --out, wait for it to end "
                        "(default: refuse, exit status 2)")
    s = sub.add_parser("status", help="done / running / failed / missing runs")
    s.add_argument("out", type=folder)
    rep = sub.add_parser("report", help="write DIR/REPORT.md and figures")
    rep.add_argument("out", type=folder)
    w = sub.add_parser("weights", help="whose weights are needed: kept, missing, "
                                       "unneeded (kgrl_min.lab.weights)")
    w.add_argument("out", type=folder)
    w.add_argument("--supersede-missing", action="store_true",
                   help="make each finished run whose weights are needed and missing a "
                        "cell to train again (its record stays in provenance.json); "
                        "then sweep run table1 and table2")
    v = sub.add_parser("verify", help="re-run stored runs at HEAD and compare "
                                      "(kgrl_min.verify)")
    v.add_argument("out", type=folder)
    pick = v.add_mutually_exclusive_group()
    pick.add_argument("--sample", type=int, default=None,
                      help="this many finished runs, drawn at random (--sample-seed)")
    pick.add_argument("--cells", nargs="+", default=None,
                      help="run folders relative to DIR, e.g. "
                           "fig3/Empty-Random-5x5/kian/seed_0")
    v.add_argument("--sample-seed", type=int, default=0)
    v.add_argument("--max-frames", type=int, default=None,
                   help="draw the sample among runs of at most this many frames")
    v.add_argument("--train-only", action="store_true",
                   help="re-run the training only, not the evaluations")
    v.add_argument("--jobs", type=int, default=1)
    v.add_argument("--record", type=Path, default=None,
                   help="also write the outcome (with commit and command) to this JSON")
    return p


def main(argv=None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    try:
        return _main(p, args, argv)
    except Busy as exc:
        print(f"error: --out {args.out} is in use by another sweep ({describe(exc.holder)}); "
              "wait for it to end, or pass --wait", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C before the sweep's own handlers (e.g. in --wait)
        print("error: stopped (Ctrl-C)", file=sys.stderr)
        return 130
    except OSError as exc:  # a results folder it cannot write, a full disk: name the path
        print(f"error: {exc.filename or args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2


def _main(p, args, argv) -> int:
    if args.cmd == "status":
        print_status(args.out)
        return 0
    if args.cmd == "verify":
        return _verify(p, args, argv)
    if args.cmd == "weights":
        if not args.out.is_dir():
            p.error(f"weights {args.out}: no such folder")
        if args.supersede_missing:
            try:
                done = weights.supersede_missing(args.out)
            except ValueError as exc:
                p.error(str(exc))
            print(json_line({"superseded": len(done)}))
            return 0
        found = weights.audit(args.out)
        for kind, runs in found.items():
            print(f"{kind}: {len(runs)}")
        print(json_line({k: len(v) for k, v in found.items()}))
        return 0
    if args.cmd == "report":
        if not args.out.is_dir():  # a typo must not become a new, empty results folder
            p.error(f"report {args.out}: no such folder")

        path = report.write_report(args.out)
        # the repository's own results/ also refresh the README's fidelity table
        readme = REPO / "README.md"
        if Path(args.out).resolve() == (REPO / "results").resolve() and readme.exists():
            readme_blocks.update(readme, args.out)
        print(json_line({"report": str(path)}))
        return 0
    try:
        exp = E.get(args.experiment)
        seeds = G.parse_seeds(args.seeds) if args.seeds is not None else None
        cells = E.cells(exp, seeds, _names(args.methods), _names(args.tasks))
    except (KeyError, ValueError) as exc:
        p.error(str(exc).strip("'\""))
    if args.jobs is not None and args.jobs < 1:
        p.error("--jobs must be at least 1")
    if args.address and args.backend != "ray":
        p.error("--address needs --backend ray")
    given = argv if argv is not None else sys.argv[1:]
    command = "python -m kgrl_min.sweep " + " ".join(given)
    counts = run_cells(cells, args.out, args.backend, args.jobs, args.address, command,
                       wait=args.wait)
    print(json_line(counts))
    return 0 if counts["failed"] == counts["interrupted"] == counts["stale"] == 0 else 1


def _verify(p, args, argv) -> int:
    if not args.out.is_dir():
        p.error(f"verify {args.out}: no such folder")
    if args.jobs < 1 or (args.sample is not None and args.sample < 1):
        p.error("--jobs and --sample must be at least 1")
    runs = V.pick(args.out, args.sample, args.cells, args.max_frames, args.sample_seed)
    missing = [r for r in runs if not training_done(r)]
    if missing:
        p.error(f"not a finished run: {missing[0]}")
    rows = V.verify(args.out, runs, args.train_only, args.jobs)
    counts = {o: sum(r["outcome"] == o for r in rows) for o in V.OUTCOMES}
    if args.record:
        given = argv if argv is not None else sys.argv[1:]
        write_json(args.record, {**git_info(), "machine": machine_info(),
                                 "command": "python -m kgrl_min.sweep "
                                            + " ".join(given),
                                 "finished": now(), "counts": counts, "runs": rows})
    print(json_line(counts))
    return 0 if counts["drifted"] == counts["failed"] == 0 else 1
