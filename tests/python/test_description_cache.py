"""The parsed model description kept in the user's cache folder
(:func:`gearsim.fmu.read_description_cached`): what it loads is what fmpy parses; an entry that
does not load is parsed again and rewritten; a folder that is not the user's own, or
``GEARSIM_CACHE=0``, is not used; old entries are removed."""

from __future__ import annotations

import os

import pytest
from fmpy import read_model_description

from gearfmu import fmu_path

from gearsim import fmu as fmu_mod

FIELDS = ("name", "valueReference", "type", "causality", "variability", "initial", "start",
          "min", "max", "unit", "description")


def _table(md):
    return [tuple(getattr(v, f) for f in FIELDS) for v in md.modelVariables]


def _entries(folder):
    return sorted(folder.glob("description-*.pickle"))


def test_a_cached_description_is_the_parsed_one(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("GEARSIM_CACHE", str(folder))
    want = read_model_description(str(fmu_path()))
    first = fmu_mod.read_description_cached(fmu_path())
    (entry,) = _entries(folder)
    assert oct(folder.stat().st_mode & 0o777) == oct(0o700)
    second = fmu_mod.read_description_cached(fmu_path())
    assert second is not first  # loaded, not this process's object
    for md in (first, second):
        assert _table(md) == _table(want)
        assert md.guid == want.guid
        assert md.coSimulation.modelIdentifier == want.coSimulation.modelIdentifier
        assert [u.variable.name for u in md.outputs] == [u.variable.name for u in want.outputs]
    # A damaged entry is parsed again and written anew.
    entry.write_bytes(entry.read_bytes()[:1000])
    again = fmu_mod.read_description_cached(fmu_path())
    assert _table(again) == _table(want)
    assert entry.stat().st_size > 1000


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX permissions")
def test_a_folder_others_can_write_is_not_used(tmp_path, monkeypatch):
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o777)
    monkeypatch.setenv("GEARSIM_CACHE", str(folder))
    assert fmu_mod.cache_dir() is None
    assert _table(fmu_mod.read_description_cached(fmu_path())) == \
        _table(read_model_description(str(fmu_path())))
    assert _entries(folder) == []
    for off in ("0", "off"):
        monkeypatch.setenv("GEARSIM_CACHE", off)
        assert fmu_mod.cache_dir() is None


def test_only_the_newest_entries_are_kept(tmp_path):
    for i in range(12):
        f = tmp_path / f"description-{i:02d}.pickle"
        f.write_bytes(b"x")
        os.utime(f, ns=(10**18 + i, 10**18 + i))
    fmu_mod._trim_cache(tmp_path, "description-*.pickle", 8)
    assert [f.name for f in _entries(tmp_path)] == \
        [f"description-{i:02d}.pickle" for i in range(4, 12)]
