"""One run at a time per output folder, with stale-lock recovery.

The lock is a file ``OUT/.seatrial.lock`` created with O_EXCL holding the
owner's host, pid and the pid's start time (``/proc/<pid>/stat`` field 22, in
clock ticks since boot). A second run stops at once with a clear message; a lock
whose process is gone (killed run) is stale and taken over. A pid can be reused
after a crash: a live pid whose start time differs from the recorded one is
another process, so the lock is stale too; a lock without a start time (or on a
system without /proc) whose live pid is not a seatrial process stops the run with
a hint how to recover.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from seatrial.common.errors import RunLockedError, as_write_error

__all__ = ["LOCK_NAME", "RunLock", "is_seatrial_command", "proc_cmdline", "proc_start_ticks"]

LOCK_NAME = ".seatrial.lock"


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this host (signal 0; another user's process counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def proc_start_ticks(pid: int) -> int | None:
    """Start time of ``pid`` in clock ticks since boot (Linux /proc/<pid>/stat field 22,
    man 5 proc), or None when unknown. With the pid it identifies one process."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read().decode(errors="replace")
        return int(stat[stat.rindex(")") + 2:].split()[19])  # fields after "(comm)" start at 3
    except (OSError, ValueError, IndexError):
        return None


def proc_cmdline(pid: int) -> str | None:
    """The command line of ``pid`` (from /proc), or None when unknown."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            raw = fh.read()
    except OSError:
        return None
    return raw.replace(b"\0", b" ").decode(errors="replace").strip()


def is_seatrial_command(cmd: str) -> bool:
    """Whether a command line (``proc_cmdline``) runs seatrial: the ``seatrial`` console script
    (also as an argument of its interpreter) or ``python -m seatrial[.…]``. A path that merely
    contains the word (a checkout or venv folder named seatrial) does not count."""
    argv = cmd.split()
    for i, tok in enumerate(argv):
        if os.path.basename(tok) == "seatrial":
            return True
        if tok == "-m" and i + 1 < len(argv) and argv[i + 1].split(".")[0] == "seatrial":
            return True
    return False


class RunLock:
    """``with RunLock(out):`` holds ``OUT/.seatrial.lock`` for the block (see the module
    docstring). Raises ``RunLockedError`` when a live run holds it; ``recovered_stale`` is
    True when a dead run's lock was taken over. A SIGKILL leaves the file; the next run
    finds its pid dead (or reused) and takes it over."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / LOCK_NAME
        self.recovered_stale = False

    def acquire(self) -> "RunLock":
        """Create the lock file atomically (O_EXCL) with this process's host, pid and start
        time; a stale lock is deleted and the creation retried (three tries)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time(),
                "proc_start": proc_start_ticks(os.getpid())}
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                fd = None
            except OSError as exc:  # a read-only folder, no permission, a full disk
                raise as_write_error(exc, self.path) or exc from None
            if fd is None:
                holder = self._read()
                same_host = holder.get("host") == socket.gethostname()
                pid = int(holder.get("pid", -1) or -1)
                if holder and same_host and pid > 0 and _alive(pid) and not self._reused(holder, pid):
                    cmd = proc_cmdline(pid)
                    if (holder.get("proc_start") is None and cmd is not None and not is_seatrial_command(cmd)
                            and pid != os.getpid()):
                        raise RunLockedError(
                            f"{self.path.parent}: the run lock names pid {pid}, which is alive but is not "
                            f"a seatrial run ({cmd[:120]}): the run that took the lock probably died and "
                            f"its pid was reused. If no run is going, delete {self.path}") from None
                    raise RunLockedError(
                        f"{self.path.parent}: another seatrial run (pid {pid}, started "
                        f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(holder.get('started', 0)))}) "
                        f"is using this output folder; wait for it to finish") from None
                if holder and not same_host:
                    raise RunLockedError(
                        f"{self.path.parent}: locked by a seatrial run on host {holder.get('host')} "
                        f"(pid {pid}); if that run is dead, delete {self.path}") from None
                # stale (dead pid, or unreadable half-written lock): take it over
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                self.recovered_stale = True
                continue
            try:
                with os.fdopen(fd, "w") as fh:
                    json.dump(info, fh)
            except OSError as exc:  # a full disk: no half-written lock is left behind
                self.path.unlink(missing_ok=True)
                raise as_write_error(exc, self.path) or exc from None
            return self
        raise RunLockedError(f"{self.path}: could not take the run lock")

    @staticmethod
    def _reused(holder: dict, pid: int) -> bool:
        """True when the live ``pid`` started at another time than the lock's owner did: a
        new process got the dead owner's pid."""
        recorded = holder.get("proc_start")
        now = proc_start_ticks(pid)
        return recorded is not None and now is not None and int(recorded) != now

    def _read(self) -> dict:
        try:
            return json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}

    def release(self) -> None:
        """Delete the lock file if this process holds it (never another run's lock)."""
        holder = self._read()
        if holder.get("pid") == os.getpid():
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
