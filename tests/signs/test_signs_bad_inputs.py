"""Every bad input of `geosense signs read` and `geosense signs locate`: exit 2, exactly one
stderr line ``geosense: error: ...``, no traceback, nothing on stdout, and (for photos) the OCR
engine never started.

The cases are tables: one row per way to get an input wrong. Rows marked ``child`` run the real
console program in a child process (a native library's crash or a stray write to the file
descriptors is seen as a user would see it); the others run in-process with the OCR engine
replaced by a tripwire, which proves the input was refused before any OCR ran.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from cli_harness import assert_user_error, run_cli, run_inprocess
from PIL import Image

from geosense.sim.sign_observations import three_sign_map

GOOD_OBS = {
    "observations": [
        {"text": "Cafe Java", "bearing_deg": 10.0},
        {"text": "Volksbank Freiburg", "bearing_deg": 100.0},
    ]
}


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """A map, good photos and bad ones, made once."""
    root = tmp_path_factory.mktemp("bad")
    three_sign_map().save(root / "map")
    (root / "empty_dir").mkdir()
    Image.new("RGB", (640, 480), (120, 120, 120)).save(root / "good.png")
    Image.new("RGB", (5000, 1), "white").save(root / "strip.png")
    Image.new("RGB", (4000, 100), "white").save(root / "long.png")
    Image.new("L", (20000, 20000)).save(root / "bomb.png")
    (root / "empty.jpg").write_bytes(b"")
    (root / "text.jpg").write_text("hello, I am not a photo\n", encoding="utf-8")
    buf = io.BytesIO()
    noise = np.random.default_rng(0).integers(0, 255, (200, 200, 3), np.uint8)
    Image.fromarray(noise).save(buf, "JPEG")
    (root / "cut.jpg").write_bytes(buf.getvalue()[: len(buf.getvalue()) // 3])
    exif = Image.Exif()
    exif.get_ifd(0x8825)[0x11] = 400.0  # GPSImgDirection out of [0, 360]
    Image.new("RGB", (640, 480)).save(root / "bad_exif.jpg", exif=exif.tobytes())
    (root / "garbage.onnx").write_bytes(b"not a model")
    (root / "good.json").write_text(json.dumps(GOOD_OBS), encoding="utf-8")
    return root


@pytest.fixture
def no_ocr(monkeypatch):
    """Any attempt to start an OCR engine fails the test."""

    def tripwire(*_a, **_k):
        raise AssertionError("an OCR engine was started for a bad input")

    import geosense.signs.from_photos as bridge
    import geosense.spotting.engines as engines
    import geosense.spotting.pipeline as pipeline

    for mod in (engines, pipeline, bridge):
        monkeypatch.setattr(mod, "get_engine", tripwire)


# ----------------------------------------------------------------------------- signs read
# (args after `signs read`, words the message must contain, run in a child process)
READ: dict[str, tuple[list[str], str, bool]] = {
    "missing file": (["{root}/nope.jpg"], "not found", False),
    "folder": (["{root}/empty_dir"], "folder", False),
    "empty file": (["{root}/empty.jpg"], "empty", False),
    "not an image": (["{root}/text.jpg"], "not a readable image", False),
    "truncated jpeg": (["{root}/cut.jpg"], "corrupt or truncated", False),
    "5000x1 strip": (["{root}/strip.png"], "too small", True),
    "4000x100 strip": (["{root}/long.png"], "too elongated", True),
    "20000x20000 bomb": (["{root}/bomb.png"], "too large", True),
    "exif heading 400": (["{root}/bad_exif.jpg"], "GPSImgDirection", False),
    "bad photo after a good one": (["{root}/good.png", "{root}/strip.png"], "strip.png", False),
    "bad third photo (a progress bar would show)": (
        ["{root}/good.png", "{root}/good.png", "{root}/text.jpg"],
        "text.jpg",
        False,
    ),
    "heading 400": (["{root}/good.png", "--heading", "400"], "[0, 360]", False),
    "heading -1": (["{root}/good.png", "--heading", "-1"], "[0, 360]", False),
    "heading nan": (["{root}/good.png", "--heading", "nan"], "[0, 360]", False),
    "heading inf": (["{root}/good.png", "--heading", "inf"], "[0, 360]", False),
    "two headings one photo": (
        ["{root}/good.png", "--heading", "1", "--heading", "2"],
        "heading",
        False,
    ),
    "fov 0": (["{root}/good.png", "--fov-deg", "0"], "field of view", False),
    "fov nan": (["{root}/good.png", "--fov-deg", "nan"], "field of view", False),
    "fov 180": (["{root}/good.png", "--fov-deg", "180"], "field of view", False),
    "unknown engine": (["{root}/good.png", "--engine", "easyocr"], "unknown OCR engine", False),
    "lang without tesseract": (["{root}/good.png", "--lang", "rus"], "--lang", False),
    "unknown script": (["{root}/good.png", "--scripts", "klingon"], "unknown script", False),
    "missing rec model": (
        ["{root}/good.png", "--rec-model", "/no/such/rec.onnx"],
        "rec model file not found",
        False,
    ),
    "rec keys without model": (
        ["{root}/good.png", "--rec-keys", "{root}/good.json"],
        "rec_keys needs rec_model",
        False,
    ),
    "det model with tesseract": (
        ["{root}/good.png", "--engine", "tesseract", "--det-model", "{root}/garbage.onnx"],
        "rapidocr engine only",
        False,
    ),
}

# Typer's own usage errors (a value that does not parse): the command line's root folds them into
# the same one line as every other bad input.
READ_USAGE: dict[str, tuple[list[str], str, bool]] = {
    "heading abc": (["{root}/good.png", "--heading", "abc"], "heading", False),
}


def _args(template: list[str], root: Path) -> list[str]:
    return [a.format(root=root) for a in template]


def _check(result, contains: str) -> None:
    assert_user_error(result, contains=contains)
    assert result.stdout == "", f"something was printed before the error:\n{result.stdout}"


@pytest.mark.parametrize("case", sorted(READ))
def test_signs_read_bad_input(files, no_ocr, case):
    template, contains, child = READ[case]
    args = ["signs", "read", *_args(template, files)]
    _check(run_cli(args) if child else run_inprocess(args), contains)


@pytest.mark.parametrize("case", sorted(READ_USAGE))
def test_signs_read_usage_errors(files, no_ocr, case):
    template, contains, _ = READ_USAGE[case]
    _check(run_inprocess(["signs", "read", *_args(template, files)]), contains)


# --------------------------------------------------------------------- signs locate OBS.json
def _obs(*items: dict, **top) -> str:
    return json.dumps({"observations": list(items), **top})


OK1 = {"text": "Cafe Java", "bearing_deg": 10.0}
OK2 = {"text": "Volksbank Freiburg", "bearing_deg": 100.0}

# (file content: str or bytes, words the message must contain)
OBS: dict[str, tuple[str | bytes, str]] = {
    "not json": ("{oops", "not valid JSON"),
    "not utf-8": (b'{"observations": [{"text": "\xff\xfe", "bearing_deg": 1}]}', "UTF-8"),
    "top-level list": ('[{"text": "a"}]', "JSON object"),
    "top-level string": ('"hello"', "JSON object"),
    "no observations key": ('{"obs": []}', "missing field"),
    "observations not a list": ('{"observations": {"text": "a"}}', "must be a list"),
    "observations a number": ('{"observations": 3}', "must be a list"),
    "empty list": ('{"observations": []}', "empty"),
    "entry a list": ('{"observations": [[1, 2]]}', "must be an object"),
    "entry a string": ('{"observations": ["Cafe Java"]}', "must be an object"),
    "missing text": (_obs({"bearing_deg": 1.0}), "missing field 'text'"),
    "missing bearing": (_obs({"text": "a"}), "missing field 'bearing_deg'"),
    "bearing null": (_obs({"text": "a", "bearing_deg": None}), "null"),
    "bearing string": (_obs({"text": "a", "bearing_deg": "abc"}), "must be a number"),
    "bearing bool": (_obs({"text": "a", "bearing_deg": True}), "must be a number"),
    "bearing 400": (_obs({"text": "a", "bearing_deg": 400}), "[0, 360)"),
    "bearing -1": (_obs({"text": "a", "bearing_deg": -1}), "[0, 360)"),
    "bearing NaN": ('{"observations": [{"text": "a", "bearing_deg": NaN}]}', "finite"),
    "bearing Infinity": ('{"observations": [{"text": "a", "bearing_deg": Infinity}]}', "finite"),
    "bearing 400 digits": (
        '{"observations": [{"text": "a", "bearing_deg": ' + "9" * 400 + "}]}",
        "out of range",
    ),
    "bearing 5000 digits": (
        '{"observations": [{"text": "a", "bearing_deg": ' + "9" * 5000 + "}]}",
        "too many digits",
    ),
    "confidence 2": (_obs({**OK1, "confidence": 2}), "[0, 1]"),
    "confidence string": (_obs({**OK1, "confidence": "high"}), "must be a number"),
    "text a number": (_obs({"text": 7, "bearing_deg": 1.0}), "text must be a string"),
    "text 600 characters": (_obs({"text": "a" * 600, "bearing_deg": 1.0}), "characters long"),
    "image -1": (_obs({**OK1, "image": -1}), "image must be an integer"),
    "image a string": (_obs({**OK1, "image": "0"}), "image must be an integer"),
    "count 0": (_obs({**OK1, "count": 0}), "count must be an integer"),
    "n_images 0": (_obs({**OK1, "image": 0}, n_images=0), "n_images"),
    "n_images without image": (_obs(OK1, n_images=2), "image index required"),
    "image beyond n_images": (_obs({**OK1, "image": 2}, n_images=2), ">= n_images"),
    "n_images 400 digits": (
        '{"observations": [{"text": "a", "bearing_deg": 1, "image": 0}], "n_images": '
        + "9" * 400
        + "}",
        "n_images must be an integer",
    ),
    "gps a list": (_obs(OK1, OK2, gps=[48.0, 7.85]), "gps must be null or an object"),
    "gps without lat": (_obs(OK1, OK2, gps={"lon": 7.85, "accuracy_m": 5}), "missing field"),
    "gps lat 100": (_obs(OK1, OK2, gps={"lat": 100, "lon": 7.85, "accuracy_m": 5}), "range"),
    "gps lat NaN": (
        '{"observations": [{"text": "a", "bearing_deg": 1}], '
        '"gps": {"lat": NaN, "lon": 7.85, "accuracy_m": 5}}',
        "finite",
    ),
    "gps accuracy 0": (_obs(OK1, OK2, gps={"lat": 48, "lon": 7.85, "accuracy_m": 0}), "accuracy"),
    "gps accuracy 1e300": (
        _obs(OK1, OK2, gps={"lat": 48, "lon": 7.85, "accuracy_m": 1e300}),
        "accuracy_m must be in",
    ),
    "100 000 nested [": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "nested object in text": (_obs({"text": {"a": [[[]]]}, "bearing_deg": 1}), "string"),
    "201 distinct observations": (
        _obs(*({"text": f"shop {i}", "bearing_deg": i % 360} for i in range(201))),
        "at most 200",
    ),
    "100 001 entries": (
        json.dumps({"observations": [OK1] * 100_001}),
        "at most 100000",
    ),
}


@pytest.mark.parametrize("case", sorted(OBS))
def test_signs_locate_bad_observation_file(files, tmp_path, case):
    content, contains = OBS[case]
    p = tmp_path / "obs.json"
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content, encoding="utf-8")
    result = run_inprocess(["signs", "locate", "--map", files / "map", p, "--json"])
    msg = assert_user_error(result, contains=contains)
    assert result.stdout == ""
    assert "obs.json" in msg, f"the message does not name the file: {msg}"


def test_lone_surrogate_with_json_in_a_child_process(files, tmp_path):
    """A text with a lone surrogate (valid JSON, not valid Unicode) could not be printed with
    --json (UnicodeEncodeError, empty stdout): it is refused when the file is read."""
    p = tmp_path / "obs.json"
    p.write_text('{"observations": [{"text": "\\ud800abc", "bearing_deg": 10}]}', "utf-8")
    result = run_cli(["signs", "locate", "--map", files / "map", p, "--json"])
    _check(result, "lone surrogate U+D800")


# (args after `signs locate --map MAP`, words the message must contain)
LOCATE: dict[str, tuple[list[str], str]] = {
    "seed -1": (["{root}/good.json", "--seed", "-1"], "--seed must be an integer in [0"),
    "json and geojson": (["{root}/good.json", "--json", "--geojson"], "exclude each other"),
    "obs file and images": (
        ["{root}/good.json", "--image", "{root}/good.png", "--heading", "10"],
        "not both",
    ),
    "neither obs nor images": ([], "give an observation file"),
    "heading without image": (["{root}/good.json", "--heading", "10"], "--image photos only"),
    "obs file missing": (["{root}/nope.json"], "not found"),
    "obs file a folder": (["{root}/empty_dir"], "folder"),
    "set unknown key": (["{root}/good.json", "--set", "bogus=1"], "unknown settings: bogus"),
    "set n_particles 0": (["{root}/good.json", "--set", "n_particles=0"], "n_particles"),
    "set n_particles 2.5": (["{root}/good.json", "--set", "n_particles=2.5"], "integer"),
    "set without =": (["{root}/good.json", "--set", "oops"], "key=value"),
    "set NaN": (["{root}/good.json", "--set", "compass_sigma_deg=NaN"], "finite"),
    "set match fuzzy": (["{root}/good.json", "--set", "match=fuzzy"], "match must be one of"),
    "set visibility maybe": (
        ["{root}/good.json", "--set", "visibility=maybe"],
        "visibility must be one of",
    ),
    "set facing_weight 1.5": (["{root}/good.json", "--set", "facing_weight=1.5"], "facing_weight"),
    "set off_point_share -0.1": (
        ["{root}/good.json", "--set", "off_point_share=-0.1"],
        "off_point_share",
    ),
    "set position_sigma_m -1": (
        ["{root}/good.json", "--set", "position_sigma_m=-1"],
        "position_sigma_m",
    ),
    "set range_tail_m -1": (["{root}/good.json", "--set", "range_tail_m=-1"], "range_tail_m"),
    "set span_range_tail_m NaN": (
        ["{root}/good.json", "--set", "span_range_tail_m=NaN"],
        "finite",
    ),
    "set street_spans maybe": (["{root}/good.json", "--set", "street_spans=maybe"], "street_spans"),
    "set estimator median": (
        ["{root}/good.json", "--set", "estimator=median"],
        "estimator must be one of",
    ),
    "set mode_bandwidth_m 0": (
        ["{root}/good.json", "--set", "mode_bandwidth_m=0"],
        "mode_bandwidth_m",
    ),
    "set gps_outlier_prob 1": (
        ["{root}/good.json", "--set", "gps_outlier_prob=1"],
        "gps_outlier_prob",
    ),
    "set gps_outlier_sigma_m 0": (
        ["{root}/good.json", "--set", "gps_outlier_sigma_m=0"],
        "gps_outlier_sigma_m",
    ),
    "set ambiguous_below 2": (
        ["{root}/good.json", "--set", "ambiguous_below=2"],
        "ambiguous_below",
    ),
    "set ambiguous_ratio -1": (
        ["{root}/good.json", "--set", "ambiguous_ratio=-1"],
        "ambiguous_ratio",
    ),
    "set ambiguous_separation_m -5": (
        ["{root}/good.json", "--set", "ambiguous_separation_m=-5"],
        "ambiguous_separation_m",
    ),
    "set min_mode_support -1": (
        ["{root}/good.json", "--set", "min_mode_support=-1"],
        "min_mode_support",
    ),
    "set min_mode_support 1.5": (
        ["{root}/good.json", "--set", "min_mode_support=1.5"],
        "min_mode_support",
    ),
    "set support_min_match 2": (
        ["{root}/good.json", "--set", "support_min_match=2"],
        "support_min_match",
    ),
    "set gps_consistency_sigmas -1": (
        ["{root}/good.json", "--set", "gps_consistency_sigmas=-1"],
        "gps_consistency_sigmas",
    ),
    "set gps_consistency_margin_m nan": (
        ["{root}/good.json", "--set", "gps_consistency_margin_m=nan"],
        "gps_consistency_margin_m",
    ),
    "set veto_fallback maybe": (
        ["{root}/good.json", "--set", "veto_fallback=maybe"],
        "veto_fallback",
    ),
    "set radius_floor_m -3": (
        ["{root}/good.json", "--set", "radius_floor_m=-3"],
        "radius_floor_m",
    ),
    "config missing": (["{root}/good.json", "--config", "{root}/nope.json"], "not found"),
    "config not json": (["{root}/good.json", "--config", "{root}/text.jpg"], "cannot read"),
    "config a list": (["{root}/good.json", "--config", "{root}/cfg_list.json"], "JSON object"),
    "config unknown key": (["{root}/good.json", "--config", "{root}/cfg_key.json"], "unknown"),
    "config unknown preset": (["{root}/good.json", "--config", "{root}/cfg_preset.json"], "preset"),
}
LOCATE_MAP: dict[str, tuple[list[str], str]] = {
    "map missing": (["--map", "{root}/nomap", "{root}/good.json"], "nomap"),
    "map an empty folder": (["--map", "{root}/empty_dir", "{root}/good.json"], "empty_dir"),
}


@pytest.fixture(scope="module")
def configs(files) -> Path:
    (files / "cfg_list.json").write_text("[1, 2]", encoding="utf-8")
    (files / "cfg_key.json").write_text('{"particles": 10}', encoding="utf-8")
    (files / "cfg_preset.json").write_text('{"preset": "fastest"}', encoding="utf-8")
    return files


@pytest.mark.parametrize("case", sorted(LOCATE))
def test_signs_locate_bad_options(configs, no_ocr, case):
    template, contains = LOCATE[case]
    args = ["signs", "locate", "--map", str(configs / "map"), *_args(template, configs)]
    _check(run_inprocess(args), contains)


@pytest.mark.parametrize("case", sorted(LOCATE_MAP))
def test_signs_locate_bad_map(files, case):
    template, contains = LOCATE_MAP[case]
    _check(run_inprocess(["signs", "locate", *_args(template, files)]), contains)


# ------------------------------------------------------------------- signs locate --image
# (args after `signs locate --map MAP`, words the message must contain, child process)
IMAGES: dict[str, tuple[list[str], str, bool]] = {
    "5000x1 strip": (["--image", "{root}/strip.png", "--heading", "10"], "too small", True),
    "20000x20000 bomb": (["--image", "{root}/bomb.png", "--heading", "10"], "too large", True),
    "not an image": (["--image", "{root}/text.jpg", "--heading", "10"], "not a readable", False),
    "missing photo": (["--image", "{root}/nope.jpg", "--heading", "10"], "not found", False),
    "bearing foo": (
        ["--image", "{root}/good.png", "--heading", "10", "--bearing", "foo"],
        "bearing must be one of",
        False,
    ),
    "no heading": (["--image", "{root}/good.png"], "no heading", False),
    "heading 400": (["--image", "{root}/good.png", "--heading", "400"], "[0, 360]", False),
    "heading nan": (["--image", "{root}/good.png", "--heading", "nan"], "[0, 360]", False),
    "exif heading 400": (["--image", "{root}/bad_exif.jpg"], "GPSImgDirection", False),
    "headings mismatch": (
        ["--image", "{root}/good.png", "--image", "{root}/good.png", "--heading", "10"],
        "one heading per image",
        False,
    ),
    "fov 200": (
        ["--image", "{root}/good.png", "--heading", "1", "--fov-deg", "200"],
        "field",
        False,
    ),
    "unknown engine": (
        ["--image", "{root}/good.png", "--heading", "1", "--engine", "x"],
        "unknown OCR engine",
        False,
    ),
    "unknown script": (
        ["--image", "{root}/good.png", "--heading", "1", "--scripts", "klingon"],
        "unknown script",
        False,
    ),
    "seed -1": (["--image", "{root}/good.png", "--heading", "1", "--seed", "-1"], "seed", False),
    "bad third photo (a progress bar would show)": (
        "--image {root}/good.png --image {root}/good.png --image {root}/cut.jpg".split()
        + "--heading 1 --heading 2 --heading 3".split(),
        "corrupt or truncated",
        False,
    ),
    "bad second photo": (
        [
            "--image",
            "{root}/good.png",
            "--image",
            "{root}/cut.jpg",
            "--heading",
            "1",
            "--heading",
            "2",
        ],
        "corrupt or truncated",
        False,
    ),
}
IMAGES_USAGE: dict[str, tuple[list[str], str, bool]] = {
    "heading abc": (["--image", "{root}/good.png", "--heading", "abc"], "heading", False),
}


@pytest.mark.parametrize("case", sorted(IMAGES))
def test_signs_locate_bad_images(files, no_ocr, case):
    template, contains, child = IMAGES[case]
    args = ["signs", "locate", "--map", str(files / "map"), *_args(template, files)]
    _check(run_cli(args) if child else run_inprocess(args), contains)


@pytest.mark.parametrize("case", sorted(IMAGES_USAGE))
def test_signs_locate_usage_errors(files, no_ocr, case):
    template, contains, _ = IMAGES_USAGE[case]
    args = ["signs", "locate", "--map", str(files / "map"), *_args(template, files)]
    _check(run_inprocess(args), contains)


# ------------------------------------------------------------------------------ the counts
TABLES: dict[str, dict] = {
    "signs read": {**READ, **READ_USAGE},
    "signs locate OBS.json": OBS,
    "signs locate options": {**LOCATE, **LOCATE_MAP},
    "signs locate --image": {**IMAGES, **IMAGES_USAGE},
}


def test_case_counts_are_what_docs_say():
    """docs/signs.md gives the counts of these tables; keep them in step."""
    tried = sum(len(t) for t in TABLES.values()) + 1  # + the child-process surrogate case
    doc = (Path(__file__).resolve().parents[2] / "docs" / "signs.md").read_text("utf-8")
    assert f"{tried} bad inputs tried, all {tried} handled" in doc


# a good input that used to cost gigabytes: many copies of one word are merged
def test_ten_thousand_copies_of_one_word_are_merged(files, tmp_path):
    p = tmp_path / "same.json"
    obs = [{"text": "Cafe Java", "bearing_deg": 12.0}] * 10_000
    p.write_text(json.dumps({"observations": [*obs, OK2]}), encoding="utf-8")
    result = run_inprocess(["signs", "locate", "--map", files / "map", p, "--json", "--seed", 1])
    assert result.code == 0, result.stderr
    doc = json.loads(result.stdout)
    assert [a["count"] for a in doc["associations"]] == [10_000, 1]
