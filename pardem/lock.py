"""The lock of a run folder: one process (rank 0 under MPI) writes into a run folder at a time.

``DIR/pardem.lock`` holds the holder's PID, host name, start time and command line (JSON), and the holder
keeps an exclusive ``flock`` on it for the whole run. The kernel drops a flock when its process ends in any
way (a normal exit, an exception, SIGKILL, a node's batch system ending the job), so

- a second run into the same folder finds the flock taken and is refused at once, with one line naming the
  holder: ``pardem: error: DIR is in use by the run of PID 4242 on host node17 (since ...)``;
- a lock file left by a killed run is *stale*: its flock is free, so the next run takes it over (saying
  whose it was) and resumes; ``--fresh`` is not needed for that.

The holder deletes the file when it releases the lock (any exit through Python, signals included). A folder
the lock had to create is removed again if the run ends before writing anything into it (bad input).
flock is coherent across the nodes of a cluster on NFSv4 and Lustre (mounted with ``flock``); on a file
system without it two runs on different nodes are not kept apart.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path

from .errors import FolderInUse, PardemError, RunIOError, os_reason

NAME = "pardem.lock"
#: the locks this process holds: resolved folder -> [RunLock, how many holders]
_HELD: dict = {}


def _holder_text(info: dict) -> str:
    since = info.get("started")
    when = time.strftime(" (since %Y-%m-%d %H:%M:%S %Z)", time.localtime(since)) if isinstance(since, (int, float)) \
        else ""
    return f"PID {info.get('pid', '?')} on host {info.get('host', '?')}{when}"


def _read(fd) -> dict:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        data = os.read(fd, 65536)
        return json.loads(data.decode()) if data.strip() else {}
    except (OSError, ValueError):
        return {}


def check_out_dir(out_dir, label: str = "--out") -> Path:
    """The run folder as a Path, or a one-line error when it cannot be one: an empty name, an existing file,
    a parent that is a file."""
    if out_dir is None or str(out_dir).strip() == "":
        raise PardemError(f"{label}: empty path; name the run folder (e.g. {label} runs/first)")
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise PardemError(f"{label} {p}: is a file, not a folder; name a folder for the run")
    for parent in p.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise PardemError(f"{label} {p}: {parent} is a file, not a folder")
            break
    return p


class RunLock:
    """The lock of one run folder (see the module docstring). ``acquire()`` / ``release()``, or ``with``."""

    def __init__(self, out_dir, label: str = "--out"):
        self.dir = check_out_dir(out_dir, label)
        self.label = label
        self.path = self.dir / NAME
        self.fd = None
        self.created_dir = False
        #: what the stale lock taken over said (pid, host, ...), or None
        self.stale = None

    def _key(self):
        return str(self.dir.resolve())

    def acquire(self) -> "RunLock":
        held = _HELD.get(self._key())
        if held is not None:  # this process holds it already (the command line, then pardem.run)
            held[1] += 1
            return held[0]
        made = not self.dir.exists()
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise RunIOError(f"{self.label} {self.dir}: cannot write the run folder ({os_reason(e)})") from None
        self.created_dir = made or self.created_dir
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            info = _read(fd)
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise FolderInUse(f"{self.dir} is in use by the run of {_holder_text(info)}; wait for it to end, "
                                  f"stop it, or choose another {self.label}") from None
            raise RunIOError(f"{self.label} {self.dir}: cannot lock the run folder ({os_reason(e)})") from None
        try:
            same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
        except OSError:
            same = False
        if not same:  # the holder deleted the file between our open and our flock: take the new one
            os.close(fd)
            return self.acquire()
        old = _read(fd)
        self.stale = old or None
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time(), "command": sys.argv}
        try:
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, (json.dumps(me) + "\n").encode())
            os.fsync(fd)
        except OSError as e:
            os.close(fd)
            raise RunIOError(f"{self.label} {self.dir}: cannot write {NAME} ({os_reason(e)})") from None
        self.fd = fd
        _HELD[self._key()] = [self, 1]
        return self

    def release(self, remove_empty: bool = True) -> None:
        """Drop the lock (the file is deleted first, then the flock let go); a folder the lock created is
        removed when nothing else was written into it."""
        key = self._key() if self.dir.exists() else None
        held = _HELD.get(key) if key else None
        if held is not None and held[0] is not self:
            held[1] -= 1
            if held[1] > 0:
                return
            return held[0].release(remove_empty)
        if self.fd is None:
            return
        if held is not None:
            held[1] -= 1
            if held[1] > 0:
                return
            del _HELD[key]
        try:
            self.path.unlink()
        except OSError:
            pass
        try:
            os.close(self.fd)  # closing drops the flock
        except OSError:
            pass
        self.fd = None
        if remove_empty and self.created_dir:
            try:
                self.dir.rmdir()  # only when empty
            except OSError:
                pass

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False


def holds(out_dir) -> bool:
    """True when this process holds the lock of ``out_dir``."""
    try:
        return str(Path(out_dir).resolve()) in _HELD
    except OSError:
        return False


class DomainLock:
    """The run folder's lock taken by rank 0 of a domain; every rank gets the same outcome (the same error on
    every rank when it is refused, so all of them end)."""

    def __init__(self, out_dir, domain, label: str = "--out"):
        self.out_dir = out_dir
        self.domain = domain
        self.label = label
        self.lock = None

    def __enter__(self):
        err = None
        if self.domain is None or self.domain.is_root:
            try:
                self.lock = RunLock(self.out_dir, self.label).acquire()
            except PardemError as e:
                err = e
        if self.domain is not None:
            err = self.domain.bcast(err)
        if err is not None:
            raise err
        if self.lock is not None and self.lock.stale:
            from . import log
            log.warning(f"pardem: took over the stale lock of {self.lock.dir} left by a run that ended without "
                        f"releasing it ({_holder_text(self.lock.stale)})")
            self.lock.stale = None
        return self

    def __exit__(self, *exc):
        if self.lock is not None:
            self.lock.release()
        return False
