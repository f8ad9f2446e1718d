"""A cache on disk of results that take long to compute and never change for the same
inputs and code: the command line's default gains (a design takes longer than the rest of
a short study's start-up, and a user runs the same command again and again).

An entry is keyed on its inputs (their ``repr``: exact for floats), on every source file
of the installed smartbeam package and on the versions of the libraries the computation
uses, so that a changed input, a changed smartbeam or an upgraded solver computes afresh.
It holds the result and the warnings the computation gave, which a hit gives again.
Entries are written atomically; an entry that cannot be read or is of another format or
key is computed afresh (and rewritten).

The folder stays bounded: after each write, :func:`prune` keeps the :data:`MAX_ENTRIES`
most recently used entries (a hit counts as a use) and removes the rest, and removes the
temporary files of writes that never finished (a killed process) once they are
:data:`STALE_TEMP_AGE` old. It touches only file names of this cache's own pattern, so
other files in the folder stay. Several processes may share the folder: a file another
process removed first is skipped, and an entry removed under a reader is computed afresh.

The folder is ``$SMARTBEAM_CACHE_DIR``, else ``$XDG_CACHE_HOME/smartbeam``, else
``~/.cache/smartbeam`` (a relative ``$XDG_CACHE_HOME`` is ignored; without a home
directory there is no cache); ``SMARTBEAM_CACHE_DIR=off`` (or empty) turns the cache off.
The entries are pickles: only this user's own folder is read.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import pickle
import re
import sys
import time
import warnings
from pathlib import Path

from . import _files, _validate
from .exceptions import FileKindError

__all__ = ["CACHE_ENV", "FORMAT", "MAX_ENTRIES", "STALE_TEMP_AGE", "cache_folder", "cached",
           "prune"]

#: The environment variable naming the cache folder (``off`` or empty: no cache).
CACHE_ENV = "SMARTBEAM_CACHE_DIR"
#: The format of an entry.
FORMAT = {"name": "smartbeam-cache", "version": 1}
#: Entries the folder keeps (the most recently used; :func:`prune`).
MAX_ENTRIES = 32
#: Age [s] from which a temporary file of an unfinished write is removed (:func:`prune`).
STALE_TEMP_AGE = 3600.0
# the names of an entry and of the temporary file of its write (smartbeam._files)
_ENTRY = re.compile(r"[A-Za-z0-9-]+-[0-9a-f]{40}\.pickle")
_TEMP = re.compile(r"\.[A-Za-z0-9-]+-[0-9a-f]{40}\.pickle\.[0-9]+\.[0-9a-f]+\.tmp")
# the libraries whose versions key every entry
_LIBRARIES = ("numpy", "scipy", "control", "cvxpy", "clarabel")


def cache_folder():
    """The cache folder (a :class:`~pathlib.Path`), or None when the cache is off.

    Examples
    --------
    >>> folder = cache_folder()
    >>> folder is None or folder.name != ""
    True
    """
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        value = value.strip()
        return None if value in ("", "off") else Path(value)
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):  # unset or relative: ignored (the XDG rule)
        base = os.path.join(os.path.expanduser("~"), ".cache")
    if not os.path.isabs(base):  # no home directory: no cache (not one in the cwd)
        return None
    return Path(base) / "smartbeam"


@functools.cache
def _code_digest():
    """sha256 of smartbeam's source files and the libraries' versions."""
    digest = hashlib.sha256(sys.version.encode())
    for name in _LIBRARIES:
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover - environment
            version = "missing"
        digest.update(f"{name}={version};".encode())
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def cached(kind, key, compute):
    """``compute()``, or the result it gave before for the same ``kind``, ``key`` (any
    object whose ``repr`` names the inputs exactly) and code.

    The warnings ``compute`` gives are recorded with the result and given again (through
    :func:`warnings.warn`) on a hit, and after a fresh computation too, so that either
    way the caller sees the same warnings.

    Parameters
    ----------
    kind : str
        What the entry is (a file name part: letters, digits, ``-``).
    key : object
        The inputs.
    compute : callable
        Computes the result (picklable) from nothing.

    Returns
    -------
    object
        What ``compute()`` returned, now or for an earlier call with the same key.
    """
    folder = cache_folder()
    if folder is None:
        return compute()
    text = repr((kind, key, _code_digest()))
    path = folder / f"{kind}-{hashlib.sha256(text.encode()).hexdigest()[:40]}.pickle"
    entry = _read(path, text)
    if entry is not None:
        _touch(path)  # a use: the entry is the newest for prune
    else:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = compute()
        entry = {"format": FORMAT, "key": text, "result": result,
                 "warnings": [(w.category, str(w.message)) for w in caught]}
        try:
            folder.mkdir(parents=True, exist_ok=True)
            _files.write_bytes(path, pickle.dumps(entry, protocol=pickle.HIGHEST_PROTOCOL))
        except (OSError, FileKindError, pickle.PicklingError, TypeError, AttributeError):
            pass  # no cache on this machine (read-only, full): computed each time
        else:
            _touch(path)
            prune(folder)
    for category, message in entry["warnings"]:
        warnings.warn(message, category, stacklevel=3)
    return entry["result"]


def prune(folder, keep=None):
    """Remove all but the ``keep`` most recently used entries of the cache folder
    ``folder``, and the temporary files of unfinished writes older than
    :data:`STALE_TEMP_AGE`.

    Only files named as this cache names its entries and their temporary files are
    removed. Safe while other processes use the folder: a file that another process
    removed first, or that cannot be removed, is skipped.

    Parameters
    ----------
    folder : path-like
        The cache folder (a missing one holds nothing).
    keep : int, optional
        Entries to keep (default :data:`MAX_ENTRIES`), at least 0.

    Returns
    -------
    int
        The number of files removed.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     for i, name in enumerate(["design-" + "a" * 40, "design-" + "b" * 40]):
    ...         p = pathlib.Path(tmp) / f"{name}.pickle"
    ...         _ = p.write_bytes(b"")
    ...         os.utime(p, ns=(i, i))
    ...     _ = (pathlib.Path(tmp) / "notes.txt").write_text("kept")
    ...     removed = prune(tmp, keep=1)
    ...     removed, sorted(q.name[:8] for q in pathlib.Path(tmp).iterdir())
    (1, ['design-b', 'notes.tx'])
    """
    keep = _validate.integer("keep", MAX_ENTRIES if keep is None else keep, low=0)
    try:
        with os.scandir(folder) as it:
            found = list(it)
    except OSError:  # missing or unreadable: nothing to prune
        return 0
    entries, stale = [], []
    oldest_temp = time.time() - STALE_TEMP_AGE
    for item in found:
        is_entry, is_temp = _ENTRY.fullmatch(item.name), _TEMP.fullmatch(item.name)
        if not (is_entry or is_temp):
            continue
        try:
            if not item.is_file(follow_symlinks=False):
                continue
            mtime_ns = item.stat(follow_symlinks=False).st_mtime_ns
        except OSError:  # removed meanwhile
            continue
        if is_entry:
            entries.append((mtime_ns, item.name, item.path))
        elif mtime_ns < oldest_temp * 1e9:
            stale.append(item.path)
    entries.sort(reverse=True)  # newest first (the name breaks a tie, the same everywhere)
    removed = 0
    for path in [p for *_, p in entries[keep:]] + stale:
        try:
            os.unlink(path)
            removed += 1
        except OSError:  # another process removed it first, or it cannot be removed
            pass
    return removed


def _touch(path):
    """Mark the entry at ``path`` used now (its modification time, to the nanosecond:
    the file system's own clock may be coarser than the uses)."""
    now = time.time_ns()
    try:
        os.utime(path, ns=(now, now))
    except OSError:  # removed by another process, or a read-only folder
        pass


def _read(path, text):
    """The entry at ``path`` if it is one of this format and key, else None."""
    try:
        with open(path, "rb") as fh:
            entry = pickle.load(fh)
    except Exception:  # missing, unreadable, truncated, of another version: compute
        return None
    if not isinstance(entry, dict) or entry.get("format") != FORMAT or \
            entry.get("key") != text:
        return None
    return entry
