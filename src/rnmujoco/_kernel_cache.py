"""Where numba caches the compiled kernels: a directory named by a hash of the package's sources.

numba invalidates a cached function when its own source file changes, but not when a function
it inlines from another module does (a loop kernel in one file calling the hydraulics of
another keeps the old hydraulics). Caching under a name that changes with any source file of
the package makes every edit recompile everything once, and never run a stale mix. The cache
lives in the package's ``__pycache__`` (or under ``$NUMBA_CACHE_DIR``, or ``~/.cache/rnmujoco``
where the package is not writable); the few newest versions are kept.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["configure", "source_hash", "arm_compile_note", "disarm_compile_note",
           "note_first_compile"]

KEEP = 3        # cache versions kept beside the current one


def source_hash(root: Path | None = None) -> str:
    """A hash of every Python source file of the package (path and content)."""
    root = Path(__file__).resolve().parent if root is None else root
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return True
    except OSError:
        return False


def configure() -> Path:
    """Point numba's cache at this source version's directory (before any kernel is
    decorated); returns it."""
    import numba
    root = Path(__file__).resolve().parent
    tag = f"numba-{source_hash(root)}"
    user = os.environ.get("NUMBA_CACHE_DIR")
    bases = [Path(user)] if user else [root / "__pycache__"]
    bases.append(Path.home() / ".cache" / "rnmujoco")
    for base in bases:
        target = base / tag
        if _writable(target):
            break
    numba.config.CACHE_DIR = str(target)
    old = sorted((p for p in base.glob("numba-*") if p.is_dir() and p != target),
                 key=lambda p: p.stat().st_mtime, reverse=True)
    for p in old[KEEP:]:
        shutil.rmtree(p, ignore_errors=True)
    return target


_COMPILE_NOTE = {"armed": False}


def arm_compile_note() -> None:
    """A command asks for the one-line "compiling" note: said by :func:`note_first_compile`
    when the first simulation is built, after the command has checked its input (a bad
    command line stays one line). The API never arms it: it prints nothing."""
    _COMPILE_NOTE["armed"] = True


def disarm_compile_note() -> None:
    """A command has ended: a note it armed but never said (its input was refused before a
    simulation was built) must not be said later by API calls in the same process."""
    _COMPILE_NOTE["armed"] = False


def note_first_compile() -> None:
    """Called where a simulation is built: once, if armed and the loop kernels are not cached
    yet, say that the first run compiles them (about a minute here)."""
    if not _COMPILE_NOTE["armed"]:
        return
    _COMPILE_NOTE["armed"] = False
    import sys

    import numba
    cache = Path(numba.config.CACHE_DIR)
    if not any(cache.rglob("core.run_ticks-*.nbi")):
        sys.stderr.write("rnmujoco: compiling the simulation kernels (first run only; numba "
                         "caches them, later runs start at once)...\n")
