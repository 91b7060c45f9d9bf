"""Property tests of the observation-file parser: arbitrary JSON documents and arbitrary bytes
either parse or raise the project's InputError, never anything else; what parses is within
the documented bounds."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from geosense.errors import InputError
from geosense.signs.observations import (
    MAX_OBSERVATIONS,
    MAX_TEXT_CHARS,
    load_observations,
    parse_observations,
)

scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**500), max_value=10**500)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=20)
)
json_values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)
keys = st.sampled_from(["text", "bearing_deg", "confidence", "image", "count", "other"])
entries = st.dictionaries(keys, json_values, max_size=6) | json_values
documents = (
    st.fixed_dictionaries(
        {},
        optional={
            "observations": st.lists(entries, max_size=5) | json_values,
            "gps": st.dictionaries(st.sampled_from(["lat", "lon", "accuracy_m"]), json_values)
            | json_values,
            "n_images": json_values,
        },
    )
    | json_values
)
PROPERTY = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _check(obs) -> None:
    assert 1 <= len(obs.readings) <= MAX_OBSERVATIONS
    for r in obs.readings:
        assert isinstance(r.text, str) and len(r.text) <= MAX_TEXT_CHARS
        assert 0.0 <= r.bearing_deg < 360.0 and 0.0 <= r.confidence <= 1.0
        assert r.count >= 1
    if obs.gps is not None:
        assert math.isfinite(obs.gps.lat) and 0 < obs.gps.accuracy_m


@PROPERTY
@given(documents)
def test_any_json_document_parses_or_is_an_input_error(doc):
    try:
        obs = parse_observations(doc)
    except InputError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    _check(obs)


@PROPERTY
@given(st.binary(max_size=300) | documents.map(lambda d: json.dumps(d).encode()))
def test_any_file_content_loads_or_is_an_input_error(tmp_path_factory, content):
    p = tmp_path_factory.mktemp("obs") / "obs.json"
    p.write_bytes(content)
    try:
        obs = load_observations(p)
    except InputError as exc:
        assert "obs.json" in str(exc) and "\n" not in str(exc)
        return
    _check(obs)


@pytest.mark.parametrize(
    "doc",
    [
        {"observations": [{"text": "a", "bearing_deg": 10**400}]},
        {"observations": [{"text": "\ud800", "bearing_deg": 1.0}]},
        {"observations": [{"text": "a", "bearing_deg": 1.0}], "gps": {"lat": 1e400}},
        {"observations": [{"text": "a", "bearing_deg": 1.0, "image": 0}], "n_images": 10**400},
    ],
)
def test_known_holes_are_input_errors(doc):
    with pytest.raises(InputError):
        parse_observations(doc)
