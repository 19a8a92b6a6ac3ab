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
    """Point numba's cache at ``<cache>/numba`` unless the user chose ``NUMBA_CACHE_DIR``,
    and key numba's cache of flexarm's functions by :func:`source_stamp`.

    Called by ``import flexarm`` before numba is imported; if numba was imported first,
    its configuration is updated in place.
    """
    caching = sys.modules.get("numba.core.caching")
    if caching is not None:
        _stamp_flexarm_sources(caching)
    elif not any(isinstance(f, _AfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterImport("numba.core.caching", _stamp_flexarm_sources))
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    os.environ["NUMBA_CACHE_DIR"] = os.path.join(_root(), "numba")
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]


_PACKAGE = os.path.dirname(os.path.abspath(__file__))


@functools.cache
def source_stamp(path, package=_PACKAGE) -> bytes:
    """Digest of flexarm source file ``path`` and of every flexarm module it imports,
    transitively (read from its import lines, lazy ones included); once per process.

    Numba keys its cache of a function by its own file alone, so a function whose callee in
    another module changed (a kernel reading a path table whose layout changed) was loaded
    compiled against the old callee. Keyed by this stamp, it is compiled anew.
    """
    import hashlib

    todo, seen = [os.path.abspath(path)], set()
    while todo:
        file = todo.pop()
        if file not in seen and os.path.isfile(file):
            seen.add(file)
            todo += _imported_files(file, package)
    h = hashlib.sha256()
    for file in sorted(seen):
        h.update(os.path.relpath(file, package).encode() + b"\0" + _read(file))
    return h.digest()


@functools.cache
def _read(file: str) -> bytes:
    with open(file, "rb") as fh:
        return fh.read()


@functools.cache
def _imported_files(file: str, package: str) -> list[str]:
    """The files a flexarm import line of ``file`` may load (module, package, submodules)."""
    import re

    found = []
    for module, names in re.findall(rb"^\s*(?:from|import)\s+(flexarm(?:\.\w+)*)"
                                    rb"(?:\s+import\s+(\([^)]*\)|[\w ,]+))?", _read(file), re.M):
        base = os.path.join(os.path.dirname(package), *module.decode().split("."))
        found += [base + ".py", os.path.join(base, "__init__.py")]
        found += [os.path.join(base, n.decode() + ".py") for n in re.findall(rb"\w+", names)]
    return found


def _stamp_flexarm_sources(caching) -> None:
    """numba's source stamp, but :func:`source_stamp` for the files of the flexarm package
    (and the kernel modules generated in the cache folder, which import flexarm's)."""
    mixin = caching._SourceFileBackedLocatorMixin
    if getattr(mixin.get_source_stamp, "flexarm", False):
        return
    numba_stamp = mixin.get_source_stamp

    def get_source_stamp(self):
        path = os.path.abspath(self._py_file)
        if path.startswith((_PACKAGE + os.sep, os.path.join(_root(), "kernels") + os.sep)):
            return source_stamp(path)
        return numba_stamp(self)

    get_source_stamp.flexarm = True
    mixin.get_source_stamp = get_source_stamp


class _AfterImport:
    """A ``sys.meta_path`` entry that runs ``patch(module)`` once module ``name`` is loaded
    (so that ``import flexarm`` does not import numba)."""

    def __init__(self, name: str, patch):
        self.name, self.patch = name, patch

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_and_patch(module):
            exec_module(module)
            self.patch(module)

        spec.loader.exec_module = exec_and_patch
        return spec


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
