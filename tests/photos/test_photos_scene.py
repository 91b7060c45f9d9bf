"""GPS clustering, the AMIGO upright vector and levelling, the scene cache's choice."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geosense.photos.cluster import gps_clusters
from geosense.photos.sfm import level_rotation, scene_key, upright_vector


def test_photos_clusters_single_linkage_largest_first():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 50, (4, 2))
    b = rng.normal(0, 50, (7, 2)) + np.array([5000.0, 0.0])
    labels = gps_clusters(np.concatenate([a, b]), 500.0)
    assert set(labels[4:]) == {0} and set(labels[:4]) == {1}
    chain = np.array([[0.0, 0], [450, 0], [900, 0], [1350, 0]])
    assert gps_clusters(chain, 500.0).tolist() == [0, 0, 0, 0]
    assert gps_clusters(chain, 400.0).tolist() == [0, 1, 2, 3]


def _cameras(rng, n, up_world, roll_deg=2.0, pitch_deg=15.0):
    """Camera axes of people photographing around: level x axes (+ small roll), any yaw."""
    to_world = Rotation.align_vectors([up_world], [[0, 0, 1.0]])[0]
    xs, ups = [], []
    for _ in range(n):
        yaw = rng.uniform(0, 360)
        # camera frame in an ENU world: x right, y down, z forward
        r = Rotation.from_euler("ZXY", [yaw, rng.normal(0, pitch_deg),
                                        rng.normal(0, roll_deg)], degrees=True)  # fmt: skip
        fwd, right = r.apply([0, 1.0, 0]), r.apply([1.0, 0, 0])
        down = np.cross(fwd, right)
        xs.append(to_world.apply(right))
        ups.append(to_world.apply(-down))
    return np.array(xs), np.array(ups)


def test_photos_upright_vector_recovers_vertical():
    rng = np.random.default_rng(3)
    errs = []
    for _ in range(20):
        up = rng.normal(size=3)
        up /= np.linalg.norm(up)
        xs, ups = _cameras(rng, 12, up)
        u, degenerate = upright_vector(xs, ups)
        assert not degenerate
        errs.append(np.degrees(np.arccos(np.clip(u @ up, -1, 1))))
        R = level_rotation(u)
        np.testing.assert_allclose(R @ u, [0, 0, 1], atol=1e-9)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0)
    # 2 deg of roll per camera, 12 cameras: the least-squares vertical is good to ~1 deg
    assert np.median(errs) < 1.0 and max(errs) < 3.0


def test_photos_upright_vector_degenerate_parallel_axes_uses_camera_up():
    x = np.tile([1.0, 0, 0], (5, 1))
    up_hint = np.tile([0.0, 0.2, 1.0], (5, 1))
    u, degenerate = upright_vector(x, up_hint)
    assert degenerate
    np.testing.assert_allclose(u, up_hint[0] / np.linalg.norm(up_hint[0]), atol=1e-9)


def test_photos_level_rotation_flip_and_key():
    R = level_rotation(np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(R @ [0, 0, -1.0], [0, 0, 1.0], atol=1e-12)
    assert scene_key(["b", "a"]) == scene_key(["a", "b"]) != scene_key(["a", "c"])


def test_photos_cached_scene_follows_the_verified_photos(tmp_path):
    import json
    from types import SimpleNamespace

    from geosense.photos.cache import SCENE_FORMAT, SCENE_VERSION, find_cached_scene

    idx = SimpleNamespace(root=tmp_path, scenes_dir=tmp_path / "scenes")
    # one 500 m cluster, two places: A (a1..a6) and B (b1..b6), each cached as its own model
    for key, reg in {"A": ["a1", "a2", "a3", "a4", "a5", "a6"], "B": ["b1", "b2", "b3"]}.items():
        (idx.scenes_dir / key).mkdir(parents=True)
        (idx.scenes_dir / key / "scene.json").write_text(json.dumps(
            {"format": SCENE_FORMAT, "version": SCENE_VERSION, "key": key, "registered": reg,
             "files": {"model/cameras.bin": "0" * 64}}
        ))  # fmt: skip
    cluster = [f"a{i}" for i in range(1, 7)] + [f"b{i}" for i in range(1, 7)]
    # a query of place B is served by B's model although A's shares more of the cluster
    assert find_cached_scene(idx, cluster, verified=["b1", "b2"])["key"] == "B"
    assert find_cached_scene(idx, cluster, verified=["a2", "a5", "b9"])["key"] == "A"
    # without verified photos, overlap with the whole cluster decides (A holds half of it)
    assert find_cached_scene(idx, cluster)["key"] == "A"
    # a scene holding the query's own photo is never used; too little overlap -> None
    assert find_cached_scene(idx, cluster, verified=["b1"], exclude={"b2"}) is None
    assert find_cached_scene(idx, cluster, verified=["c1", "c2"]) is None


def test_photos_frozen_cache_finds_only_the_scenes_cached_before(tmp_path):
    """An evaluation's view of the index: a scene another query saves during the run is not
    found through it (so no answer depends on the order the queries ran in), the index
    itself finds it, and freezing a frozen view keeps its snapshot."""
    import json

    from geosense.photos.cache import (
        SCENE_FORMAT,
        SCENE_VERSION,
        find_cached_scene,
        freeze_scene_cache,
    )
    from geosense.photos.config import IndexConfig
    from geosense.photos.index import PhotoIndex

    def cache(key: str, reg: list[str]) -> None:
        (tmp_path / "scenes" / key).mkdir(parents=True)
        (tmp_path / "scenes" / key / "scene.json").write_text(json.dumps(
            {"format": SCENE_FORMAT, "version": SCENE_VERSION, "key": key, "registered": reg,
             "files": {"model/cameras.bin": "0" * 64}}
        ))  # fmt: skip

    idx = PhotoIndex(tmp_path, tmp_path, IndexConfig(), [], {}, 0)
    cache("A", ["a1", "a2", "a3"])
    (tmp_path / "scenes" / ".B.123.tmp").mkdir()  # a scene being written: not in the view
    view = freeze_scene_cache(idx)
    assert view.visible_scenes == frozenset({"A"}) and idx.visible_scenes is None
    cache("B", ["b1", "b2", "b3"])  # saved by another query meanwhile
    assert find_cached_scene(idx, ["b1", "b2", "b3"])["key"] == "B"
    assert find_cached_scene(view, ["b1", "b2", "b3"]) is None
    assert find_cached_scene(view, ["a1", "a2"])["key"] == "A"
    assert freeze_scene_cache(view) is view
    assert freeze_scene_cache(view, frozenset({"B"})).visible_scenes == {"B"}


def test_photos_scene_module_is_a_deprecated_alias():
    import geosense.photos.scene as old
    from geosense.photos import cluster

    with pytest.warns(DeprecationWarning, match=r"geosense\.photos\.cluster\.gps_clusters"):
        assert old.gps_clusters is cluster.gps_clusters
    with pytest.raises(AttributeError):
        old.no_such_name  # noqa: B018


def test_photos_register_query_without_3d_points_is_none_not_a_crash():
    """Verified matches that all land on keypoints without a 3-D point (a scene that placed
    the photo but triangulated none of the matched features): no pose (``None``), so the
    caller reconstructs. It raised IndexError from the one-point-per-keypoint step (seen on a
    simulated Helsinki query in the anchoring bench)."""
    from types import SimpleNamespace

    from geosense.photos.register import register_query

    no_point = SimpleNamespace(has_point3D=lambda: False, point3D_id=-1)
    image = SimpleNamespace(has_pose=True, points2D=[no_point] * 5)
    rec = SimpleNamespace(find_image_with_name=lambda name: image if name == "a.jpg" else None)
    scene = SimpleNamespace(rec=rec)
    matches = {"a.jpg": np.array([[0, 1], [2, 3], [4, 4]]), "b.jpg": np.array([[1, 1]])}
    assert register_query(scene, None, matches, min_inliers=1) is None
