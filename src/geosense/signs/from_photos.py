"""The bridge from text spotting to sign localization: photos -> readings -> :class:`Estimate`.

Each photo needs a compass heading (given, or EXIF ``GPSImgDirection``). Every text line read
(:mod:`geosense.spotting`) becomes one reading (a sign's name is one observation, not one per
word) whose bearing is the photo heading plus the angle of the line's centre from the optical
axis (``bearing="word"``, the default) or, as in the paper, the photo heading itself
(``bearing="photo"``). The readings then go to :func:`~geosense.signs.locate.locate_signs`.

Everything a user gives (photos, headings, field of view, options, GPS fix, seed) is checked
before the OCR engine loads. "unknown" / "not enough data" when text spotting finds text in
fewer than ``SignConfig.min_text_image_fraction`` (half) of the photos (paper, section V),
decided here so the reason names the photos (:func:`too_little_text`; until issue 14 this
bridge also refused exactly half, which the engine's rule accepts: one photo of two).
When the photos yield more distinct lines than one request may hold
(:data:`~geosense.signs.observations.MAX_OBSERVATIONS`), the most confident are kept.

Which scripts to re-read (:mod:`geosense.spotting.reread`) is a question about the map: the
scripts its place names are written in (:func:`map_script_langs`).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from geosense.errors import InputError
from geosense.signs.config import SignConfig
from geosense.signs.locate import as_generator, locate_signs
from geosense.signs.observations import MAX_IMAGES, MAX_OBSERVATIONS, GpsFix, parse_gps
from geosense.signs.results import Estimate
from geosense.spotting import langs
from geosense.spotting.camera import camera_view, check_heading, check_hfov, heading_from_exif
from geosense.spotting.config import SpottingConfig
from geosense.spotting.engines import get_engine
from geosense.spotting.images import LoadedImage, load_image
from geosense.spotting.pipeline import spot
from geosense.spotting.types import SpotResult

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap

__all__ = [
    "BEARINGS",
    "UNITS",
    "ImagesEstimate",
    "check_reading_options",
    "locate_images",
    "map_script_langs",
    "readings_from_spots",
    "too_little_text",
]

log = logging.getLogger(__name__)

BEARINGS = ("word", "photo")
UNITS = ("line", "word")


@dataclass(frozen=True)
class ImagesEstimate:
    """What :func:`locate_images` returns: the engine's estimate, what was read in each photo,
    and the readings sent to the engine (``words``: dicts with ``text, bearing_deg,
    confidence, image, box``)."""

    estimate: Estimate
    spots: tuple[SpotResult, ...]
    words: tuple[dict[str, Any], ...]

    @property
    def status(self) -> str:
        return str(self.estimate.status)

    def to_dict(self) -> dict[str, Any]:
        """The estimate's JSON (:meth:`Estimate.to_dict`) plus ``images`` (what was read in
        each photo) and ``words_per_image``."""
        d = self.estimate.to_dict()
        d["images"] = [s.to_dict() for s in self.spots]
        d["words_per_image"] = [len(s.words) for s in self.spots]
        return d

    def to_geojson(self) -> dict[str, Any]:
        """The estimate's FeatureCollection (:meth:`Estimate.to_geojson`)."""
        return self.estimate.to_geojson()


def map_script_langs(names: Iterable[str], *, min_fraction: float = 0.05) -> tuple[str, ...]:
    """The re-reading languages a map calls for: scripts (of
    :data:`~geosense.spotting.langs.SCRIPT_OF_LANG`) that write at least ``min_fraction`` of
    its place ``names``, among those Tesseract has installed. A Munich map gives ``()``, a
    Moscow one ``("rus",)``."""
    return langs.langs_for_texts(
        names, min_fraction=min_fraction, installed=langs.installed_tesseract_langs()
    )


def check_reading_options(unit: str, bearing: str) -> None:
    """:class:`InputError` unless ``unit`` is one of :data:`UNITS` and ``bearing`` one of
    :data:`BEARINGS`.

    >>> check_reading_options("line", "foo")
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: bearing must be one of word, photo: 'foo'
    """
    if unit not in UNITS:
        raise InputError(f"unit must be one of {', '.join(UNITS)}: {unit!r}")
    if bearing not in BEARINGS:
        raise InputError(f"bearing must be one of {', '.join(BEARINGS)}: {bearing!r}")


def _headings(
    images: Sequence[LoadedImage], headings_deg: Sequence[float | None] | None
) -> list[float]:
    if headings_deg is not None and len(headings_deg) != len(images):
        raise InputError(
            f"{len(images)} image(s) but {len(headings_deg)} heading(s): give one per image"
        )
    out = []
    for i, img in enumerate(images):
        h = headings_deg[i] if headings_deg is not None else None
        if h is None:
            h = heading_from_exif(img.exif)
            if h is None:
                raise InputError(
                    f"no heading for {img.path}: give --heading DEG or a photo with EXIF "
                    "GPSImgDirection"
                )
        out.append(check_heading(h, what=f"heading of {img.path}"))
    return out


def readings_from_spots(
    spots: Sequence[SpotResult],
    *,
    unit: Literal["line", "word"] = "line",
    bearing: Literal["word", "photo"] = "word",
) -> list[dict[str, Any]]:
    """Readings for :func:`~geosense.signs.locate.locate_signs`: one per line (or word), with
    the per-box bearing or the photo heading, confidence and image index."""
    check_reading_options(unit, bearing)
    out = []
    for i, s in enumerate(spots):
        if s.heading_deg is None:
            raise InputError(f"no heading for {s.image}")
        items = s.lines if unit == "line" else s.words
        for it in items:
            b = it.bearing_deg if bearing == "word" else s.heading_deg
            out.append(
                {
                    "text": it.text,
                    "bearing_deg": float(b if b is not None else s.heading_deg),
                    "confidence": float(it.confidence),
                    "image": i,
                    "box": [float(v) for v in it.box],
                }
            )
    return out


def too_little_text(with_text: int, n_images: int, cfg: SignConfig) -> bool:
    """Whether text found in ``with_text`` of ``n_images`` photos is too little to locate:
    fewer than ``cfg.min_text_image_fraction`` of them (the engine's own rule,
    :func:`~geosense.signs.locate.locate_signs` with ``n_images``, applied before it to the
    photos with any text read).

    >>> too_little_text(1, 2, SignConfig()), too_little_text(1, 3, SignConfig())
    (False, True)
    >>> too_little_text(1, 2, SignConfig(min_text_image_fraction=0.51))  # the rule until issue 14
    True
    """
    return with_text < cfg.min_text_image_fraction * n_images


def _most_confident(words: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """At most :data:`MAX_OBSERVATIONS` distinct readings: the most confident, in order."""
    distinct = {(w["text"], w["bearing_deg"], w["image"]) for w in words}
    if len(distinct) <= MAX_OBSERVATIONS:
        return words
    best: dict[tuple[Any, ...], float] = {}
    for w in words:
        key = (w["text"], w["bearing_deg"], w["image"])
        best[key] = max(best.get(key, 0.0), w["confidence"])
    ranked = sorted(best, key=lambda k: -best[k])[:MAX_OBSERVATIONS]
    keep = set(ranked)
    log.warning(
        "%d distinct lines read; the %d most confident are used", len(distinct), MAX_OBSERVATIONS
    )
    return [w for w in words if (w["text"], w["bearing_deg"], w["image"]) in keep]


def locate_images(
    landmarks: LandmarkMap,
    images: Sequence[str | os.PathLike[str] | LoadedImage],
    headings_deg: Sequence[float | None] | None = None,
    *,
    rng: np.random.Generator | int | None = None,
    config: SignConfig | None = None,
    spotting: SpottingConfig | None = None,
    hfov_deg: float | None = None,
    gps: GpsFix | Mapping[str, Any] | None = None,
    unit: Literal["line", "word"] = "line",
    bearing: Literal["word", "photo"] = "word",
    progress: bool = False,
) -> ImagesEstimate:
    """Locate the camera from photos of signs and their compass headings.

    Parameters
    ----------
    landmarks:
        The landmark map.
    images:
        Photo paths (or loaded images), all checked before any OCR runs.
    headings_deg:
        One compass heading per photo (degrees, ``[0, 360]``); ``None`` entries (or ``None``
        for all) are read from EXIF ``GPSImgDirection``.
    rng, config, gps:
        Passed to :func:`~geosense.signs.locate.locate_signs`.
    spotting, hfov_deg:
        Text-spotting settings (default: :class:`~geosense.spotting.config.SpottingConfig`
        with the script re-reading languages the map's place names call for,
        :func:`map_script_langs`) and field of view (default: EXIF, else
        :data:`~geosense.spotting.camera.DEFAULT_HFOV_DEG`).
    unit, bearing:
        One reading per ``"line"`` (default) or ``"word"``; bearing of each reading from its
        box (``"word"``, default) or the photo heading for all (``"photo"``, the paper).

    Raises
    ------
    InputError
        No photos or too many, an unreadable photo, a missing or out-of-range heading, a bad
        option, GPS fix or seed: all before the OCR engine loads.
    """
    from tqdm import tqdm

    if len(images) == 0:
        raise InputError("no images given")
    if len(images) > MAX_IMAGES:
        raise InputError(f"{len(images)} images; at most {MAX_IMAGES} per request")
    check_reading_options(unit, bearing)
    gen = as_generator(rng)
    gps_fix = parse_gps(gps)
    if hfov_deg is not None:
        check_hfov(hfov_deg)
    loaded = [im if isinstance(im, LoadedImage) else load_image(im) for im in images]
    heads = _headings(loaded, headings_deg)
    for img, h in zip(loaded, heads, strict=True):
        camera_view(img.width, img.height, img.exif, heading_deg=h, hfov_deg=hfov_deg)
    if spotting is None:
        spotting = SpottingConfig(script_langs=map_script_langs(landmarks.names))
    if spotting.script_langs:
        langs.check_langs(spotting.script_langs)
    eng = get_engine(spotting)
    spots = tuple(
        spot(im, heading_deg=h, hfov_deg=hfov_deg, config=spotting, engine=eng)
        for im, h in tqdm(
            list(zip(loaded, heads, strict=True)),
            desc="reading signs",
            unit="img",
            disable=not progress,
        )
    )
    words = readings_from_spots(spots, unit=unit, bearing=bearing)
    empty = [s.image for s in spots if not s.words]
    if not words or too_little_text(len(spots) - len(empty), len(spots), config or SignConfig()):
        detail = f"no text found in {len(empty)} of {len(spots)} photo(s)"
        est = Estimate(status="unknown", reason="not enough data", detail=detail)
        return ImagesEstimate(est, spots, tuple(words))
    obs = [
        {k: w[k] for k in ("text", "bearing_deg", "confidence", "image")}
        for w in _most_confident(words)
    ]
    est = locate_signs(landmarks, obs, rng=gen, config=config, gps=gps_fix, n_images=len(spots))
    return ImagesEstimate(est, spots, tuple(words))
