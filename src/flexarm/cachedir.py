"""Where flexarm keeps what it compiles: one folder per user, outside the package.

``FLEXARM_CACHE_DIR`` sets it; the default follows the platform's convention
(``$XDG_CACHE_HOME/flexarm``, else ``~/.cache/flexarm``; ``%LOCALAPPDATA%\\flexarm`` on
Windows), so an installed, read-only package works. Numba's own cache goes to
``<cache>/numba`` unless ``NUMBA_CACHE_DIR`` is set. Deleting the folder is always safe:
the next run compiles again.
"""

from __future__ import annotations

import functools
import os
import sys

# ``import flexarm`` runs configure_numba_cache, which needs only os: the other modules are
# imported where they are used, to keep that import at a few milliseconds.


def cache_root():
    """The cache folder, a ``pathlib.Path`` (not created here)."""
    from pathlib import Path

    return Path(_root())


def _root() -> str:
    explicit = os.environ.get("FLEXARM_CACHE_DIR")
    if explicit:
        return os.path.expanduser(explicit)
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        return os.path.join(os.environ["LOCALAPPDATA"], "flexarm")
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "flexarm")


def configure_numba_cache() -> None:
    """Point numba's cache at ``<cache>/numba`` unless the user chose ``NUMBA_CACHE_DIR``.

    Called by ``import flexarm`` before numba is imported; if numba was imported first,
    its configuration is updated in place.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(_root(), "numba")
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]


@functools.cache
def sources_digest() -> str:
    """Hash of every flexarm source file (computed once per process, a few ms): what is
    derived from the sources and cached is keyed by it."""
    import hashlib
    from pathlib import Path

    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()


#: Versions of the sources whose cached files are kept besides the current one: a user who
#: switches between a few checkouts (or installs) does not recompile at every switch, and
#: editing the sources grows the cache by at most this many versions of each file.
KEEP_OTHER_VERSIONS = 2


def stale(paths, keep: int = KEEP_OTHER_VERSIONS) -> list:
    """The ``paths`` (cached files of other source versions) but the ``keep`` most recently
    written: what to delete. (Cached files are never rewritten, and reading them does not
    mark them: a mark would change the files numba's index checks.)"""
    def written(p):
        try:
            return p.stat().st_mtime
        except OSError:
            return 0.0
    return sorted(paths, key=written, reverse=True)[keep:]


def write_once(path, text: str) -> None:
    """Write ``path`` atomically unless it exists (concurrent writers write the same text)."""
    import tempfile

    if path.exists():
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def cached_json(name: str, compute):
    """``compute()`` (JSON-able), kept in ``<cache>/<name>-<sources digest>.json``; a cache
    that cannot be written (read-only home) only costs the recomputation."""
    import json

    path = cache_root() / f"{name}-{sources_digest()[:20]}.json"
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        pass
    value = compute()
    try:
        for old in stale(p for p in path.parent.glob(f"{name}-*.json") if p != path):  # other sources
            old.unlink(missing_ok=True)
        write_once(path, json.dumps(value))
    except OSError:
        pass
    return value
