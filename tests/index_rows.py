"""The rows of a photo index's COLMAP database, for tests that compare two indexes."""

from __future__ import annotations

import sqlite3
from pathlib import Path


def db_rows(db: Path) -> dict[str, list]:
    """Every row of the ``cameras``, ``images``, ``keypoints`` and ``descriptors`` tables of
    the SQLite database ``db`` (opened read-only), ordered by their first column."""
    con = sqlite3.connect(f"{db.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return {
            t: con.execute(f"SELECT * FROM {t} ORDER BY 1").fetchall()
            for t in ("cameras", "images", "keypoints", "descriptors")
        }
    finally:
        con.close()
