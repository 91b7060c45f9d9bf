"""Every bad input of `geosense photos index` / `photos locate`, as a user would meet it.

Each case runs the real command in a child process (so a native crash or a traceback from
COLMAP would show) and must give exit code 2, exactly one stderr line ``geosense: error: ...``
naming what is wrong, no traceback, and leave the pre-existing index and the photo folder
byte-identical. The counts of this table are in docs/photos.md.
"""

from __future__ import annotations

import fcntl
import json
import os
import pty
import shutil
import sqlite3
import struct
import subprocess
import sys
import termios
import zlib
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import pytest
from cli_harness import assert_user_error, run_cli, snapshot
from photo_images import noise_photo, square_map
from PIL import ExifTags, Image, TiffImagePlugin

Case = Callable[[Path, SimpleNamespace], tuple[list[str], list[Path]]]
"""``case(tmp, tiny) -> (command-line arguments, folders that must stay byte-identical)``."""


# ------------------------------------------------------------------------------ inputs
def _big_png(path: Path, side: int = 20000) -> Path:
    """A real, valid 1-bit ``side x side`` PNG (a decompression bomb), written by streaming."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    comp = zlib.compressobj(9)
    row = b"\x00" * (1 + (side + 7) // 8)
    idat = b"".join(comp.compress(row) for _ in range(side)) + comp.flush()
    ihdr = struct.pack(">IIBBBBB", side, side, 1, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat)
                     + chunk(b"IEND", b""))  # fmt: skip
    return path


def _strip_png(path: Path, size: tuple[int, int] = (5000, 1)) -> Path:
    Image.new("RGB", size, (128, 128, 128)).save(path)
    return path


def _exif_ref_photo(path: Path, ref: str = "Q", lat_deg: int = 46) -> Path:
    """A JPEG whose GPS block is there but wrong (latitude reference ``ref``)."""
    rational = TiffImagePlugin.IFDRational
    noise_photo(path, 7)
    with Image.open(path) as im:
        im.load()
        exif = Image.Exif()
        gps = exif.get_ifd(ExifTags.IFD.GPSInfo)
        gps[ExifTags.GPS.GPSLatitudeRef] = ref
        gps[ExifTags.GPS.GPSLatitude] = (rational(lat_deg, 1), rational(0, 1), rational(0, 1))
        gps[ExifTags.GPS.GPSLongitudeRef] = "E"
        gps[ExifTags.GPS.GPSLongitude] = (rational(6, 1), rational(0, 1), rational(0, 1))
        im.save(path, "JPEG", exif=exif)
    return path


def _folder(tmp: Path, name: str = "photos", n: int = 2, gps: bool = True) -> Path:
    d = tmp / name
    d.mkdir()
    for k in range(n):
        noise_photo(d / f"p{k}.jpg", 100 + k, gps=(46.5, 6.5 + 1e-4 * k) if gps else None)
    return d


def _index_copy(tmp: Path, tiny: SimpleNamespace, damage: Callable[[Path], None] | None = None):
    idx = tmp / "idx"
    shutil.copytree(tiny.root, idx)
    if damage is not None:
        damage(idx)
    return idx


def _garbage(path: Path, n: int = 20000) -> None:
    path.write_bytes(os.urandom(n))


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _foreign_sqlite(path: Path) -> None:
    path.unlink()
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE notes (x TEXT)")
    con.commit()
    con.close()


def _edit_manifest(change: Callable[[dict], None]) -> Callable[[Path], None]:
    def damage(idx: Path) -> None:
        d = json.loads((idx / "index.json").read_text())
        change(d)
        (idx / "index.json").write_text(json.dumps(d))

    return damage


def _csv(tmp: Path, text: str | bytes, n: int = 2) -> tuple[list[str], list[Path]]:
    photos = _folder(tmp, n=n)
    csv = tmp / "gps.csv"
    if isinstance(text, bytes):
        csv.write_bytes(text)
    else:
        csv.write_text(text)
    return ["photos", "index", photos, "-o", tmp / "out", "--gps", csv], [photos]


def _index_over(idx_damage: Callable[[Path], None] | None, *extra: str) -> Case:
    """``photos index`` run again over a (damaged) copy of the tiny index."""

    def case(tmp: Path, tiny: SimpleNamespace) -> tuple[list[str], list[Path]]:
        idx = _index_copy(tmp, tiny, idx_damage)
        return ["photos", "index", tiny.photos, "-o", idx, *extra], [idx, tiny.photos]

    return case


def _locate_in(idx_damage: Callable[[Path], None] | None, *extra: str) -> Case:
    """``photos locate`` of a good query with a (damaged) copy of the tiny index."""

    def case(tmp: Path, tiny: SimpleNamespace) -> tuple[list[str], list[Path]]:
        idx = _index_copy(tmp, tiny, idx_damage)
        return ["photos", "locate", "--index", idx, tiny.photos / "p1.jpg", *extra], [idx]

    return case


def _query(make: Callable[[Path], Path | None], *extra: str) -> Case:
    """``photos locate`` of a bad query with a good copy of the tiny index."""

    def case(tmp: Path, tiny: SimpleNamespace) -> tuple[list[str], list[Path]]:
        idx = _index_copy(tmp, tiny)
        q = make(tmp)
        return ["photos", "locate", "--index", idx, q, *extra], [idx]

    return case


def _new_index(make: Callable[[Path], Path], *extra: str) -> Case:
    """``photos index`` of a bad photo folder into a new INDEX."""

    def case(tmp: Path, tiny: SimpleNamespace) -> tuple[list[str], list[Path]]:
        photos = make(tmp)
        return ["photos", "index", photos, "-o", tmp / "out", *extra], [photos]

    return case


def _dir_with(*files: tuple[str, Callable[[Path], object]]) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        d = tmp / "photos"
        d.mkdir(exist_ok=True)
        for name, write in files:
            write(d / name)
        return d

    return make


def _text(path: Path, text: str = "not a photo") -> None:
    path.write_text(text)


def _file(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _file(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _folder_named_jpg(tmp: Path) -> Path:
    (tmp / "q.jpg").mkdir()
    return tmp / "q.jpg"


def _truncated_jpeg(path: Path) -> Path:
    noise_photo(path, 3, gps=(1.0, 2.0))
    return _file(path, path.read_bytes()[:400])


def _out_is_a_file(tmp: Path, tiny: SimpleNamespace) -> tuple[list[str], list[Path]]:
    (tmp / "f").write_text("x")
    return ["photos", "index", _folder(tmp), "-o", tmp / "f"], [tmp / "f"]


def _out_is_another_folder(tmp: Path, tiny: SimpleNamespace) -> tuple[list[str], list[Path]]:
    (tmp / "docs").mkdir()
    (tmp / "docs" / "a.txt").write_text("x")
    return ["photos", "index", _folder(tmp), "-o", tmp / "docs"], [tmp / "docs"]


def _tiny_map(tmp: Path, lat: float = 46.5, lon: float = 6.5) -> Path:
    return square_map(tmp / "map", lat, lon)


def _index_map(make_map: Callable[[Path], Path], *extra: str) -> Case:
    """``photos index --map MAP`` over a copy of the tiny index (no new photos)."""

    def case(tmp: Path, tiny: SimpleNamespace) -> tuple[list[str], list[Path]]:
        idx = _index_copy(tmp, tiny)
        return ["photos", "index", tiny.photos, "-o", idx, "--map", make_map(tmp), *extra], [
            idx, tiny.photos]  # fmt: skip

    return case


def _recorded(change: Callable[[Path], None]) -> Callable[[Path], None]:
    """Damage for :func:`_locate_in`: the index records a map next to it, then ``change``
    happens to that map folder."""

    def damage(idx: Path) -> None:
        from geosense.photos.map_record import map_record

        mdir = square_map(idx.parent / "recorded_map", 46.5, 6.5)
        _edit_manifest(lambda d: d.update(map=map_record(mdir)))(idx)
        change(mdir)

    return damage


def _rewrite_meta(mdir: Path) -> None:
    meta = json.loads((mdir / "meta.json").read_text())
    meta["built_at"] = "2030-01-01T00:00:00Z"
    (mdir / "meta.json").write_text(json.dumps(meta))


# ------------------------------------------------------------------------------ the table
INDEX_CASES: dict[str, tuple[Case, str]] = {
    "folder missing": (
        lambda t, _: (["photos", "index", t / "nope", "-o", t / "o"], []),
        "photo folder not found",
    ),
    "folder empty": (_new_index(_dir_with()), "no photos"),
    "only other files": (
        _new_index(_dir_with(("a.txt", _text), ("b.csv", _text))),
        "2 other files",
    ),
    "no gps anywhere": (_new_index(lambda t: _folder(t, gps=False)), "GPS tag"),
    "truncated jpeg": (_new_index(_dir_with(("cut.jpg", _truncated_jpeg))), "cut.jpg"),
    "text named .jpg": (_new_index(_dir_with(("a.jpg", _text))), "not a readable image"),
    "only a 5000x1 png": (_new_index(_dir_with(("strip.png", _strip_png))), "no usable photos"),
    "only a 20000x20000 png": (_new_index(_dir_with(("bomb.png", _big_png))), "no usable photos"),
    "exif GPSLatitudeRef Q": (_new_index(_dir_with(("q.jpg", _exif_ref_photo))), "GPSLatitudeRef"),
    "exif latitude 95": (
        _new_index(
            _dir_with(("n.jpg", lambda p: _exif_ref_photo(p, "N", 95))),
        ),
        "out of range",
    ),
    "gps csv missing": (
        lambda t, _: (["photos", "index", _folder(t), "-o", t / "o", "--gps", t / "none.csv"], []),
        "GPS CSV not found",
    ),
    "gps csv bad header": (lambda t, _: _csv(t, "file,lat,lon\np0.jpg,1,2\n"), "header"),
    "gps csv bad number": (lambda t, _: _csv(t, "name,lat,lon\np0.jpg,north,2\n"), "bad number"),
    "gps csv lat 95": (lambda t, _: _csv(t, "name,lat,lon\np0.jpg,95,2\n"), "out of range"),
    "gps csv nan": (lambda t, _: _csv(t, "name,lat,lon\np0.jpg,nan,2\n"), "out of range"),
    "gps csv negative accuracy": (
        lambda t, _: _csv(t, "name,lat,lon,accuracy_m\np0.jpg,1,2,-3\n"),
        "positive",
    ),
    "gps csv duplicate name": (
        lambda t, _: _csv(t, "name,lat,lon\np0.jpg,1,2\np0.jpg,1,3\n"),
        "listed twice",
    ),
    "gps csv empty name": (lambda t, _: _csv(t, "name,lat,lon\n,1,2\n"), "empty photo name"),
    "gps csv unknown photo": (lambda t, _: _csv(t, "name,lat,lon\nzz.jpg,1,2\n"), "not in"),
    "gps csv not utf-8": (lambda t, _: _csv(t, b"name,lat,lon\n\xff\xfe.jpg,1,2\n"), "UTF-8"),
    "out is a file": (_out_is_a_file, "is not a folder"),
    "out is another folder": (_out_is_another_folder, "not a photo index"),
    "out parent missing": (
        lambda t, _: (["photos", "index", _folder(t), "-o", t / "a" / "b"], []),
        "does not exist",
    ),
    "max image size 10": (_new_index(_folder, "--max-image-size", "10"), "max_image_size"),
    "first octave 5": (_new_index(_folder, "--first-octave", "5"), "first_octave"),
    "unknown preset": (_new_index(_folder, "--preset", "nope"), "unknown preset"),
    "unknown setting": (_new_index(_folder, "--set", "foo=1"), "unknown settings"),
    "seed -1": (_new_index(_folder, "--set", "seed=-1"), "seed"),
    "setting of the wrong type": (
        _new_index(_folder, "--set", "max_num_features=lots"),
        "must be an integer",
    ),
    "index: garbage database.db": (
        _index_over(lambda i: _garbage(i / "database.db")),
        "not a SQLite database",
    ),
    "index: truncated database.db": (
        _index_over(lambda i: _truncate(i / "database.db")),
        "truncated",
    ),
    "index: empty database.db": (
        _index_over(lambda i: (i / "database.db").write_bytes(b"")),
        "empty (0 bytes)",
    ),
    "index: missing database.db": (_index_over(lambda i: (i / "database.db").unlink()), "missing"),
    "index: foreign sqlite database.db": (
        _index_over(lambda i: _foreign_sqlite(i / "database.db")),
        "not a COLMAP database",
    ),
    "index: garbage visual_index.bin": (
        _index_over(lambda i: _garbage(i / "visual_index.bin")),
        "visual_index.bin",
    ),
    "index: missing visual_index.bin": (
        _index_over(lambda i: (i / "visual_index.bin").unlink()),
        "missing",
    ),
    "index: index.json not json": (
        _index_over(lambda i: (i / "index.json").write_text("{no")),
        "corrupt",
    ),
    "index: index.json version 99": (
        _index_over(_edit_manifest(lambda d: d.update(version=99))),
        "unsupported index version",
    ),
    "index: other settings": (_index_over(None, "--max-features", "1000"), "keeps its settings"),
    "index: --map missing": (_index_map(lambda t: t / "nomap"), "map not found"),
    "index: --map not a map": (
        _index_map(lambda t: _folder(t)),
        "not a geosense map folder",
    ),
    "index: --map of another city": (
        _index_map(lambda t: _tiny_map(t, 60.17, 24.94)),
        "does not cover the collection",
    ),
    "index: --map with --shard-m": (
        _index_map(_tiny_map, "--shard-m", "1000"),
        "not recorded in a sharded index",
    ),
    "index: other photo folder": (
        lambda t, tiny: (["photos", "index", _folder(t), "-o", _index_copy(t, tiny)], [t / "idx"]),
        "built from",
    ),
}

LOCATE_CASES: dict[str, tuple[Case, str]] = {
    "index missing": (
        lambda t, tiny: (["photos", "locate", "--index", t / "nope", tiny.photos / "p1.jpg"], []),
        "not a photo index",
    ),
    "index without index.json": (
        _locate_in(lambda i: (i / "index.json").unlink()),
        "not a photo index",
    ),
    "index.json not json": (_locate_in(lambda i: (i / "index.json").write_text("{no")), "corrupt"),
    "index.json another format": (
        _locate_in(_edit_manifest(lambda d: d.update(format="x"))),
        "manifest",
    ),
    "index.json version 99": (
        _locate_in(_edit_manifest(lambda d: d.update(version=99))),
        "unsupported index version",
    ),
    "index.json photos malformed": (
        _locate_in(_edit_manifest(lambda d: d.update(photos=[{}]))),
        "corrupt photo index manifest",
    ),
    "index.json photos not a list": (
        _locate_in(_edit_manifest(lambda d: d.update(photos=3))),
        "corrupt photo index manifest",
    ),
    "index.json config bad": (
        _locate_in(_edit_manifest(lambda d: d["config"].update(top=1))),
        "corrupt photo index manifest",
    ),
    "index.json map malformed": (
        _locate_in(_edit_manifest(lambda d: d.update(map={"path": 3}))),
        "corrupt photo index manifest",
    ),
    "recorded map missing": (_locate_in(_recorded(shutil.rmtree)), "which is missing"),
    "recorded map changed": (_locate_in(_recorded(_rewrite_meta)), "has changed since"),
    "database.db missing": (_locate_in(lambda i: (i / "database.db").unlink()), "missing"),
    "database.db empty": (
        _locate_in(lambda i: (i / "database.db").write_bytes(b"")),
        "empty (0 bytes)",
    ),
    "database.db garbage": (
        _locate_in(lambda i: _garbage(i / "database.db")),
        "not a SQLite database",
    ),
    "database.db truncated": (_locate_in(lambda i: _truncate(i / "database.db")), "truncated"),
    "database.db foreign sqlite": (
        _locate_in(lambda i: _foreign_sqlite(i / "database.db")),
        "not a COLMAP database",
    ),
    "database.db lacks photos": (
        _locate_in(_edit_manifest(lambda d: d["photos"][0].update(image_id=999))),
        "lacks 1 of the 4 photos",
    ),
    "visual_index.bin missing": (
        _locate_in(lambda i: (i / "visual_index.bin").unlink()),
        "visual_index.bin",
    ),
    "visual_index.bin empty": (
        _locate_in(lambda i: (i / "visual_index.bin").write_bytes(b"")),
        "empty (0 bytes)",
    ),
    "visual_index.bin garbage": (
        _locate_in(lambda i: _garbage(i / "visual_index.bin")),
        "does not match",
    ),
    "visual_index.bin garbage, no hash recorded": (
        _locate_in(
            lambda i: (
                _garbage(i / "visual_index.bin"),
                _edit_manifest(lambda d: d.pop("visual_index_sha256"))(i),
            )
        ),
        "cannot read",
    ),
    "query missing": (_query(lambda t: t / "nope.jpg"), "not found"),
    "query is a folder": (_query(_folder_named_jpg), "not an image file"),
    "query empty": (_query(lambda t: _file(t / "q.jpg", b"")), "empty"),
    "query text named .jpg": (_query(lambda t: _file(t / "q.jpg", b"x")), "not a readable image"),
    "query truncated jpeg": (_query(lambda t: _truncated_jpeg(t / "q.jpg")), "not a readable"),
    "query 5000x1 png": (_query(lambda t: _strip_png(t / "q.png")), "too small"),
    "query 4000x100 png": (_query(lambda t: _strip_png(t / "q.png", (4000, 100))), "too elongated"),
    "query 20000x20000 png": (_query(lambda t: _big_png(t / "q.png")), "too large"),
    "query first octave 3": (_locate_in(None, "--query-first-octave", "3"), "query_first_octave"),
    "top-k 0": (_locate_in(None, "--top-k", "0"), "top_k"),
    "min cluster 1": (_locate_in(None, "--min-cluster", "1"), "min_cluster_photos"),
    "seed -1": (_locate_in(None, "--seed", "-1"), "seed"),
    "seed 2**40": (_locate_in(None, "--seed", str(2**40)), "seed"),
    "top_k as a string": (_locate_in(None, "--set", 'top_k="20"'), "must be an integer"),
    "mapper threads 0": (_locate_in(None, "--set", "mapper_threads=0"), "mapper_threads"),
    "expand_top_k -1": (_locate_in(None, "--set", "expand_top_k=-1"), "expand_top_k"),
    "verify_depth -1": (_locate_in(None, "--set", "verify_depth=-1"), "verify_depth"),
    "sign_sigma_m 0.1": (_locate_in(None, "--set", "sign_sigma_m=0.1"), "sign_sigma_m"),
    "anchor_height_scale_range 0.5": (
        _locate_in(None, "--set", "anchor_height_scale_range=0.5"),
        "anchor_height_scale_range must be >= 1",
    ),
    "anchor_scale_steps 0": (
        _locate_in(None, "--set", "anchor_scale_steps=0"),
        "anchor_scale_steps must be in [1, 41]",
    ),
    "anchor_free_clear_m -1": (
        _locate_in(None, "--set", "anchor_free_clear_m=-1"),
        "anchor_free_clear_m must be in [0, 20]",
    ),
    "anchor_height_scale_sigma 5": (
        _locate_in(None, "--set", "anchor_height_scale_sigma=5"),
        "anchor_height_scale_sigma must be in [0, 2]",
    ),
    "anchor_sight_samples 11": (
        _locate_in(None, "--set", "anchor_sight_samples=11"),
        "anchor_sight_samples must be in [0, 10]",
    ),
    "anchor_query_gps a number": (
        _locate_in(None, "--set", "anchor_query_gps=2"),
        "anchor_query_gps",
    ),
    "anchor_signs a string": (
        _locate_in(None, "--set", 'anchor_signs="yes"'),
        "anchor_signs",
    ),
    "unknown setting": (_locate_in(None, "--set", "nope=1"), "unknown settings"),
    "malformed --set": (_locate_in(None, "--set", "nope"), "key=value"),
    "unknown preset": (_locate_in(None, "--preset", "nope"), "unknown preset"),
    "json and geojson": (_locate_in(None, "--json", "--geojson"), "exclusive"),
}

CASES = {f"index/{k}": v for k, v in INDEX_CASES.items()} | {
    f"locate/{k}": v for k, v in LOCATE_CASES.items()
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_photos_bad_input_is_one_line_and_touches_nothing(name, tmp_path, tiny_index):
    make, expected = CASES[name]
    work = tmp_path / "work"
    work.mkdir()
    args, watched = make(work, tiny_index)
    before = {p: snapshot(p) for p in watched}
    result = run_cli(args, cwd=tmp_path)
    assert_user_error(result, contains=expected)
    for p in watched:
        assert snapshot(p) == before[p], f"{p} changed"
    assert not list(work.glob(".*.tmp")), "a temporary folder was left behind"


# ------------------------------------------------------------------------------ beyond the table
def _run_on_a_terminal(args: list[str]) -> tuple[int, str]:
    """Run the command with its stderr on a pseudo-terminal, so progress bars would show."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen(
        [sys.executable, "-m", "geosense.cli", *map(str, args)],
        stdout=subprocess.DEVNULL, stderr=slave, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return proc.wait(timeout=300), b"".join(chunks).decode(errors="replace")


@pytest.mark.parametrize(
    "name", ["index/index: garbage database.db", "index/gps csv duplicate name",
             "index/exif GPSLatitudeRef Q", "locate/query 5000x1 png"],
)  # fmt: skip
def test_photos_no_progress_bar_before_the_error_line(name, tmp_path, tiny_index):
    work = tmp_path / "work"
    work.mkdir()
    args, _ = CASES[name][0](work, tiny_index)
    code, err = _run_on_a_terminal(args)
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("geosense: error:"), err


def test_photos_collection_skips_and_counts_photos_colmap_cannot_take(tmp_path):
    photos = _folder(tmp_path, n=3)
    _strip_png(photos / "strip.png")
    _big_png(photos / "bomb.png")
    result = run_cli(["photos", "index", photos, "-o", tmp_path / "idx", "--json",
                      "--max-image-size", "256"], cwd=tmp_path)  # fmt: skip
    assert result.code == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["n_photos"] == 3 and info["n_skipped"] == 2
    assert sorted(s["name"] for s in info["skipped"]) == ["bomb.png", "strip.png"]
    assert any("too small" in s["reason"] for s in info["skipped"])
    warnings = [ln for ln in result.stderr_lines if "skipped 2 of 5 photos" in ln]
    assert len(warnings) == 1, result.stderr
    assert "Traceback" not in result.stderr
    # the skipped photos stay out, and say so again, when the index is extended
    noise_photo(photos / "p9.jpg", 9, gps=(46.5, 6.5))
    again = run_cli(["photos", "index", photos, "-o", tmp_path / "idx", "--json"], cwd=tmp_path)
    assert again.code == 0, again.stderr
    info = json.loads(again.stdout)
    assert info["n_photos"] == 4 and info["n_skipped"] == 2
