"""Both evaluations end to end on tiny synthetic datasets (documented formats)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from eval_synth import (
    noisy_geotagger,
    tiny_map,
    triangulating_locator,
    write_photos_dataset,
    write_signs_dataset,
)

from geosense.errors import DatasetError, InputError
from geosense.eval import report
from geosense.eval.photos_eval import PhotosEvalConfig
from geosense.eval.run import eval_photos, eval_signs
from geosense.eval.signs_eval import SignsEvalConfig

SIGNS_KEYS = {
    "n_poses", "mean_error_m", "median_error_m", "within_10m", "within_25m", "failure_rate",
    "text_spotting_failure_rate", "association_failure_rate", "gps", "per_pose", "parameters",
    "geosense_version",
}  # fmt: skip
PHOTOS_KEYS = {"n_queries", "located_fraction", "user", "scene", "distance", "heading",
               "gps_sensor", "per_query", "parameters", "geosense_version"}  # fmt: skip


@pytest.fixture()
def signs_world(tmp_path: Path):
    lmap = tiny_map()
    lmap.save(tmp_path / "map")
    ds = write_signs_dataset(tmp_path / "ds", lmap, n_poses=8)
    return tmp_path, ds


def _html_numbers(page: str) -> str:
    return re.sub(r"<[^>]+>", " ", page)


def test_signs_text_mode_end_to_end(signs_world) -> None:
    tmp, ds = signs_world
    out = tmp / "report"
    cfg = SignsEvalConfig(mode="text", seed=1, n_maps=2)
    res = eval_signs(ds, tmp / "map", out, cfg, locators={"text": triangulating_locator(5)},
                     progress=False)  # fmt: skip
    on_disk = json.loads((out / "results.json").read_text())
    assert SIGNS_KEYS <= set(on_disk)
    assert set(on_disk["gps"]) >= {"mean_error_m", "median_error_m"}
    assert on_disk["n_poses"] == 8 == len(on_disk["per_pose"])
    by_id = {p["pose_id"]: p for p in on_disk["per_pose"]}
    # pose 5 raised: counted as a failure with its reason, not fatal
    assert by_id[5]["status"] == "error" and "engine exploded" in by_id[5]["reason"]
    # pose 1 has text in 1 of 4 photos: text-spotting failure
    assert by_id[1]["text_spotting_failure"] and not by_id[0]["text_spotting_failure"]
    located = [p for p in on_disk["per_pose"] if p["error_m"] is not None]
    errs = np.array([p["error_m"] for p in located])
    assert on_disk["mean_error_m"] == pytest.approx(errs.mean())
    assert on_disk["median_error_m"] == pytest.approx(np.median(errs))
    assert on_disk["failure_rate"] == pytest.approx(1 - len(located) / 8)
    assert on_disk["within_25m"] == pytest.approx(np.count_nonzero(errs <= 25) / 8)
    # the triangulation with 3-deg compass noise lands within a few metres; GPS (15 m) does not
    assert on_disk["mean_error_m"] < 10.0 < on_disk["gps"]["mean_error_m"]
    assert on_disk["parameters"]["eval"]["seed"] == 1
    assert on_disk["parameters"]["dataset_params"]["n_poses"] == 8
    assert res["mean_error_m"] == on_disk["mean_error_m"]
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert "signs_cdf.png" in figs and "signs_histogram.png" in figs
    assert sum(f.startswith("pose_") for f in figs) == 2
    for f in (out / "figures").glob("*.png"):
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 5000
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(figs)
    assert not re.search(r"""(src|href)=["']?(https?:|//|[^"'d#])""", page)
    text = _html_numbers(page)
    assert f"{on_disk['mean_error_m']:.1f} m" in text
    assert f"{on_disk['gps']['mean_error_m']:.1f} m" in text
    for paper in ("10.7 m", "12.5 m", "23.2 m", "7.0 m", "9.6 m", "9.7 m", "27.0 m"):
        assert paper in text


def test_signs_images_mode_runs_both_curves(signs_world) -> None:
    tmp, ds = signs_world
    out = tmp / "report_img"
    loc = triangulating_locator()
    cfg = SignsEvalConfig(mode="images", n_maps=1)
    res = eval_signs(ds, tmp / "map", out, cfg, locators={"images": loc, "text": loc},
                     progress=False)  # fmt: skip
    assert res["mode"] == "images"
    assert res["ground_truth_text"]["mean_error_m"] == pytest.approx(res["mean_error_m"])
    assert (out / "figures" / "signs_cdf.png").is_file()


def test_signs_without_images_pipeline_counts_every_pose_as_error(signs_world) -> None:
    tmp, ds = signs_world

    def broken(*a, **k):
        raise InputError("the images pipeline is absent")

    res = eval_signs(ds, tmp / "map", tmp / "r", SignsEvalConfig(mode="images"),
                     locators={"images": broken, "text": triangulating_locator()},
                     progress=False)  # fmt: skip
    assert res["failure_rate"] == 1.0 and res["mean_error_m"] is None
    assert all(p["status"] == "error" for p in res["per_pose"])
    assert (tmp / "r" / "report.html").is_file()


def test_photos_end_to_end(tmp_path: Path) -> None:
    ds = write_photos_dataset(tmp_path / "pds", n_q=6)
    out = tmp_path / "preport"
    tagger = noisy_geotagger(ds, fail="queries/q00002.jpg", unknown="queries/q00004.jpg")
    res = eval_photos(ds, out, PhotosEvalConfig(n_views=2), geotagger=tagger, index=object(),
                      progress=False)  # fmt: skip
    doc = json.loads((out / "results.json").read_text())
    assert PHOTOS_KEYS <= set(doc)
    for k in ("user", "scene", "distance", "gps_sensor"):
        assert set(doc[k]) >= {"mean_error_m", "median_error_m", "std_m"}
    assert set(doc["heading"]) >= {"mean_error_deg", "median_error_deg", "std_deg"}
    assert doc["n_queries"] == 6
    assert doc["located_fraction"] == pytest.approx(4 / 6)
    rows = {r["name"]: r for r in doc["per_query"]}
    assert rows["queries/q00002.jpg"]["status"] == "error"
    assert rows["queries/q00004.jpg"]["status"] == "unknown"
    user = np.array([r["user_error_m"] for r in doc["per_query"] if r["status"] == "ok"])
    assert doc["user"]["mean_error_m"] == pytest.approx(user.mean())
    assert doc["user"]["std_m"] == pytest.approx(user.std())
    assert doc["user"]["mean_error_m"] < 10 < doc["gps_sensor"]["mean_error_m"]
    assert 0 < doc["heading"]["mean_error_deg"] < 20
    assert doc["distance"]["mean_error_m"] < 6
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figs == ["photos_errors.png", "query_0.png", "query_1.png"]
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 3
    text = _html_numbers(page)
    assert f"{doc['user']['mean_error_m']:.2f} m" in text
    assert f"{doc['heading']['mean_error_deg']:.2f} deg" in text
    for paper in ("10.536 m", "14.050 m", "21.442 deg", "38.632 m", "49.554 m"):
        assert paper in text
    assert res["n_queries"] == 6


def test_bad_datasets_are_dataset_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="not found"):
        eval_photos(tmp_path / "nope", tmp_path / "o", index=object())
    d = tmp_path / "bad"
    d.mkdir()
    (d / "manifest.json").write_text('{"format": "geosense-photos-dataset", "version": 1}')
    with pytest.raises(DatasetError, match="expected format") as e:
        eval_signs(d, tmp_path / "m", tmp_path / "o")
    assert "geosense-signs-dataset" in str(e.value)
    lmap = tiny_map()
    ds = write_signs_dataset(tmp_path / "s", lmap, n_poses=2)
    lines = (ds / "poses.jsonl").read_text().splitlines()
    (ds / "poses.jsonl").write_text(lines[0] + "\n{not json\n")
    with pytest.raises(DatasetError, match=r"poses.jsonl:2"):
        eval_signs(ds, lmap, tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_config_rejects_unknown_keys_and_modes() -> None:
    with pytest.raises(InputError, match="unknown"):
        SignsEvalConfig.from_dict({"mode": "text", "sede": 1})
    with pytest.raises(InputError, match="mode"):
        SignsEvalConfig(mode="video")
    with pytest.raises(InputError, match="unknown"):
        PhotosEvalConfig.from_dict({"views": 2})


def test_report_table_formats() -> None:
    assert report.fmt(float("nan")) == "-"
    assert report.pct(0.0233) == "2.3%"


def test_signs_text_mode_with_the_real_engine(signs_world) -> None:
    pytest.importorskip("geosense.signs.locate", reason="sign engine not available")
    tmp, ds = signs_world
    res = eval_signs(ds, tmp / "map", tmp / "real", SignsEvalConfig(n_maps=1), progress=False)
    by_id = {p["pose_id"]: p for p in res["per_pose"]}
    assert by_id[1]["status"] == "unknown"  # text in 1 photo of 4: not enough data
    assert all(p["status"] == "ok" for k, p in by_id.items() if k != 1)
    # 3-deg compass noise, 6+ signs in view: metres, far better than the 15 m GPS
    assert res["mean_error_m"] < 5.0 < res["gps"]["mean_error_m"]
    assert res["association_failure_rate"] == 0.0
    assert res["parameters"]["engine"] is not None


def test_images_result_adapter_uses_words_per_image() -> None:
    from dataclasses import dataclass

    from geosense.eval.signs_eval import _pose_run_from_images_result

    @dataclass
    class FakeImagesEstimate:
        words: tuple

        def to_dict(self) -> dict:
            return {"status": "ok", "lat": 1.0, "lon": 2.0, "words_per_image": [2, 0, 1],
                    "images": [{"big": "ocr dump"}], "associations": []}  # fmt: skip

    words = ({"text": "A", "image": 0, "box": [0, 0, 1, 1]}, {"text": "B", "image": 2})
    run = _pose_run_from_images_result(FakeImagesEstimate(words), 3)
    assert run.words_per_photo == [2, 0, 1]
    assert [w["text"] for w in run.words] == ["A", "B"]
    assert "images" not in run.estimate and run.estimate["lat"] == 1.0
