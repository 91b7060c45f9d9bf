"""`geosense simulate` commands."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from geosense.cli._common import print_json

app = typer.Typer(help="Simulate street-level datasets on a real OSM map.", no_args_is_help=True)

MAP = typer.Option(..., "--map", help="Map folder (from `geosense map build`).")
SEED = typer.Option(0, "--seed", help="Random seed: the same seed gives byte-identical images.")
OUT = typer.Option(..., "-o", "--out", help="Output dataset folder (must not exist or be empty).")
CONFIG = typer.Option(None, "--config", help="JSON file of parameters overriding the defaults.")
JSON = typer.Option(False, "--json", help="Print the manifest as JSON.")


def _config(cls: type, path: Path | None):  # type: ignore[no-untyped-def]
    from geosense.errors import InputError

    if path is None:
        return cls()
    try:
        return cls.from_dict(json.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, json.JSONDecodeError, TypeError) as exc:
        raise InputError(f"bad --config {path}: {exc}") from None


def _report(manifest: dict, out: Path, as_json: bool) -> None:
    if as_json:
        print_json(manifest)
    else:
        n = {k: v for k, v in manifest.items() if k.startswith("n_")}
        typer.echo(f"wrote {out}: " + ", ".join(f"{k[2:]} {v}" for k, v in n.items()))


@app.command("signs")
def signs(
    map_dir: Path = MAP,
    poses: int = typer.Option(..., "--poses", help="Number of walker poses (>= 1)."),
    seed: int = SEED,
    out: Path = OUT,
    config: Path | None = CONFIG,
    as_json: bool = JSON,
) -> None:
    """Sign-localization walk: 2-4 photos per pose toward signs, compass + phone GPS."""
    from geosense.maps import LandmarkMap
    from geosense.sim.scenarios import SignsConfig, _check_n, simulate_signs

    _check_n("--poses", poses)
    cfg = _config(SignsConfig, config)
    m = LandmarkMap.load(map_dir)
    _report(simulate_signs(m, out, poses=poses, seed=seed, config=cfg), out, as_json)


@app.command("photos")
def photos(
    map_dir: Path = MAP,
    n_photos: int = typer.Option(..., "--photos", help="Collection photos (>= 1)."),
    queries: int = typer.Option(..., "--queries", help="Query photos (>= 1)."),
    seed: int = SEED,
    out: Path = OUT,
    config: Path | None = CONFIG,
    as_json: bool = JSON,
) -> None:
    """Crowd-sourced collection around popular places (EXIF GPS) plus query photos."""
    from geosense.maps import LandmarkMap
    from geosense.sim.scenarios import PhotosConfig, _check_n, simulate_photos

    _check_n("--photos", n_photos)
    _check_n("--queries", queries)
    cfg = _config(PhotosConfig, config)
    m = LandmarkMap.load(map_dir)
    manifest = simulate_photos(m, out, photos=n_photos, queries=queries, seed=seed, config=cfg)
    _report(manifest, out, as_json)
