"""GPS clustering of the retrieved photos (AMIGO 3.1): which photos a scene model is built from.

The retrieved photos' tags are put in a local metric frame and linked by single linkage
(``cluster_radius_m``, AMIGO: 500 m); the largest cluster is the query's scene, accepted when it
holds at least ``min_cluster_photos`` photos (AMIGO: "more than five").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from geosense.geo import LocalFrame
from geosense.photos.collection import PhotoRecord


def gps_clusters(xy: NDArray[np.float64], radius_m: float) -> NDArray[np.int64]:
    """Single-linkage clusters: photos within ``radius_m`` of each other share a cluster.

    ``xy`` is ``(N, 2)`` metres in a local frame; returns ``(N,)`` labels, label 0 being the
    largest cluster (ties: the one containing the earliest point).

    >>> gps_clusters(np.array([[0.0, 0], [400, 0], [800, 0], [5000, 0]]), 500.0).tolist()
    [0, 0, 0, 1]
    >>> gps_clusters(np.zeros((0, 2)), 500.0).tolist()
    []
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = len(xy)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(xy).query_pairs(radius_m, output_type="ndarray")
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    sizes = np.bincount(labels)
    first = np.full(len(sizes), n)
    np.minimum.at(first, labels, np.arange(n))
    order = sorted(range(len(sizes)), key=lambda c: (-sizes[c], first[c]))
    remap = np.empty(len(sizes), dtype=np.int64)
    remap[order] = np.arange(len(sizes))
    return remap[labels]


@dataclass(frozen=True)
class Cluster:
    """The GPS cluster of a query's retrieved photos.

    Attributes
    ----------
    frame : local metric frame around the retrieved photos' tags.
    photos : names of the tagged retrieved photos in the largest cluster (retrieval order).
    untagged : retrieved photos without a tag that join the reconstruction (empty unless
        ``include_untagged``).
    retrieved : how many photos were retrieved.
    tags_xy : ``(len(photos), 2)`` metres, the cluster photos' tags in ``frame``.
    accuracy_m : ``(len(photos),)`` metres, their 1-sigma accuracies.
    """

    frame: LocalFrame
    photos: tuple[str, ...]
    untagged: tuple[str, ...]
    retrieved: int
    tags_xy: NDArray[np.float64]
    accuracy_m: NDArray[np.float64]

    @property
    def reconstruct(self) -> list[str]:
        """The photos a scene model of this cluster is built from (tagged, then untagged)."""
        return [*self.photos, *self.untagged]

    def tags_of(self, names: list[str]) -> NDArray[np.float64]:
        """``(len(names), 2)`` metres: the tags of some of the cluster photos."""
        where = {n: k for k, n in enumerate(self.photos)}
        return self.tags_xy[[where[n] for n in names]].reshape(-1, 2)

    def accuracy_of(self, names: list[str]) -> NDArray[np.float64]:
        """``(len(names),)`` metres: the tag accuracies of some of the cluster photos."""
        where = {n: k for k, n in enumerate(self.photos)}
        return self.accuracy_m[[where[n] for n in names]]


def cluster_retrieved(
    retrieved: list[str],
    records: dict[str, PhotoRecord],
    *,
    radius_m: float,
    include_untagged: bool = True,
    default_accuracy_m: float = 10.0,
    verified: Mapping[str, int] | None = None,
) -> Cluster | None:
    """The largest GPS cluster of the ``retrieved`` photos, or ``None`` when none is tagged.

    ``records`` maps every name to its :class:`PhotoRecord`; a tag without an accuracy counts
    as ``default_accuracy_m``. With ``verified`` (``{name: verified matches}`` of the photos
    that passed geometric verification; our addition) the cluster holding the most verified
    photos is taken instead (ties: the larger); with none of them tagged, the largest.

    >>> from geosense.photos.collection import PhotoRecord
    >>> recs = {n: PhotoRecord(n, 48.0, 11.0 + d, 10.0, "csv", 1, 1, "")
    ...         for n, d in [("a", 0.0), ("b", 0.001), ("c", 0.002), ("v", 0.05), ("w", 0.0501)]}
    >>> cluster_retrieved(list(recs), recs, radius_m=500.0).photos
    ('a', 'b', 'c')
    >>> cluster_retrieved(list(recs), recs, radius_m=500.0, verified={"v": 80}).photos
    ('v', 'w')
    """
    tagged = [n for n in retrieved if records[n].has_gps]
    if not tagged:
        return None
    lat = [float(records[n].lat) for n in tagged]  # type: ignore[arg-type]
    lon = [float(records[n].lon) for n in tagged]  # type: ignore[arg-type]
    frame = LocalFrame.around(lat, lon)
    xy = frame.xy(lat, lon)
    labels = gps_clusters(xy, radius_m)
    chosen = 0
    if verified:
        votes = np.bincount(
            [lab for n, lab in zip(tagged, labels, strict=True) if n in verified],
            minlength=int(labels.max()) + 1,
        )
        if votes.max() > 0:
            chosen = int(np.argmax(votes))  # first of the ties = the larger cluster
    keep = labels == chosen
    photos = tuple(n for n, k in zip(tagged, keep, strict=True) if k)
    untagged = tuple(n for n in retrieved if not records[n].has_gps) if include_untagged else ()
    acc = np.array([records[n].accuracy_m or default_accuracy_m for n in photos])
    return Cluster(frame, photos, untagged, len(retrieved), np.asarray(xy)[keep], acc)
