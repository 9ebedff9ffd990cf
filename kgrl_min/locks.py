"""Exclusive folder locks: ``fcntl.flock`` on a small file inside the folder they guard.

* ``<results>/.sweep.lock``: held by ``python -m kgrl_min.sweep run`` for the whole sweep, so
  two sweeps never run (or delete) the same cells;
* ``<run>/.train.lock``: held by ``python -m kgrl_min.train`` while it writes a run folder, so
  nothing deletes or overwrites a training in progress (a second trainer, ``--overwrite``,
  ``--resume`` or a sweep cleaning a cell's ``_train`` folder).

The kernel frees a flock when the holder's last descriptor closes, so a holder that dies, even
by SIGKILL, frees its lock: a lock is never stale. The file itself only says who holds it (pid,
host, start time, command), for the one-line message of whoever is refused; a clean release
removes it (a killed holder leaves it behind, and the next holder takes it over). Descriptors
are not inherited by child processes (Python opens them close-on-exec). On a network
filesystem the lock is as reliable as that filesystem's locking (NFSv4: yes).
"""
from __future__ import annotations

import datetime as dt
import fcntl
import json
import os
import socket
import sys
from pathlib import Path

SWEEP_LOCK = ".sweep.lock"
TRAIN_LOCK = ".train.lock"


class Busy(Exception):
    """Another process holds the lock; ``holder`` is what it wrote (None: not yet known)."""

    def __init__(self, path: Path, holder: dict | None):
        self.path, self.holder = path, holder
        super().__init__(f"{path} is held by {describe(holder)}")


def describe(holder: dict | None) -> str:
    """``pid 123 on host since 2026-01-01T12:00:00+00:00: python -m kgrl_min.train ...``"""
    if not holder:
        return "a process that has not said which yet"
    text = f"pid {holder.get('pid')} on {holder.get('host')} since {holder.get('started')}"
    return text + (f": {holder['command']}" if holder.get("command") else "")


def holder(path) -> dict | None:
    """What the lock's holder wrote into ``path`` (None: no file, empty or not ours)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def held(path) -> bool:
    """Whether some process holds the lock at ``path`` now (creates nothing)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # closing the descriptor also drops the lock this call took
    return False


def command_line() -> str:
    """This process's command as typed: ``python -m kgrl_min.sweep run ...``."""
    argv = list(sys.argv)
    if argv and argv[0].endswith(".py") and "kgrl_min" in argv[0]:
        mod = Path(argv[0]).stem
        argv = ["python", "-m", f"kgrl_min.{mod}", *argv[1:]]
    return " ".join(argv)


class FolderLock:
    """``with FolderLock(path): ...`` holds an exclusive lock on the file ``path``; a holder
    elsewhere raises :class:`Busy` (``wait=True``: blocks until it is free)."""

    def __init__(self, path, command: str | None = None, wait: bool = False, on_wait=None):
        self.path = Path(path)
        self.command = command if command is not None else command_line()
        self.wait, self.on_wait = wait, on_wait
        self.fd = None

    def acquire(self) -> FolderLock:
        on_wait = self.on_wait
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    if not self.wait:
                        raise Busy(self.path, holder(self.path)) from None
                    if on_wait is not None:
                        on_wait(holder(self.path))
                        on_wait = None
                    fcntl.flock(fd, fcntl.LOCK_EX)
                # a holder that released meanwhile removed the file: this descriptor then
                # locks a file nobody else sees, so take the lock again on the new one
                try:
                    here, now = os.fstat(fd), os.stat(self.path)
                    same = (here.st_dev, here.st_ino) == (now.st_dev, now.st_ino)
                except FileNotFoundError:
                    same = False
            except BaseException:
                os.close(fd)
                raise
            if same:
                break
            os.close(fd)
        self.fd = fd
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "started": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                "command": self.command}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        return self

    def release(self) -> None:
        """Remove the file (while still holding it, see :meth:`acquire`), then unlock."""
        if self.fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass  # a folder that turned read-only: the lock is released all the same
        finally:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
