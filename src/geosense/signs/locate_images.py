"""The whole sign pipeline from photos: text spotting -> readings -> :func:`locate_signs`.

Each photo needs a compass heading (given, or EXIF ``GPSImgDirection``). Every text line read
becomes one reading (a sign's name is one observation, not one per word) whose bearing is the
photo heading plus the angle of the line's centre from the optical axis (``bearing="word"``,
the default) or, as in the paper, the photo heading itself (``bearing="photo"``).

"unknown" / "not enough data" when text spotting finds nothing in half or more of the photos
(paper, section V) -- decided here before the engine runs, so the reason names the photos.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from geosense.errors import InputError
from geosense.signs.camera import check_heading, heading_from_exif
from geosense.signs.images import LoadedImage, load_image
from geosense.signs.scripts import map_script_langs
from geosense.signs.spotting import SpotResult, SpottingConfig, get_engine, spot

if TYPE_CHECKING:
    from geosense.maps import LandmarkMap
    from geosense.signs.config import SignConfig
    from geosense.signs.particles import Estimate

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
        """The estimate's JSON (DESIGN.md) plus ``images`` (what was read in each photo) and
        ``words_per_image``."""
        e = self.estimate
        d = dict(e.to_dict() if hasattr(e, "to_dict") else e.to_json())
        d["images"] = [s.to_dict() for s in self.spots]
        d["words_per_image"] = [len(s.words) for s in self.spots]
        return d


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
    if unit not in UNITS:
        raise InputError(f"unit must be one of {', '.join(UNITS)}: {unit!r}")
    if bearing not in BEARINGS:
        raise InputError(f"bearing must be one of {', '.join(BEARINGS)}: {bearing!r}")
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


def locate_images(
    map: LandmarkMap,
    images: Sequence[str | os.PathLike[str] | LoadedImage],
    headings_deg: Sequence[float | None] | None = None,
    *,
    rng: np.random.Generator | int | None = None,
    config: SignConfig | None = None,
    spotting: SpottingConfig | None = None,
    hfov_deg: float | None = None,
    gps: Mapping[str, Any] | Any | None = None,
    unit: Literal["line", "word"] = "line",
    bearing: Literal["word", "photo"] = "word",
    progress: bool = False,
) -> ImagesEstimate:
    """Locate the camera from photos of signs and their compass headings.

    Parameters
    ----------
    map:
        The landmark map.
    images:
        Photo paths (or loaded images), all validated before any OCR runs.
    headings_deg:
        One compass heading per photo (degrees, ``[0, 360]``); ``None`` entries (or ``None``
        for all) are read from EXIF ``GPSImgDirection``.
    rng, config, gps:
        Passed to :func:`~geosense.signs.locate.locate_signs`.
    spotting, hfov_deg:
        Text-spotting settings (default: :class:`SpottingConfig` with the script re-reading
        languages the map's place names call for, :func:`~geosense.signs.scripts.
        map_script_langs`) and field of view (default: EXIF, else
        :data:`~geosense.signs.camera.DEFAULT_HFOV_DEG`).
    unit, bearing:
        One reading per ``"line"`` (default) or ``"word"``; bearing of each reading from its
        box (``"word"``, default) or the photo heading for all (``"photo"``, the paper).

    Raises
    ------
    InputError
        No photos, an unreadable photo, a missing or out-of-range heading.
    """
    from tqdm import tqdm

    from geosense.signs.locate import locate_signs
    from geosense.signs.particles import Estimate

    if len(images) == 0:
        raise InputError("no images given")
    loaded = [im if isinstance(im, LoadedImage) else load_image(im) for im in images]
    heads = _headings(loaded, headings_deg)
    if spotting is None:
        # scripts the shipped recognizer cannot read, when the map's names use them
        spotting = SpottingConfig(script_langs=map_script_langs(map.names))
    scfg = spotting
    eng = get_engine(scfg)
    spots = tuple(
        spot(im, heading_deg=h, hfov_deg=hfov_deg, config=scfg, engine=eng)
        for im, h in tqdm(
            list(zip(loaded, heads, strict=True)),
            desc="reading signs",
            unit="img",
            disable=not progress,
        )
    )
    words = readings_from_spots(spots, unit=unit, bearing=bearing)
    empty = [s.image for s in spots if not s.words]
    if 2 * len(empty) >= len(spots) or not words:
        detail = f"no text found in {len(empty)} of {len(spots)} photo(s)"
        est = Estimate(status="unknown", reason="not enough data", detail=detail)
        return ImagesEstimate(est, spots, tuple(words))
    obs = [{k: w[k] for k in ("text", "bearing_deg", "confidence", "image")} for w in words]
    kwargs: dict[str, Any] = {"rng": rng, "n_images": len(spots)}
    if config is not None:
        kwargs["config"] = config
    if gps is not None:
        kwargs["gps"] = gps
    est = locate_signs(map, obs, **kwargs)
    return ImagesEstimate(est, spots, tuple(words))
