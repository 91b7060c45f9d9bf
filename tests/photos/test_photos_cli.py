"""`geosense photos index|locate`: bad input is one line + exit 2; no match is "unknown"."""

from __future__ import annotations

import json
import shutil

import numpy as np
from PIL import Image

from geosense.cli import main
from geosense.photos.collection import write_gps_exif


def _run(capsys, *args):
    code = main(list(map(str, args)))
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(err: str) -> None:
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith(("I2", "W2"))]
    assert len(lines) == 1 and lines[0].startswith("geosense: error:"), err
    assert "Traceback" not in err


def _noise_jpg(path, seed=0, gps=None):
    rng = np.random.default_rng(seed)
    tmp = path.with_suffix(".png")
    Image.fromarray(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)).save(tmp)
    write_gps_exif(tmp, path, *(gps or (None, None)))
    tmp.unlink()
    return path


def test_photos_cli_index_bad_folders(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = _run(capsys, "photos", "index", empty, "-o", tmp_path / "i1")
    assert code == 2 and "no photos" in err
    _one_line_error(err)

    txt = tmp_path / "txt"
    txt.mkdir()
    (txt / "a.txt").write_text("x")
    (txt / "b.csv").write_text("y")
    code, _, err = _run(capsys, "photos", "index", txt, "-o", tmp_path / "i2")
    assert code == 2 and "2 other files" in err
    _one_line_error(err)

    nogps = tmp_path / "nogps"
    nogps.mkdir()
    _noise_jpg(nogps / "a.jpg", 1)
    _noise_jpg(nogps / "b.jpg", 2)
    code, _, err = _run(capsys, "photos", "index", nogps, "-o", tmp_path / "i3")
    assert code == 2 and "GPS" in err
    _one_line_error(err)
    assert not (tmp_path / "i3").exists()

    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    good = _noise_jpg(corrupt / "good.jpg", 3, gps=(1.0, 2.0))
    (corrupt / "cut.jpg").write_bytes(good.read_bytes()[:400])
    code, _, err = _run(capsys, "photos", "index", corrupt, "-o", tmp_path / "i4")
    assert code == 2 and "cut.jpg" in err
    _one_line_error(err)


def test_photos_cli_locate_bad_index_and_query(tmp_path, capsys, berlin_index, berlin_dir):
    q = berlin_dir / "01.jpg"
    code, _, err = _run(capsys, "photos", "locate", "--index", tmp_path / "nope", q)
    assert code == 2 and "not a photo index" in err
    _one_line_error(err)

    broken = tmp_path / "broken"
    shutil.copytree(berlin_index.root, broken)
    (broken / "index.json").write_text("{not json")
    code, _, err = _run(capsys, "photos", "locate", "--index", broken, q)
    assert code == 2 and "corrupt" in err
    _one_line_error(err)

    novocab = tmp_path / "novocab"
    shutil.copytree(berlin_index.root, novocab)
    (novocab / "visual_index.bin").unlink()
    code, _, err = _run(capsys, "photos", "locate", "--index", novocab, q)
    assert code == 2 and "visual_index.bin" in err
    _one_line_error(err)

    text = tmp_path / "query.jpg"
    text.write_text("this is not a JPEG")
    code, _, err = _run(capsys, "photos", "locate", "--index", berlin_index.root, text)
    assert code == 2 and "not a readable image" in err
    _one_line_error(err)

    code, _, err = _run(capsys, "photos", "locate", "--index", berlin_index.root,
                        tmp_path / "missing.jpg")  # fmt: skip
    assert code == 2
    _one_line_error(err)

    code, _, err = _run(capsys, "photos", "locate", "--index", berlin_index.root,
                        "--query-first-octave", "3", q)  # fmt: skip
    assert code == 2 and "query_first_octave" in err
    _one_line_error(err)


def test_photos_cli_berlin_too_few_photos(capsys, berlin_index, berlin_dir):
    code, out, _ = _run(capsys, "photos", "index", berlin_dir, "-o", berlin_index.root, "--json")
    assert code == 0
    info = json.loads(out)
    assert info["n_photos"] == 3 and info["n_gps"] == 3 and info["no_gps"] == []
    code, out, _ = _run(capsys, "photos", "locate", "--index", berlin_index.root,
                        berlin_dir / "02.jpg", "--json")  # fmt: skip
    assert code == 0
    res = json.loads(out)
    assert res["status"] == "unknown"
    assert "too few photos" in res["reason"]
    assert res["lat"] is None and res["cluster"]["photos"] == 2
    assert res["details"]["excluded"] == ["02.jpg"]


def test_photos_cli_query_matching_nothing_is_unknown(capsys, berlin_index, shared_data):
    q = shared_data / "multiview" / "sacre_coeur" / "02928139_3448003521.jpg"
    code, out, _ = _run(capsys, "photos", "locate", "--index", berlin_index.root, q, "--json")
    assert code == 0
    res = json.loads(out)
    assert res["status"] == "unknown" and "matches the query" in res["reason"]
    code, out, _ = _run(capsys, "photos", "locate", "--index", berlin_index.root, q)
    assert code == 0 and out.startswith("unknown:")
