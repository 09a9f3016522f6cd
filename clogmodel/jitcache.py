"""Whether numba's on-disk cache already holds a set of kernels, and the one line a
run prints before they compile.

numba compiles a ``@njit(cache=True)`` function on its first call and keeps the
machine code in its cache (``<package>/__pycache__/*.nbi, *.nbc``, or under
``NUMBA_CACHE_DIR``); later processes load it in milliseconds. The first call after
an install, an upgrade of numba or an edit of the kernel's file compiles instead: the
reduced model's kernels take ~20-30 s, the DEM's ~1-3 min, and nothing else says so.
:func:`say_if_compiling` looks at the cache index of the entry points a run will call
(:func:`is_cached`: an index written for the current source file, with at least one
compiled signature) and prints one line to stderr when they are not there. It says so
once per process and kind of kernel, and only when a compile is due.
"""
from __future__ import annotations

import sys
import threading

__all__ = ["is_cached", "say_if_compiling", "cache_location", "invalidate_stale"]

_SAID: set[str] = set()
_LOCK = threading.Lock()


def _cache_file(dispatcher):
    cache = getattr(dispatcher, "_cache", None)
    return getattr(cache, "_cache_file", None)


def is_cached(dispatchers) -> bool:
    """True when every dispatcher is compiled in this process already or has a cache
    index, valid for its source file as it is now, with a compiled signature (False
    when any would compile on its first call). A dispatcher without an on-disk cache
    (``cache=False``) does not count."""
    for d in dispatchers:
        if getattr(d, "overloads", None):
            continue                      # compiled (or loaded) in this process
        cf = _cache_file(d)
        if cf is None:
            continue
        try:
            # {} when there is no index, or one of another source stamp or numba
            if not cf._load_index():
                return False
        except Exception:                 # an unreadable index is recompiled, too
            return False
    return True


def cache_location(dispatchers) -> str | None:
    """The cache directory of the first dispatcher that has one (for the message)."""
    for d in dispatchers:
        cf = _cache_file(d)
        path = getattr(cf, "_cache_path", None)
        if path:
            return str(path)
    return None


def say_if_compiling(kind: str, dispatchers, expected: str, prefix: str,
                     file=None) -> bool:
    """Print one line to stderr (``file``) if ``dispatchers`` are not in numba's cache,
    before the caller's first call compiles them: ``PREFIX: compiling KIND (numba,
    first use after an install or an edit: ~EXPECTED, once; ...)``, KIND e.g. "the
    DEM's kernels". Returns whether it printed. The
    first call per ``kind`` in a process decides; later ones return False at once."""
    with _LOCK:
        if kind in _SAID:
            return False
        _SAID.add(kind)
    dispatchers = list(dispatchers)
    if is_cached(dispatchers):
        return False
    where = cache_location(dispatchers)
    print(f"{prefix}: compiling {kind} (numba, first use after an install or an edit: "
          f"~{expected}, once; later runs load them from the cache"
          + (f" in {where}" if where else "") + ")",
          file=file if file is not None else sys.stderr, flush=True)
    return True


def _forget() -> None:
    """Tests: let the next :func:`say_if_compiling` decide again."""
    with _LOCK:
        _SAID.clear()


def invalidate_stale(module, sources, group: str) -> bool:
    """Drop numba's cached machine code of every ``@njit(cache=True)`` function defined
    in the files ``sources`` (paths, the group's modules, imported or not) when any of
    them changed since it was cached. numba checks a cached function against its own
    file only: a kernel that inlines or calls a function of another module (a pair law,
    a per-grain piece) would load its old machine code after that module was edited, and
    run the old law. One stamp, the sha256 of all the group's sources, is kept beside the
    cache as ``<group>.sources.stamp``; when it differs, the cache indexes of the group's
    files (``<file stem>.*.nbi``) are removed (numba then compiles each function again
    on its first call, and writes it anew) and the stamp rewritten. ``module``: the
    imported module that calls it (its functions' cache tells where the cache is; all
    the group's files must sit in its directory). Call it once per group, on the import
    of the module whose kernels call the others, before any of them runs. Returns whether
    it dropped anything; a cache that cannot be read or written is left to numba."""
    import hashlib
    import os
    from pathlib import Path

    from numba.core.dispatcher import Dispatcher
    files = [cf for cf in (_cache_file(d) for d in vars(module).values()
                           if isinstance(d, Dispatcher)) if cf is not None]
    where = getattr(files[0], "_cache_path", None) if files else None
    if not where:
        return False
    where = Path(where)
    h = hashlib.sha256()
    stems = []
    for src in sorted(Path(p) for p in sources):
        try:
            h.update(src.name.encode() + b"\0" + src.read_bytes())
        except OSError:
            return False
        stems.append(src.stem)
    stamp = h.hexdigest()
    stamp_file = where / f"{group}.sources.stamp"
    try:
        if stamp_file.read_text() == stamp:
            return False
    except OSError:
        pass
    dropped = False
    for stem in stems:
        for index in where.glob(f"{stem}.*.nbi"):
            try:
                os.remove(index)
                dropped = True
            except OSError:
                pass
    try:
        where.mkdir(parents=True, exist_ok=True)
        tmp = stamp_file.with_name(f".{stamp_file.name}.{os.getpid()}")
        tmp.write_text(stamp)
        os.replace(tmp, stamp_file)
    except OSError:
        pass
    return dropped
