"""Import modules a command needs later in a background thread while it simulates.

The simulation kernels release the GIL (numba ``nogil``), so on a second core the imports of,
say, python-control and matplotlib (1-3 s) cost no wall time. Safe with Python's per-module
import locks: the thread imports only third-party packages the command's own thread does not
import until later, and a later ``import`` of one still loading waits for it.
"""

from __future__ import annotations

import importlib
import threading

__all__ = ["preload", "wait_preloaded"]

_STARTED: list[threading.Thread] = []


def _import_all(names) -> None:
    for name in names:
        try:
            importlib.import_module(name)
        except Exception:        # the command's own import reports it, in its own thread
            return


def preload(*names: str) -> threading.Thread:
    """Start importing ``names`` in a daemon thread (an interrupt never waits for it)."""
    t = threading.Thread(target=_import_all, args=(names,), name="rnmujoco-preload",
                         daemon=True)
    t.start()
    _STARTED.append(t)
    return t


def wait_preloaded() -> None:
    """Wait for every preload started (before forking: a child must not inherit an import
    lock held by a thread that does not exist in it)."""
    while _STARTED:
        _STARTED.pop().join()
