"""Query expansion from the verified photos (AMIGO-style retrieval + verification, once more).

When the query's own retrieval does not lead to a scene model it registers into (too few of
its scene's photos in the top k, so the GPS cluster is mostly another place's, or SfM of a
mixed cluster fails), the photos it *did* verify against are the best evidence of its
scene: their own visual-word neighbours are retrieved, verified against them by two-view
geometry (the reconstruction's matching; the pairs are stored in the index, so the
reconstruction that follows reuses them), and the verified ones become the candidates of a
second attempt. ``rounds`` > 1 expands again from the photos the last round verified (a walk
over the verified-match graph, breadth first, bounded by ``max_photos``).

Our addition to AMIGO (3.1 retrieves once from the query); off by default
(``PhotoConfig.query_expansion``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from geosense.photos.colmap import database, index_lock
from geosense.photos.index import PhotoIndex, read_features, retrieve
from geosense.photos.retrieve import Retrieval
from geosense.photos.sfm import pair_inliers
from geosense.photos.timing import StageTimer


@dataclass(frozen=True)
class Expansion:
    """What the expansion found.

    Attributes
    ----------
    retrieval : the query's retrieval with ``names`` = the sources, then the verified
        neighbours (in the order found); its query matches are the original ones.
    sources : the query's verified photos the expansion started from (most matches first).
    neighbours : ``{name: inlier matches with the photo that retrieved it}`` of the
        neighbours that verified (at least ``min_verified_matches``).
    checked : photo pairs verified (read from the index or matched now).
    """

    retrieval: Retrieval
    sources: tuple[str, ...]
    neighbours: dict[str, int]
    checked: int

    def to_dict(self) -> dict[str, object]:
        return {
            "sources": list(self.sources),
            "neighbours": dict(self.neighbours),
            "pairs_checked": self.checked,
        }


def expand_from_verified(
    idx: PhotoIndex,
    found: Retrieval,
    *,
    top_k: int = 20,
    rounds: int = 2,
    max_photos: int = 20,
    seed: int = 0,
    timer: StageTimer | None = None,
) -> Expansion:
    """Retrieve the ``top_k`` visual-word neighbours of each photo the query verified, keep
    those with at least ``found.min_verified_matches`` two-view inliers with it, and repeat
    from the newly kept ones for ``rounds`` rounds, until ``max_photos`` photos (sources
    included) are held. Photos the query file itself is (``found.excluded``) are never used.
    Lap ``expansion_s`` on ``timer``."""
    sources = tuple(sorted(found.verified, key=lambda n: (-found.verified[n], n)))
    held: list[str] = list(sources)
    seen = set(held) | set(found.excluded)
    neighbours: dict[str, int] = {}
    checked = 0
    frontier = list(sources)
    for _ in range(max(rounds, 0)):
        if not frontier or len(held) >= max_photos:
            break
        pairs: list[tuple[str, str]] = []
        for src in frontier:
            with index_lock(idx.root), database(idx.db_path) as db:
                feats = read_features(db, idx.image_ids[src])
            ranked = retrieve(idx, feats, top_k=top_k + 1 + len(seen), verify=False)
            cands = [n for n in ranked if n not in seen][:top_k]
            pairs.extend((src, n) for n in cands)
            seen.update(cands)
        counts = pair_inliers(idx, pairs, seed=seed)
        checked += len(pairs)
        frontier = []
        for (_src, n), c in counts.items():
            if c >= found.min_verified_matches and len(held) < max_photos:
                neighbours[n] = c
                held.append(n)
                frontier.append(n)
    if timer is not None:
        timer.lap("expansion_s")
    return Expansion(replace(found, names=tuple(held)), sources, neighbours, checked)
