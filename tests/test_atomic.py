"""Atomic outputs: what an output folder may replace, and that nothing is left behind."""

from __future__ import annotations

import contextlib
import json

import pytest
from cli_harness import read_only, snapshot

from geosense.atomic import (
    MARKER,
    OUTPUT_KINDS,
    check_output_dir,
    output_dir,
    output_kind,
    write_bytes,
    write_marker,
)
from geosense.errors import InputError


def _leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_new_output_carries_its_marker(tmp_path):
    with output_dir(tmp_path / "m", kind="landmark-map") as d:
        (d / "a.txt").write_text("x")
    assert output_kind(tmp_path / "m") == "landmark-map"
    assert json.loads((tmp_path / "m" / MARKER).read_text())["kind"] == "landmark-map"
    assert _leftovers(tmp_path) == []


def test_replaces_an_output_of_the_same_kind_only(tmp_path):
    for _ in range(2):  # the second run replaces the first
        with output_dir(tmp_path / "m", kind="landmark-map") as d:
            (d / "b.txt").write_text("new")
    assert (tmp_path / "m" / "b.txt").read_text() == "new"
    before = snapshot(tmp_path / "m")
    with pytest.raises(InputError, match="holds a geosense landmark map, not an evaluation report"):
        with output_dir(tmp_path / "m", kind="eval-report"):
            pytest.fail("the body must not run")
    assert snapshot(tmp_path / "m") == before


def test_unrelated_folder_is_never_replaced(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "a.txt").write_text("mine")
    before = snapshot(docs)
    for kind in (None, "landmark-map", "demo"):
        with pytest.raises(InputError, match="refusing to replace"):
            check_output_dir(docs, kind=kind)
    assert snapshot(docs) == before


def test_a_garbage_marker_is_not_a_kind(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    (d / MARKER).write_text("[1, 2")
    assert output_kind(d) is None
    with pytest.raises(InputError, match="refusing to replace"):
        check_output_dir(d, kind="landmark-map")


@pytest.mark.parametrize(
    ("kind", "file", "doc"),
    [
        ("landmark-map", "meta.json", {"format": "geosense-map", "version": 1}),
        ("map-tiles", "tiles.json", {"format": "geosense-tiles"}),
        ("photo-index", "index.json", {"format": "geosense-photo-index"}),
        ("signs-dataset", "manifest.json", {"format": "geosense-signs-dataset"}),
        ("photos-dataset", "manifest.json", {"format": "geosense-photos-dataset"}),
        ("eval-report", "results.json", {"n_poses": 3, "geosense_version": "0.1.0"}),
        ("demo", "summary.json", {"timings_s": {}}),
    ],
)
def test_outputs_from_before_markers_are_recognised(tmp_path, kind, file, doc):
    d = tmp_path / "old"
    d.mkdir()
    (d / file).write_text(json.dumps(doc))
    assert output_kind(d) == kind
    check_output_dir(d, kind=kind)
    key = OUTPUT_KINDS[kind][1]
    foreign = {k: v for k, v in doc.items() if k != key}
    (d / file).write_text(json.dumps({**foreign, "format": "another-tool"}))
    assert output_kind(d) is None  # a file of the same name that is not ours


def test_empty_folder_is_accepted_and_overwrite_false_refuses_any_content(tmp_path):
    (tmp_path / "e").mkdir()
    with output_dir(tmp_path / "e", kind="signs-dataset", overwrite=False) as d:
        (d / "x").write_text("1")
    with pytest.raises(InputError, match="not empty"):
        check_output_dir(tmp_path / "e", kind="signs-dataset", overwrite=False)


def test_working_directory_and_its_parents_are_refused_whatever_they_hold(tmp_path):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    write_marker(tmp_path / "a", "landmark-map")  # even an output of the right kind
    with contextlib.chdir(work):
        for target in (".", "..", str(work), str(tmp_path / "a")):
            with pytest.raises(InputError, match="working directory"):
                check_output_dir(target, kind="landmark-map")
        # an empty working directory too
        with pytest.raises(InputError, match="working directory"):
            with output_dir(".", kind="landmark-map"):
                pytest.fail("the body must not run")
    assert sorted(p.name for p in work.iterdir()) == []


def test_an_error_in_the_body_leaves_the_previous_output(tmp_path):
    with output_dir(tmp_path / "r", kind="eval-report") as d:
        (d / "results.json").write_text('{"n_poses": 1}')
    before = snapshot(tmp_path / "r")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with output_dir(tmp_path / "r", kind="eval-report") as d:
                (d / "half").write_text("x")
                raise exc
    assert snapshot(tmp_path / "r") == before
    assert _leftovers(tmp_path) == []


def test_in_place_build_restores_the_previous_output_on_error(tmp_path):
    out = tmp_path / "demo"
    with output_dir(out, kind="demo", in_place=True) as d:
        assert d == out
        (d / "summary.json").write_text('{"timings_s": {}}')
    before = snapshot(out)
    with pytest.raises(KeyboardInterrupt):
        with output_dir(out, kind="demo", in_place=True) as d:
            assert d == out and not (d / "summary.json").exists()
            (d / "map").mkdir()
            raise KeyboardInterrupt
    assert snapshot(out) == before
    assert _leftovers(tmp_path) == []
    with output_dir(out, kind="demo", in_place=True) as d:
        (d / "new").write_text("1")
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "new"])
    assert _leftovers(tmp_path) == []


def test_missing_parent_and_file_targets(tmp_path):
    with pytest.raises(InputError, match="output folder does not exist"):
        check_output_dir(tmp_path / "no" / "x", kind="demo")
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        check_output_dir(tmp_path / "f", kind="demo")
    with pytest.raises(InputError, match="is a folder"):
        write_bytes(tmp_path, b"x")


def test_read_only_parent_is_one_input_error_before_any_work(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    with read_only(ro):
        with pytest.raises(InputError, match=r"cannot write .*(permission denied|not permitted)"):
            check_output_dir(ro / "m", kind="landmark-map")
        with pytest.raises(InputError, match=r"cannot write .*(permission denied|not permitted)"):
            write_bytes(ro / "a.txt", b"x")
    assert list(ro.iterdir()) == []
