"""`geosense eval signs|photos` and the demo's reporting, through the CLI entry point."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from eval_synth import (
    noisy_geotagger,
    tiny_map,
    triangulating_locator,
    write_photos_dataset,
    write_signs_dataset,
)

from geosense import demo
from geosense.cli import main
from geosense.eval import photos_eval, report, signs_eval


def test_cli_eval_signs_json(tmp_path: Path, capsys, monkeypatch) -> None:
    lmap = tiny_map()
    lmap.save(tmp_path / "map")
    ds = write_signs_dataset(tmp_path / "ds", lmap, n_poses=5)
    monkeypatch.setattr(signs_eval, "text_locator", lambda *a, **k: triangulating_locator())
    out = tmp_path / "rep"
    code = main(["eval", "signs", str(ds), "--map", str(tmp_path / "map"), "-o", str(out),
                 "--maps", "1", "--json"])  # fmt: skip
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    assert s["n_poses"] == 5 and s["report"] == str(out / "report.html")
    assert s["mean_error_m"] == json.loads((out / "results.json").read_text())["mean_error_m"]
    assert "per_pose" not in s


def test_cli_eval_photos_text(tmp_path: Path, capsys, monkeypatch) -> None:
    ds = write_photos_dataset(tmp_path / "pds", n_q=4)
    built = []

    def fake_open(d, path, rebuild=False, **kw):
        built.append((path, rebuild))
        return object()

    monkeypatch.setattr("geosense.eval.run.open_index", fake_open)
    monkeypatch.setattr(photos_eval, "default_geotagger", lambda *a: noisy_geotagger(ds))
    out = tmp_path / "prep"
    assert main(["eval", "photos", str(ds), "-o", str(out), "--views", "1"]) == 0
    text = capsys.readouterr().out
    doc = json.loads((out / "results.json").read_text())
    assert f"user {doc['user']['mean_error_m']:.1f} m" in text
    assert f"report: {out / 'report.html'}" in text
    assert built == [(ds / "index", False)]


def test_cli_bad_input_is_one_line_exit_2(tmp_path: Path, capsys) -> None:
    code = main(["eval", "signs", str(tmp_path / "missing"), "--map", str(tmp_path),
                 "-o", str(tmp_path / "o")])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("geosense: error:") and "\n" not in err
    lmap = tiny_map()
    ds = write_signs_dataset(tmp_path / "ds", lmap, n_poses=2)
    code = main(["eval", "signs", str(ds), "--map", str(tmp_path / "nomap"), "-o",
                 str(tmp_path / "o"), "--mode", "video"])  # fmt: skip
    assert code == 2
    assert "mode" in capsys.readouterr().err


def test_combined_report_has_both_sections(tmp_path: Path) -> None:
    lmap = tiny_map()
    ds = write_signs_dataset(tmp_path / "ds", lmap, n_poses=4)
    pds = write_photos_dataset(tmp_path / "pds", n_q=3)
    from geosense.eval.run import eval_photos, eval_signs

    s = eval_signs(ds, lmap, tmp_path / "s", locators={"text": triangulating_locator()},
                   progress=False)  # fmt: skip
    p = eval_photos(pds, tmp_path / "p", geotagger=noisy_geotagger(pds), index=object(),
                    progress=False)  # fmt: skip
    page = report.write_combined_report(tmp_path / "all.html", [tmp_path / "s", tmp_path / "p"],
                                        title="both").read_text()  # fmt: skip
    assert "Sign localization" in page and "Photo geotagging" in page
    n_png = sum(len(list((tmp_path / d / "figures").glob("*.png"))) for d in "sp")
    assert page.count("data:image/png;base64,") == n_png >= 4
    assert f"{s['mean_error_m']:.1f} m" in page and f"{p['user']['mean_error_m']:.2f} m" in page
    from geosense.eval.run import HEADLINE_SIGNS, headline

    sg = headline(s, (*HEADLINE_SIGNS, "ground_truth_text"))  # what the demo keeps
    summary = {"signs": {**sg, "mode": "text"}, "photos": p, "failed": {"x": "boom"},
               "timings_s": {"map": 1.0}, "total_s": 2.0, "report": "r.html"}  # fmt: skip
    table = demo.format_summary(summary)
    assert f"{s['mean_error_m']:.1f} m" in table and "10.536 m" in table
    assert "FAILED x: boom" in table and "report: r.html" in table
    honesty = {ln.split("  ")[0]: ln.split()[-2] for ln in table.splitlines() if "signs:" in ln}
    assert honesty["signs: ambiguous"] == f"{100 * s['ambiguous_rate']:.1f}%"
    assert honesty['signs: confident far-off "ok"'] == str(s["confident_far"])


def test_demo_steps_record_failures_and_skip_dependents() -> None:
    st = demo._Steps()
    assert st.run("a", lambda: 1) == 1
    assert st.run("b", lambda: 1 / 0) is None
    assert st.run("c", lambda: 3, needs=("b",)) is None
    assert st.run("d", lambda: 4, needs=("a",)) == 4
    assert "ZeroDivisionError" in st.failed["b"] and st.failed["c"].startswith("skipped")
    assert set(st.timings) == {"a", "b", "d"}
    with pytest.raises(Exception, match="poses"):
        demo.DemoConfig(poses=0)
