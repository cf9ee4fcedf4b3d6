"""Test configuration: single-threaded BLAS, as the command line uses (granular_dating.cli)."""

import os

import pytest

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")


@pytest.fixture
def coarse_expansion_table(monkeypatch, tmp_path):
    """The expanding table on a coarse grid (9 x 17 x 65 nodes, built and certified in a few
    seconds into a private cache), so that the default suite exercises the expanding table's
    machinery without the minute-long build of the production grid (tested under ``slow``)."""
    from granular_dating.kinetics import expansion_table as et

    for name, value in (("N_DELTA", 9), ("N_SE", 17), ("N_XI", 65), ("N_CHECK_INSIDE", 2),
                        ("N_CHECK_FACE", 1)):
        monkeypatch.setattr(et, name, value)
    monkeypatch.setenv("GRANULAR_DATING_CACHE", str(tmp_path / "coarse-cache"))
    et.load.cache_clear()
    yield et
    et.load.cache_clear()


@pytest.fixture(scope="module")
def private_cache(tmp_path_factory):
    """One private cache for a module's mixture tables (built there, shared by its tests)."""
    path = tmp_path_factory.mktemp("mixture-cache")
    from granular_dating.inference import mixturefit

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GRANULAR_DATING_CACHE", str(path))
        mixturefit._TABLES.clear()
        yield path
    mixturefit._TABLES.clear()
