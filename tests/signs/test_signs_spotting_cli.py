"""`geosense signs read` and `geosense signs locate --image`: output, JSON, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFont

from geosense.cli import main

FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"


def _registered() -> bool:
    from geosense.cli import signs_cmd

    names = {c.name or c.callback.__name__ for c in signs_cmd.app.registered_commands}
    return "read" in names


pytestmark = pytest.mark.skipif(
    not _registered(), reason="`signs read` is not registered in cli/signs_cmd.py yet"
)


@pytest.fixture(scope="module")
def sign_jpg(tmp_path_factory):
    p = tmp_path_factory.mktemp("cli") / "sign.jpg"
    im = Image.new("RGB", (640, 480), (100, 100, 100))
    d = ImageDraw.Draw(im)
    d.rectangle((60, 180, 420, 250), fill=(245, 245, 240))
    d.text((80, 190), "Café Größenwahn", font=ImageFont.truetype(FONT, 36), fill=(20, 20, 80))
    im.save(p, "JPEG", quality=92)
    return p


def test_read_json_with_heading(sign_jpg, capsys):
    assert main(["signs", "read", str(sign_jpg), "--heading", "90", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert isinstance(doc, list) and doc[0]["image"] == str(sign_jpg)
    words = doc[0]["words"]
    assert [w["text"] for w in words] == ["Café", "Größenwahn"]
    for w in words:
        assert set(w) == {"text", "confidence", "box", "bearing_deg"} and len(w["box"]) == 4
        assert 0.5 <= w["confidence"] <= 1.0 and w["bearing_deg"] < 90.0  # left of centre


def test_read_text_output_and_no_text_image(sign_jpg, tmp_path, capsys):
    blank = tmp_path / "blank.png"
    Image.fromarray(np.full((120, 160, 3), 128, np.uint8)).save(blank)
    assert main(["signs", "read", str(sign_jpg), str(blank)]) == 0
    out = capsys.readouterr().out
    assert "Größenwahn" in out and f"{blank}: no text found" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["--heading", "400"], "[0, 360]"),
        (["--heading", "nan"], "[0, 360]"),
        (["--heading", "10", "--heading", "20"], "heading"),
        (["--engine", "easyocr"], "unknown OCR engine"),
        (["--fov-deg", "0"], "field of view"),
        (["--scripts", "klingon"], "unknown script language"),
        (["--rec-model", "/no/such/rec.onnx"], "rec model file not found"),
        (["--rec-keys", "/no/such/keys.txt"], "rec keys file not found"),
    ],
)
def test_read_bad_options_exit_2(sign_jpg, capsys, args, message):
    assert main(["signs", "read", str(sign_jpg), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    "content, message",
    [(None, "not found"), (b"", "empty"), (b"GIF89a-not-really", "image"), (b"hello", "image")],
)
def test_read_bad_files_exit_2(tmp_path, capsys, content, message):
    p = tmp_path / "bad.jpg"
    if content is not None:
        p.write_bytes(content)
    assert main(["signs", "read", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_locate_image_needs_a_heading(sign_jpg, tmp_path, capsys):
    from geosense.geo import LocalFrame
    from geosense.maps import LandmarkMap

    m = LandmarkMap.from_arrays(
        frame=LocalFrame(48.1, 11.5),
        ids=["node/1"],
        names=["Café Größenwahn"],
        xy=np.array([[0.0, 20.0]]),
        facing_deg=np.array([180.0]),
        range_m=np.array([60.0]),
    )
    m.save(tmp_path / "map")
    base = ["signs", "locate", "--map", str(tmp_path / "map"), "--image", str(sign_jpg)]
    assert main(base) == 2
    assert "no heading" in capsys.readouterr().err
    assert main([*base, "--heading", "-3"]) == 2
    assert "[0, 360]" in capsys.readouterr().err
    assert main([*base, "--heading", "0", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status"] in ("ok", "ambiguous", "unknown") and doc["images"][0]["words"]
