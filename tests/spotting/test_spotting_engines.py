"""The engine cache: one engine per set of settings the engine reads, nothing else."""

from __future__ import annotations

import dataclasses

import pytest

from geosense.spotting import SpottingConfig, get_engine
from geosense.spotting.engines import engine_key
from geosense.spotting.engines.rapidocr_engine import RapidOcrEngine
from geosense.spotting.engines.tesseract_engine import TesseractEngine

FIELDS = {f.name for f in dataclasses.fields(SpottingConfig)}


@pytest.mark.parametrize("cls", [RapidOcrEngine, TesseractEngine])
def test_settings_name_config_fields(cls):
    assert cls.SETTINGS and set(cls.SETTINGS) <= FIELDS


CHANGED = {  # a different value for every setting an engine reads
    "det_box_thresh": 0.4,
    "det_unclip_ratio": 2.0,
    "det_thresh": 0.2,
    "use_cls": False,
    "threads": 1,
    "tesseract_langs": ("eng",),
    "tesseract_psm": 7,
}


@pytest.mark.parametrize(
    "engine, name",
    [(e, n) for e, cls in (("rapidocr", RapidOcrEngine), ("tesseract", TesseractEngine))
     for n in cls.SETTINGS if n in CHANGED],
)  # fmt: skip
def test_every_setting_an_engine_reads_is_in_its_key(engine, name):
    base = SpottingConfig(engine=engine)
    assert engine_key(dataclasses.replace(base, **{name: CHANGED[name]})) != engine_key(base)


def test_settings_the_engine_does_not_read_share_one_engine():
    a = get_engine(SpottingConfig())
    assert get_engine(SpottingConfig(min_confidence=0.9, rim_text=False, max_upscale=2.0)) is a
    assert get_engine(SpottingConfig.fast(use_cls=True)) is a  # fast differs in sizes only
    b = get_engine(SpottingConfig(use_cls=False))
    assert b is not a and get_engine(SpottingConfig.fast()) is b
