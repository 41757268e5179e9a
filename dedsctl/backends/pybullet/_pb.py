"""Import pybullet without its C-level "pybullet build time" banner on stdout.

The banner is written with printf by the extension on import; it would corrupt the
one-object-per-line output of ``dedsctl simulate --json``.  File descriptor 1 is
pointed at /dev/null for the duration of the import only.
"""

from __future__ import annotations

import os
import sys


def _c_fflush() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _quiet_import():  # type: ignore[no-untyped-def]
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        import pybullet

        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        import pybullet

        _c_fflush()  # the banner sits in C's stdio buffer: flush it into /dev/null
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
    return pybullet


pb = _quiet_import()
