"""EXIF blocks for test photos, written with PIL (the one EXIF library of text spotting)."""

from __future__ import annotations

from PIL import Image


def exif_bytes(
    *,
    orientation: int | None = None,
    focal_35mm: int | None = None,
    direction: tuple[int, int] | None = None,
) -> bytes:
    """An EXIF block written with PIL (Orientation, FocalLengthIn35mmFilm, GPSImgDirection as a
    ``(numerator, denominator)`` rational with reference "T")."""
    from PIL.TiffImagePlugin import IFDRational

    ex = Image.Exif()
    if orientation is not None:
        ex[0x0112] = orientation
    if focal_35mm is not None:
        ex.get_ifd(0x8769)[0xA405] = focal_35mm
    if direction is not None:
        gps = ex.get_ifd(0x8825)
        gps[0x11] = IFDRational(*direction)
        gps[0x10] = "T"
    return ex.tobytes()
