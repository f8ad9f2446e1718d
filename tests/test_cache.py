"""The cache on disk of the command line's default gains (smartbeam._cache): a hit gives
the object the computation gave, to the bit, and its warnings; another key, a damaged
entry or the cache turned off compute afresh."""

import json
import os
import time
import warnings

import pytest

from smartbeam import ArmParameters, _cache, _json
from smartbeam.studies.runner import design_digest


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv(_cache.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


def _counting(value, message="careful"):
    calls = []

    def compute():
        calls.append(1)
        warnings.warn(message, UserWarning, stacklevel=2)
        return value

    return compute, calls


def test_a_hit_gives_the_result_and_the_warnings_again(folder):
    compute, calls = _counting({"x": [1.0, 0.1 + 0.2]})
    for _ in range(2):
        with pytest.warns(UserWarning, match="careful"):
            assert _cache.cached("test", (1, 2.5), compute) == {"x": [1.0, 0.1 + 0.2]}
    assert len(calls) == 1 and len(list(folder.iterdir())) == 1


def test_another_key_a_damaged_entry_or_off_compute_afresh(folder, monkeypatch):
    compute, calls = _counting(3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _cache.cached("test", "a", compute)
        _cache.cached("test", "b", compute)  # another key
        assert len(calls) == 2
        for path in folder.iterdir():  # damaged entries: computed and rewritten
            path.write_bytes(b"not a pickle")
        assert _cache.cached("test", "a", compute) == 3.0 and len(calls) == 3
        assert _cache.cached("test", "a", compute) == 3.0 and len(calls) == 3
        monkeypatch.setenv(_cache.CACHE_ENV, "off")
        assert _cache.cache_folder() is None
        _cache.cached("test", "a", compute)
        assert len(calls) == 4


def test_the_cached_default_gains_are_the_design(folder):
    """The command line's default gains through the cache: the entry read back is the
    design it stored, to the bit (every number of its document, solver reports included,
    and the digest a study records)."""
    from smartbeam.cli import _default_gains

    params = ArmParameters.paper()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fresh = _default_gains(params, 3)
        assert len(list(folder.iterdir())) == 1  # the entry written
        again = _default_gains(params, 3)
    assert again is not fresh
    assert design_digest(again) == design_digest(fresh)
    text = [json.dumps(_json.encode(d.to_dict()), sort_keys=True) for d in (fresh, again)]
    assert text[0] == text[1]
    assert again.fast_feedback.n_modes == 3


def test_no_home_directory_or_a_relative_xdg_folder_is_no_cache_in_the_cwd(monkeypatch,
                                                                          tmp_path):
    """Without $SMARTBEAM_CACHE_DIR: a relative $XDG_CACHE_HOME is ignored (the XDG
    rule) and an unresolvable home ('~' left as it is) turns the cache off instead of
    writing a '~' folder into the working directory."""
    monkeypatch.delenv(_cache.CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert _cache.cache_folder() == tmp_path / ".cache" / "smartbeam"
    monkeypatch.setattr(_cache.os.path, "expanduser", lambda path: path)
    assert _cache.cache_folder() is None
    monkeypatch.chdir(tmp_path)
    compute, _ = _counting(1.0)
    with pytest.warns(UserWarning, match="careful"):
        assert _cache.cached("test", "a", compute) == 1.0
    assert list(tmp_path.iterdir()) == []


def test_an_entry_path_taken_by_a_folder_computes_each_time(folder):
    compute, calls = _counting(2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _cache.cached("test", "a", compute)
        (entry,) = folder.iterdir()
        entry.unlink()
        entry.mkdir()  # neither readable nor writable as an entry
        assert _cache.cached("test", "a", compute) == 2.0
        assert _cache.cached("test", "a", compute) == 2.0
    assert len(calls) == 3 and entry.is_dir()


def _quiet(kind, key, compute):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _cache.cached(kind, key, compute)


def test_the_folder_keeps_the_most_recently_used_entries(folder, monkeypatch):
    """With room for 3 entries, a fourth removes the least recently used one (a hit is a
    use): that key is computed again, the kept ones are not; other files stay."""
    monkeypatch.setattr(_cache, "MAX_ENTRIES", 3)
    compute, calls = _counting(1.0)
    for key in "abc":
        _quiet("test", key, compute)
    (folder / "notes.txt").write_text("not an entry")
    _quiet("test", "a", compute)  # a hit: now b is the least recently used
    assert len(calls) == 3
    _quiet("test", "d", compute)
    entries = sorted(p for p in folder.iterdir() if p.suffix == ".pickle")
    assert len(entries) == 3 and (folder / "notes.txt").read_text() == "not an entry"
    for key in "acd":  # kept: no computation
        _quiet("test", key, compute)
    assert len(calls) == 4
    _quiet("test", "b", compute)  # removed: computed again
    assert len(calls) == 5
    assert len([p for p in folder.iterdir() if p.suffix == ".pickle"]) == 3


def test_prune_removes_stale_temporary_files_only(folder):
    """A write that never finished leaves a temporary file: removed once it is older
    than STALE_TEMP_AGE, kept while it may be another process's write in progress; a
    folder with an entry's name and a missing folder are left alone."""
    compute, _ = _counting(1.0)
    _quiet("test", "a", compute)
    (entry,) = folder.iterdir()
    old, fresh = (folder / f".{entry.name}.{pid}.7f00.tmp" for pid in (11, 12))
    for path in (old, fresh):
        path.write_bytes(b"partial")
    age = int((_cache.STALE_TEMP_AGE + 60) * 1e9)
    os.utime(old, ns=(time.time_ns() - age,) * 2)
    (folder / ("test-" + "0" * 40 + ".pickle")).mkdir()
    assert _cache.prune(folder, keep=5) == 1
    assert not old.exists() and fresh.exists() and entry.exists()
    assert _cache.prune(folder, keep=0) == 1 and not entry.exists()
    assert (folder / ("test-" + "0" * 40 + ".pickle")).is_dir()
    assert _cache.prune(folder / "missing") == 0
    with pytest.raises(ValueError, match="keep must be an integer >= 0"):
        _cache.prune(folder, keep=-1)


def _writer(index, keys):
    for key in keys:
        assert _quiet("test", (index, key), lambda key=key: key) == key


def test_processes_sharing_the_folder_keep_it_bounded(folder, monkeypatch):
    """Four processes writing and pruning one folder at once: none fails, each gets its
    results, and the folder ends with at most MAX_ENTRIES entries and no temporary
    file."""
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("needs the fork start method (the children share the patched limit)")
    monkeypatch.setattr(_cache, "MAX_ENTRIES", 4)
    context = multiprocessing.get_context("fork")
    procs = [context.Process(target=_writer, args=(i, range(12))) for i in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    names = [p.name for p in folder.iterdir()]
    assert 1 <= len(names) <= 4 and all(n.endswith(".pickle") for n in names), names
