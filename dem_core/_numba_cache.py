"""Keep numba's on-disk cache of a package consistent with all its sources.

numba keeps a cached function's machine code until that function's own
source file changes.  The step loop inlines kernels from other files
(contact sub-models, geometry), so editing one of those would leave stale
code in the caller's cache.  :func:`drop_stale_caches` compares a digest of
every ``.py`` file of the package with the digest stored beside the cache
and, when they differ, empties the cache index of every cached function of
the package, so that each recompiles once.
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from ._files import write_bytes


def sources_digest(root: Path) -> str:
    """SHA-256 over the names and contents of the ``.py`` files under root."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _cached_functions(package: str) -> list:
    found = {}
    for name, mod in list(sys.modules.items()):
        if mod is None or not (name == package or name.startswith(package + ".")):
            continue
        for obj in vars(mod).values():
            cache = getattr(obj, "_cache", None)
            if hasattr(cache, "flush") and hasattr(cache, "_cache_path"):
                found[id(obj)] = obj
    return list(found.values())


def drop_stale_caches(package: str) -> bool:
    """Empty the numba caches of the (imported) ``package`` when any of its
    sources changed since the last call; returns whether it did.  A cache
    directory that cannot be written is left alone (numba then does not
    cache there either)."""
    functions = _cached_functions(package)
    if not functions:
        return False
    digest = sources_digest(Path(sys.modules[package].__file__).parent)
    stamp = Path(functions[0]._cache._cache_path) / f"{package}-sources.sha256"
    try:
        if stamp.read_bytes() == digest.encode():
            return False
    except OSError:
        pass
    try:
        for fn in functions:
            fn._cache.flush()
        write_bytes(stamp, digest.encode())
    except OSError:
        pass
    return True
