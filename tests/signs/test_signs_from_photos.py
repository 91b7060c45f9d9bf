"""The photos -> position pipeline (locate_images) on a synthetic map with rendered signs."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFont

from geosense.errors import InputError
from geosense.geo import LocalFrame, bearing_deg
from geosense.maps import LandmarkMap
from geosense.signs.config import SignConfig
from geosense.signs.from_photos import locate_images, readings_from_spots
from geosense.spotting.camera import column_angle_deg

FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"
SHOPS = {
    "Konditorei Hofbauer": (30.0, 40.0),
    "Apotheke am Markt": (-35.0, 25.0),
    "Buchhandlung Lehmann": (-20.0, -30.0),
    "Metzgerei Wagner": (45.0, -15.0),
}
HFOV = 60.0


@pytest.fixture(scope="module")
def shop_map() -> LandmarkMap:
    names = list(SHOPS)
    xy = np.array([SHOPS[n] for n in names])
    facing = bearing_deg(xy, np.zeros(2))  # every sign faces the square's centre
    return LandmarkMap.from_arrays(
        frame=LocalFrame(48.137, 11.575),
        ids=[f"node/{i + 1}" for i in range(len(names))],
        names=names,
        xy=xy,
        facing_deg=facing,
        range_m=np.full(len(names), 80.0),
        kinds=["shop"] * len(names),
    )


def photo(path, text: str | None, heading: float, observer=(0.0, 0.0), exif_heading=None):
    """A 640x480 photo from ``observer`` facing ``heading`` with the sign ``text`` painted at
    the image column of its true bearing."""
    im = Image.new("RGB", (640, 480), (120, 110, 100))
    if text is not None:
        f = ImageFont.truetype(FONT, 30)
        b = float(bearing_deg(np.asarray(observer), np.asarray(SHOPS[text])))
        off = (b - heading + 180) % 360 - 180
        # column whose angle from the axis is `off`
        cols = np.arange(640)
        u = int(cols[np.argmin(np.abs(column_angle_deg(cols, 640, HFOV) - off))])
        d = ImageDraw.Draw(im)
        w = d.textlength(text, font=f)
        x = u - w / 2
        d.rectangle((x - 10, 190, x + w + 10, 240), fill=(245, 240, 230))
        d.text((x, 195), text, font=f, fill=(30, 30, 90))
    kw = {}
    if exif_heading is not None:
        from PIL.TiffImagePlugin import IFDRational

        exif = Image.Exif()
        exif.get_ifd(0x8825)[0x11] = IFDRational(round(exif_heading * 100), 100)  # direction
        kw["exif"] = exif.tobytes()
    im.save(path, "JPEG", quality=92, **kw)
    return path


def _aim(text: str, jitter: float) -> float:
    return (float(bearing_deg(np.zeros(2), np.asarray(SHOPS[text]))) + jitter) % 360


def test_three_photos_locate_the_observer(shop_map, tmp_path):
    names = ["Konditorei Hofbauer", "Apotheke am Markt", "Buchhandlung Lehmann"]
    heads = [_aim(n, j) for n, j in zip(names, (12.0, -15.0, 8.0), strict=True)]
    paths = [
        photo(tmp_path / f"{i}.jpg", n, h)
        for i, (n, h) in enumerate(zip(names, heads, strict=True))
    ]
    res = locate_images(shop_map, paths, heads, rng=1, hfov_deg=HFOV)
    assert res.status == "ok", res.to_dict()
    err = float(np.hypot(*shop_map.frame.xy(res.estimate.lat, res.estimate.lon)))
    assert err < 10.0, err
    d = res.to_dict()
    assert all(n >= 1 for n in d["words_per_image"])
    matched = {a["name"] for a in d["associations"] if a.get("landmark_id")}
    assert set(names) <= matched
    # per-word bearings point at the signs (the photo heading is off by 8-15 degrees)
    for w in res.words:
        true = float(bearing_deg(np.zeros(2), np.asarray(SHOPS[w["text"]])))
        assert abs((w["bearing_deg"] - true + 180) % 360 - 180) < 1.5, w


def test_photo_bearing_mode_uses_the_heading(shop_map, tmp_path):
    h = _aim("Metzgerei Wagner", 20.0)
    p = photo(tmp_path / "m.jpg", "Metzgerei Wagner", h)
    res = locate_images(shop_map, [p, p], [h, h], rng=0, hfov_deg=HFOV, bearing="photo")
    assert res.words and all(w["bearing_deg"] == pytest.approx(h) for w in res.words)


def test_text_in_less_than_half_the_photos_is_not_enough_data(shop_map, tmp_path):
    p1 = photo(tmp_path / "a.jpg", "Konditorei Hofbauer", _aim("Konditorei Hofbauer", 0))
    p2 = photo(tmp_path / "b.jpg", None, 100.0)
    res = locate_images(shop_map, [p1, p2, p2], [10.0, 100.0, 100.0], rng=0)
    d = res.to_dict()
    assert d["status"] == "unknown" and d["reason"] == "not enough data"
    assert d["words_per_image"][1:] == [0, 0] and "2 of 3" in d["detail"]
    # exactly half is not "less than half" (the engine's own rule): the words go to the engine,
    # which finds one observation too few here; the rule until issue 14 refused it outright
    half = locate_images(shop_map, [p1, p2], [10.0, 100.0], rng=0).to_dict()
    assert half["status"] == "unknown" and "1 observation(s) matched" in half["detail"]
    old = SignConfig(min_text_image_fraction=0.51)
    half = locate_images(shop_map, [p1, p2], [10.0, 100.0], rng=0, config=old).to_dict()
    assert half["status"] == "unknown" and "no text found in 1 of 2" in half["detail"]


def test_headings_from_exif_and_bad_headings(shop_map, tmp_path):
    h = _aim("Apotheke am Markt", 5.0)
    p = photo(tmp_path / "e.jpg", "Apotheke am Markt", h, exif_heading=h)
    res = locate_images(shop_map, [p], None, rng=0, hfov_deg=HFOV)
    assert res.spots[0].heading_deg == pytest.approx(h, abs=0.01)
    q = photo(tmp_path / "n.jpg", "Apotheke am Markt", h)
    with pytest.raises(InputError, match="no heading"):
        locate_images(shop_map, [q], None)
    with pytest.raises(InputError, match=r"\[0, 360\]"):
        locate_images(shop_map, [q], [361.0])
    with pytest.raises(InputError, match="heading"):
        locate_images(shop_map, [q, q], [10.0])
    with pytest.raises(InputError, match="no images"):
        locate_images(shop_map, [], [])


def test_readings_one_per_line_or_word(shop_map, tmp_path):
    h = _aim("Apotheke am Markt", 0.0)
    p = photo(tmp_path / "r.jpg", "Apotheke am Markt", h)
    res = locate_images(shop_map, [p, p], [h, h], rng=0, hfov_deg=HFOV)
    lines = readings_from_spots(res.spots, unit="line")
    words = readings_from_spots(res.spots, unit="word")
    assert [r["text"] for r in lines] == ["Apotheke am Markt"] * 2
    assert [r["text"] for r in words] == ["Apotheke", "am", "Markt"] * 2
    assert [r["image"] for r in lines] == [0, 1]
    with pytest.raises(InputError):
        readings_from_spots(res.spots, unit="letter")
