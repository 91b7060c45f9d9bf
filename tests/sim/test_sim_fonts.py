"""The simulator's sign fonts: which faces drew a dataset, and a warning when some are missing
(a seed draws a face from the faces found, so fewer faces give another world)."""

from __future__ import annotations

import logging
import shutil

import pytest

from geosense.sim import fonts


@pytest.fixture
def two_faces(tmp_path, monkeypatch):
    """A font folder with two of the expected faces (copied from this machine's)."""
    have = {p.name: p for p in fonts.sign_fonts()}
    picked = [n for n in sorted(fonts.EXPECTED_FACES) if n in have][:2]
    if len(picked) < 2:
        pytest.skip("fewer than two of the expected sign fonts are installed")
    for n in picked:
        shutil.copy(have[n], tmp_path / n)
    monkeypatch.setenv("GEOSENSE_FONT_DIR", str(tmp_path))
    fonts.sign_fonts.cache_clear()
    yield picked
    fonts.sign_fonts.cache_clear()


def test_expected_faces_are_the_families_the_simulator_reads():
    assert len(fonts.EXPECTED_FACES) == 29
    assert all(fonts._FAMILIES.match(n) for n in fonts.EXPECTED_FACES)


def test_font_set_names_the_missing_faces_and_warns(two_faces, caplog):
    got = fonts.font_set()
    assert got["n_faces"] == 2 and len(got["id"]) == 12
    assert got["missing"] == sorted(fonts.EXPECTED_FACES - set(two_faces))
    with caplog.at_level(logging.WARNING, logger="geosense.sim.fonts"):
        fonts.warn_missing_fonts()
    assert "27 of the 29 sign fonts are missing" in caplog.text
    assert "fonts-liberation2" in caplog.text


def test_the_id_depends_on_the_faces(two_faces, monkeypatch):
    small = fonts.font_set()["id"]
    monkeypatch.delenv("GEOSENSE_FONT_DIR")
    fonts.sign_fonts.cache_clear()
    assert fonts.font_set()["id"] != small
