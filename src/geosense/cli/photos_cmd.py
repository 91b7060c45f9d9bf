"""`geosense photos` commands."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from geosense.cli._common import print_json, ray_address_option, workers_option

app = typer.Typer(
    help="Photo geotagging (AMIGO): index geotagged photos, locate a query photo.",
    no_args_is_help=True,
)

_SET_HELP = "Change one setting, e.g. --set top_k=30 (repeatable; JSON values)."


def _mapping(preset: str | None, pairs: list[str] | None, **options: Any) -> dict[str, Any]:
    """The settings a user gave: ``--preset``, the explicit options, then ``--set`` pairs."""
    from geosense.config import settings

    out: dict[str, Any] = {} if preset is None else {"preset": preset}
    out.update({k: v for k, v in options.items() if v is not None})
    out.update(settings(pairs or []))
    return out


def _recorded_map(idx: Any) -> Any:
    """The map ``idx`` recorded (``photos index --map``), loaded, or ``None``."""
    from geosense.maps import LandmarkMap
    from geosense.photos.map_record import recorded_map_path

    path = recorded_map_path(idx.map, idx.root)
    return None if path is None else LandmarkMap.load(path)


@app.command("index")
def index(
    photo_dir: Path = typer.Argument(..., help="Folder of photos with GPS in EXIF."),
    out: Path = typer.Option(..., "-o", "--out", help="Index folder (new, or one to extend)."),
    gps: Path | None = typer.Option(None, "--gps", help="CSV name,lat,lon[,accuracy_m]."),
    map_path: Path | None = typer.Option(
        None, "--map", help="Map folder the index remembers: locate anchors on it by default."
    ),
    max_image_size: int | None = typer.Option(None, help="Longer side (px) SIFT runs at [1600]."),
    max_features: int | None = typer.Option(None, help="SIFT features per photo [4096]."),
    first_octave: int | None = typer.Option(
        None, help="SIFT first octave (-1 upsamples; 0 is ~5x faster) [-1]."
    ),
    preset: str | None = typer.Option(None, "--preset", help="Named settings: fast."),
    set_: list[str] | None = typer.Option(None, "--set", help=_SET_HELP),
    workers: int | None = workers_option(),
    ray_address: str | None = ray_address_option(),
    shard_m: float | None = typer.Option(
        None, "--shard-m", help="One sub-index per GPS cell of this size (metres, >= 100)."
    ),
    shard_margin_m: float = typer.Option(
        500.0, "--shard-margin-m", help="With --shard-m: photos this near a cell join it too."
    ),
    words: bool = typer.Option(
        False, "--words", help="Also read the photos' words now (sign anchors: no OCR at query)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Extract SIFT features and build the visual index; new photos are added incrementally.

    An existing index keeps its settings (giving different ones is an error). Photos of a
    size COLMAP cannot take are skipped and counted.
    """
    from geosense.errors import InputError
    from geosense.photos.index import build_index

    given = _mapping(
        preset, set_, max_image_size=max_image_size, max_num_features=max_features,
        first_octave=first_octave,
    )  # fmt: skip
    if shard_m is not None:
        from geosense.photos.shards import build_sharded_index

        if map_path is not None:
            raise InputError(
                "--map is not recorded in a sharded index (--shard-m): give --map to "
                "`photos locate` instead"
            )
        if words:
            raise InputError(
                "--words is not supported with --shard-m: a scene's first query reads them"
            )

        sharded = build_sharded_index(
            photo_dir, out, gps, shard_m=shard_m, margin_m=shard_margin_m,
            config=given or None, workers=workers, ray_address=ray_address,
        ).info()  # fmt: skip
        if as_json:
            print_json(sharded)
            return
        pps = sharded["photos_per_shard"]
        typer.echo(
            f"indexed {sharded['n_shards']} shards ({pps['min']}-{pps['max']} photos each, "
            f"{pps['total']} with the margins) into {out}"
        )
        if sharded["n_no_gps"]:
            typer.echo(f"{sharded['n_no_gps']} photos without GPS (listed, not indexed)")
        return
    info = build_index(
        photo_dir, out, gps, config=given or None, workers=workers, ray_address=ray_address,
        map_dir=map_path, words=words,
    ).info()  # fmt: skip
    if as_json:
        print_json(info)
        return
    typer.echo(f"indexed {info['n_photos']} photos ({info['n_gps']} with GPS) into {out}")
    if info["no_gps"]:
        shown = ", ".join(info["no_gps"][:10]) + (" ..." if len(info["no_gps"]) > 10 else "")
        typer.echo(f"{len(info['no_gps'])} photos without GPS (not used to geotag): {shown}")
    if info["skipped"]:
        typer.echo(f"{info['n_skipped']} photos skipped (sizes COLMAP cannot take)")


@app.command("locate")
def locate(
    query: Path = typer.Argument(..., help="Query photo."),
    index_dir: Path = typer.Option(..., "--index", help="Index folder (geosense photos index)."),
    map_path: Path | None = typer.Option(
        None,
        "--map",
        help="Map folder: anchor the fit on its buildings (and the compass) "
        "[the map the index recorded, if any].",
    ),
    no_cache: bool = typer.Option(False, "--no-cache", help="Reconstruct (AMIGO's way)."),
    top_k: int | None = typer.Option(None, help="Photos retrieved [20]."),
    min_cluster: int | None = typer.Option(None, help="Smallest accepted GPS cluster [6]."),
    query_octave: int | None = typer.Option(
        None, "--query-first-octave", help="SIFT first octave of the query (-1: as the index) [0]."
    ),
    seed: int | None = typer.Option(
        None, "--seed", help="Random seed [0]: same seed, same numbers."
    ),
    preset: str | None = typer.Option(None, "--preset", help="Named settings: amigo."),
    set_: list[str] | None = typer.Option(None, "--set", help=_SET_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
    as_geojson: bool = typer.Option(False, "--geojson", help="Print GeoJSON."),
    near: str | None = typer.Option(
        None, "--near", help="Sharded index: the shards near LAT,LON,RADIUS_M (else EXIF GPS)."
    ),
    workers: int | None = workers_option(),
    ray_address: str | None = ray_address_option(),
) -> None:
    """Where was the photo taken, which way was the camera looking, where is the scene."""
    from geosense.config import load
    from geosense.errors import InputError
    from geosense.photos.locate import PhotoConfig, geotag_photo

    if as_json and as_geojson:
        raise InputError("--json and --geojson are exclusive: choose one")
    given = _mapping(
        preset, set_, top_k=top_k, min_cluster_photos=min_cluster,
        query_first_octave=query_octave, seed=seed, use_cache=False if no_cache else None,
    )  # fmt: skip
    from geosense.parallel import check_workers, resolve_address
    from geosense.photos.shards import is_sharded, locate_sharded, parse_near

    resolve_address(ray_address, check_workers(workers))
    pos = None if near is None else parse_near(near)
    cfg = load(PhotoConfig, given)
    lmap = None
    if map_path is not None:  # checked before any shard or index is opened
        from geosense.maps import LandmarkMap

        lmap = LandmarkMap.load(map_path)
    if is_sharded(index_dir):
        res, _ = locate_sharded(index_dir, query, config=cfg, near=pos, workers=workers,
                                ray_address=ray_address, map_dir=map_path)  # fmt: skip
    elif near is not None or workers not in (None, 1) or ray_address is not None:
        raise InputError("--near, --workers and --ray-address apply to a sharded index only")
    else:
        from geosense.photos.index import PhotoIndex

        idx = PhotoIndex.load(index_dir)
        if lmap is None:  # the map the index remembers (a missing or changed one: MapError)
            lmap = _recorded_map(idx)
        res = geotag_photo(idx, query, config=cfg, lmap=lmap)
    if as_json:
        print_json(res.to_dict())
        return
    if as_geojson:
        print_json(res.to_geojson())
        return
    if not res.ok:
        typer.echo(f"unknown: {res.reason}")
        return
    heading = "?" if res.heading_deg is None else f"{res.heading_deg:.1f}"
    anchor = res.details.get("anchor")
    if anchor is not None:
        typer.echo(f"anchor: {anchor['status']}" + (f" ({anchor['reason']})"
                                                     if anchor.get("reason") else ""))  # fmt: skip
    typer.echo(
        f"user {res.lat:.6f}, {res.lon:.6f}  heading {heading} deg  "
        f"scene {res.scene_lat:.6f}, {res.scene_lon:.6f}  distance {res.distance_m:.1f} m  "
        f"({res.inliers}/{res.cluster_photos} tags inliers)"
    )
