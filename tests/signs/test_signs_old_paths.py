"""Old import paths still work for one release, say where the name moved, and give the very
object of the new path."""

from __future__ import annotations

import importlib

import pytest

MOVED = [
    ("geosense.signs.spotting", "spot", "geosense.spotting.pipeline"),
    ("geosense.signs.spotting", "SpottingConfig", "geosense.spotting.config"),
    ("geosense.signs.spotting", "get_engine", "geosense.spotting.engines"),
    ("geosense.signs.spotting", "Word", "geosense.spotting.types"),
    ("geosense.signs.spotting", "clean_text", "geosense.spotting.assembly"),
    ("geosense.signs.images", "load_image", "geosense.spotting.images"),
    ("geosense.signs.camera", "column_bearing_deg", "geosense.spotting.camera"),
    ("geosense.signs.rims", "find_round_signs", "geosense.spotting.rims"),
    ("geosense.signs.scripts", "langs_for_texts", "geosense.spotting.langs"),
    ("geosense.signs.scripts", "best_script_reading", "geosense.spotting.reread"),
    ("geosense.signs.scripts", "map_script_langs", "geosense.signs.from_photos"),
    ("geosense.signs.spotting_eval", "count_read", "geosense.spotting.evaluate"),
    ("geosense.signs.locate_images", "locate_images", "geosense.signs.from_photos"),
    ("geosense.signs.locate", "locate_images", "geosense.signs.from_photos"),
    ("geosense.signs.synth", "three_sign_map", "geosense.sim.sign_observations"),
    ("geosense.signs.particles", "Estimate", "geosense.signs.results"),
    ("geosense.tiles", "locate_tiled", "geosense.signs.tiled"),
]


@pytest.mark.parametrize("old, name, new", MOVED)
def test_old_path_warns_and_gives_the_new_object(old, name, new):
    with pytest.warns(DeprecationWarning, match=new.replace(".", r"\.")):
        got = getattr(importlib.import_module(old), name)
    assert got is getattr(importlib.import_module(new), name)


def test_unknown_names_are_still_attribute_errors():
    with pytest.raises(AttributeError):
        importlib.import_module("geosense.signs.spotting").no_such_name  # noqa: B018


def test_to_json_is_the_old_name_of_to_dict():
    from geosense.signs.results import Estimate

    est = Estimate(status="unknown", reason="not enough data")
    with pytest.deprecated_call():
        assert est.to_json() == est.to_dict()
