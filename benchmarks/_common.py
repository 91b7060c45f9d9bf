"""Shared helpers for the benchmark scripts: where the real data is, and JSON output."""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"


def shared_data() -> Path:
    """``../shared/data`` (or ``$GEOSENSE_SHARED_DATA``); exits with a message when absent."""
    d = Path(os.environ.get("GEOSENSE_SHARED_DATA", REPO.parent / "shared" / "data"))
    if not d.is_dir():
        sys.exit(f"benchmark needs the real data in {d} (set GEOSENSE_SHARED_DATA)")
    return d


def save(name: str, results: dict[str, Any]) -> Path:
    """Write ``benchmarks/results/<name>.json`` with machine info; return its path."""
    from geosense import __version__

    RESULTS.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": name,
        "geosense_version": __version__,
        "date": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "results": results,
    }
    out = RESULTS / f"{name}.json"
    out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {out.relative_to(REPO)}")
    return out
