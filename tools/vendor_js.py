#!/usr/bin/env python3
"""Refresh the JavaScript libraries the map page and the API docs use, from the npm registry.

``geosense serve`` never loads a script from a CDN: the libraries are vendored under
``src/geosense/serve/static/vendor/<package>/`` with their licence files, and
``vendor.json`` there records each package's version, the npm tarball's integrity (sha512, as
the registry publishes it) and the sha256 of every file copied.

    python tools/vendor_js.py            # download the pinned versions with `npm pack`, copy
    python tools/vendor_js.py --latest   # the registry's latest versions instead of the pins
    python tools/vendor_js.py --check    # offline: the vendored files match vendor.json

Only ``npm pack`` (the ordinary npm client) talks to the registry; the tarball's integrity is
checked against what ``npm pack --json`` reports before anything is copied.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENDOR = ROOT / "src" / "geosense" / "serve" / "static" / "vendor"
MANIFEST = VENDOR / "vendor.json"

# package -> (pinned version, files to copy: path in the tarball's package/ -> path under vendor)
PACKAGES: dict[str, tuple[str, dict[str, str]]] = {
    "leaflet": (
        "1.9.4",
        {
            "LICENSE": "LICENSE",
            "dist/leaflet.js": "leaflet.js",
            "dist/leaflet.css": "leaflet.css",
            "dist/images/layers.png": "images/layers.png",
            "dist/images/layers-2x.png": "images/layers-2x.png",
            "dist/images/marker-icon.png": "images/marker-icon.png",
            "dist/images/marker-icon-2x.png": "images/marker-icon-2x.png",
            "dist/images/marker-shadow.png": "images/marker-shadow.png",
        },
    ),
    "swagger-ui-dist": (
        "5.36.0",
        {
            "LICENSE": "LICENSE",
            "NOTICE": "NOTICE",
            "swagger-ui-bundle.js": "swagger-ui-bundle.js",
            "swagger-ui-bundle.js.LICENSE.txt": "swagger-ui-bundle.js.LICENSE.txt",
            "swagger-ui.css": "swagger-ui.css",
        },
    ),
}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _npm_pack(spec: str, dest: Path) -> dict:
    """``npm pack SPEC`` into ``dest``; returns npm's JSON record of the tarball."""
    out = subprocess.run(
        ["npm", "pack", spec, "--json", "--pack-destination", str(dest)],
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode != 0:
        sys.exit(f"npm pack {spec} failed: {out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout)[0]


def _integrity_ok(tarball: Path, integrity: str) -> bool:
    algo, _, b64 = integrity.partition("-")
    if algo != "sha512":
        return False
    return base64.b64encode(hashlib.sha512(tarball.read_bytes()).digest()).decode() == b64


def refresh(latest: bool) -> None:
    manifest: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="geosense-vendor-") as tmp_s:
        tmp = Path(tmp_s)
        for name, (pinned, files) in PACKAGES.items():
            rec = _npm_pack(f"{name}@{'latest' if latest else pinned}", tmp)
            tarball = tmp / rec["filename"]
            if not _integrity_ok(tarball, rec["integrity"]):
                sys.exit(f"{name}: the tarball does not match the registry's integrity")
            unpack = tmp / name
            with tarfile.open(tarball) as tf:
                tf.extractall(unpack, filter="data")
            target = VENDOR / name
            if target.exists():
                shutil.rmtree(target)
            copied = {}
            for src, dst in files.items():
                s = unpack / "package" / src
                if not s.is_file():
                    sys.exit(f"{name}@{rec['version']}: {src} is not in the package")
                d = target / dst
                d.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(s, d)
                copied[dst] = _sha256(d)
            pkg = json.loads((unpack / "package" / "package.json").read_text("utf-8"))
            manifest[name] = {
                "version": rec["version"],
                "license": pkg.get("license"),
                "integrity": rec["integrity"],
                "files": copied,
            }
            print(f"{name}@{rec['version']}: {len(copied)} files")
    MANIFEST.write_text(json.dumps(manifest, indent=2) + "\n", "utf-8")
    print(f"wrote {MANIFEST.relative_to(ROOT)}")


def check() -> list[str]:
    """Differences between the vendored files and ``vendor.json`` (empty: all match)."""
    if not MANIFEST.is_file():
        return [f"{MANIFEST} is missing"]
    problems = []
    for name, rec in json.loads(MANIFEST.read_text("utf-8")).items():
        for rel, digest in rec["files"].items():
            p = VENDOR / name / rel
            if not p.is_file():
                problems.append(f"{name}: {rel} is missing")
            elif _sha256(p) != digest:
                problems.append(f"{name}: {rel} differs from vendor.json")
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--latest", action="store_true", help="the registry's latest versions")
    ap.add_argument("--check", action="store_true", help="verify the vendored files (offline)")
    args = ap.parse_args()
    if args.check:
        problems = check()
        for p in problems:
            print(p, file=sys.stderr)
        return 1 if problems else 0
    refresh(args.latest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
