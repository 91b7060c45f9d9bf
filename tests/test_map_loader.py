"""The map loader on anything a hand-edited or damaged ``meta.json`` can hold: it loads the map or
raises :class:`MapError` (one line naming the file), never anything else."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from geosense.errors import MapError
from geosense.geo import LocalFrame
from geosense.maps import LandmarkMap, read_meta

JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
LEAKED = re.compile(r"\b[A-Z]\w*Error\b|object has no attribute|object is not|unhashable")
"""Exception text that says nothing to a user about their file."""
META_KEYS = (
    "format", "version", "origin", "origin.lat", "origin.lon", "origin.max_extent_m", "bbox",
    "counts", "source", "built_at",
)  # fmt: skip
PROPERTY = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module")
def good_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small real map folder (three shops) written by :meth:`LandmarkMap.save`."""
    m = LandmarkMap.from_arrays(
        frame=LocalFrame(60.17, 24.94),
        ids=["node/1", "node/2", "node/3"],
        names=["Cafe Java", "Apteekki", "Kirja"],
        xy=np.array([[0.0, 10.0], [20.0, 10.0], [40.0, -10.0]]),
        facing_deg=np.array([180.0, 180.0, 0.0]),
        range_m=np.full(3, 40.0),
    )
    return m.save(tmp_path_factory.mktemp("maps") / "good")


@pytest.fixture
def scratch(good_map: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    dest = tmp_path_factory.mktemp("edited") / "map"
    shutil.copytree(good_map, dest)
    return dest


def _loads_or_map_error(folder: Path) -> None:
    try:
        m = LandmarkMap.load(folder)
    except MapError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg
        assert str(folder) in msg, f"the message names no file: {msg}"
        assert not LEAKED.search(msg), f"Python's own words leak into the message: {msg}"
    else:
        assert len(m) == 3


def test_the_good_map_loads(good_map):
    m = LandmarkMap.load(good_map)
    assert list(m.names) == ["Cafe Java", "Apteekki", "Kirja"]
    assert read_meta(good_map)["format"] == "geosense-map"


@PROPERTY
@given(data=st.binary(max_size=300))
def test_any_bytes_in_meta_json(scratch, data):
    (scratch / "meta.json").write_bytes(data)
    _loads_or_map_error(scratch)


@PROPERTY
@given(doc=JSON)
def test_any_json_in_meta_json(scratch, doc):
    (scratch / "meta.json").write_text(json.dumps(doc))
    _loads_or_map_error(scratch)


@PROPERTY
@given(
    path=st.sampled_from(META_KEYS),
    value=JSON,
)
def test_any_value_at_any_key_of_a_real_meta_json(good_map, scratch, path, value):
    meta = json.loads((good_map / "meta.json").read_text())
    *parents, key = path.split(".")
    d = meta
    for p in parents:
        d = d[p]
    d[key] = value
    (scratch / "meta.json").write_text(json.dumps(meta))
    _loads_or_map_error(scratch)


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_deep_nesting_is_a_map_error(scratch, depth):
    (scratch / "meta.json").write_text("[" * depth)
    with pytest.raises(MapError, match=r"meta\.json"):
        LandmarkMap.load(scratch)
