"""Query expansion (``PhotoConfig.query_expansion``): a query whose own retrieval does not give
a scene retrieves again from the photos it verified against; on the Strecha fountain (11
overlapping photos of one scene), indexed once per session (a fresh copy per test)."""

from __future__ import annotations

import shutil

import pytest

from geosense.errors import InputError
from geosense.photos.colmap import database
from geosense.photos.config import PhotoConfig
from geosense.photos.expansion import expand_from_verified
from geosense.photos.index import PhotoIndex
from geosense.photos.locate import geotag_photo
from geosense.photos.retrieve import retrieve_and_verify
from geosense.photos.sfm import pair_inliers
from geosense.photos.timing import StageTimer


def _fresh(fountain, tmp_path) -> PhotoIndex:
    shutil.copytree(fountain.fresh, tmp_path / "index")
    return PhotoIndex.load(tmp_path / "index")


@pytest.mark.parametrize(
    "key, value",
    [("expansion_top_k", 0), ("expansion_rounds", 0), ("expansion_rounds", 6),
     ("expansion_max_photos", 1)],
)  # fmt: skip
def test_expansion_settings_out_of_range_are_errors(key, value):
    with pytest.raises(InputError, match=key):
        PhotoConfig(**{key: value})


def test_pair_inliers_stores_the_pairs_it_matched_and_reads_them_back(fountain, tmp_path):
    idx = _fresh(fountain, tmp_path)
    names = sorted(idx.image_ids)[:3]
    pairs = [(names[0], names[1]), (names[2], names[0]), (names[1], names[1])]
    first = pair_inliers(idx, pairs, seed=0)
    assert set(first) == set(pairs)
    assert first[names[1], names[1]] == 0  # a photo with itself is not a pair
    assert first[names[0], names[1]] >= 30  # neighbouring fountain views verify
    with database(idx.db_path) as db:  # stored under (smaller id, larger id)
        i, j = sorted((idx.image_ids[names[0]], idx.image_ids[names[1]]))
        assert db.exists_two_view_geometry(i, j)
    again = pair_inliers(idx, list(reversed(pairs)), seed=0)
    assert again == first  # read from the index, whatever the order


def test_expansion_keeps_only_verified_neighbours_sources_first(fountain, tmp_path):
    idx = _fresh(fountain, tmp_path)
    query = fountain.photos / fountain.gt.names[5]
    cfg = PhotoConfig(top_k=2, register_images=1)
    found = retrieve_and_verify(idx, query, cfg, StageTimer())
    assert len(found.verified) == 1 and found.excluded  # the query's own file is in the index
    timer = StageTimer()
    ex = expand_from_verified(idx, found, top_k=4, rounds=2, max_photos=7, seed=0, timer=timer)
    names = ex.retrieval.names
    assert names[: len(ex.sources)] == ex.sources == tuple(found.verified)
    assert len(set(names)) == len(names) <= 7
    assert not set(names) & set(found.excluded)  # never the query's own photo
    assert ex.neighbours and set(ex.neighbours) == set(names) - set(ex.sources)
    assert min(ex.neighbours.values()) >= found.min_verified_matches
    assert ex.retrieval.matches == found.matches  # the query's own matches are kept
    assert "expansion_s" in timer.as_dict()
    # deterministic: the second expansion reads the pairs the first stored
    again = expand_from_verified(idx, found, top_k=4, rounds=2, max_photos=7, seed=0)
    assert again.retrieval.names == names and again.neighbours == ex.neighbours
    one = expand_from_verified(idx, found, top_k=4, rounds=1, max_photos=7, seed=0)
    assert set(one.retrieval.names) <= set(names) and len(one.retrieval.names) <= 5


@pytest.mark.slow
def test_expansion_locates_a_query_whose_own_cluster_is_too_small(fountain, tmp_path):
    idx = _fresh(fountain, tmp_path)
    query = fountain.photos / fountain.gt.names[3]
    # three photos retrieved, no deeper retrieval: the cluster is under min_cluster_photos
    base = dict(top_k=3, expand_top_k=0, register_images=3)
    plain = geotag_photo(idx, query, config=PhotoConfig(**base))
    assert plain.status == "unknown" and plain.reason.startswith("too few photos")
    assert "query_expansion" not in plain.details
    got = geotag_photo(idx, query, config=PhotoConfig(**base, query_expansion=True))
    assert got.status == "ok", got.reason
    qe = got.details["query_expansion"]
    assert qe["result"] == "located" and qe["cluster_photos"] >= 6
    assert got.cluster_photos == qe["cluster_photos"]
    assert "expansion_s" in got.details["timing"]
    # a query located at the first attempt never expands
    first = geotag_photo(idx, query, config=PhotoConfig(query_expansion=True))
    assert first.status == "ok" and "query_expansion" not in first.details
