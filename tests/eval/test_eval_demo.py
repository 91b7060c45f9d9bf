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
        "map", "simulate signs", "eval signs", "simulate photos", "eval photos"
    }  # fmt: skip
