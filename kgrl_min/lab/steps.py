"""One step of a run (a training or an evaluation) as a child process, and what its
provenance records about it.

The lab drives training only through the command line (``python -m kgrl_min.train`` /
``kgrl_min.evaluate``), each step in its own process with one thread per library, so
that a run is the same whichever runner starts it: the sweep (:mod:`.sweep`) or the
verifier (:mod:`.verify`). :data:`STOPPER` knows every child of this process, so that
SIGTERM or Ctrl-C reaches all of them (each trainer saves its agent and exits 130).
"""
from __future__ import annotations

import datetime as dt
import json
import os
import platform
import shlex
import signal
import socket
import subprocess
import threading
import time
from importlib import metadata
from pathlib import Path

from .. import numerics

#: the checkout this module runs from (the children import kgrl_min from here)
REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("torch", "numpy", "gymnasium", "minigrid", "gymnasium-robotics", "mujoco",
            "scipy")


def now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


# --- what the driver knows once: code version, packages, machine ----------------------
def git_info(repo: Path = REPO) -> dict:
    def git(*args):
        r = subprocess.run(["git", "-C", str(repo), *args], capture_output=True,
                           text=True)
        return r.stdout.strip() if r.returncode == 0 else None

    status = git("status", "--porcelain", "--", ".", ":(exclude)results")
    return {"commit": git("rev-parse", "HEAD"), "dirty": bool(status)}


def package_versions() -> dict:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def machine_info() -> dict:
    """The machine a step ran on: host, OS, cores, the CPU model and instruction sets,
    and the numeric pins in force (``kgrl_min.numerics``; the trainer records them in
    full)."""
    cpu = numerics.cpu_info()
    return {"host": socket.gethostname(), "platform": platform.platform(),
            "cpus": os.cpu_count(), "processor": cpu["model"],
            "cpu": cpu, "numerics": {"mode": numerics.pin()["mode"],
                                     **{v: os.environ.get(v) for v in numerics.PINS}}}


# --- the child processes ------------------------------------------------------------
class Stopper:
    """Child processes of this process's runs, so that a stop reaches all of them."""

    def __init__(self):
        self.stopping = threading.Event()
        self._lock = threading.Lock()
        self._procs: set[subprocess.Popen] = set()

    def run(self, argv, cwd, env) -> tuple[int, str, str, float]:
        start = time.perf_counter()
        with self._lock:
            if self.stopping.is_set():
                return 130, "", "stopped before start", 0.0
            proc = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True)
            self._procs.add(proc)
        try:
            out, err = proc.communicate()
        finally:
            with self._lock:
                self._procs.discard(proc)
        return proc.returncode, out, err, time.perf_counter() - start

    def stop(self) -> None:
        with self._lock:
            self.stopping.set()
            for p in self._procs:
                if p.poll() is None:
                    # the trainer saves its agent and exits 130
                    p.send_signal(signal.SIGTERM)


STOPPER = Stopper()


def child_env(code_dir: str) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = code_dir + os.pathsep + env.get("PYTHONPATH", "")
    # one thread per process for every library that might start more
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[var] = "1"
    return env


def last_json(stdout: str):
    """A command's result: its last stdout line that is JSON (None: there is none)."""
    for line in reversed(stdout.strip().splitlines()):
        try:
            return json.loads(line)
        except ValueError:
            continue
    return None


def short(argv: list[str], python: str) -> str:
    """The command as a user would type it: ``python``, paths relative to the cwd."""
    cwd = os.getcwd() + os.sep
    return " ".join("python" if a == python else shlex.quote(a.removeprefix(cwd))
                    for a in argv)
