"""Real TrueType fonts for sign boards, found on the system (Debian font packages).

The project installs ``fonts-dejavu-core fonts-dejavu-extra fonts-liberation2
fonts-freefont-ttf fonts-noto-core`` (see ``.ci/sysdeps.sh``). We use the Latin/Cyrillic text
faces of those families; the many Noto faces for other scripts are skipped.
:func:`sign_fonts` raises a clear :class:`~geosense.errors.InputError` when none is installed.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
from functools import lru_cache
from pathlib import Path

from geosense.errors import InputError

log = logging.getLogger(__name__)

FONT_DIRS = ("/usr/share/fonts", "/usr/local/share/fonts")
"""Folders searched (recursively) for ``.ttf``/``.otf`` files; ``GEOSENSE_FONT_DIR`` overrides."""

_FAMILIES = re.compile(
    r"^(DejaVu(Sans|Serif)(Condensed)?(-Bold)?|Liberation(Sans|Serif|Mono)-(Regular|Bold|Italic)"
    r"|Free(Sans|Serif|Mono)(Bold)?|Noto(Sans|Serif)-(Regular|Bold|Italic))\.(ttf|otf)$"
)
FALLBACK = "DejaVuSans.ttf"
"""Face with the widest coverage; used when a chosen face lacks a glyph of the text."""
PACKAGES = (
    "fonts-dejavu-core fonts-dejavu-extra fonts-liberation2 fonts-freefont-ttf fonts-noto-core"
)
EXPECTED_FACES = frozenset(
    [f"DejaVu{s}{c}{b}.ttf" for s in ("Sans", "Serif") for c in ("", "Condensed")
     for b in ("", "-Bold")]
    + [f"Free{s}{b}.ttf" for s in ("Mono", "Sans", "Serif") for b in ("", "Bold")]
    + [f"Liberation{s}-{v}.ttf" for s in ("Mono", "Sans", "Serif")
       for v in ("Bold", "Italic", "Regular")]
    + [f"Noto{s}-{v}.ttf" for s in ("Sans", "Serif") for v in ("Bold", "Italic", "Regular")]
)  # fmt: skip
"""The 29 faces the Debian packages give. The simulator draws a sign's face from the faces
found, so with fewer (a machine with only DejaVu: 8) the same seed gives another world (other
faces, and every later draw shifted): :func:`font_set` goes into each dataset's manifest and
:func:`warn_missing_fonts` says so."""


@lru_cache(maxsize=1)
def sign_fonts() -> tuple[Path, ...]:
    """Sorted paths of the sign-board fonts on this machine.

    Raises
    ------
    InputError
        When no usable font is installed (install the Debian packages listed above).
    """
    dirs = [os.environ["GEOSENSE_FONT_DIR"]] if os.environ.get("GEOSENSE_FONT_DIR") else FONT_DIRS
    found: dict[str, Path] = {}
    for d in dirs:
        root = Path(d)
        if not root.is_dir():
            continue
        for p in root.rglob("*"):
            if _FAMILIES.match(p.name) and p.name not in found:
                found[p.name] = p
    if not found:
        raise InputError("no sign fonts found under " + ", ".join(dirs) + ": install " + PACKAGES)
    return tuple(found[k] for k in sorted(found))


@lru_cache(maxsize=64)
def _cmap(path: Path) -> frozenset[int]:
    from fontTools.ttLib import TTFont

    with TTFont(str(path), lazy=True, fontNumber=0) as f:
        return frozenset(f.getBestCmap() or {})


def covers(path: Path, text: str) -> bool:
    """Whether the font at ``path`` has a glyph for every non-space character of ``text``."""
    cmap = _cmap(path)
    return all(ord(c) in cmap for c in text if not c.isspace())


def pick_font(index: int, text: str) -> Path:
    """The ``index``-th font (modulo the list) if it covers ``text``, else the first that does.

    Falls back to the widest face when nothing covers the text (a missing glyph then renders as
    a box, which is what a real sign printer would not do, so it is rare: DejaVu covers Latin,
    Greek and Cyrillic).
    """
    fonts = sign_fonts()
    order = fonts[index % len(fonts) :] + fonts[: index % len(fonts)]
    for p in order:
        if covers(p, text):
            return p
    for p in fonts:
        if p.name == FALLBACK:
            return p
    return fonts[0]


def font_set() -> dict[str, object]:
    """The sign faces in use, for a dataset's manifest: how many, an id (the first 12 hex digits
    of the sha256 of their sorted file names) and the expected faces missing here."""
    names = sorted(p.name for p in sign_fonts())
    return {
        "n_faces": len(names),
        "id": hashlib.sha256("\n".join(names).encode()).hexdigest()[:12],
        "missing": sorted(EXPECTED_FACES - set(names)),
    }


def warn_missing_fonts() -> None:
    """Log one warning when some of :data:`EXPECTED_FACES` are not installed (the datasets
    made here then differ from those made with all of them for the same seed)."""
    missing = font_set()["missing"]
    if missing:
        log.warning(
            "%d of the %d sign fonts are missing (%s...): this dataset differs from one made "
            "with all of them for the same seed; install %s",
            len(missing), len(EXPECTED_FACES), ", ".join(missing[:3]), PACKAGES,
        )  # fmt: skip
