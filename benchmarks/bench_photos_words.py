"""Issue #15: what the sign anchors' OCR adds to a scene's first query, and to indexing.

On a copy of a cached case (``--work DIR`` as ``bench_photos.py --anchor-work``: ``DIR/<city>_map``,
``DIR/<city>_sim/index`` with its scenes cached) with its words removed, for the first query
of each of ``--scenes`` scenes, interleaved:

* ``first``: the default (signs on) with no words cached: the query reads its scene's photos;
* ``cached``: the same query again (the words now cached in ``INDEX/words/<key>.json``);
* ``off``: ``anchor_signs=False`` (no OCR, the default before issue #15's eighth session);

then, on another copy without words, :func:`~geosense.photos.scene_words.read_index_words`
over every photo (``photos index --words``, in-process) and the same first queries after it.
CPU seconds (``time.process_time``: every thread of this process, OCR's included) and wall;
answers compared (``first`` vs ``cached`` vs after the index-time words).

Run: ``.venv/bin/python benchmarks/bench_photos_words.py --work /tmp/s8flip-m6 --city munich
--name photos_words_munich_s6``.
"""

from __future__ import annotations

import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import save


def _timed(fn: Any) -> tuple[Any, float, float]:
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def _copy_without_words(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("words"))
    return dst


def _words_from_scenes(src: Path, dst_root: Path) -> int:
    """``dst_root/words/photos.json`` made of the entries of ``src/words/<key>.json`` (the same
    per-photo records index-time reading writes: SHA-256, spotting settings, lines); returns
    how many photos it holds."""
    import json

    from geosense.atomic import write_json
    from geosense.photos.index_words import PHOTO_WORDS_FILE, PHOTO_WORDS_FORMAT, WORDS_VERSION

    photos: dict[str, Any] = {}
    for f in sorted((src / "words").glob("*.json")):
        if f.name != PHOTO_WORDS_FILE:
            photos.update(json.loads(f.read_text(encoding="utf-8")).get("photos") or {})
    (dst_root / "words").mkdir(parents=True, exist_ok=True)
    doc = {"format": PHOTO_WORDS_FORMAT, "version": WORDS_VERSION, "photos": photos}
    write_json(dst_root / "words" / PHOTO_WORDS_FILE, doc)
    return len(photos)


def main() -> None:
    import argparse

    from geosense.eval.datasets import load_photos_dataset
    from geosense.maps import LandmarkMap
    from geosense.photos.index import PhotoIndex
    from geosense.photos.locate import PhotoConfig, geotag_photo
    from geosense.photos.scene_words import read_index_words

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, required=True)
    ap.add_argument("--city", default="munich")
    ap.add_argument("--scenes", type=int, default=3, help="first queries of this many scenes")
    ap.add_argument(
        "--queries", default=None, help="comma list of query names [each scene's first]"
    )
    ap.add_argument("--reuse-words", action="store_true",
                    help="index-time words from the scene files (no OCR timed)")  # fmt: skip
    ap.add_argument("--name", default=None, help="results/<name>.json (default: not saved)")
    args = ap.parse_args()
    m = LandmarkMap.load(args.work / f"{args.city}_map")
    ds = load_photos_dataset(args.work / f"{args.city}_sim")
    src = args.work / f"{args.city}_sim" / "index"
    with tempfile.TemporaryDirectory(prefix="bench-words-") as tmp:
        a = PhotoIndex.load(_copy_without_words(src, Path(tmp) / "a"))
        # the first query of each scene (by its cached scene key, found with signs off)
        picked: list[tuple[str, str]] = []
        wanted = set((args.queries or "").split(",")) - {""}
        for q in ds.queries:
            if wanted and q["name"] not in wanted:
                continue
            r = geotag_photo(a, ds.root / q["name"], config=PhotoConfig(anchor_signs=False),
                             lmap=m)  # fmt: skip
            key = r.details.get("scene_key")
            if r.ok and key and key not in {k for _, k in picked}:
                picked.append((q["name"], key))
            if len(picked) == args.scenes:
                break
        rows = []
        for name, key in picked:
            path = ds.root / name
            _off, off_cpu, off_s = _timed(lambda p=path: geotag_photo(
                a, p, config=PhotoConfig(anchor_signs=False), lmap=m))  # fmt: skip
            first, f_cpu, f_s = _timed(lambda p=path: geotag_photo(a, p, lmap=m))
            again, c_cpu, c_s = _timed(lambda p=path: geotag_photo(a, p, lmap=m))
            rows.append({
                "query": name, "scene_key": key,
                "off_cpu_s": off_cpu, "off_s": off_s,
                "first_cpu_s": f_cpu, "first_s": f_s,
                "cached_cpu_s": c_cpu, "cached_s": c_s,
                "scene_words_first": first.details.get("scene_words"),
                "scene_words_cached": again.details.get("scene_words"),
                "first_equals_cached": (first.lat, first.lon) == (again.lat, again.lon),
                "answer": (first.lat, first.lon),
            })  # fmt: skip
            print(f"  {name}: off {off_cpu:.2f} s CPU, first {f_cpu:.2f} s CPU "
                  f"({first.details.get('scene_words')}), cached {c_cpu:.2f} s CPU",
                  flush=True)  # fmt: skip
        b = PhotoIndex.load(_copy_without_words(src, Path(tmp) / "b"))
        if args.reuse_words:  # the source's scene readings as index-time ones: no OCR timed
            n_read, idx_cpu, idx_s = _words_from_scenes(src, b.root), None, None
        else:
            n_read, idx_cpu, idx_s = _timed(lambda: read_index_words(b))
        print(f"  index-time words: {n_read} photos, {idx_cpu} s CPU, {idx_s} s wall",
              flush=True)  # fmt: skip
        for row in rows:
            path = ds.root / row["query"]
            # the same state as index a's: the query's pairs matched once with signs off
            geotag_photo(b, path, config=PhotoConfig(anchor_signs=False), lmap=m)
            r, cpu, s_ = _timed(lambda p=path: geotag_photo(b, p, lmap=m))
            row.update(after_index_words_cpu_s=cpu, after_index_words_s=s_,
                       scene_words_after_index=r.details.get("scene_words"),
                       after_index_equals_first=(r.lat, r.lon) == tuple(row["answer"]))  # fmt: skip
            print(f"  {row['query']}: first query after index-time words {cpu:.2f} s CPU "
                  f"({r.details.get('scene_words')})", flush=True)  # fmt: skip
    med = statistics.median
    read = [r["scene_words_first"]["read_now"] for r in rows if r["scene_words_first"]]
    summary = {
        "scenes": len(rows),
        "first_cpu_s_median": med(r["first_cpu_s"] for r in rows),
        "cached_cpu_s_median": med(r["cached_cpu_s"] for r in rows),
        "off_cpu_s_median": med(r["off_cpu_s"] for r in rows),
        "after_index_words_cpu_s_median": med(r["after_index_words_cpu_s"] for r in rows),
        "photos_read_by_first_query_median": med(read) if read else None,
        "index_words_photos": n_read,
        "index_words_cpu_s": idx_cpu,
        "index_words_s": idx_s,
        "index_words_cpu_s_per_photo": idx_cpu / n_read if n_read and idx_cpu else None,
        "answers_first_equal_cached": sum(r["first_equals_cached"] for r in rows),
        "answers_after_index_equal_first": sum(r["after_index_equals_first"] for r in rows),
        "load_average_1min_at_end": __import__("os").getloadavg()[0],
    }
    for k, v in summary.items():
        print(f"{k:40s} {v:10.3f}" if isinstance(v, float) else f"{k:40s} {v!s:>10s}")
    if args.name:
        save(args.name, {"city": args.city, "work": str(args.work), "per_query": rows,
                         "summary": summary})  # fmt: skip


if __name__ == "__main__":
    main()
