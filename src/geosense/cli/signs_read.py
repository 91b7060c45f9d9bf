"""`geosense signs read` and the photo options of `geosense signs locate` (text spotting)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from geosense.cli._common import print_json

SCRIPTS_HELP = (
    "Re-read low-confidence lines in these scripts with Tesseract, e.g. kor,tha,hin "
    "(RapidOCR's model reads Latin, Chinese and Japanese only)."
)


FAST_HELP = "Fast profile: no upscaling, no direction classifier (~3x faster, fewer words)."
DET_MODEL_HELP = "Your own PP-OCR detection model (ONNX) instead of the shipped one."
REC_MODEL_HELP = "Your own PP-OCR recognition model (ONNX), e.g. a larger or per-script one."
REC_KEYS_HELP = "Character dictionary of --rec-model, if the model does not carry one."


def model_options(
    det_model: Path | None, rec_model: Path | None, rec_keys: Path | None
) -> dict[str, str]:
    """The ``--det-model`` / ``--rec-model`` / ``--rec-keys`` options as SpottingConfig fields."""
    given = {"det_model": det_model, "rec_model": rec_model, "rec_keys": rec_keys}
    return {k: str(v) for k, v in given.items() if v is not None}


def spotting_config(
    engine: str,
    lang: str | None,
    scripts: str | None = None,
    *,
    fast: bool = False,
    map_names: Any = None,
    models: dict[str, str] | None = None,
) -> Any:
    """A :class:`SpottingConfig` from the ``--engine`` / ``--lang`` / ``--scripts`` /
    ``--fast`` options and the model paths of :func:`model_options`.

    ``scripts``: comma-separated Tesseract codes, ``"none"``, or ``None`` = automatic (the
    scripts of ``map_names`` when a map is used, else none).
    """
    from geosense import config as cfgload
    from geosense.errors import InputError
    from geosense.signs.from_photos import map_script_langs
    from geosense.spotting.config import SpottingConfig
    from geosense.spotting.langs import check_langs

    over: dict[str, Any] = {"engine": engine, **(models or {})}
    if lang:
        if engine != "tesseract":
            raise InputError("--lang applies to --engine tesseract only")
        over["tesseract_langs"] = tuple(x for x in lang.split("+") if x)
    if scripts is None:
        if map_names is not None:
            over["script_langs"] = map_script_langs(map_names)
    elif scripts.strip().lower() != "none":
        over["script_langs"] = check_langs(scripts.replace("+", ",").split(","))
    return cfgload.load(SpottingConfig, {"preset": "fast" if fast else "default", **over})


def read(
    images: list[Path] = typer.Argument(..., help="Photos to read (JPEG, PNG, ...)."),
    heading: list[float] | None = typer.Option(
        None,
        "--heading",
        help="Compass heading of each photo, degrees (one per image; "
        "default: EXIF GPSImgDirection). Gives every word a bearing.",
    ),
    fov_deg: float | None = typer.Option(
        None,
        "--fov-deg",
        help="Horizontal field of view when EXIF has no focal length [default: 65].",
    ),
    engine: str = typer.Option("rapidocr", "--engine", help="OCR engine: rapidocr | tesseract."),
    lang: str | None = typer.Option(None, "--lang", help="Tesseract languages, e.g. rus+eng."),
    scripts: str | None = typer.Option(None, "--scripts", help=SCRIPTS_HELP),
    fast: bool = typer.Option(False, "--fast", help=FAST_HELP),
    det_model: Path | None = typer.Option(None, "--det-model", help=DET_MODEL_HELP),
    rec_model: Path | None = typer.Option(None, "--rec-model", help=REC_MODEL_HELP),
    rec_keys: Path | None = typer.Option(None, "--rec-keys", help=REC_KEYS_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list, one object per image."),
) -> None:
    """Read the words on street photos: text, confidence, box and bearing."""
    from geosense.spotting.pipeline import spot_many

    models = model_options(det_model, rec_model, rec_keys)
    cfg = spotting_config(engine, lang, scripts, fast=fast, models=models)
    res = spot_many(images, headings_deg=heading or None, hfov_deg=fov_deg, config=cfg)
    if as_json:
        print_json([r.to_dict() for r in res])
        return
    for r in res:
        if not r.words:
            typer.echo(f"{r.image}: no text found")
            continue
        head = f", heading {r.heading_deg:.1f} deg" if r.heading_deg is not None else ""
        typer.echo(f"{r.image}: {len(r.words)} word(s) ({r.engine}, {r.mode}{head})")
        for w in r.words:
            box = ",".join(f"{v:.0f}" for v in w.box)
            brg = f"  bearing {w.bearing_deg:6.1f}" if w.bearing_deg is not None else ""
            typer.echo(f"  {w.confidence:4.2f}  [{box}]{brg}  {w.text}")


def locate_images_cmd(
    map_dir: Path,
    images: list[Path],
    headings: list[float] | None,
    *,
    fov_deg: float | None,
    engine: str,
    lang: str | None,
    scripts: str | None,
    fast: bool,
    bearing: str,
    rng: Any,
    config: Any,
    models: dict[str, str] | None = None,
) -> Any:
    """Run :func:`~geosense.signs.from_photos.locate_images` for ``signs locate --image``:
    the options, photos and headings are checked before the map loads."""
    from geosense.errors import InputError
    from geosense.maps import LandmarkMap
    from geosense.signs.from_photos import check_reading_options, locate_images
    from geosense.spotting.camera import check_heading, check_hfov
    from geosense.spotting.images import load_image

    check_reading_options("line", bearing)
    if headings and len(headings) != len(images):
        raise InputError(
            f"{len(images)} --image but {len(headings)} --heading: give one heading per image "
            "(or none, to use EXIF GPSImgDirection)"
        )
    for h in headings or ():
        check_heading(h)
    if fov_deg is not None:
        check_hfov(fov_deg)
    cfg = spotting_config(engine, lang, scripts, fast=fast, models=models)
    loaded = [load_image(p) for p in images]
    m = LandmarkMap.load(map_dir)
    if scripts is None:  # the scripts the map's place names are written in
        cfg = spotting_config(engine, lang, None, fast=fast, map_names=m.names, models=models)
    return locate_images(
        m,
        loaded,
        headings or None,
        rng=rng,
        config=config,
        spotting=cfg,
        hfov_deg=fov_deg,
        bearing=bearing,  # type: ignore[arg-type]
        progress=len(images) > 2,
    )


def print_images_words(res: Any) -> None:
    """Text output of what was read in each photo (after the estimate)."""
    for s in res.spots:
        words = " | ".join(ln.text for ln in s.lines) if s.lines else "no text found"
        typer.echo(f"  {s.image}: {words}")
