"""`geosense signs locate`: output formats and bad input (one line on stderr, exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from geosense.cli import main
from geosense.geo import bearing_deg
from geosense.sim.sign_observations import three_sign_map


@pytest.fixture(scope="module")
def map_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("signs") / "three"
    three_sign_map().save(out)
    return out


def _obs_file(tmp_path, doc, name="obs.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc), encoding="utf-8")
    return p


def _good(tmp_path):
    m = three_sign_map()
    b = bearing_deg([2.0, -4.0], m.xy)
    texts = ["Cafe Java", "VOLKSBANK", "Baeckerei Müller"]
    return _obs_file(
        tmp_path,
        {"observations": [{"text": t, "bearing_deg": float(x), "confidence": 0.9}
                          for t, x in zip(texts, b, strict=True)], "gps": None},
    )  # fmt: skip


def _run(capsys, *args):
    code = main(["signs", "locate", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_output(capsys, tmp_path, map_dir):
    code, out, _ = _run(capsys, "--map", map_dir, _good(tmp_path), "--json", "--seed", 1)
    assert code == 0
    doc = json.loads(out)
    assert doc["status"] == "ok" and doc["reason"] is None
    assert [a["landmark_id"] for a in doc["associations"]] == ["node/1", "node/2", "node/3"]
    m = three_sign_map()
    x, y = m.frame.to_xy(doc["lat"], doc["lon"])
    assert np.hypot(x - 2.0, y + 4.0) < 3.0
    # reproducible
    _, out2, _ = _run(capsys, "--map", map_dir, _good(tmp_path), "--json", "--seed", 1)
    assert out2 == out


def test_geojson_and_text_output(capsys, tmp_path, map_dir):
    code, out, _ = _run(capsys, "--map", map_dir, _good(tmp_path), "--geojson", "--seed", 1)
    assert code == 0 and json.loads(out)["type"] == "FeatureCollection"
    code, out, _ = _run(capsys, "--map", map_dir, _good(tmp_path), "--seed", 1)
    assert code == 0 and out.startswith("ok: ") and "Volksbank Freiburg" in out


def test_paper_preset_config_file_and_set(capsys, tmp_path, map_dir):
    cfg = _obs_file(tmp_path, {"n_particles": 400, "compass_sigma_deg": 8}, "cfg.json")
    code, out, _ = _run(
        capsys, "--map", map_dir, _good(tmp_path), "--json", "--config", cfg,
        "--set", "top_n=3", "--seed", 2,
    )  # fmt: skip
    assert code == 0 and json.loads(out)["status"] == "ok"
    code, out, _ = _run(capsys, "--map", map_dir, _good(tmp_path), "--json", "--paper")
    assert code == 0
    # the paper's full-name score does not read "VOLKSBANK" as "Volksbank Freiburg"
    assocs = json.loads(out)["associations"]
    assert assocs[1]["status"] == "no candidate"


def test_words_that_match_nothing_exit_0_unknown(capsys, tmp_path, map_dir):
    f = _obs_file(
        tmp_path,
        {
            "observations": [
                {"text": "Quantenphysik", "bearing_deg": 3},
                {"text": "Hyperraum", "bearing_deg": 100},
            ]
        },
    )
    code, out, err = _run(capsys, "--map", map_dir, f, "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert doc["status"] == "unknown" and doc["reason"] == "not enough data"
    code, out, _ = _run(capsys, "--map", map_dir, f)
    assert code == 0 and out.startswith("unknown: not enough data")


@pytest.mark.parametrize(
    "doc",
    [
        '{"observations": [',
        "[]",
        "{}",
        '{"observations": []}',
        '{"observations": [{"text": "Cafe Java"}]}',
        '{"observations": [{"bearing_deg": 3}]}',
        '{"observations": [{"text": "Cafe Java", "bearing_deg": NaN}]}',
        '{"observations": [{"text": "Cafe Java", "bearing_deg": 361}]}',
        '{"observations": [{"text": "Cafe Java", "bearing_deg": -5}]}',
        '{"observations": [{"text": "Cafe Java", "bearing_deg": null}]}',
        '{"observations": [{"text": "Cafe Java", "bearing_deg": 3}], "gps": {"lat": 1}}',
        "\u00ff\u00fe",
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, map_dir, doc):
    f = _obs_file(tmp_path, doc)
    code, out, err = _run(capsys, "--map", map_dir, f)
    assert code == 2, err
    assert out == ""
    assert err.startswith("geosense: error: ") and err.count("\n") == 1


def test_unknown_map_missing_file_and_bad_options(capsys, tmp_path, map_dir):
    good = _good(tmp_path)
    for args in (
        ("--map", tmp_path / "nomap", good),
        ("--map", tmp_path, good),  # a folder that is not a map
        ("--map", map_dir, tmp_path / "missing.json"),
        ("--map", map_dir, good, "--json", "--geojson"),
        ("--map", map_dir, good, "--set", "bogus=1"),
        ("--map", map_dir, good, "--set", "n_particles=0"),
        ("--map", map_dir, good, "--config", tmp_path / "nocfg.json"),
        ("--map", map_dir),
    ):
        code, _, err = _run(capsys, *args)
        assert code == 2, (args, err)
        assert err.startswith("geosense: error: ") and err.count("\n") == 1, (args, err)
