"""`geosense signs` commands."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from geosense.cli import signs_read
from geosense.cli._common import print_json, ray_address_option, workers_option

app = typer.Typer(
    help="Sign localization: read signs, locate from words and bearings.", no_args_is_help=True
)
app.command("read")(signs_read.read)


@app.command("locate")
def locate(
    obs_file: Path | None = typer.Argument(
        None, help='OBS.json: {"observations": [{"text", "bearing_deg", "confidence"}], "gps"}.'
    ),
    map_dir: Path = typer.Option(
        ..., "--map", help="Map folder (`geosense map build`) or tile folder (`map split`)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    as_geojson: bool = typer.Option(False, "--geojson", help="Print a GeoJSON FeatureCollection."),
    seed: int | None = typer.Option(None, "--seed", help="Random seed (reproducible runs)."),
    config: Path | None = typer.Option(None, "--config", help="Engine settings (JSON file)."),
    paper: bool = typer.Option(False, "--paper", help="The paper's method, none of ours."),
    settings: list[str] | None = typer.Option(
        None, "--set", help="Override one setting, e.g. --set n_particles=2000 (repeatable)."
    ),
    image: list[Path] | None = typer.Option(
        None, "--image", help="Photo of signs (repeatable; instead of OBS.json)."
    ),
    heading: list[float] | None = typer.Option(
        None, "--heading", help="Compass heading of each --image (default: EXIF)."
    ),
    fov_deg: float | None = typer.Option(None, "--fov-deg", help="Field of view if no EXIF."),
    engine: str = typer.Option("rapidocr", "--engine", help="OCR: rapidocr | tesseract."),
    lang: str | None = typer.Option(None, "--lang", help="Tesseract languages (rus+eng)."),
    scripts: str | None = typer.Option(
        None, "--scripts", help="Scripts to re-read, e.g. kor,tha (default: from the map)."
    ),
    fast: bool = typer.Option(False, "--fast", help="Fast text spotting (see signs read)."),
    det_model: Path | None = typer.Option(None, "--det-model", help=signs_read.DET_MODEL_HELP),
    rec_model: Path | None = typer.Option(None, "--rec-model", help=signs_read.REC_MODEL_HELP),
    rec_keys: Path | None = typer.Option(None, "--rec-keys", help=signs_read.REC_KEYS_HELP),
    bearing: str = typer.Option("word", "--bearing", help="word (per box) | photo (paper)."),
    workers: int | None = workers_option(),
    ray_address: str | None = ray_address_option(),
) -> None:
    """Locate the observer from words read on signs and the compass bearings they were seen at."""
    from geosense.errors import InputError
    from geosense.maps import LandmarkMap
    from geosense.signs.locate import as_generator, load_observations, locate_signs

    # every input is checked before the map loads or an OCR engine starts
    cfg = _engine_config(config, paper, settings or [])
    fmt = _output_format(as_json, as_geojson)
    rng = as_generator(seed)
    from geosense.parallel import check_workers, resolve_address

    if (check_workers(workers) not in (None, 1) or ray_address is not None) and (
        image or not (map_dir / "tiles.json").is_file()
    ):
        raise InputError(
            "--workers and --ray-address apply to OBS.json on a tile folder (--map TILES) only"
        )
    resolve_address(ray_address, workers)
    if image and obs_file is not None:
        raise InputError(
            f"give either an observation file ({obs_file}) or --image photos, not both"
        )
    if image:
        res = signs_read.locate_images_cmd(
            map_dir, image, heading, fov_deg=fov_deg, engine=engine, lang=lang,
            scripts=scripts, fast=fast, bearing=bearing, rng=rng, config=cfg,
            models=signs_read.model_options(det_model, rec_model, rec_keys),
        )  # fmt: skip
        if fmt == "json":
            print_json(res.to_dict())
            return
        _print_estimate(res.estimate, fmt)
        if fmt == "text":
            signs_read.print_images_words(res)
        return
    if heading or fov_deg is not None:
        raise InputError("--heading and --fov-deg apply to --image photos only")
    if obs_file is None:
        raise InputError("give an observation file (OBS.json) or --image photos")
    obs = load_observations(obs_file)
    if (map_dir / "tiles.json").is_file():
        from geosense.signs.tiled import locate_tiled
        from geosense.tiles import TileSet

        est, _ = locate_tiled(
            TileSet.load(map_dir), obs.readings, rng=rng, config=cfg, gps=obs.gps,
            n_images=obs.n_images, workers=workers, ray_address=ray_address,
        )  # fmt: skip
    else:
        est = locate_signs(LandmarkMap.load(map_dir), obs, rng=rng, config=cfg)
    _print_estimate(est, fmt)


@app.command("track")
def track(
    walk_file: Path = typer.Argument(
        ..., help="Walk file (geosense-walk v1: steps of observations + pedometer/compass legs)."
    ),
    map_dir: Path = typer.Option(..., "--map", help="Map folder (`geosense map build`)."),
    as_json: bool = typer.Option(False, "--json", help="Print the track as JSON."),
    as_geojson: bool = typer.Option(
        False, "--geojson", help="Print a GeoJSON FeatureCollection (LineString + points)."
    ),
    seed: int | None = typer.Option(None, "--seed", help="Random seed (reproducible runs)."),
    config: Path | None = typer.Option(None, "--config", help="Tracker settings (JSON file)."),
    settings: list[str] | None = typer.Option(
        None, "--set", help="Override one tracker setting, e.g. --set n_particles=4000."
    ),
) -> None:
    """Track a walker along a walk: signs read at each stop + the odometry between stops."""
    from geosense import config as cfgload
    from geosense.maps import LandmarkMap
    from geosense.signs.locate import as_generator
    from geosense.signs.track import TrackConfig, track_signs
    from geosense.signs.walk_file import load_walk

    # every input is checked before the map loads
    cfg = TrackConfig()
    if config is not None:
        cfg = cfgload.load_file(TrackConfig, config, base=cfg)
    cfg = cfgload.load(TrackConfig, cfgload.settings(settings or []), base=cfg)
    fmt = _output_format(as_json, as_geojson)
    rng = as_generator(seed)
    walk = load_walk(walk_file)
    tr = track_signs(walk, LandmarkMap.load(map_dir), cfg, rng)
    if fmt == "json":
        print_json(tr.to_dict())
        return
    if fmt == "geojson":
        print_json(tr.to_geojson())
        return
    typer.echo(f"walk {tr.walk_id}: {tr.n_located} of {len(tr)} poses located")
    for p in tr.poses:
        where = (
            f"{p.lat:.6f}, {p.lon:.6f} (radius {p.radius_m:.1f} m)" if p.lat is not None else "-"
        )
        why = f" ({p.reason})" if p.reason else ""
        typer.echo(
            f"  step {p.step}: {p.status}{why} {where}; {p.update}, "
            f"{p.n_matched} of {p.n_readings} words matched"
        )


# ------------------------------------------------------------------------------ helpers
def _engine_config(path: Path | None, paper: bool, settings: list[str]) -> Any:
    """``--paper`` (the preset), then the ``--config`` file, then each ``--set``."""
    from geosense import config as cfgload
    from geosense.signs.config import SignConfig

    cfg = SignConfig.paper() if paper else SignConfig()
    if path is not None:
        cfg = cfgload.load_file(SignConfig, path, base=cfg)
    return cfgload.load(SignConfig, cfgload.settings(settings), base=cfg)


def _output_format(as_json: bool, as_geojson: bool) -> str:
    if as_json and as_geojson:
        from geosense.errors import InputError

        raise InputError("--json and --geojson exclude each other")
    return "json" if as_json else "geojson" if as_geojson else "text"


def _print_estimate(est: Any, fmt: str) -> None:
    if fmt == "json":
        print_json(est.to_dict())
        return
    if fmt == "geojson":
        print_json(est.to_geojson())
        return
    if est.located:
        n_ok = sum(a.status == "matched" for a in est.associations)
        typer.echo(
            f"{est.status}: {est.lat:.6f}, {est.lon:.6f} (radius {est.radius_m:.1f} m; "
            f"{n_ok} of {len(est.associations)} words matched)"
            + (f"; {est.detail}" if est.detail else "")
        )
    else:
        typer.echo(f"unknown: {est.reason}" + (f" ({est.detail})" if est.detail else ""))
    for a in est.associations:
        where = f"-> {a.name} [{a.landmark_id}] p={a.probability:.2f}" if a.landmark_id else ""
        typer.echo(f"  {a.text!r} at {a.bearing_deg:.1f} deg: {a.status} {where}".rstrip())
    for rank, h in enumerate(est.hypotheses[1:], start=2):
        typer.echo(f"  hypothesis {rank}: {h.lat:.6f}, {h.lon:.6f} p={h.probability:.3f}")
