"""`geosense simulate ...`: end to end on a saved synthetic map, and bad input."""

from __future__ import annotations

import json

import pytest
from sim_synthetic import street_map

from geosense.cli import main


@pytest.fixture(scope="module")
def map_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("simcli") / "map"
    street_map().save(out)
    return out


def _one_line_error(capsys, code):
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith("geosense: error:") and "\n" not in err and "Traceback" not in err
    return err


def test_signs_and_photos_commands(map_dir, tmp_path, capsys):
    cfg = tmp_path / "small.json"
    cfg.write_text(json.dumps({"width": 240, "height": 180}))
    out = tmp_path / "signs"
    code = main(
        [
            "simulate",
            "signs",
            "--map",
            str(map_dir),
            "--poses",
            "2",
            "--seed",
            "3",
            "-o",
            str(out),
            "--config",
            str(cfg),
            "--json",
        ]
    )
    assert code == 0
    man = json.loads(capsys.readouterr().out)
    assert man["n_poses"] == 2 and (out / "poses.jsonl").is_file()
    assert man["params"]["width"] == 240
    pcfg = tmp_path / "p.json"
    pcfg.write_text(
        json.dumps(
            {"width": 240, "height": 180, "photos_per_scene": 6, "min_scene_separation_m": 20}
        )
    )
    pout = tmp_path / "photos"
    code = main(
        [
            "simulate",
            "photos",
            "--map",
            str(map_dir),
            "--photos",
            "7",
            "--queries",
            "2",
            "--seed",
            "3",
            "-o",
            str(pout),
            "--config",
            str(pcfg),
        ]
    )
    assert code == 0
    assert "wrote" in capsys.readouterr().out
    assert len(list((pout / "collection").glob("*.jpg"))) == 7
    assert len(list((pout / "queries").glob("*.jpg"))) == 2


def test_unknown_map(tmp_path, capsys):
    code = main(
        [
            "simulate",
            "signs",
            "--map",
            str(tmp_path / "nope"),
            "--poses",
            "1",
            "-o",
            str(tmp_path / "o"),
        ]
    )
    assert "map not found" in _one_line_error(capsys, code)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("n", ["0", "-3"])
def test_n_below_one(map_dir, tmp_path, capsys, n):
    code = main(
        ["simulate", "signs", "--map", str(map_dir), "--poses", n, "-o", str(tmp_path / "o")]
    )
    assert "--poses" in _one_line_error(capsys, code)
    code = main(
        [
            "simulate",
            "photos",
            "--map",
            str(map_dir),
            "--photos",
            n,
            "--queries",
            "1",
            "-o",
            str(tmp_path / "o"),
        ]
    )
    assert "--photos" in _one_line_error(capsys, code)


def test_output_not_empty(map_dir, tmp_path, capsys):
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "x").write_text("keep")
    code = main(
        [
            "simulate",
            "photos",
            "--map",
            str(map_dir),
            "--photos",
            "2",
            "--queries",
            "1",
            "-o",
            str(tmp_path / "o"),
        ]
    )
    assert "not empty" in _one_line_error(capsys, code)
    assert (tmp_path / "o" / "x").read_text() == "keep"


def test_bad_config(map_dir, tmp_path, capsys):
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"no_such_key": 1}))
    code = main(
        [
            "simulate",
            "signs",
            "--map",
            str(map_dir),
            "--poses",
            "1",
            "-o",
            str(tmp_path / "o"),
            "--config",
            str(cfg),
        ]
    )
    assert "no_such_key" in _one_line_error(capsys, code)
    cfg.write_text("{not json")
    code = main(
        [
            "simulate",
            "signs",
            "--map",
            str(map_dir),
            "--poses",
            "1",
            "-o",
            str(tmp_path / "o"),
            "--config",
            str(cfg),
        ]
    )
    _one_line_error(capsys, code)
