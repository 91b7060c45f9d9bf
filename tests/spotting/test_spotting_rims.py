"""Rim text of round signs (geosense.spotting.rims): the geometry of the unrolled strips, and
real OCR of words written along the arcs of a drawn plaque and of the real blue plaque."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFont

from geosense.spotting import SpottingConfig, get_engine, spot
from geosense.spotting.evaluate import count_read
from geosense.spotting.rims import BAND, find_round_signs, rim_strips

FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"
CX, CY, R = 320.0, 240.0, 180.0


def _font(size: int) -> ImageFont.FreeTypeFont:
    try:
        return ImageFont.truetype(FONT, size)
    except OSError:
        pytest.skip(f"font not installed: {FONT} (apt install fonts-dejavu-core)")


def _arc_text(img: Image.Image, text: str, rho: float, upper: bool, font) -> None:
    """Draw ``text`` along a circle of radius ``rho`` around (CX, CY), one rotated glyph at a
    time (independent of the module's unrolling): over the top, read left to right with the
    tops outward, or under the bottom with the tops inward."""
    widths = [font.getlength(ch) for ch in text]
    total = sum(widths) / rho  # radians
    pos = -total / 2
    for ch, w in zip(text, widths, strict=True):
        mid = pos + w / (2 * rho)  # angle from north (upper) or south (lower), clockwise > 0
        pos += w / rho
        if ch == " ":
            continue
        glyph = Image.new("L", (int(w) + 24, font.size + 24), 0)
        ImageDraw.Draw(glyph).text((12, 12), ch, font=font, fill=255)
        if upper:
            theta = 1.5 * np.pi + mid
            glyph = glyph.rotate(-np.rad2deg(mid), resample=Image.BICUBIC, expand=True)
        else:
            theta = 0.5 * np.pi - mid
            glyph = glyph.rotate(np.rad2deg(mid), resample=Image.BICUBIC, expand=True)
        x = CX + rho * np.cos(theta) - glyph.width / 2
        y = CY + rho * np.sin(theta) - glyph.height / 2
        img.paste((255, 255, 255), (round(x), round(y)), glyph)


@pytest.fixture(scope="module")
def plaque() -> np.ndarray:
    """A 640x480 photo of a blue round plaque: "GEOSENSE PLAQUE" over the top, "ROUND SIGN"
    under the bottom, "HELLO" written straight across the middle."""
    img = Image.new("RGB", (640, 480), (150, 90, 70))
    d = ImageDraw.Draw(img)
    disc = (CX - R, CY - R, CX + R, CY + R)
    d.ellipse(disc, fill=(25, 60, 150), outline=(240, 240, 240), width=6)
    font = _font(30)
    _arc_text(img, "GEOSENSE PLAQUE", 0.84 * R, True, font)
    _arc_text(img, "ROUND SIGN", 0.84 * R - 24, False, font)
    d.text((CX - 55, CY - 20), "HELLO", font=_font(36), fill=(255, 255, 255))
    return np.asarray(img)


def test_strip_geometry_maps_back_onto_the_band():
    rgb = np.zeros((480, 640, 3), np.uint8)
    upper, lower = rim_strips(rgb, np.array([CX, CY, R]))
    assert (upper.which, lower.which) == ("upper", "lower")
    assert upper.image.shape == lower.image.shape and upper.image.shape[0] >= 48
    h, w = upper.image.shape[:2]
    # the strip's middle column is north (upper) / south (lower) of the centre; its top row
    # is the outer edge (upper) / the inner edge (lower)
    top_mid = np.array([[(w - 1) / 2, 0.0]])
    np.testing.assert_allclose(upper.to_image(top_mid), [[CX, CY - BAND[1] * R]], atol=1e-6)
    np.testing.assert_allclose(lower.to_image(top_mid), [[CX, CY + BAND[0] * R]], atol=1e-6)
    # left to right is west to east on both arcs
    ends = np.array([[0.0, h / 2], [w - 1.0, h / 2]])
    assert np.diff(upper.to_image(ends)[:, 0])[0] > 0
    assert np.diff(lower.to_image(ends)[:, 0])[0] > 0
    # an outline stays inside the band
    out = upper.outline(np.array([[10, 5], [200, 5], [200, 30], [10, 30]], float))
    rho = np.hypot(out[:, 0] - CX, out[:, 1] - CY)
    assert out.shape == (16, 2) and rho.min() >= BAND[0] * R - 1e-6 and rho.max() <= BAND[1] * R


def test_finds_the_plaque_and_nothing_in_noise(plaque):
    c = find_round_signs(plaque)
    assert len(c) >= 1
    np.testing.assert_allclose(c[0], [CX, CY, R], atol=0.06 * R)
    noise = np.random.default_rng(3).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    assert len(find_round_signs(noise)) == 0
    assert len(find_round_signs(np.full((480, 640, 3), 128, np.uint8))) == 0


@pytest.mark.slow
def test_reads_words_along_both_arcs(plaque):
    cfg = SpottingConfig()
    on = spot(plaque, config=cfg, engine=get_engine(cfg))
    read = [w.text for w in on.words]
    for word in ("GEOSENSE", "PLAQUE", "ROUND", "SIGN", "HELLO"):
        assert count_read([word], read) == 1, (word, read)
    # rim words keep boxes on the rim (not the whole disc), so their bearings are their own
    for w in on.words:
        if w.text in ("GEOSENSE", "PLAQUE", "ROUND", "SIGN"):
            x, y = (w.box[0] + w.box[2]) / 2, (w.box[1] + w.box[3]) / 2
            assert 0.5 * R < np.hypot(x - CX, y - CY) < 1.1 * R, w
    # the straight reader alone garbles the long upper arc (measured: "CEOSESE LAUE")
    off = spot(plaque, config=SpottingConfig(rim_text=False), engine=get_engine(cfg))
    assert count_read(["GEOSENSE PLAQUE"], [w.text for w in off.words]) == 0


@pytest.mark.slow
def test_real_blue_plaque_rim(shared_data):
    from geosense.spotting.images import load_image

    img = load_image(shared_data / "scene_text" / "mmocr_demo" / "demo_text_det.jpg")
    cfg = SpottingConfig()
    read = [w.text for w in spot(img, config=cfg, engine=get_engine(cfg)).words]
    assert count_read(["London Borough of Southwark", "Voted by the People"], read) == 8, read
    off = spot(img, config=SpottingConfig(rim_text=False), engine=get_engine(cfg))
    assert count_read(["London Borough of Southwark"], [w.text for w in off.words]) < 4


def test_rim_settings_are_checked():
    from geosense.errors import InputError

    with pytest.raises(InputError, match="rim_min_confidence"):
        SpottingConfig(rim_min_confidence=1.5)
    with pytest.raises(InputError, match="rim_max_circles"):
        SpottingConfig(rim_max_circles=-1)
