"""`geosense map` commands."""

from __future__ import annotations

from pathlib import Path

import typer

from geosense.cli._common import config_option, load_config, output_option, print_json, set_option

app = typer.Typer(help="Build and inspect OpenStreetMap landmark maps.", no_args_is_help=True)


@app.command("build")
def build(
    osm_file: Path = typer.Argument(..., help=".osm.pbf, .osm, .osm.bz2 or .osm.gz extract."),
    out: Path = output_option("Map folder to write (a new folder, or a map to replace)."),
    config: Path | None = config_option(),
    sets: list[str] | None = set_option(),
) -> None:
    """Build a landmark map (landmarks, streets, buildings as GeoParquet) from an OSM extract."""
    from geosense.osm.build import MapConfig, write_map

    m = write_map(osm_file, out, config=load_config(MapConfig, config, sets), progress=True)
    info = m.info()
    typer.echo(
        f"wrote {out}: {info['landmarks']} landmarks ({info['street_signs']} street signs), "
        f"{info['streets']} streets, {info['buildings']} buildings"
    )


@app.command("info")
def info(
    map_dir: Path = typer.Argument(..., help="Map folder written by `geosense map build`."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Counts, bounding box, source file and checksum, build date."""
    from geosense.maps import LandmarkMap

    doc = LandmarkMap.load(map_dir).info()
    if as_json:
        print_json(doc)
        return
    for key in ("landmarks", "street_signs", "streets", "buildings", "bbox", "source",
                "source_sha256", "built_at", "geosense_version"):  # fmt: skip
        typer.echo(f"{key:16s} {doc[key]}")


@app.command("split")
def split(
    map_dir: Path = typer.Argument(..., help="Map folder written by `geosense map build`."),
    out: Path = output_option("Tile folder to write (a new folder, or a tile set to replace)."),
    tile_m: float = typer.Option(2000.0, "--tile-m", help="Side of a tile's core, metres."),
    margin_m: float = typer.Option(
        None, "--margin-m", help="Overlap around each core (default 2 x max reading range + 10 m)."
    ),
) -> None:
    """Cut a map into overlapping tiles plus a word router, for workers on several machines."""
    from geosense.atomic import check_output_dir
    from geosense.maps import LandmarkMap
    from geosense.tiles import TileSet, write_tiles

    check_output_dir(out, kind="map-tiles")
    write_tiles(LandmarkMap.load(map_dir), out, tile_m=tile_m, margin_m=margin_m)
    ts = TileSet.load(out)
    sizes = [t.n_landmarks for t in ts.tiles]
    typer.echo(
        f"wrote {out}: {len(sizes)} tiles (largest {max(sizes)} landmarks), "
        f"{len(ts.words)} router words"
    )
