"""`geosense demo` end to end on the real Helsinki extract (small sizes)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from geosense.cli import main, sim_cmd


def _sim_commands() -> set[str]:
    return {c.name or c.callback.__name__ for c in sim_cmd.app.registered_commands}


@pytest.mark.slow
def test_demo_small_end_to_end(tmp_path: Path, capsys) -> None:
    if not {"signs", "photos"} <= _sim_commands():
        pytest.skip("the simulator commands (geosense simulate signs|photos) are not available")
    out = tmp_path / "demo"
    code = main(["demo", "-o", str(out), "--poses", "3", "--photos", "20", "--queries", "1",
                 "--json"])  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert code == 0, summary["failed"]
    assert summary == json.loads((out / "summary.json").read_text())
    for d in ("map", "signs-dataset", "signs-report", "photos-dataset", "photos-report"):
        assert (out / d).is_dir(), d
    assert summary["signs"]["n_poses"] == 3 and summary["photos"]["n_queries"] == 1
    page = re.sub(r"<[^>]+>", " ", (out / "report.html").read_text())
    assert "Sign localization" in page and "Photo geotagging" in page
    gps = summary["signs"]["gps"]["mean_error_m"]
    assert f"{gps:.1f} m" in page
    assert set(summary["timings_s"]) == {
        "map", "simulate signs", "eval signs", "simulate photos", "index photos", "eval photos"
    }  # fmt: skip
    # the index records the demo's map and the report is anchored on it without --map
    manifest = json.loads((out / "photos-index" / "index.json").read_text())
    assert Path(manifest["map"]["path"]) == (out / "map").resolve()
    if summary["photos"]["located_fraction"] > 0:  # anchored: AMIGO's own answer beside it
        assert summary["photos"]["amigo"] is not None


def test_summary_shows_the_anchored_figures_beside_amigos() -> None:
    """With a map the photos rows carry AMIGO's own answer on the same queries beside the
    anchored one (``results.json`` ``amigo``); without it they do not appear."""
    from geosense.demo import format_summary

    stats = {"mean_error_m": 5.0, "median_error_m": 3.0}
    ph = {
        "located_fraction": 1.0, "user": stats, "scene": stats, "gps_sensor": stats,
        "heading": {"mean_error_deg": 4.0, "median_error_deg": 2.0},
        "amigo": {"user": {"median_error_m": 31.5}, "heading": {"median_error_deg": 66.0}},
        "n_anchored": 2, "n_rotation_only": 1, "n_ambiguous": 0,
    }  # fmt: skip
    text = format_summary({"photos": ph, "report": "r"})
    assert "user median error, AMIGO only" in text and "31.5" in text
    assert "viewing angle median, AMIGO only" in text and "66.0" in text
    assert "2/1/0" in text
    del ph["amigo"]
    assert "AMIGO only" not in format_summary({"photos": ph, "report": "r"})
