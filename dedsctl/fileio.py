"""Writing files so that nothing a user made is lost: atomic replace, no silent overwrite.

Shared by every room that writes user-visible files (figures, automata, run directories).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from dedsctl.errors import Position, UserError


def _file_mode() -> int:
    """0666 minus the umask: what ``open()`` would give (mkstemp's temporaries are 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_MODE = _file_mode()


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and ``os.replace``.

    A crash leaves either the old file or the new one, never half of either.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, _MODE)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def check_new(paths: Iterable[str | Path], force: bool) -> None:
    """Refuse to overwrite existing files unless ``force``."""
    if force:
        return
    for p in paths:
        if Path(p).exists():
            raise UserError("exists; pass --force to overwrite it", Position(str(p)))
