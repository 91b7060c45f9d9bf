"""`geosense photos` commands."""

from __future__ import annotations

from pathlib import Path

import typer

from geosense.cli._common import print_json

app = typer.Typer(
    help="Photo geotagging (AMIGO): index geotagged photos, locate a query photo.",
    no_args_is_help=True,
)


@app.command("index")
def index(
    photo_dir: Path = typer.Argument(..., help="Folder of photos with GPS in EXIF."),
    out: Path = typer.Option(..., "-o", "--out", help="Index folder (new, or one to extend)."),
    gps: Path | None = typer.Option(None, "--gps", help="CSV name,lat,lon[,accuracy_m]."),
    max_image_size: int = typer.Option(1600, help="Longer side (px) SIFT runs at."),
    max_features: int = typer.Option(4096, help="SIFT features per photo."),
    first_octave: int = typer.Option(-1, help="SIFT first octave (-1 upsamples; 0 is ~5x faster)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Extract SIFT features and build the visual index; new photos are added incrementally."""
    from geosense.photos.index import IndexConfig, PhotoIndex, build_index

    cfg = None
    if not (out / "index.json").is_file():
        cfg = IndexConfig(
            max_image_size=max_image_size, max_num_features=max_features, first_octave=first_octave
        )
    build_index(photo_dir, out, gps, config=cfg)
    info = PhotoIndex.load(out).info()
    if as_json:
        print_json(info)
        return
    typer.echo(f"indexed {info['n_photos']} photos ({info['n_gps']} with GPS) into {out}")
    if info["no_gps"]:
        shown = ", ".join(info["no_gps"][:10]) + (" ..." if len(info["no_gps"]) > 10 else "")
        typer.echo(f"{len(info['no_gps'])} photos without GPS (not used to geotag): {shown}")


@app.command("locate")
def locate(
    query: Path = typer.Argument(..., help="Query photo."),
    index_dir: Path = typer.Option(..., "--index", help="Index folder (geosense photos index)."),
    no_cache: bool = typer.Option(False, "--no-cache", help="Reconstruct (AMIGO's way)."),
    top_k: int = typer.Option(20, help="Photos retrieved."),
    min_cluster: int = typer.Option(6, help="Smallest accepted GPS cluster."),
    query_octave: int = typer.Option(
        0, "--query-first-octave", help="SIFT first octave of the query (-1: as the index)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Where was the photo taken, which way was the camera looking, where is the scene."""
    from geosense.photos.locate import PhotoConfig, geotag_photo

    cfg = PhotoConfig(
        top_k=top_k, min_cluster_photos=min_cluster, use_cache=not no_cache,
        query_first_octave=query_octave,
    )  # fmt: skip
    res = geotag_photo(index_dir, query, config=cfg)
    if as_json:
        print_json(res.to_dict())
        return
    if not res.ok:
        typer.echo(f"unknown: {res.reason}")
        return
    heading = "?" if res.heading_deg is None else f"{res.heading_deg:.1f}"
    typer.echo(
        f"user {res.lat:.6f}, {res.lon:.6f}  heading {heading} deg  "
        f"scene {res.scene_lat:.6f}, {res.scene_lon:.6f}  distance {res.distance_m:.1f} m  "
        f"({res.inliers}/{res.cluster_photos} tags inliers)"
    )
