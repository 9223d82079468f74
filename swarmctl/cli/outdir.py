"""One live writer per output directory (``--out`` of `swarmctl run`, `sim`, `monitor`).

Two runs into one directory would interleave events.jsonl, overwrite each other's report,
summary and figures, and leave a zenoh.json pointing at either. ``claim_out_dir`` creates
the directory, takes an exclusive ``flock`` on ``DIR/.lock`` (the holder's pid and command
written in it) and keeps it until the process ends; a second claim while the holder lives
is one line naming the directory and the pid. The kernel drops the lock of a process that
died, so a ``.lock`` left by one is taken over without a word.
"""
from __future__ import annotations

import atexit
import fcntl
import os
from pathlib import Path

from .errors import UsageError

LOCK_NAME = ".lock"


class OutDirLock:
    """The claim on one directory (``release()``, also at exit)."""

    def __init__(self, directory: Path, fd: int):
        self.directory, self._fd = directory, fd
        atexit.register(self.release)

    @property
    def path(self) -> Path:
        return self.directory / LOCK_NAME

    def release(self) -> None:
        """Remove the lock file (while still holding it: a writer that opened it meanwhile
        finds its inode gone and retries) and unlock."""
        if self._fd is None:
            return
        try:
            if os.stat(self.path).st_ino == os.fstat(self._fd).st_ino:
                self.path.unlink()
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None
        atexit.unregister(self.release)


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    pid, _, command = text.partition(" ")
    return f"{command or 'another swarmctl'} (pid {pid or '?'})"


def claim_out_dir(out, command: str, option: str = "--out") -> OutDirLock:
    """Create ``out`` and claim it for this process (``command``, e.g. "swarmctl run", is
    what a refused second writer is told). Raises UsageError in one line naming the option
    and the directory: not writable, or another live process writes there."""
    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{option} {out}: cannot create the directory: "
                         f"{exc.strerror or exc}") from None
    path = d / LOCK_NAME
    for _ in range(5):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise UsageError(f"{option} {out}: cannot write there: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            who = _holder(fd)
            os.close(fd)
            raise UsageError(f"{option} {out}: {who} is writing there now: give another "
                             f"{option}, or end that one first") from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:            # its holder removed it as we opened it: take the new one
            os.close(fd)
            continue
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()} {command}\n".encode(), 0)
        except OSError as exc:
            os.close(fd)
            raise UsageError(f"{option} {out}: cannot write there: {exc.strerror or exc}") from None
        return OutDirLock(d, fd)
    raise UsageError(f"{option} {out}: its {LOCK_NAME} keeps changing: is another process "
                     f"starting there?")


__all__ = ["LOCK_NAME", "OutDirLock", "claim_out_dir"]
