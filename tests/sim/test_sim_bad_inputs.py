"""Every bad input of `geosense simulate` is one line `geosense: error: ...`, exit code 2, no
traceback, and nothing is written: a pre-existing dataset and the output's parent folder are
byte-identical afterwards."""

from __future__ import annotations

import json

import pytest
from cli_harness import assert_user_error, run_cli, run_inprocess, snapshot
from osm_synthetic import write_extract
from sim_synthetic import street_map

NAN_JSON = '{"compass_sigma_deg": NaN}'  # json.loads accepts NaN: the loader must refuse it

# (id, command args with placeholders, files to create {name: text}, expected message part)
SIGNS = ["simulate", "signs", "--map", "{map}", "-o", "{out}"]
PHOTOS = ["simulate", "photos", "--map", "{map}", "-o", "{out}"]
PROTOCOL = ["simulate", "protocol", "--osm", "{osm}", "-o", "{out}"]
CASES = [
    ("poses-zero", [*SIGNS, "--poses", "0"], {}, "--poses must be an integer >= 1"),
    ("poses-negative", [*SIGNS, "--poses", "-3"], {}, "--poses"),
    ("poses-text", [*SIGNS, "--poses", "abc"], {}, "--poses must be an integer"),
    ("poses-too-many", [*SIGNS, "--poses", "100001"], {}, "at most 100000"),
    ("seed-negative", [*SIGNS, "--poses", "1", "--seed", "-1"], {}, "--seed"),
    ("seed-text", [*SIGNS, "--poses", "1", "--seed", "x1"], {}, "--seed must be an integer"),
    ("seed-huge", [*SIGNS, "--poses", "1", "--seed", str(2**63)], {}, "--seed"),
    ("walk-one-step", [*SIGNS, "--poses", "2", "--walk-steps", "1"], {}, "walk steps"),
    ("walk-not-multiple", [*SIGNS, "--poses", "10", "--walk-steps", "3"], {}, "multiple"),
    ("walk-text", [*SIGNS, "--poses", "10", "--walk-steps", "ten"], {}, "--walk-steps"),
    ("config-missing", [*SIGNS, "--poses", "1", "--config", "{tmp}/nope.json"], {}, "not found"),
    ("config-folder", [*SIGNS, "--poses", "1", "--config", "{tmp}"], {}, "config"),
    ("config-not-json", [*SIGNS, "--poses", "1", "--config", "c.json"], {"c.json": "{oops"},
     "cannot read config"),
    ("config-array", [*SIGNS, "--poses", "1", "--config", "c.json"], {"c.json": "[1, 2]"},
     "JSON object"),
    ("config-nan", [*SIGNS, "--poses", "1", "--config", "c.json"], {"c.json": NAN_JSON},
     "compass_sigma_deg must be a finite number"),
    ("config-string-number", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"compass_sigma_deg": "8"}'}, "must be a number"),
    ("config-nested-gps", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"gps": {"p_core": 2}}'}, "probabilities"),
    ("config-nested-nan", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"gps": {"core_sigma_m": NaN}}'}, "gps: core_sigma_m"),
    ("config-map-error", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"world": {"map_error": {"p_blade": 1.5}}}'}, "p_blade"),
    ("config-unknown-nested", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"world": {"bogus": 1}}'}, "bogus"),
    ("config-huge-image", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"width": 50000, "height": 40000}'}, "too large"),
    ("config-tiny-image", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"width": 4}'}, "too small"),
    ("config-walk-spacing", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"walk": {"spacing_m": [5, 1]}}'}, "spacing_m"),
    ("config-world-step", [*SIGNS, "--poses", "1", "--set", "world.frontage_step_m=0"], {},
     "frontage_step_m"),
    ("config-world-cache", [*SIGNS, "--poses", "1", "--set", "world.texture_cache=0"], {},
     "texture_cache"),
    ("config-jpeg-quality", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"photometric": {"jpeg_quality": [10, 500]}}'}, "jpeg_quality"),
    ("config-photometric-nan", [*SIGNS, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"photometric": {"p_motion_blur": NaN}}'}, "p_motion_blur"),
    ("set-no-equals", [*SIGNS, "--poses", "1", "--set", "oops"], {}, "key=value"),
    ("set-bad-value", [*SIGNS, "--poses", "1", "--set", "world.map_error.p_blade=abc"], {},
     "p_blade must be a number"),
    ("set-group-clash", [*SIGNS, "--poses", "1", "--set", "world=1", "--set", "world.x=2"], {},
     "group"),
    ("map-missing", ["simulate", "signs", "--map", "{tmp}/nomap", "-o", "{out}", "--poses", "1"],
     {}, "map not found"),
    ("map-is-a-file", ["simulate", "signs", "--map", "f.txt", "-o", "{out}", "--poses", "1"],
     {"f.txt": "x"}, "map"),
    ("out-not-empty", ["simulate", "signs", "--map", "{map}", "-o", "{dataset}", "--poses", "1"],
     {}, "not empty"),
    ("out-is-a-file", ["simulate", "signs", "--map", "{map}", "-o", "f.txt", "--poses", "1"],
     {"f.txt": "x"}, "not a folder"),
    ("out-parent-missing", ["simulate", "signs", "--map", "{map}", "-o", "{tmp}/a/b",
                            "--poses", "1"], {}, "does not exist"),
    ("photos-too-many", [*PHOTOS, "--photos", "1000000000", "--queries", "1"], {},
     "--photos must be at most 100000"),
    ("photos-text", [*PHOTOS, "--photos", "many", "--queries", "1"], {}, "--photos"),
    ("queries-zero", [*PHOTOS, "--photos", "5", "--queries", "0"], {}, "--queries"),
    ("queries-too-many", [*PHOTOS, "--photos", "5", "--queries", "10001"], {}, "at most 10000"),
    ("photos-seed-negative", [*PHOTOS, "--photos", "5", "--queries", "1", "--seed", "-1"], {},
     "--seed"),
    ("photos-compass-share", [*PHOTOS, "--photos", "5", "--queries", "1", "--config", "c.json"],
     {"c.json": '{"compass_share": 2}'}, "compass_share"),
    ("photos-compass-nan", [*PHOTOS, "--photos", "5", "--queries", "1", "--config", "c.json"],
     {"c.json": '{"compass": {"sigma_deg": NaN}}'}, "sigma_deg"),
    ("photos-hfov", [*PHOTOS, "--photos", "5", "--queries", "1", "--config", "c.json"],
     {"c.json": '{"hfov_deg": [70, 50]}'}, "hfov_deg"),
    ("photos-out-not-empty", ["simulate", "photos", "--map", "{map}", "-o", "{dataset}",
                              "--photos", "5", "--queries", "1"], {}, "not empty"),
    ("protocol-osm-missing", ["simulate", "protocol", "--osm", "{tmp}/no.osm.pbf", "-o", "{out}",
                              "--poses", "1"], {}, "not found"),
    ("protocol-osm-suffix", ["simulate", "protocol", "--osm", "f.txt", "-o", "{out}",
                             "--poses", "1"], {"f.txt": "x"}, "unknown OSM file type"),
    ("protocol-osm-empty", ["simulate", "protocol", "--osm", "e.osm.pbf", "-o", "{out}",
                            "--poses", "1"], {"e.osm.pbf": ""}, "empty"),
    ("protocol-osm-garbage", ["simulate", "protocol", "--osm", "g.osm.pbf", "-o", "{out}",
                              "--poses", "1"], {"g.osm.pbf": "not a pbf file at all"},
     "cannot read OSM file"),
    ("protocol-poses-zero", [*PROTOCOL, "--poses", "0"], {}, "--poses"),
    ("protocol-seed-negative", [*PROTOCOL, "--poses", "1", "--seed", "-1"], {}, "--seed"),
    ("protocol-places", [*PROTOCOL, "--poses", "1", "--config", "c.json"],
     {"c.json": '{"min_places": 5, "max_places": 3}'}, "min_places"),
    ("protocol-unknown-key", [*PROTOCOL, "--poses", "1", "--set", "view_limit_deg=180"], {},
     "view_limit_deg"),
    ("protocol-out-not-empty", ["simulate", "protocol", "--osm", "{osm}", "-o", "{dataset}",
                                "--poses", "1"], {}, "not empty"),
]  # fmt: skip
IN_A_CHILD = {"seed-negative", "photos-too-many", "protocol-osm-garbage", "config-nan"}
"""Cases also run as a real `python -m geosense.cli` process (native code, stray output)."""


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad-inputs")
    street_map().save(root / "map")
    osm = write_extract(root / "town.osm")
    dataset = root / "dataset"
    small = ["--set", "width=160", "--set", "height=120"]
    res = run_inprocess(
        [
            "simulate",
            "signs",
            "--map",
            str(root / "map"),
            "--poses",
            "1",
            "-o",
            str(dataset),
            *small,
        ]
    )
    assert res.code == 0, res.stderr
    return {"map": root / "map", "osm": osm, "dataset": dataset}


@pytest.mark.parametrize(("case", "args", "files", "message"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_writes_nothing(inputs, tmp_path, case, args, files, message):
    for name, text in files.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    values = {k: str(v) for k, v in inputs.items()} | {"tmp": str(tmp_path),
                                                       "out": str(tmp_path / "out")}  # fmt: skip
    argv = [a.format(**values) for a in args]
    before_ds, before_tmp = snapshot(inputs["dataset"]), snapshot(tmp_path)
    runs = [run_inprocess(argv, cwd=tmp_path)]
    if case in IN_A_CHILD:
        runs.append(run_cli(argv, cwd=tmp_path))
    for res in runs:
        assert_user_error(res, contains=message)
        assert res.stdout == ""
    assert snapshot(inputs["dataset"]) == before_ds
    assert snapshot(tmp_path) == before_tmp  # no output, no temporary folder left behind


def test_table_counts():
    """The counts docs/simulator.md states."""
    assert len(CASES) == 53
    assert len({c[0] for c in CASES}) == len(CASES)
    assert json.loads(NAN_JSON.replace("NaN", "null")) == {"compass_sigma_deg": None}
