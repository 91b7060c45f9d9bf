"""Photo geotagging under real use: parallel queries on one index, the same numbers for the
same seed, a damaged scene cache.

Each test copies the fountain index as it was built (no pairs matched, no scene cached) and runs
the real command line in child processes, as users and scripts do.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest
from cli_harness import run_cli

pytestmark = [pytest.mark.shared_data, pytest.mark.slow]


def _locate(index, photo, *extra: str) -> dict:
    r = run_cli(["photos", "locate", "--index", index, photo, "--json", *extra])
    assert r.code == 0 and r.stderr_lines == [], r.stderr
    return json.loads(r.stdout)


def _without_timing(d: dict) -> dict:
    d = json.loads(json.dumps(d))
    d["details"].pop("timing")
    return d


def test_photos_four_parallel_queries_on_a_fresh_index_all_succeed(fountain, tmp_path):
    from geosense.photos.cache import cached_scenes, load_scene
    from geosense.photos.index import PhotoIndex

    index = tmp_path / "index"
    shutil.copytree(fountain.fresh, index)
    names = [fountain.gt.names[k] for k in (1, 4, 7, 9)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "geosense.cli",
                "photos",
                "locate",
                "--index",
                str(index),
                str(fountain.photos / n),
                "--json",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for n in names
    ]
    outs = [(p.wait(timeout=900), *p.communicate()) for p in procs]
    for name, (code, out, err) in zip(names, outs, strict=True):
        assert code == 0, f"{name}: exit {code}\n{err[-2000:]}"
        assert err.strip() == "", err
        res = json.loads(out)
        assert res["status"] == "ok", (name, res["reason"])
        assert res["cluster"]["photos"] == 10
    # the index is whole afterwards: it loads, every cached scene loads, and a fifth query is
    # served by a cached scene
    idx = PhotoIndex.load(index)
    scenes = cached_scenes(idx)
    assert scenes
    for d in scenes:
        assert load_scene(idx, d["key"]).registered
    again = _locate(index, fountain.photos / names[0])
    assert again["status"] == "ok" and again["details"]["scene_cached"] is True
    assert not [p for p in index.rglob("*.tmp")]


def test_photos_same_seed_same_numbers(fountain, tmp_path):
    """Two runs of the same commands on two fresh copies of the index: identical results
    (every number; only the timing differs). A different seed is allowed to differ."""
    queries = [fountain.photos / fountain.gt.names[k] for k in (2, 6)]
    runs = []
    for run in ("a", "b"):
        index = tmp_path / run
        shutil.copytree(fountain.fresh, index)
        runs.append([_without_timing(_locate(index, q)) for q in queries])
        runs[-1].append(_without_timing(_locate(index, queries[0], "--no-cache")))
    assert runs[0] == runs[1]
    assert all(r["status"] == "ok" for r in runs[0])


_RANKING = """
import hashlib, json, sys
from geosense.photos.config import PhotoConfig
from geosense.photos.index import PhotoIndex
from geosense.photos.retrieve import retrieve_and_verify
from geosense.photos.timing import StageTimer
idx = PhotoIndex.load(sys.argv[1])
out = []
for q in sys.argv[2:]:
    r = retrieve_and_verify(idx, q, PhotoConfig(), StageTimer())
    out.append({"names": r.names, "matches": {n: [len(m), hashlib.sha1(m.tobytes()).hexdigest()]
                                              for n, m in r.matches.items()}})
print(json.dumps(out))
"""


def test_verified_ranking_is_the_same_in_every_process(fountain):
    """The retrieved photos and their order after spatial verification, and the matches two
    queries are registered with, from four processes at once (COLMAP's own verified re-ranking
    changed the order of near-tied photos between processes: 3 of 8 runs on these photos;
    it made the same-seed test above flaky)."""
    qs = [str(fountain.photos / fountain.gt.names[k]) for k in (2, 6)]
    cmd = [sys.executable, "-c", _RANKING, str(fountain.fresh), *qs]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    procs = [subprocess.Popen(cmd, **pipes) for _ in range(4)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e[-1500:] for _, e in outs]
    runs = [json.loads(o) for o, _ in outs]
    assert all(r == runs[0] for r in runs[1:])
    for k, res in zip((2, 6), runs[0], strict=True):
        names, matches = res["names"], res["matches"]
        assert len(names) == 10 and fountain.gt.names[k] not in names
        top = names[: len(matches)]
        assert list(matches) == top  # the registered photos: the best-verified, in order
        counts = [matches[n][0] for n in top]
        assert counts == sorted(counts, reverse=True) and counts[-1] >= 30


def test_photos_damaged_cached_scene_is_rebuilt_with_one_warning(fountain, tmp_path):
    index = tmp_path / "index"
    shutil.copytree(fountain.fresh, index)
    q = fountain.photos / fountain.gt.names[5]
    first = _locate(index, q)
    key = first["details"]["scene_key"]
    model = index / "scenes" / key / "model"
    (model / "points3D.bin").write_bytes(os.urandom(3000))  # crashes COLMAP if read

    r = run_cli(["photos", "locate", "--index", index, q, "--json"])
    assert r.code == 0, r.stderr
    assert len(r.stderr_lines) == 1 and "damaged cached scene" in r.stderr_lines[0], r.stderr
    rebuilt = json.loads(r.stdout)
    assert rebuilt["status"] == "ok" and rebuilt["details"]["scene_cached"] is False
    assert (model / "points3D.bin").is_file()

    third = _locate(index, q)  # the rebuilt scene is good: no warning, served from the cache
    assert third["details"]["scene_cached"] is True

    (index / "scenes" / third["details"]["scene_key"] / "scene.json").write_text("{oops")
    r = run_cli(["photos", "locate", "--index", index, q, "--json"])
    assert r.code == 0 and len(r.stderr_lines) == 1, r.stderr
    assert "unreadable cached scene" in r.stderr_lines[0]
    assert json.loads(r.stdout)["status"] == "ok"
