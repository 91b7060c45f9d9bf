"""Report folders: ``results.json`` + ``figures/*.png`` + one self-contained ``report.html``.

The HTML page embeds every figure as a base64 PNG and carries its own CSS: no external asset,
it opens offline and can be mailed as one file. Each results table puts geosense's numbers
beside the papers' published ones (:data:`PAPER_SIGNS`, :data:`PAPER_AMIGO`).

Folders are written atomically (:func:`geosense.atomic.output_dir`): a failed run leaves the
previous report as it was, and ``-o`` replaces only a report of the same kind.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from geosense.atomic import output_dir, write_json, write_text
from geosense.eval import plots

log = logging.getLogger(__name__)

REPORT_KIND = "eval-report"
"""Output kind of a report folder (signs or photos): ``eval -o`` replaces only a report."""

PAPER_SIGNS: dict[str, dict[str, float | None]] = {
    "Freiburg": {
        "pipeline_mean_m": 10.7,
        "text_mean_m": 7.0,
        "gps_mean_m": 27.0,
        "text_spotting_failure_rate": 0.183,
        "association_failure_rate": None,
    },
    "London": {
        "pipeline_mean_m": 12.5,
        "text_mean_m": 9.6,
        "gps_mean_m": None,
        "text_spotting_failure_rate": 0.533,
        "association_failure_rate": 0.0233,
    },
    "Zurich": {
        "pipeline_mean_m": 23.2,
        "text_mean_m": 9.7,
        "gps_mean_m": None,
        "text_spotting_failure_rate": 0.576,
        "association_failure_rate": 0.0366,
    },
}
"""Paper 1 (text-based sign localization), Section V: mean errors per dataset."""

PAPER_AMIGO: dict[str, tuple[float, float]] = {
    "user": (10.536, 14.806),
    "scene": (14.050, 19.883),
    "heading": (21.442, 34.381),
    "gps_sensor": (38.632, 49.554),
}
"""AMIGO Table 1: (mean error, std) of user / scene location (m), viewing angle (deg), GPS (m).
175 of 803 queries located; 93.7% of user locations within 20 m."""

CSS = """
body{font-family:DejaVu Sans,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
color:#222;padding:0 1em}
h1{font-size:1.6em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:1em 0}th,td{border:1px solid #ccc;padding:.35em .7em;
text-align:right}th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}
td.ours{font-weight:bold;background:#fff7e6}figure{margin:1.5em 0}figure img{max-width:100%;
border:1px solid #eee}figcaption{font-size:.9em;color:#555}.note{color:#666;font-size:.9em}
code{background:#f4f4f4;padding:0 .25em}
"""


@dataclass(frozen=True)
class Section:
    """One part of a report page: a heading, HTML tables/paragraphs, figures (title, PNG path)."""

    title: str
    body_html: str
    figures: list[tuple[str, Path]]


def fmt(v: Any, digits: int = 1, suffix: str = "") -> str:
    """Number for a table cell; ``-`` for missing values.

    >>> fmt(10.536, 2, " m"), fmt(None), fmt(0.5)
    ('10.54 m', '-', '0.5')
    """
    if v is None:
        return "-"
    try:
        f = float(v)
    except (TypeError, ValueError):
        return html.escape(str(v))
    if f != f:  # NaN
        return "-"
    return f"{f:.{digits}f}{suffix}"


def pct(v: Any) -> str:
    """Fraction as a percentage cell: ``0.183 -> '18.3%'``.

    >>> pct(0.183), pct(None)
    ('18.3%', '-')
    """
    return "-" if v is None else f"{100 * float(v):.1f}%"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], ours_col: int = 1) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = []
    for r in rows:
        cells = []
        for i, c in enumerate(r):
            cls = ' class="ours"' if i == ours_col else ""
            cells.append(f"<td{cls}>{c}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{h}</tr>{''.join(body)}</table>"


# --------------------------------------------------------------------------------- signs
def signs_table_html(res: dict[str, Any]) -> str:
    """Results beside paper 1's numbers (Freiburg / London / Zurich)."""
    p = PAPER_SIGNS
    gt = res.get("ground_truth_text") or {}
    text_mode = res.get("mode") == "text"
    pipe = None if text_mode else res.get("mean_error_m")
    text = res.get("mean_error_m") if text_mode else gt.get("mean_error_m")
    rows = [
        [
            "mean error, whole pipeline (images)",
            fmt(pipe, 1, " m"),
            *(fmt(p[c]["pipeline_mean_m"], 1, " m") for c in p),
        ],
        [
            "mean error, ground-truth text",
            fmt(text, 1, " m"),
            *(fmt(p[c]["text_mean_m"], 1, " m") for c in p),
        ],
        [
            "mean error, phone GPS",
            fmt(res["gps"]["mean_error_m"], 1, " m"),
            *(fmt(p[c]["gps_mean_m"], 1, " m") for c in p),
        ],
        ["median error", fmt(res.get("median_error_m"), 1, " m"), "-", "-", "-"],
        ["median error, phone GPS", fmt(res["gps"]["median_error_m"], 1, " m"), "-", "-", "-"],
        ["within 10 m", pct(res.get("within_10m")), "-", "-", "-"],
        ["within 25 m", pct(res.get("within_25m")), "-", "80%", "60%"],
        ["failure rate (unknown)", pct(res.get("failure_rate")), "-", "-", "-"],
        [
            "text-spotting failures",
            pct(res.get("text_spotting_failure_rate")),
            *(pct(p[c]["text_spotting_failure_rate"]) for c in p),
        ],
        [
            "association failures",
            pct(res.get("association_failure_rate")),
            *(pct(p[c]["association_failure_rate"]) for c in p),
        ],
        ["better than GPS", pct(res.get("better_than_gps_fraction")), "85%", "-", "-"],
        ["poses", str(res["n_poses"]), "60", "-", "-"],
    ]
    return _table(["", "geosense", "paper: Freiburg", "paper: London", "paper: Zurich"], rows)


def signs_figures(
    evaluation: Any, lmap: Any, ds: Any, fig_dir: Path, *, progress: bool = False
) -> list[tuple[str, Path]]:
    """Write the sign figures into ``fig_dir``; returns (title, path) pairs."""
    from geosense.eval.signs_eval import pose_errors, sample_poses

    res_main = pose_errors(evaluation.per_pose)
    res_text = pose_errors(evaluation.baseline)
    gps = pose_errors(evaluation.per_pose, "gps_error_m")
    curves: dict[str, Any] = {}
    if evaluation.config.mode != "text":
        curves["geosense (images)"] = res_main
    curves["ground-truth text"] = res_text
    curves["GPS"] = gps
    figs = [
        (
            "Cumulative error (paper 1, Fig. 4)",
            plots.plot_cdf(
                curves, fig_dir / "signs_cdf.png", title="Cumulative localization error"
            ),
        ),
        (
            "Error histogram (paper 1, Figs. 5-6)",
            plots.plot_histogram(
                {k: v for k, v in curves.items() if k != "GPS"} or curves,
                fig_dir / "signs_histogram.png",
                title="Localization error histogram",
            ),
        ),
    ]
    poses = {p["pose_id"]: p for p in ds.poses}
    for rec in sample_poses(evaluation.per_pose, evaluation.config.n_maps):
        try:
            path = plots.plot_sign_pose(
                lmap, poses[rec["pose_id"]], rec, ds.root, fig_dir / f"pose_{rec['pose_id']}.png"
            )
        except Exception as exc:  # a figure must not sink the report
            log.warning("cannot draw pose %s: %s", rec["pose_id"], exc)
            continue
        figs.append((f"Pose {rec['pose_id']}: error {rec['error_m']:.1f} m", path))
    return figs


def signs_section(res: dict[str, Any], figs: list[tuple[str, Path]]) -> Section:
    mode = res.get("mode", "text")
    body = (
        f"<p>{res['n_poses']} poses, mode <code>{html.escape(mode)}</code>: "
        f"mean error <b>{fmt(res['mean_error_m'], 1, ' m')}</b>, median "
        f"{fmt(res['median_error_m'], 1, ' m')}; phone GPS mean "
        f"<b>{fmt(res['gps']['mean_error_m'], 1, ' m')}</b>. Means are over located poses; "
        "within-X fractions count failures as misses.</p>" + signs_table_html(res)
    )
    return Section("Sign localization (text-based, paper 1)", body, figs)


def write_signs_report(
    evaluation: Any, lmap: Any, ds: Any, out: str | Path, *, progress: bool = False
) -> dict[str, Any]:
    """Write ``out/{results.json, figures/, report.html}`` atomically; returns results."""
    res = evaluation.results()
    with output_dir(out, kind=REPORT_KIND) as tmp:
        (tmp / "figures").mkdir()
        figs = signs_figures(evaluation, lmap, ds, tmp / "figures", progress=progress)
        write_json(tmp / "results.json", res)
        _write_figure_list(tmp, figs)
        sec = signs_section(res, figs)
        write_text(tmp / "report.html", render_html("geosense: sign localization", [sec]))
        make_readable(tmp)
    return res


# -------------------------------------------------------------------------------- photos
def photos_table_html(res: dict[str, Any]) -> str:
    """AMIGO Table 1 layout, geosense beside the paper."""
    a = PAPER_AMIGO
    rows = []
    for key, label, unit in (
        ("user", "user location", " m"),
        ("scene", "scene location", " m"),
        ("heading", "viewing angle", " deg"),
        ("distance", "user-scene distance", " m"),
        ("gps_sensor", "GPS sensor location", " m"),
    ):
        d = res[key]
        mean = d.get("mean_error_deg", d.get("mean_error_m"))
        std = d.get("std_deg", d.get("std_m"))
        med = d.get("median_error_deg", d.get("median_error_m"))
        pm, ps = a.get(key, (None, None))
        rows.append(
            [
                label,
                fmt(mean, 2, unit),
                fmt(std, 2, unit),
                fmt(med, 2, unit),
                fmt(pm, 3, unit),
                fmt(ps, 3, unit),
            ]
        )
    rows.append(["located", pct(res["located_fraction"]), "", "", pct(175 / 803), ""])
    rows.append(["user within 20 m", pct(res.get("user_within_20m")), "", "", "93.7%", ""])
    return _table(
        ["", "geosense mean", "std", "median", "AMIGO mean", "AMIGO std"], rows, ours_col=1
    )


def photos_figures(
    evaluation: Any, ds: Any, fig_dir: Path, *, lmap: Any = None
) -> list[tuple[str, Path]]:
    """Write the photo figures into ``fig_dir``; returns (title, path) pairs."""
    from geosense.eval.photos_eval import sample_queries

    figs = [
        (
            "Error distribution (AMIGO, Fig. 4)",
            plots.plot_photo_errors(evaluation.per_query, fig_dir / "photos_errors.png"),
        )
    ]
    for k, rec in enumerate(sample_queries(evaluation.per_query, evaluation.config.n_views)):
        try:
            path = plots.plot_photo_view(
                rec,
                ds.root,
                fig_dir / f"query_{k}.png",
                lmap=lmap,
                collection=ds.collection_truth,
            )
        except Exception as exc:  # a figure must not sink the report
            log.warning("cannot draw query %s: %s", rec["name"], exc)
            continue
        figs.append((f"{rec['name']}: user error {rec['user_error_m']:.1f} m", path))
    return figs


def photos_section(res: dict[str, Any], figs: list[tuple[str, Path]]) -> Section:
    body = (
        f"<p>{res['n_queries']} queries, {pct(res['located_fraction'])} located: user location "
        f"mean error <b>{fmt(res['user']['mean_error_m'], 2, ' m')}</b>, scene "
        f"<b>{fmt(res['scene']['mean_error_m'], 2, ' m')}</b>, viewing angle "
        f"<b>{fmt(res['heading']['mean_error_deg'], 2, ' deg')}</b>; phone GPS "
        f"<b>{fmt(res['gps_sensor']['mean_error_m'], 2, ' m')}</b> on the same queries. "
        "Statistics over located queries, as in AMIGO Table 1.</p>" + photos_table_html(res)
    )
    return Section("Photo geotagging (AMIGO, paper 2)", body, figs)


def write_photos_report(
    evaluation: Any, ds: Any, out: str | Path, *, lmap: Any = None
) -> dict[str, Any]:
    """Write ``out/{results.json, figures/, report.html}`` atomically; returns results."""
    res = evaluation.results()
    with output_dir(out, kind=REPORT_KIND) as tmp:
        (tmp / "figures").mkdir()
        figs = photos_figures(evaluation, ds, tmp / "figures", lmap=lmap)
        write_json(tmp / "results.json", res)
        _write_figure_list(tmp, figs)
        sec = photos_section(res, figs)
        write_text(tmp / "report.html", render_html("geosense: photo geotagging", [sec]))
        make_readable(tmp)
    return res


def _write_figure_list(folder: Path, figs: list[tuple[str, Path]]) -> None:
    items = [{"title": t, "file": f"figures/{Path(p).name}"} for t, p in figs]
    write_json(folder / "figures" / "figures.json", items)


def load_section(report_dir: str | Path) -> Section:
    """Rebuild the page section of a finished report folder (for combined pages)."""
    import json

    d = Path(report_dir)
    res = json.loads((d / "results.json").read_text(encoding="utf-8"))
    items = json.loads((d / "figures" / "figures.json").read_text(encoding="utf-8"))
    figs = [(it["title"], d / it["file"]) for it in items]
    return photos_section(res, figs) if "n_queries" in res else signs_section(res, figs)


def write_combined_report(
    path: str | Path, report_dirs: Sequence[str | Path], *, title: str, intro_html: str = ""
) -> Path:
    """One self-contained page with the sections of several report folders."""
    sections = [load_section(d) for d in report_dirs]
    return write_text(path, render_html(title, sections, intro_html=intro_html))


def make_readable(folder: Path) -> None:
    """Give a report folder built in a private temp dir the usual permissions (umask)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(folder, 0o777 & ~mask)
    for p in folder.rglob("*"):
        os.chmod(p, (0o777 if p.is_dir() else 0o666) & ~mask)


# ---------------------------------------------------------------------------------- page
def _img_tag(path: Path, alt: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def render_html(title: str, sections: Sequence[Section], *, intro_html: str = "") -> str:
    """One self-contained HTML page: inline CSS, figures as base64 PNG ``data:`` URIs."""
    from geosense._version import __version__

    when = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p class='note'>geosense {html.escape(__version__)}, generated {when}. "
        "Paper numbers are the published ones (paper 1: Freiburg / London / Zurich; AMIGO "
        "Table 1: San Francisco); ours are measured on simulated data.</p>",
        intro_html,
    ]
    for sec in sections:
        parts.append(f"<h2>{html.escape(sec.title)}</h2>{sec.body_html}")
        for cap, path in sec.figures:
            parts.append(
                f"<figure>{_img_tag(path, cap)}<figcaption>{html.escape(cap)}</figcaption></figure>"
            )
    parts.append("</body></html>")
    return "\n".join(parts)
