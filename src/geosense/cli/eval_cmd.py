"""`geosense eval` commands."""

from __future__ import annotations

from pathlib import Path

import typer

from geosense.cli._common import (
    output_option,
    print_json,
    ray_address_option,
    seed_option,
    workers_option,
)

app = typer.Typer(
    help="Evaluate both pipelines and write paper-style reports.", no_args_is_help=True
)


@app.command("signs")
def signs(
    dataset: Path = typer.Argument(..., help="Dataset folder from `geosense simulate signs`."),
    map_path: Path = typer.Option(..., "--map", help="Landmark map folder."),
    out: Path = output_option("Report folder to write (a new folder, or a report to replace)."),
    mode: str = typer.Option("text", help="text: ground-truth words; images: whole pipeline."),
    seed: int = seed_option(help="Base random seed; pose k draws from the seed pair (seed, k)."),
    use_gps: bool = typer.Option(False, help="Give the phone GPS fix to the engine as a prior."),
    maps: int = typer.Option(3, min=0, help="Number of sample poses drawn as bird's-eye maps."),
    workers: int | None = workers_option(),
    ray_address: str | None = ray_address_option(),
    as_json: bool = typer.Option(False, "--json", help="Print the headline results as JSON."),
) -> None:
    """Locate every pose of a sign dataset; results.json + figures + report.html in OUT."""
    from geosense.config import load
    from geosense.eval.run import HEADLINE_SIGNS, eval_signs, headline
    from geosense.eval.signs_eval import SignsEvalConfig

    settings = {"mode": mode, "seed": seed, "use_gps": use_gps, "n_maps": maps}
    cfg = load(SignsEvalConfig, settings, what="eval signs")
    res = eval_signs(dataset, map_path, out, cfg, workers=workers, ray_address=ray_address)
    summary = {**headline(res, HEADLINE_SIGNS), "report": str(out / "report.html")}
    if as_json:
        print_json(summary)
    else:
        typer.echo(_signs_line(summary))


@app.command("photos")
def photos(
    dataset: Path = typer.Argument(..., help="Dataset folder from `geosense simulate photos`."),
    out: Path = output_option("Report folder to write (a new folder, or a report to replace)."),
    index: Path = typer.Option(None, help="Photo index folder (default DATASET/index)."),
    rebuild_index: bool = typer.Option(False, help="Rebuild the index even if it exists."),
    map_path: Path = typer.Option(
        None, "--map", help="Map: anchors every query on it, and draws the bird's-eye views."
    ),
    views: int = typer.Option(3, min=0, help="Number of sample queries drawn as bird's-eye views."),
    workers: int | None = workers_option(),
    ray_address: str | None = ray_address_option(),
    as_json: bool = typer.Option(False, "--json", help="Print the headline results as JSON."),
) -> None:
    """Geotag every query of a photo dataset; results.json + figures + report.html in OUT."""
    from geosense.config import load
    from geosense.eval.photos_eval import PhotosEvalConfig
    from geosense.eval.run import HEADLINE_PHOTOS, eval_photos, headline

    cfg = load(PhotosEvalConfig, {"n_views": views}, what="eval photos")
    res = eval_photos(dataset, out, cfg, index_path=index, rebuild_index=rebuild_index,
                      map_path=map_path, workers=workers, ray_address=ray_address)  # fmt: skip
    summary = {**headline(res, HEADLINE_PHOTOS), "report": str(out / "report.html")}
    if as_json:
        print_json(summary)
    else:
        typer.echo(_photos_line(summary))


def _m(v: object) -> str:
    return "-" if v is None else f"{float(v):.1f} m"  # type: ignore[arg-type]


def _signs_line(s: dict) -> str:
    return (
        f"{s['n_poses']} poses: mean {_m(s['mean_error_m'])}, median {_m(s['median_error_m'])}, "
        f"failures {100 * (s['failure_rate'] or 0):.1f}%; GPS mean {_m(s['gps']['mean_error_m'])}"
        f"\nreport: {s['report']}"
    )


def _photos_line(s: dict) -> str:
    h = s["heading"]["mean_error_deg"]
    return (
        f"{s['n_queries']} queries, {100 * (s['located_fraction'] or 0):.1f}% located: user "
        f"{_m(s['user']['mean_error_m'])}, scene {_m(s['scene']['mean_error_m'])}, heading "
        f"{'-' if h is None else f'{h:.1f} deg'}; GPS {_m(s['gps_sensor']['mean_error_m'])}"
        f"\nreport: {s['report']}"
    )
