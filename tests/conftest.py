"""Shared test fixtures.

Real data lives in ``../shared/data`` next to the repository (CI has it; a user's clone may not).
Tests that need it take the ``shared_data`` fixture and skip with a clear reason where it is
absent. ``GEOSENSE_SHARED_DATA`` overrides the location.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    env = os.environ.get("GEOSENSE_SHARED_DATA")
    return Path(env) if env else (REPO.parent / "shared" / "data")


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data``; skips the test when it is not there."""
    d = shared_data_dir()
    if not d.is_dir():
        pytest.skip(f"real data not available: {d} is absent (set GEOSENSE_SHARED_DATA)")
    return d


@pytest.fixture(scope="session")
def osm_dir(shared_data: Path) -> Path:
    return shared_data / "osm"


@pytest.fixture(scope="session")
def munich_map(osm_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    """The Munich Altstadt landmark map, built once per test session."""
    from geosense.maps import LandmarkMap
    from geosense.osm.build import build_map

    out = tmp_path_factory.mktemp("maps") / "munich"
    build_map(osm_dir / "munich_altstadt.osm.pbf").save(out)
    return LandmarkMap.load(out)


@pytest.fixture(scope="session")
def helsinki_map(osm_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    """The Helsinki landmark map, built once per test session."""
    from geosense.maps import LandmarkMap
    from geosense.osm.build import build_map

    out = tmp_path_factory.mktemp("maps") / "helsinki"
    build_map(osm_dir / "helsinki.osm.pbf").save(out)
    return LandmarkMap.load(out)
