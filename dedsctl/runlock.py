"""The lock a process holds on a directory it writes: an exclusive ``flock`` that dies with the process.

A second writer (another dedsctl process on the same run, trials or curriculum directory) is
refused in one line naming the holder's pid; ``kill -9`` of the holder frees the lock at once,
because the kernel drops a ``flock`` with its last descriptor.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from pathlib import Path

from dedsctl.errors import UserError
from dedsctl.fileio import os_error

LOCK = ".dedsctl-lock"


class RunLock:
    """An exclusive ``flock`` on a directory's lock file; the OS drops it when the process dies."""

    def __init__(self, fd: int, path: Path) -> None:
        self.fd, self.path = fd, path

    def release(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


_HELD: dict[str, RunLock] = {}


def lock_directory(directory: Path, shown: str | Path, create_only: bool = False) -> RunLock:
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC | (os.O_EXCL if create_only else 0)
    try:
        fd = os.open(Path(directory) / LOCK, flags, 0o644)
    except FileExistsError:
        raise UserError(f"{shown} is being set up by another dedsctl process") from None
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise UserError(f"{Path(shown) / LOCK} is a symbolic link; remove it") from None
        raise os_error(err, shown, "cannot lock") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        holder = ""
        with contextlib.suppress(OSError, ValueError):
            holder = f" (pid {int(os.pread(fd, 32, 0).decode().strip())})"
        os.close(fd)
        if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise UserError(
                f"{shown} is in use by another dedsctl process{holder}; wait for it to end"
            ) from None
        raise os_error(err, shown, "cannot lock") from None
    with contextlib.suppress(OSError):
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return RunLock(fd, Path(directory))


def _key(path: Path) -> str:
    return os.path.realpath(path)


def release(path: Path) -> None:
    """Release this process's lock on ``path`` (a no-op if it holds none)."""
    lock = _HELD.pop(_key(path), None)
    if lock is not None:
        lock.release()


def hold(path: Path, lock: RunLock) -> None:
    old = _HELD.pop(_key(path), None)
    if old is not None:
        old.release()
    _HELD[_key(path)] = lock
