"""Directories dedsctl owns (runs, trials, curricula): a marker, a lock, replacement without loss.

* ``.dedsctl-run``  the marker: this directory is dedsctl's (format, kind, run id, created);
* ``.dedsctl-lock`` the lock file a writing process holds (``flock``; it dies with the process).

Rules that keep a user's files safe (:func:`claim_new`, :func:`claim_existing`):

* a new directory goes where nothing is, or into an empty directory; an existing directory
  is replaced only with ``force`` and only if its marker says it is a dedsctl directory of
  the same kind -- anything else is refused, whatever the flags;
* a replacement is built beside the old directory (``.NAME.dedsctl-new-*``) and swapped in
  with one atomic ``renameat2(RENAME_EXCHANGE)`` (two renames where the kernel lacks it);
  only then is the old directory removed.  A process killed before the swap leaves the
  old directory untouched (the half-built sibling is removed by the next claim); killed
  between the swap and the removal, the old one survives as a hidden sibling
  ``.NAME.dedsctl-new-*`` (or ``.NAME.dedsctl-old-*``), which is never removed automatically;
* nothing is removed through a symbolic link: a symlinked target is refused, and the
  removal runs on the directory this process just renamed, after checking its marker;
* a process writing a directory holds its lock; a second writer is refused in one line.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import shutil
import stat
import sys
import tempfile
import time
import uuid
from pathlib import Path
from typing import Any

from dedsctl.errors import UserError
from dedsctl.fileio import atomic_write_bytes, os_error
from dedsctl.runlock import LOCK, RunLock, hold, lock_directory

MARKER = ".dedsctl-run"
MARKER_FORMAT = 1
KINDS = ("run", "trials", "curriculum")
_WHAT = {"run": "learning run", "trials": "trials directory", "curriculum": "curriculum directory"}
_SHORT = {"run": "run", "trials": "set of trials", "curriculum": "curriculum"}
LEGACY_CONFIG = "config.json"


def _json_bytes(obj: Any) -> bytes:
    return (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode()


# --------------------------------------------------------------------------- markers
def read_marker(path: Path) -> dict[str, Any] | None:
    """The marker of directory ``path`` if it has a valid one (a regular file, not a link), else None."""
    m = Path(path) / MARKER
    try:
        st = os.lstat(m)
        if not stat.S_ISREG(st.st_mode) or st.st_size > 4096:
            return None
        data = json.loads(m.read_bytes().decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    ok = (
        isinstance(data, dict)
        and type(data.get("format")) is int
        and data["format"] == MARKER_FORMAT
        and data.get("kind") in KINDS
        and isinstance(data.get("run_id"), str)
        and isinstance(data.get("created"), str)
    )
    return data if ok else None


def marker(kind: str) -> dict[str, Any]:
    return {
        "format": MARKER_FORMAT,
        "kind": kind,
        "run_id": uuid.uuid4().hex,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def write_marker(path: Path, kind: str) -> None:
    atomic_write_bytes(Path(path) / MARKER, _json_bytes(marker(kind)))


# --------------------------------------------------------------------------- claiming a directory
def _target(path: Path) -> tuple[Path, os.stat_result | None]:
    """The directory's real location (parents resolved, the last component not) and its lstat."""
    path = Path(os.path.abspath(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise os_error(err, path.parent, "cannot create") from None
    target = Path(os.path.realpath(path.parent)) / path.name
    try:
        return target, os.lstat(target)
    except FileNotFoundError:
        return target, None
    except OSError as err:
        raise os_error(err, path, "cannot inspect") from None


def _judge(shown: Path, target: Path, lst: os.stat_result | None, kind: str, force: bool) -> str:
    """What claiming ``target`` means -- "new", "empty" or "replace" -- or the one-line refusal."""
    if lst is None:
        return "new"
    if stat.S_ISLNK(lst.st_mode):
        raise UserError(f"{shown} is a symbolic link; give the directory itself")
    if not stat.S_ISDIR(lst.st_mode):
        raise UserError(f"{shown} exists and is not a directory")
    try:
        if not os.listdir(target):
            return "empty"
    except OSError as err:
        raise os_error(err, shown, "cannot list") from None
    found = read_marker(target)
    if found is None:
        raise UserError(f"{shown} is not empty and is not a dedsctl {_WHAT[kind]}; choose another --out")
    if found["kind"] != kind:
        raise UserError(
            f"{shown} holds a dedsctl {_WHAT[found['kind']]}, not a {_WHAT[kind]}; choose another --out"
        )
    if not force:
        hint = f"use --resume {shown} to continue it or --force" if kind == "run" else "use --force"
        raise UserError(f"{shown} already holds a {_SHORT[kind]}; {hint} to replace it")
    return "replace"


def check_claim(path: str | Path, kind: str = "run", force: bool = False) -> None:
    """Refuse now, before any work, what :func:`claim_new` would refuse later (nothing is created).

    Besides :func:`claim_new`'s rules: the nearest existing folder must be writable (a
    probe file is created and removed there) and a run to replace must not be in use.
    """
    from dedsctl.fileio import check_writable

    shown = Path(path)
    target = Path(os.path.abspath(shown))
    try:
        lst: os.stat_result | None = os.lstat(target)
    except (FileNotFoundError, NotADirectoryError):
        lst = None
    except OSError as err:
        raise os_error(err, shown, "cannot inspect") from None
    how = _judge(shown, target, lst, kind, force)
    check_writable(target / ".dedsctl-probe" if how != "new" else target)
    if how == "replace":
        lock_directory(target, shown).release()  # refused if another process holds it


def claim_new(
    path: str | Path, kind: str = "run", force: bool = False, files: dict[str, bytes] | None = None
) -> Path:
    """Make ``path`` a fresh, marked directory of ``kind`` holding ``files``, locked by this process.

    Returns ``path``.  See the module docstring for what is refused and how a forced
    replacement is swapped in.  Release the lock with :func:`release` when done.
    """
    shown = Path(path)
    target, lst = _target(shown)
    how = _judge(shown, target, lst, kind, force)
    _remove_stale(target)
    if how == "new":
        new, lock = _build_beside(target, kind, files)
        try:
            os.rename(new, target)
        except OSError as err:
            lock.release()
            shutil.rmtree(new, ignore_errors=True)
            if err.errno in (errno.EEXIST, errno.ENOTEMPTY):
                raise UserError(
                    f"{shown} was created by another process meanwhile; choose another --out"
                ) from None
            raise os_error(err, shown, "cannot create") from None
        hold(target, lock)
        return shown
    if how == "empty":
        lock = lock_directory(target, shown, create_only=True)
        try:
            if set(os.listdir(target)) != {LOCK}:
                raise UserError(
                    f"{shown} is not empty and is not a dedsctl {_WHAT[kind]}; choose another --out"
                )
            _populate(target, kind, files)
        except BaseException:
            lock.release()
            with contextlib.suppress(OSError):
                os.unlink(target / LOCK)
            raise
        hold(target, lock)
        return shown
    old_lock = lock_directory(target, shown)
    try:
        new, lock = _build_beside(target, kind, files)
        try:
            aside = _swap(new, target)
        except BaseException:
            lock.release()
            shutil.rmtree(new, ignore_errors=True)
            raise
    finally:
        old_lock.release()
    hold(target, lock)
    _remove_old(aside)
    return shown


def claim_existing(path: str | Path, kind: str = "run") -> Path:
    """Lock the existing dedsctl directory ``path`` for writing (``--resume``); refuse if another holds it.

    A run made before markers existed (a ``config.json`` of ``"kind": "learn"``) is accepted;
    the caller adds its marker with :func:`write_marker` once its checkpoint proved valid.
    """
    shown = Path(path)
    target = Path(os.path.realpath(shown))  # a link to a run is fine here: resuming removes nothing
    try:
        st = os.stat(target)
    except OSError as err:
        raise os_error(err, shown, "cannot open the run") from None
    if not stat.S_ISDIR(st.st_mode):
        raise UserError(f"{shown} is not a directory")
    found = read_marker(target)
    if found is None and not _legacy_run(target):
        raise UserError(f"{shown} is not a dedsctl {_WHAT[kind]} (it has no valid {MARKER})")
    if found is not None and found["kind"] != kind:
        raise UserError(f"{shown} holds a dedsctl {_WHAT[found['kind']]}, not a {_WHAT[kind]}")
    with contextlib.suppress(OSError):
        for entry in os.scandir(target):
            if entry.is_symlink():  # a run's files are its own: writing them must not reach elsewhere
                raise UserError(
                    f"{Path(shown) / entry.name} is a symbolic link; a run's files must be its own"
                )
    hold(target, lock_directory(target, shown))
    return shown


def has_marker(path: Path) -> bool:
    return read_marker(Path(path)) is not None


def _legacy_run(path: Path) -> bool:
    try:
        cfg = json.loads((path / LEGACY_CONFIG).read_bytes().decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(cfg, dict) and cfg.get("kind") == "learn"


def _populate(directory: Path, kind: str, files: dict[str, bytes] | None) -> None:
    # the marker first: if this process dies half-way, what it left is recognisably dedsctl's
    # (--force may replace it, a half-built sibling is cleaned up, --resume finds no checkpoint)
    write_marker(directory, kind)
    for name, data in (files or {}).items():
        if name not in (MARKER, LOCK):  # ours are written here (copied ones would replace the held lock)
            atomic_write_bytes(directory / name, data)


def _build_beside(target: Path, kind: str, files: dict[str, bytes] | None) -> tuple[Path, RunLock]:
    try:
        new = Path(tempfile.mkdtemp(prefix=f".{target.name}.dedsctl-new-", dir=target.parent))
    except OSError as err:
        raise os_error(err, target.parent, "cannot write in") from None
    try:
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(new, 0o777 & ~mask)
        lock = lock_directory(new, new)
    except BaseException:
        shutil.rmtree(new, ignore_errors=True)
        raise
    try:
        _populate(new, kind, files)
    except BaseException:
        lock.release()
        shutil.rmtree(new, ignore_errors=True)
        raise
    return new, lock


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically exchange two directory entries (Linux renameat2); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _swap(new: Path, target: Path) -> Path:
    """Put ``new`` at ``target``; return where the old directory went."""
    try:
        if _exchange(new, target):
            return new
        aside = Path(tempfile.mkdtemp(prefix=f".{target.name}.dedsctl-old-", dir=target.parent))
        os.rename(target, aside)  # onto the empty directory mkdtemp made
        try:
            os.rename(new, target)
        except OSError:
            os.rename(aside, target)
            raise
        return aside
    except OSError as err:
        raise os_error(err, target, "cannot replace") from None


def _remove_old(old: Path) -> None:
    """Remove the directory swapped out -- only if it is still a real, marked dedsctl directory."""
    try:
        st = os.lstat(old)
    except OSError:
        return
    if stat.S_ISDIR(st.st_mode) and read_marker(old) is not None:
        shutil.rmtree(old, ignore_errors=True)


def _remove_stale(target: Path) -> None:
    """Remove half-built replacements of ``target`` left by killed processes (marked, unlocked)."""
    prefix = f".{target.name}.dedsctl-new-"
    with contextlib.suppress(OSError):
        for entry in os.scandir(target.parent):
            if not entry.name.startswith(prefix) or not entry.is_dir(follow_symlinks=False):
                continue
            p = Path(entry.path)
            if read_marker(p) is None:
                continue
            try:
                lock = lock_directory(p, p)
            except UserError:
                continue  # another process is building it
            lock.release()
            shutil.rmtree(p, ignore_errors=True)
