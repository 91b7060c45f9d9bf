"""`geosense simulate` commands."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import typer

from geosense.cli._common import print_json

app = typer.Typer(help="Simulate street-level datasets on a real OSM map.", no_args_is_help=True)

MAP = typer.Option(..., "--map", help="Map folder (from `geosense map build`).")
SEED = typer.Option(
    "0", "--seed", metavar="S", help="Random seed >= 0: the same seed gives the same dataset."
)
OUT = typer.Option(..., "-o", "--out", help="Output dataset folder (must not exist or be empty).")
CONFIG = typer.Option(None, "--config", help="JSON file of parameters overriding the defaults.")
SET = typer.Option(
    None,
    "--set",
    metavar="KEY=VALUE",
    help="Override one parameter (after --config); dotted keys reach nested ones, e.g. "
    "world.map_error.p_blade=0.3. Repeatable.",
)
WORLD_AS_MAP = typer.Option(
    False,
    "--world-as-map",
    help="Build the world exactly from the map (no map errors: signs where the map's model "
    "puts them, outlines as mapped), as datasets were made before map errors existed.",
)
JSON = typer.Option(False, "--json", help="Print the manifest as JSON.")
_INT = re.compile(r"[+-]?\d+")


def _int(name: str, text: str) -> int:
    """An integer option parsed here, so a bad value is one line like every other error."""
    from geosense.errors import InputError

    if not _INT.fullmatch(text.strip()):
        raise InputError(f"{name} must be an integer, got {text!r}")
    return int(text)


def _config(
    cls: type,
    path: Path | None,
    sets: list[str] | None,
    *,
    world_as_map: bool = False,
    extra: dict[str, Any] | None = None,
) -> Any:
    """``cls`` from the defaults, then ``--config``, then ``--set``, then the flags."""
    from geosense.sim.settings import load_config, merge, nest_dotted, read_settings_file

    data: dict[str, Any] = read_settings_file(path) if path is not None else {}
    data = merge(data, nest_dotted(sets or []))
    if world_as_map:
        data = merge(data, {"world": {"map_error": {"enabled": False}}})
    return load_config(cls, merge(data, extra or {}))


def _report(manifest: dict, out: Path, as_json: bool) -> None:
    if as_json:
        print_json(manifest)
    else:
        n = {k: v for k, v in manifest.items() if k.startswith("n_")}
        typer.echo(f"wrote {out}: " + ", ".join(f"{k[2:]} {v}" for k, v in n.items()))


@app.command("signs")
def signs(
    map_dir: Path = MAP,
    poses: str = typer.Option(..., "--poses", metavar="N", help="Number of walker poses (>= 1)."),
    seed: str = SEED,
    out: Path = OUT,
    config: Path | None = CONFIG,
    sets: list[str] | None = SET,
    walk_steps: str | None = typer.Option(
        None,
        "--walk-steps",
        metavar="K",
        help="Walk mode: the poses are walks of K consecutive stops along the streets, with "
        "pedometer and compass odometry (walks/walk_NNNNN.json); N must be a multiple of K.",
    ),
    world_as_map: bool = WORLD_AS_MAP,
    as_json: bool = JSON,
) -> None:
    """Sign-localization walk: 2-4 photos per pose toward signs, compass + phone GPS."""
    from geosense.maps import LandmarkMap
    from geosense.sim.scenarios import SignWalkConfig, simulate_signs
    from geosense.sim.settings import MAX_POSES, check_count, check_output, check_seed

    n = check_count("--poses", _int("--poses", poses), MAX_POSES)
    s = check_seed(_int("--seed", seed))
    extra = {"walk": {"steps": _int("--walk-steps", walk_steps)}} if walk_steps else None
    cfg = _config(SignWalkConfig, config, sets, world_as_map=world_as_map, extra=extra)
    check_output(out)
    m = LandmarkMap.load(map_dir)
    _report(simulate_signs(m, out, poses=n, seed=s, config=cfg), out, as_json)


@app.command("photos")
def photos(
    map_dir: Path = MAP,
    n_photos: str = typer.Option(
        ..., "--photos", metavar="N", help="Collection photos (1 to 100000)."
    ),
    queries: str = typer.Option(..., "--queries", metavar="Q", help="Query photos (1 to 10000)."),
    seed: str = SEED,
    out: Path = OUT,
    config: Path | None = CONFIG,
    sets: list[str] | None = SET,
    world_as_map: bool = WORLD_AS_MAP,
    as_json: bool = JSON,
) -> None:
    """Crowd-sourced collection around popular places (EXIF GPS) plus query photos."""
    from geosense.maps import LandmarkMap
    from geosense.sim.scenarios import PhotoCollectionConfig, simulate_photos
    from geosense.sim.settings import (
        MAX_PHOTOS,
        MAX_QUERIES,
        check_count,
        check_output,
        check_seed,
    )

    n = check_count("--photos", _int("--photos", n_photos), MAX_PHOTOS)
    q = check_count("--queries", _int("--queries", queries), MAX_QUERIES)
    s = check_seed(_int("--seed", seed))
    cfg = _config(PhotoCollectionConfig, config, sets, world_as_map=world_as_map)
    check_output(out)
    m = LandmarkMap.load(map_dir)
    manifest = simulate_photos(m, out, photos=n, queries=q, seed=s, config=cfg)
    _report(manifest, out, as_json)


@app.command("protocol")
def protocol(
    osm: Path = typer.Option(
        ..., "--osm", help="Raw OSM extract (.osm.pbf, .osm, .osm.bz2) the map was built from."
    ),
    poses: str = typer.Option(..., "--poses", metavar="N", help="Number of poses (>= 1)."),
    seed: str = SEED,
    out: Path = OUT,
    config: Path | None = CONFIG,
    sets: list[str] | None = SET,
    as_json: bool = JSON,
) -> None:
    """Independent sign protocol from raw OSM geometry: named places in sight, exact names,
    compass noise; a dataset for `eval signs --mode text` plus one OBS.json per pose."""
    from geosense.sim.independent import ProtocolConfig, simulate_protocol
    from geosense.sim.settings import MAX_POSES, check_count, check_output, check_seed

    n = check_count("--poses", _int("--poses", poses), MAX_POSES)
    s = check_seed(_int("--seed", seed))
    cfg = _config(ProtocolConfig, config, sets)
    check_output(out)
    _report(simulate_protocol(osm, out, poses=n, seed=s, config=cfg), out, as_json)
