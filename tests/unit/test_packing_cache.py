"""A placement is read back from the user's cache, whatever the cache holds: a damaged file
is placed again and replaced, a cache that cannot be written leaves the placement as it is."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dem_orch import packing
from dem_orch.mixes import SizeDistribution
from dem_orch.packing import Column, place

COLUMN = Column(((0.0, 0.06, 0.04, 0.04),))
PSD = SizeDistribution((0.008, 0.012), (0.5, 0.5))
SOLID = 2.0e-5   # m³: some 40 grains


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path / "dem_orch" / "packings"


def _same(a, b):
    return np.array_equal(a.positions, b.positions) and np.array_equal(a.radii, b.radii)


def test_a_second_placement_is_read_back_and_equal(cache, monkeypatch):
    first = place(COLUMN, PSD, SOLID, 3)
    (kept,) = cache.glob("*.npz")

    def fail(*args):
        raise AssertionError("placed again instead of read back")
    monkeypatch.setattr(packing, "_place", fail)
    assert _same(place(COLUMN, PSD, SOLID, 3), first)
    assert kept.exists()


def test_another_seed_or_volume_is_another_placement(cache):
    a = place(COLUMN, PSD, SOLID, 3)
    assert not _same(place(COLUMN, PSD, SOLID, 4), a)
    assert len(place(COLUMN, PSD, 0.5 * SOLID, 3).radii) < len(a.radii)
    assert len(list(cache.glob("*.npz"))) == 3


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(damage=st.one_of(st.binary(max_size=200),
                        st.integers(min_value=0, max_value=2000).map(lambda n: ("cut", n))))
def test_a_damaged_cache_file_is_placed_again(cache, damage):
    fresh = place(COLUMN, PSD, SOLID, 5)
    (path,) = [p for p in cache.glob("*.npz")
               if _same(packing.Packing(**_load(p), psd=PSD), fresh)]
    raw = path.read_bytes()
    path.write_bytes(raw[:damage[1]] if isinstance(damage, tuple) else damage)
    assert _same(place(COLUMN, PSD, SOLID, 5), fresh)
    assert _same(packing.Packing(**_load(path), psd=PSD), fresh)


def _load(path):
    with np.load(path) as f:
        return {"positions": f["positions"], "radii": f["radii"]}


@pytest.mark.parametrize("positions, radii", [
    (np.zeros((2, 2)), np.full(5, 0.004)),                # shapes that do not match
    (np.full((5, 3), np.nan), np.full(5, 0.004)),         # not finite
    (np.zeros((5, 3)), np.zeros(5)),                      # no size
], ids=["shape", "nan", "zero radius"])
def test_wrong_arrays_in_a_cache_file_are_placed_again(cache, positions, radii):
    fresh = place(COLUMN, PSD, SOLID, 6)
    (path,) = cache.glob("*.npz")
    np.savez(path.with_suffix(""), positions=positions, radii=radii)
    assert _same(place(COLUMN, PSD, SOLID, 6), fresh)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_a_read_only_cache_leaves_the_placement_as_it_is(cache):
    fresh = place(COLUMN, PSD, SOLID, 7)
    for p in cache.glob("*.npz"):
        p.unlink()
    cache.chmod(0o500)
    try:
        assert _same(place(COLUMN, PSD, SOLID, 7), fresh)
        assert not list(cache.glob("*"))
    finally:
        cache.chmod(0o700)


def test_a_cache_path_that_is_a_file_leaves_the_placement_as_it_is(tmp_path, monkeypatch):
    blocker = tmp_path / "dem_orch"
    blocker.write_text("not a directory")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    a = place(COLUMN, PSD, SOLID, 8)
    assert _same(place(COLUMN, PSD, SOLID, 8), a)
    assert blocker.read_text() == "not a directory"
