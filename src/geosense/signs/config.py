"""Every tunable of the sign localization engine, in one frozen dataclass.

:class:`SignConfig` holds the documented defaults; :meth:`SignConfig.paper` (preset
``"paper"``) reproduces paper 1 (sections III-B and IV) step by step, with none of our
refinements. Both are overridable key by key (``SignConfig().replace(n_particles=500)``, a JSON
file, or the CLI's ``--set key=value``) through the project's one loader,
:func:`geosense.config.load`: unknown keys, wrongly typed values and non-finite numbers are
errors, and the class checks the ranges.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar, Literal

from geosense import config as _config
from geosense.errors import InputError

__all__ = [
    "ESTIMATORS",
    "MATCH_MODES",
    "MIXTURE_MODES",
    "MODE_SCORES",
    "RADIUS_MODELS",
    "VISIBILITY_MODES",
    "WEIGHTINGS",
    "SignConfig",
]

MATCH_MODES = ("tokens", "paper")
MIXTURE_MODES = ("probability", "uniform")
MODE_SCORES = ("mean", "sum")
ESTIMATORS = ("mode", "mean")
VISIBILITY_MODES = ("geometry", "mixture", "veto")
RADIUS_MODELS = ("floor", "misfit")
WEIGHTINGS = ("leave_out", "all", "balance")


@dataclass(frozen=True)
class SignConfig:
    """Defaults of the sign engine (words -> association -> particle filter -> estimate).

    Word clean-up (paper section IV)
    --------------------------------
    min_confidence:
        Drop words whose OCR confidence is below this (paper: 50 %).
    min_word_chars:
        Drop words shorter than this many letters/digits (paper: single letters).
    max_char_run:
        Drop words with a run of more than this many identical letters (paper: "gaummm").
        A word that is itself in the map's dictionary is kept ("Schifffahrt").
    spell_correct:
        Replace a word that is not in the map's dictionary by its closest dictionary word when
        the number of edits is below half the word's length (paper: Aspell, custom dictionary).
    lookalike_cyrillic:
        On a map with Cyrillic names, a Latin word that is not in the dictionary is also tried
        as the Cyrillic word its letters look like (``"KPOIIKA"`` -> ``"кропка"``, then spell
        correction -> ``"крошка"``; :mod:`geosense.signs.lookalikes`), and kept in that form
        when it is a dictionary word or needs fewer edits than the Latin word. The shipped
        recognizer has no Cyrillic and reads Cyrillic signs confidently as Latin look-alikes.

    Association (paper section IV, eq. 6)
    -------------------------------------
    match:
        ``"tokens"`` (default): the distance is the smallest of the full-string distance, the
        distance with spaces removed, and the token-wise distance to any part of a multi-word name
        plus ``partial_penalty`` (a sign reading "VOLKSBANK" for "Volksbank Freiburg"); edits are
        scaled by ``edit_scale_chars / length`` so one typo in a long word costs less than in a
        short one. ``"paper"``: the raw Levenshtein distance between text and full name.
    match_sigma:
        Standard deviation of the Gaussian on the distance score, ``p ~ N(s; 0, match_sigma)``
        (paper: 1).
    edit_scale_chars:
        ``"tokens"`` mode: an edit in a word of this many characters counts as 1.
    partial_penalty:
        ``"tokens"`` mode: score added when the text matches only part of a landmark's name.
    max_word_edits:
        ``"tokens"`` mode: a word read matches a word of a name with at most this many edits
        (and fewer than half its letters); further away it counts as not read (the full-string
        score still applies). Bounds the dictionary search on very large maps.
    min_match_prob:
        Keep candidates whose relative probability ``exp(-s^2 / 2 sigma^2)`` is at least this.
    top_n:
        Keep at most this many candidates per observation (paper: "the top n").
    view_limit_deg:
        A sign is readable when the angle between the direction it faces and the direction back
        towards the observer (bearing + 180) is at most this (eq. 6, ``visible(l, beta)``) ...
    view_noise_sigmas:
        ... plus this many ``compass_sigma_deg``: the bearing is measured with compass noise.
    visibility:
        ``"veto"`` (default): the paper's hard rule (a sign not facing the observer is no
        candidate; exact points; hard range). ``"mixture"``: the facing rule is a likelihood,
        not a veto. The view angle
        of a true sign is a mixture of a facing-consistent term (``U(0, L)``, ``L`` the limit
        above) with weight ``facing_weight`` and an any-direction term (``U(0, 180)``): OSM
        puts a shop's node anywhere in its footprint, corner shops face two streets, blade
        signs stand perpendicular to the facade. A share ``off_point_share`` of signs hangs
        away from the map's point by ``position_sigma_m`` (their bearing seen from ``d``
        metres has ``atan(position_sigma / d)`` more noise: the bearing likelihood is
        ``(1 - q) N(sigma) + q N(sqrt(sigma^2 + atan(s / d)^2))``), and the reading range is
        soft (a half-normal tail of ``range_tail_m`` beyond the map's range). Every weight is
        measured on Vancouver and Moscow (``tools/fit_sign_visibility.py``, 300 independent-
        protocol poses each, seed 101), cities no benchmark reports. Not the default: on
        ground-truth text of the independent protocol it ends the "unknown" answers (Munich
        20 % -> 0 %), but on simulated image walks (OCR'd words, distractor texts, the
        perturbed world; ``benchmarks/bench_signs_images.py``, 30 poses, seed 5) it answers
        "ok" hundreds of metres away where the veto does not (mean error Munich 69.4 vs
        6.5 m, Helsinki 32.5 vs 14.5 m; the largest error 1738 vs 17 m and 397 vs 82 m).
    veto_fallback:
        With ``visibility = "veto"``: a pose the veto leaves with fewer than
        ``min_observations`` observations with candidates (while its words were enough) is
        solved again with the ``"mixture"`` model instead of answering "unknown". Such an
        answer is at most ``"ambiguous"`` (reason ``"only with signs facing away"``) unless a
        GPS fix agrees with it, and the other honesty rules judge it like any other. Off by
        default: on the held-out independent protocol it ends the unknown answers (Moscow 34 %
        -> 0 %) without a new confident far-off answer, but on image walks the poses it
        rescues include answers hundreds of metres off (flagged "ambiguous", yet in the mean:
        Moscow 7.6 -> 15.5 m; ``docs/signs.md``, "Honest answers"). Not in the paper.
    facing_weight, street_facing_weight:
        Weight of the facing-consistent term for places and for street-name plates (measured:
        0.39 and 0.0: a street's name is read from either side).
    off_point_share, street_off_point_share:
        Share of signs away from the map's point (measured: 0.15 and 0.65).
    position_sigma_m, street_position_sigma_m:
        How far those hang from the map's point, metres (measured: 160, i.e. a bearing that
        says little, and 56).
    range_tail_m, street_range_tail_m:
        Scale of the half-normal tail beyond the map's reading range, metres (measured: 20
        and 14.5).
    street_spans:
        With the ``"mixture"`` model: a street name is read anywhere along its stretch of
        street (:mod:`geosense.signs.spans`), not at the map's plate point; streets then use
        ``span_off_point_share`` and ``span_range_tail_m`` (measured with spans: 0.0 and 12 m)
        instead of the ``street_*`` values. Off by default: on the held-out cities it halves
        the independent protocol's mean error but costs ~1 m (Moscow) to ~8 m of median
        (Vancouver, whose streets are most of its landmarks) on the current protocol, whose
        plates are points (``docs/signs.md``).
    span_off_point_share, span_range_tail_m:
        See ``street_spans``.
    visibility = "geometry":
        Issue 14, an option: the map is the anchor. Every landmark with an outline
        (:mod:`geosense.signs.outlines`: the convex hull of its building, the place's own
        outline (a building or an area of the map's ``areas`` layer) or the building its
        point lies in or touches; a street name's stretch of centre line) is read under a
        mixture of its map point (share ``1 - outline_share``)
        and anywhere on the outline that faces the observer (``outline_share``): the bearing
        density is flat over the bearings the outline subtends, with the compass noise's
        shoulders, so the facing test becomes "some part of the outline faces the particle"
        and is no candidate veto (nor, with ``outline_free_points``, for points on no
        building). The reading range applies to the distance to the point and to the
        outline. Not the default: best on the independent protocol in all four cities
        (Munich mean 18.4 -> 9.0 m, unknown 20 -> 0 %), 0.2-1.2 m worse on the current one
        and one confident far-off answer on Helsinki's image walks (``docs/signs.md``, "The
        map as the anchor").
    outline_share, host_outline_share, street_outline_share:
        See ``"geometry"`` above: share of the signs anywhere on the outline rather than at the
        map point, for a place's own area, for a place in (or touching) a building, and for a
        street name. Chosen on the held-out cities (Vancouver, Moscow; 80 poses of both
        protocols, seed 101) after ten settings: 0.8, 0.1 and 0.3 (a node's map point is
        where the independent protocol reads it; an area is read at its outline).
    outline_range_tail_m:
        Tail of the soft range with ``"geometry"`` (0: the hard range, as the veto; with
        shares 0.8 / 0.5 / 0.5, tails of 20 m and 12 m gave Moscow's current protocol 6.5 m
        mean error against 4.5 m with the hard range).
    outline_min_range_m:
        With ``"geometry"``: the reading range is at least this (metres; the map's range is
        ``15 + 3 x`` the nearest street's width, at least 25 m). 35 m chosen on the held-out
        cities among 25 (none), 35, 40 and 50 m.
    outline_legibility:
        With ``"geometry"``: how the outline term spreads a sign over the facades the
        observer sees (:func:`~geosense.signs.outlines.facade_bearing`): ``0`` flat over the
        subtended bearings (the term above), ``1`` or ``2`` in proportion to how large a sign
        on each part looks, ``(cos(incidence) / distance) ^ k`` (the near facade, seen
        head-on). Off (0): on the held-out cities within noise of the flat term on the
        independent protocol (80 poses with ``weighting="all"``: Moscow 5.85 vs 5.78 m,
        Vancouver 36.0 vs 36.6 m), worse on Moscow's current protocol (3.5 -> 4.2 m), for
        twice the CPU (``docs/signs.md``, "The map as the anchor, continued"). Not in the
        paper.
    outline_nearest_share, street_nearest_share:
        With ``"geometry"`` (issue 14, options, 0 = off): the share of a place's own outline's
        signs (an area, a building that is the place itself) and of a street span's that is
        read at the outline's point **nearest to the observer** (the park's near edge, the
        near end of a cross street), a compass-noise Gaussian around the bearing to that
        point (:func:`~geosense.signs.outlines.nearest_bearing`); the rest of the outline
        term stays flat over the bearings the outline subtends. Host buildings keep the flat
        term (a node is read at its point). Not in the paper.
    host_facing_weight, own_facing_weight, span_facing_weight:
        With ``"geometry"`` (issue 14, the per-landmark switch; options, 0 = off): the
        facing rule kept per landmark class as the ``"mixture"`` model's likelihood factor
        (:func:`~geosense.signs.association.facing_factor`, weight of the facing-consistent
        term): for a node in or on a building, a place's own outline, a street span. 1 is
        the paper's veto for that class. Measured on the held-out cities' independent
        protocol (``benchmarks/bench_signs_floor.py``, true associations, 80 poses each,
        seed 101, pooled, closed-form ML): 0.44 (180 host nodes), 0.35 (79 own outlines),
        0.0 (136 streets: 60 % within the limit, chance is 61 %).
    frontage_share, own_frontage_share, near_frontage_share:
        Issue 14, the sign-position model (options, 0 = off; with ``visibility = "veto"``,
        the point model, only): the share of a place's signs that hangs on its building's
        **frontage** rather than at the map's point, for a node in or on a building, a place
        whose own way is a building, and a node on no building whose nearest building lies
        within ``frontage_reach_m``. Such a sign hangs at the foot of the node on a
        street-facing edge of the building's convex outline that the particle sees from in
        front (:func:`~geosense.signs.outlines.frontage_for_map`; the edges' prior falls off
        with their distance from the node, scale ``frontage_scale_m``), spread by
        ``frontage_sigma_m`` around it; the bearing likelihood and the proposal mix it with
        the point (:class:`~geosense.signs.outlines.FrontageModel`). OSM puts a shop's node
        anywhere in its footprint; its sign is on the facade in front of it. Measured
        (``benchmarks/bench_signs_frontage.py``, ``docs/signs.md``, "Where a sign hangs"):
        chosen on the held-out cities' image walks (Moscow, Vancouver, seeds 5 and 6) among
        0.3 / 0.5 / 0.7 / 0.9, 0.5 best (mean of poses within 100 m 9.58 -> 9.19 m, with GPS
        9.42 -> 8.01 m); Helsinki's walks 11.5 -> 9.5 m mean, 7.9 -> 5.7 m median (seed 5).
        Not the default: on the current protocol, whose signs are at their map points, it
        costs 0.1-0.3 m (Munich, Moscow), and on the independent protocol it is mixed. Own
        and near shares changed nothing measurable on the held-out walks. Not in the paper.
    frontage_scale_m, frontage_sigma_m, frontage_reach_m, frontage_street_m:
        See ``frontage_share``: the distance scale of the edges' prior (6 m; 3 and 10 m within
        noise on the held-out walks), the spread along the facade around the foot (3 m: the
        simulator's 2 m along the wall plus the map's 1-3 m outline offset; 1.5 and 5 m no
        better), how far a node on no building looks for its building (15 m), and how near a
        street centre line an edge must face for a sign to hang on it (20 m, 0 = every edge;
        12, 20 and 30 m equal, all better than every edge: 9.31 -> 9.19 m on the held-out
        walks).
    frontage_near_m:
        With the frontage model: a foot within this many metres of the map's point is the
        point itself (a node on its wall), so its edge's prior share moves to the point's
        term instead of a frontage term ``frontage_sigma_m`` wide around (almost) the same
        place; the landmark's share becomes ``q (1 - mass of those edges)``, the other edges'
        prior renormalized (:func:`~geosense.signs.outlines.frontage_model`). 0 = off (every
        street-facing edge carries its share, as before). Issue 14, round 8 (``docs/signs.md``,
        "Where a sign hangs", round 8): 3 m (2 m the same) with ``frontage_share = 0.5``
        took the held-out Moscow current protocol 3.66 -> 3.58 m (default 3.40 m) and the
        held-out walks' pooled mean 9.11 -> 9.03 m. Off: see ``frontage_point_prior``.
    frontage_point_prior:
        With the frontage model: the share becomes the pose's evidence. The pose's likelihood
        is ``pi0 prod_i point_i + (1 - pi0) prod_i mixture_i`` (``pi0`` this prior, in [0, 1)):
        a neighbourhood whose mappers put the nodes where the signs are, or one whose signs
        hang on the frontages, rather than an independent coin per sign (``0`` = off, the
        per-sign mixture). Three bearings that meet at the map points choose the first; the
        radius' misfit (``frontage_misfit``) weighs the frontage by that world's posterior at
        the estimate. Issue 14, round 8 (``docs/signs.md``, "Where a sign hangs", round 8):
        0.5 with ``frontage_near_m = 3`` and ``frontage_propose_scale = 0.5``, chosen on the
        held-out cities, halves the frontage model's loss on the current protocol (Munich
        2.87 -> 3.02 -> 2.91 m, Helsinki 2.96 -> 3.16 -> 3.05 m; truth inside the radius 72
        -> 85 -> 76 %, 69 -> 88 -> 76 %) and keeps its gains on the walks (held out 9.58 ->
        8.80 m, Helsinki 11.47 -> 9.72 m, Munich 6.51 -> 6.45 m); still 0.04-0.12 m worse on
        the current protocol, so off. Not in the paper.
    frontage_propose_scale:
        With the frontage model: the proposal draws ``frontage_share`` times this of a
        candidate's particles from its building's feet (1 = the likelihood's share, as
        before; 0 = every proposal at the map's point, the likelihood unchanged). Issue 14,
        round 8 (``docs/signs.md``, "Where a sign hangs", round 8): 0.5 with
        ``frontage_point_prior``; 0 loses the walks (held-out Moscow seed 6 8.4 -> 9.8 m).
    frontage_misfit:
        With the frontage model, the radius' misfit (``radius_model = "misfit"``) measures a
        bearing against where the model hangs its sign (the root of the squared residuals to
        the point and to each seen facade's foot, weighted by how much each explains it,
        :func:`~geosense.signs.outlines.frontage_residuals_deg`), not against the map's
        point alone (``False``): against the point, the held-out Moscow walks had 93 % of the
        truths inside the radius; against the best-explaining foot alone, Helsinki 41-46 %.
    plate_span_share:
        Issue 14, an option (0 = off; with ``visibility = "veto"`` only): the share of a
        street name's plates read anywhere along its span (:mod:`geosense.signs.spans`, the
        stretch of street its map plate stands for) rather than at the plate's point: flat
        over the bearings the span subtends, with the compass noise's shoulders
        (:func:`~geosense.signs.particles._add_plates`). Measured on the image walks with
        ``frontage_share = 0.5`` (``docs/signs.md``, "Where a sign hangs"): 0.3 lowers the
        held-out cities' pooled mean without GPS (9.11 -> 8.74 m) but raises it with GPS
        (8.02 -> 9.20 m), so it stays off; Helsinki 9.6 -> 8.1 m pooled, Munich 6.8 -> 6.9 m.
        Not in the paper.
    outline_free_points:
        With ``"geometry"``: a landmark without an outline (a node on no building: an
        artwork, a fountain, a kiosk) is read from any direction (no facing veto).
    outline_point_facing:
        With ``"geometry"``: the map point's term counts only where the paper's facing test
        passes (else any direction; the outline term never has a facing test).
    cooccurrence:
        Before cutting to ``top_n``, keep only candidates that have a candidate of another
        observation within reading range of both (the observer stands within range of every
        sign it read), so chains with hundreds of branches keep the right branch. Not in the paper.
    cooccurrence_pairwise:
        The co-occurrence check's distance rule: two candidates support each other when they
        are within the sum of **their own** farthest reading distances (the second rounded
        up by at most 25 %, :func:`~geosense.signs.association.reach_class`), not the
        candidate's own plus the largest of the other observation's. Off by default (the
        rule since the check was added). With ``visibility = "geometry"`` the reach includes
        an outline's extent, so one huge park among a word's partial matches made every
        candidate of the other words "supported", and ``top_n`` then cut equal candidates
        (67 exact plates of "Ontario Street") by landmark index (issue 14, Vancouver's
        East/West 21st Avenue at Ontario Street). Not in the paper.
    cooccurrence_weighted:
        Rank candidates before the ``top_n`` cut by the sum, over the other observations, of
        the match probability of their best partner within range (rounded up to 0.01),
        not by how many observations have any partner: on a street grid every plate of
        "Ontario Street" has some partial match of "East 21st Avenue" ("East 20th Avenue",
        ...) at its corner, only the true corner has the exact one. Off by default. Not in
        the paper.
    cooccurrence_as_read:
        In the co-occurrence check, a spell-correction guess (a corrected reading whose words
        as read match none of its candidates with ``support_min_match``,
        :func:`~geosense.signs.association.corrected_guess`) cannot empty the other
        observations: when the only other texts are such guesses, an observation keeps its
        candidates. A correction may choose candidates but not vouch for them
        (``support_as_read``), nor veto the signs read as they are: a distractor "EINGANG"
        corrected to "finland", matched to a statue 600 m away, emptied "Westerback 1897" read
        exactly twice 11 m away (Helsinki image walk, pose 6). Off by default: on the held-out
        image walks it locates poses that were "unknown" (Moscow unknown 53 -> 50 %) and helps
        Vancouver (median 12.0 -> 11.4 m), and it takes Helsinki's unknown share from 13 to
        10 %, but the pose it adds in Munich (7.6 m off) moves Munich's median from 4.9 to
        5.1 m, above the issue's 5 m target that the default meets (``docs/signs.md``). Not in
        the paper.
    max_candidates:
        Cap on candidates per observation before the co-occurrence check (by score).

    Particle filter (paper section III-B, eq. 3-5)
    ----------------------------------------------
    n_particles:
        Importance samples per pose (paper preset: 1000). 600 since the ``"mixture"``
        visibility model, whose terms cost ~1.5x more per particle: on Moscow (held out) 600
        and 1000 are within 0.3 m of each other in mean error on both protocols.
    compass_sigma_deg:
        Compass noise: proposal bearing noise and the sigma of the bearing likelihood ``N``.
    range_m:
        Reading range used for ``U(d; 0, range)``; ``None`` uses each landmark's ``range_m``
        from the map (paper: from the width of the nearest street).
    mixture:
        ``"uniform"``: every association of an observation weighs ``1 / |a_i|`` (paper, eq. 5);
        ``"probability"`` (default): weights proportional to the association probability.
    outlier_prob:
        Each observation's likelihood is ``(1 - eps) * mixture + eps * u0`` where ``u0`` is the
        density of a random bearing and distance (``1 / (2 pi range)``): a false association
        costs a fixed factor instead of vetoing the particle. ``eps = outlier_prob`` (0 in the
        paper), raised by ``use_confidence``.
    trim_percentile:
        Trimmed estimator: for each observation, likelihood values below this percentile of its
        positive values over all particles are raised to it, so that one false association
        cannot veto an otherwise consistent particle (paper: "the lowest percentile").
    use_confidence:
        ``eps = 1 - (1 - outlier_prob) * confidence``: an unsure word weighs less. Not in the
        paper (which uses the confidence only in the 50 % filter).
    temper_same_text:
        Observations of the same cleaned text at bearings chained within
        ``temper_within_deg`` of each other (one sign read in several photos) are one piece of
        evidence: each of ``k`` such observations enters a particle's weight with exponent
        ``1 / k`` (two plates of one street seen in different directions stay two). Without
        it three readings of "EINGANG" outvoted two distinct shop names and put a simulated
        image-walk pose 792 m away with status "ok". Not in the paper.
    use_gps:
        Multiply the weights by the optional GPS prior ``N(x; gps, accuracy)`` and drop
        candidates farther than ``range + gps_gate_sigmas * accuracy`` from it. Not in the paper.
    gps_gate_sigmas:
        See ``use_gps``.
    gps_outlier_prob, gps_outlier_sigma_m:
        A robust GPS prior: ``(1 - p) N(x; gps, accuracy) + p N(x; gps, outlier_sigma)``, and
        the candidate gate then at ``range + gps_gate_sigmas * max(accuracy, outlier_sigma)``.
        A phone's reported accuracy is over-confident for multipath and outlier fixes (paper 1
        measured 27 m mean phone error; the simulator's ``PHONE`` model has 10 % outliers 60-150
        m off claiming 10-35 m): with ``p = 0`` such a fix pulls the answer to it and gates the
        true landmarks away. 0.1 and 100 m are that stated outlier share and range, not tuned
        on the benchmark poses.
    weighting:
        How the observation a particle was proposed from enters its weight. ``"leave_out"``
        (the paper, default): not at all (the proposal is taken to be its likelihood).
        ``"all"``: every observation, the proposing one included, which corrects a proposal
        wider than its likelihood (the ``"geometry"`` model draws from a whole outline, a
        soft range's tail) at the price of counting that observation twice where they agree.
        ``"balance"``: every observation, divided by the mean of their likelihoods (multiple
        importance sampling with the balance heuristic; each observation's likelihood stands
        for its proposal's density). With ``visibility="geometry"``, ``"all"`` was the best on
        the held-out cities (Vancouver independent 80 poses 78.3 -> 36.6 m, 200 poses 308 ->
        198 m; Moscow 6.1 -> 5.8 m; current protocols no worse: ``docs/signs.md``). The
        default keeps the paper's rule: with the veto, ``"all"`` gave Vancouver's current
        protocol a km-off answer, and ``"balance"``, better or equal on the held-out cities
        (200 poses: Moscow independent 11.2 -> 9.9 m, Vancouver's current 6.2 m both), was
        0.06 m worse on Munich's current protocol (2.87 -> 2.93 m; Helsinki independent
        26.0 -> 20.3 m). Not in the paper.
    street_prior:
        Weigh particles by where a pedestrian stands (:mod:`geosense.signs.standing`): on or
        near a street, footway or square of the map: flat up to ``street_prior_margin_m``
        beyond the carriageway (the centre line minus half the street's width), then a
        half-normal of ``street_prior_scale_m``, never below ``street_prior_floor`` (a
        courtyard or an unmapped path stays possible). A prior on the observer, one raster
        lookup per particle (the raster is built once per map). Off by default (see
        ``docs/signs.md`` for the held-out and reported figures); 0 m / 3 m / 0.05 chosen on
        Vancouver and Moscow among (4 m, 5 m), (0 m, 3 m), (0 m, 2 m, floor 0.01). Not in
        the paper.
    street_prior_margin_m, street_prior_scale_m, street_prior_floor:
        See ``street_prior``.
    avoid_buildings:
        Down-weight particles that stand inside a building footprint (``map.buildings``,
        rasterised at ``sight_cell_m``; one raster lookup per particle). Not in the paper.
    line_of_sight:
        Also down-weight associations whose line of sight crosses another building (per-landmark
        isovists, see :mod:`geosense.signs.sight`). Off by default: on Munich and Helsinki it
        brings no measurable gain over ``avoid_buildings`` for 1.5x the time
        (``docs/signs.md``).
    sight_cell_m:
        Raster cell of the building occupancy grid, metres.
    refine:
        After the paper's estimate, draw a second particle set around the best mode and weigh it
        with all observations (one more importance-sampling round). Not in the paper.

    Output (paper section V)
    ------------------------
    mode_score:
        How the data-association modes are ranked: ``"mean"`` weight of the mode's particles
        (the paper: "the mode with the highest average weights") or their ``"sum"``
        (posterior mass).
    estimator:
        The estimate within the chosen mode: ``"mean"``, the weighted mean of its particles
        (the paper, default), or ``"mode"``, the local maximum of their weighted density
        (mean-shift from the mean, Gaussian kernel of ``mode_bandwidth_m``): with the
        ``"mixture"`` visibility model the posterior has wide shoulders that pull the mean
        (measured on Moscow: within 0.5 m of the mean, so off by default).
    mode_bandwidth_m:
        Kernel of the ``"mode"`` estimator, metres.
    min_mode_fraction:
        Modes holding fewer than this fraction of the particles are not candidates for the
        estimate (an average over two particles is noise).
    radius_quantile:
        ``radius_m`` is this weighted quantile of the distances of the mode's particles from
        the estimate (0.68, like a phone's GPS accuracy circle).
    radius_floor_m:
        ``radius_m`` in quadrature with this floor, ``sqrt(r^2 + floor^2)``: the map's own
        error (a sign metres from its map point, an outline offset), which particles weighed
        against the map cannot see. 0 by default since issue 14's calibration pass, whose
        ``radius_model = "misfit"`` measures that error per answer; with ``radius_model =
        "floor"``, 8 m was the previous default (chosen on the held-out cities: the truth
        inside ``radius_m`` for 52-86 % of located image-walk poses, 64-74 % of Moscow's
        independent ones, but 99-100 % on the current protocol, whose signs sit on their map
        points; ``docs/signs.md``, "Calibration"). ``0`` with ``"floor"``: the particles
        alone (the paper). Hypotheses keep their particles' radius.
    radius_model:
        ``"floor"``: ``radius_m`` is the particles' radius in quadrature with
        ``radius_floor_m`` (the default until issue 14's calibration pass, with 8 m).
        ``"misfit"`` (default): it grows with how badly the answer's mode explains
        its observations (:mod:`geosense.signs.misfit`), instead of a fixed floor: the *a
        posteriori* variance factor of the bearing residuals at the estimate, ``F^2 = (nu0
        k^2 + sum (r_i / compass_sigma)^2) / (nu0 + n - 2)`` over the ``n`` observations the
        best mode explains (``k = radius_prior_factor`` for a fix with no redundancy, two
        signs; ``nu0 = radius_prior_dof`` its weight), scales the particles' radius ``r``,
        and the excess over compass noise counts as map error: ``sqrt((F r)^2 +
        radius_misfit_m^2 max(F^2 - 1, 0))``, then in quadrature with ``radius_floor_m``.
        Signs that agree as compass noise predicts (the current protocol's, on their map
        points) keep about the particles' radius; signs metres off their points widen it.
        An ``"ambiguous"`` answer's radius (covering its hypotheses, or reaching the GPS fix)
        is the larger of that and this.
    radius_prior_factor, radius_prior_dof, radius_misfit_m:
        See ``radius_model``: 1.25, 0.1 and 20 m, chosen on the held-out cities
        (``docs/signs.md``, "Calibration"; 16 m until the GPS fix counted,
        ``radius_counts_gps``, refitted with it: "Calibration with a GPS fix").
    radius_per_photo:
        The particles' radius times ``sqrt(n / k)`` for the ``n`` readings the answer's mode
        explains taken in ``k`` distinct photos (when every reading says its photo,
        :func:`~geosense.signs.misfit.photo_design_factor`): a photo's heading is measured
        once, so the words of one photo share its compass error and are not independent
        bearings. No effect on readings without a photo index or one reading per photo.
        See ``docs/signs.md``, "Calibration with a GPS fix". Not in the paper.
    radius_counts_gps:
        With ``radius_model = "misfit"`` and a GPS prior: the fix counts in the variance factor
        as a 2-D observation of the position (2 more degrees of freedom, its squared distance
        from the estimate in accuracies, capped at ``gps_gate_sigmas``, added to the sum;
        :mod:`geosense.signs.misfit`). Issue 14: without it a GPS prior left a two-sign fix
        at the prior factor and the radius too large (the truth inside it for 81-83 % of the
        independent protocol's poses with the fix). On by default: chosen on the held-out
        cities (``docs/signs.md``, "Calibration with a GPS fix"). Not in the paper.
    max_hypotheses:
        Ranked hypotheses reported.
    flag_ambiguous:
        Answer ``status "ambiguous"`` (with the estimate, the hypotheses, and a radius that
        covers all of them) instead of ``"ok"`` when the best mode does not dominate: the
        hypotheses within ``max(2 radius, ambiguous_separation_m)`` of it hold less than
        ``ambiguous_below`` of the posterior, or a hypothesis farther away holds at least
        ``ambiguous_ratio`` of theirs. On by default since issue 14 in its "far" form only:
        ``ambiguous_below = 0`` (the near-mass test flagged poses read off street names
        whose plates are 20-40 m apart) and ``ambiguous_separation_m = 50``: a hypothesis
        more than 50 m away holding at least half the mass of the best makes the answer
        ambiguous. Chosen on Vancouver and Moscow (held out): with ``min_mode_support`` it
        cut the confident far-off answers of the independent protocol from 36 to 3
        (Vancouver) and 2 to 0 (Moscow), turning 5 of 17 and 5 of 47 good "ok" answers
        (within 20 m) into "ambiguous" (``docs/signs.md``). Not in the paper.
    ambiguous_below, ambiguous_ratio, ambiguous_separation_m:
        See ``flag_ambiguous``.
    ambiguous_cover_min:
        An ``"ambiguous"`` answer's radius reaches (with its own radius) every hypothesis
        holding at least this share of the posterior, not only the 68 % quantile of their
        particles, which stays inside the best mode when it holds most of the mass (a Munich
        image-walk answer 919 m off had a 16 m radius while a hypothesis near the truth was
        reported). ``0``: the quantile alone (before). 0.05 by default: on the held-out cities
        it changes no position or status and brings the ambiguous answers' truths inside
        (Vancouver independent 52 -> 59 %, with GPS 62 -> 67 %, image walks 67 -> 71 %; no
        other held-out row moves; 0.2 moves less; ``docs/signs.md``, "Calibration with a GPS
        fix"). Not in the paper.
    min_mode_support:
        Independent signs a mode must rest on to be the answer
        (:func:`~geosense.signs.particles.mode_support`: distinct landmarks explained,
        readings of one text counting once). Modes with fewer compete only when no mode has
        enough, and the answer is then ``status "ambiguous"`` (reason ``"rests on one
        sign"``, a radius covering the hypotheses) unless a GPS fix agrees with it (within
        :meth:`gps_limit_m`: one sign and an agreeing fix are two pieces of evidence).
        Issue 14: on simulated image walks every confident far-off answer (69-1742 m off,
        radius 7-29 m) was a mode explained by one sign ("Keskuskatu" read twice, a token
        "DO" matched to a consulate 1.7 km away) that outweighed a mode explaining two.
        ``0`` or ``1``: off (the paper). Not in the paper.
    support_min_match:
        An association counts towards ``min_mode_support`` only when its match probability
        ``p(t | l)`` is at least this (a word read that shares only a generic token with the
        name, "Ross Street" matched to "Ash Street", says little about which landmark it is).
    support_as_read:
        For a spell-corrected reading, that match is the one of the words *as read*: a
        correction may choose candidates, but not vouch for them ("NEU" corrected to "new"
        matched "New Face" 1.4 km away at 0.88, a partial match of an exact word, and with
        "EINGANG" corrected to "finland" made a two-sign "ok" answer there; as read, "neu" and
        "eingang" match no Helsinki name above ``min_match_prob``, while "Kaisaniemen
        puist0" keeps 0.95 for "Kaisaniemen puisto"). ``False``: the corrected words' match
        (before issue 14's calibration pass).
    gps_consistency_sigmas, gps_consistency_margin_m:
        With a GPS fix: an answer farther than ``gps_consistency_sigmas * accuracy_m +
        gps_consistency_margin_m`` from the fix is at most ``status "ambiguous"`` (reason
        ``"far from the GPS fix"``; ``radius_m`` reaches the fix). The robust prior lets strong
        sign evidence outvote a fix that is an outlier (the simulator's phone has 10 % fixes
        60-150 m off that claim 10-35 m), so such an answer may be right, but it is not a
        confident one. ``gps_consistency_sigmas = 0``: off. Not in the paper.
    support_relative_match:
        An association counts towards a mode's support only when its text match is also at
        least this times the reading's best match over the whole map (before the facing
        rule, the GPS gate and the co-occurrence check cut candidates;
        :func:`~geosense.signs.locate.strong_support`): "West 11th Avenue" read exactly and
        explained by West 12th Avenue (0.93: one digit in a long name) is a misreading the
        mode needs, not evidence of the place, when the map has West 11th Avenue. 0: off
        (before). Issue 14's far-off pass turned this and the three rules below on together,
        chosen on Vancouver and Moscow (200 poses of both protocols, seed 7, and the image
        walks): Vancouver's confident far-off answers 8 -> 4 (independent), 6 -> 5 (with
        GPS), 1 -> 0 (current), its independent mean with GPS 57.0 -> 31.3 m, 1 good answer
        of 37 demoted; Moscow unchanged (no far answer before) but 7.9 -> 7.7 m with GPS
        (``docs/signs.md``, "No confident far-off answer, on every protocol"). Not in the
        paper.
    support_by_name:
        A mode's support counts distinct *names*, not landmarks: two plates of one street
        (or "Kaisaniemen puisto" read as the plates of "Kaisaniemen puistokuja") say "near
        that street", which runs hundreds of metres. On by default (see above). Not in the
        paper.
    flag_unexplained, unexplained_min_match, unexplained_ratio, unexplained_max_places:
        ``"ambiguous"`` (reason ``"a word is explained elsewhere"``) when the best mode
        leaves a distinctive text unexplained (no reading of it explained; at most
        ``unexplained_max_places`` candidates match it strongly: a chain's name is read
        anywhere) that a hypothesis farther than ``max(2 radius, ambiguous_separation_m)``
        explains with a match of at least ``unexplained_min_match`` and at least
        ``unexplained_ratio`` of the best mode's near mass
        (:func:`~geosense.signs.locate.disagreement`): two street names meeting at one
        corner against a shop name read exactly 100 m away, at the truth (Munich,
        independent protocol). On by default (see ``support_relative_match``); 0.9, 0.1 and
        3 places. Not in the paper.
    flag_alternative:
        ``"ambiguous"`` (same reason) when the texts the best mode explains also meet at a
        second place, farther than ``max(2 radius, ambiguous_separation_m)``: two of their
        strong candidates triangulate within reach at the bearings read, and every other
        explained text has a strong candidate seen from there
        (:func:`~geosense.signs.locate.alternative_place`). Finds second modes the sampler
        never visited (two roads of one park crossing twice). Off: on Vancouver's current
        protocol it turned 4 of 194 good answers "ambiguous" (5 with GPS) for 1 far-off
        answer caught (``docs/signs.md``). Not in the paper.
    weak_gps_fallback:
        With a GPS fix: an answer resting on one sign (``"rests on one sign"``) that lies
        beyond :meth:`gps_limit_m` of the fix is answered at the most probable hypothesis
        within that limit, else at the fix itself (still ``"ambiguous"``, its radius reaching
        the fix, at least the fix's own 68 % circle, and the signs' answer set aside;
        :func:`~geosense.signs.locate.weak_gps_answer`): one association of one word against
        a fix that is right nine times in ten. On by default (see
        ``support_relative_match``): Vancouver's independent protocol with GPS had 19
        answers more than 100 m off, 6 with it. Not in the paper.
    far_gps_fallback:
        The same for an answer of two or more signs beyond that limit (``"far from the GPS
        fix"``). Off: it halves Vancouver's independent-protocol error with the fix, but
        where the fix is an outlier (60-150 m off) and the signs are right it moves the
        answer to the fix (Vancouver current protocol + GPS 3.0 -> 5.9 m mean, largest 13 ->
        148 m). Not in the paper.
    min_observations:
        Fewer surviving observations than this -> ``"unknown"``, reason ``"not enough data"``.
    min_text_image_fraction:
        With ``n_images`` known: text found (a word surviving clean-up) in fewer than this
        fraction of the images -> ``"unknown"``, reason ``"not enough data"``; the photo
        bridge (:func:`~geosense.signs.from_photos.too_little_text`) applies it to the photos
        with any text read. Until issue 14 the bridge refused exactly half as well (one photo
        of two: ``0.51`` restores that).
    """

    CONFIG_NAME: ClassVar[str] = "sign config"

    # words
    min_confidence: float = 0.5
    min_word_chars: int = 2
    max_char_run: int = 2
    spell_correct: bool = True
    lookalike_cyrillic: bool = True
    # association
    match: Literal["tokens", "paper"] = "tokens"
    match_sigma: float = 1.0
    edit_scale_chars: float = 6.0
    partial_penalty: float = 0.5
    max_word_edits: int = 3
    min_match_prob: float = 0.05
    top_n: int = 20
    view_limit_deg: float = 90.0
    view_noise_sigmas: float = 2.0
    visibility: Literal["geometry", "mixture", "veto"] = "veto"
    veto_fallback: bool = False
    facing_weight: float = 0.39
    street_facing_weight: float = 0.0
    position_sigma_m: float = 160.0
    street_position_sigma_m: float = 56.0
    off_point_share: float = 0.15
    street_spans: bool = False
    span_off_point_share: float = 0.0
    span_range_tail_m: float = 12.0
    outline_share: float = 0.8
    host_outline_share: float = 0.1
    street_outline_share: float = 0.3
    outline_point_facing: bool = False
    outline_free_points: bool = True
    outline_nearest_share: float = 0.0
    host_facing_weight: float = 0.0
    own_facing_weight: float = 0.0
    span_facing_weight: float = 0.0
    street_nearest_share: float = 0.0
    outline_range_tail_m: float = 0.0
    frontage_share: float = 0.0
    own_frontage_share: float = 0.0
    near_frontage_share: float = 0.0
    frontage_scale_m: float = 6.0
    frontage_sigma_m: float = 3.0
    frontage_reach_m: float = 15.0
    frontage_street_m: float = 20.0
    frontage_near_m: float = 0.0
    frontage_point_prior: float = 0.0
    frontage_propose_scale: float = 1.0
    frontage_misfit: bool = True
    plate_span_share: float = 0.0
    outline_legibility: int = 0
    weighting: Literal["leave_out", "all", "balance"] = "leave_out"
    street_prior: bool = False
    street_prior_margin_m: float = 0.0
    street_prior_scale_m: float = 3.0
    street_prior_floor: float = 0.05
    outline_min_range_m: float = 35.0
    street_off_point_share: float = 0.65
    range_tail_m: float = 20.0
    street_range_tail_m: float = 14.5
    cooccurrence: bool = True
    cooccurrence_pairwise: bool = False
    cooccurrence_weighted: bool = False
    cooccurrence_as_read: bool = False
    max_candidates: int = 20_000
    # particle filter
    n_particles: int = 600
    compass_sigma_deg: float = 10.0
    range_m: float | None = None
    mixture: Literal["probability", "uniform"] = "probability"
    outlier_prob: float = 0.05
    trim_percentile: float = 1.0
    use_confidence: bool = True
    temper_same_text: bool = True
    temper_within_deg: float = 20.0
    use_gps: bool = True
    gps_gate_sigmas: float = 3.0
    gps_outlier_prob: float = 0.1
    gps_outlier_sigma_m: float = 100.0
    avoid_buildings: bool = True
    line_of_sight: bool = False
    sight_cell_m: float = 1.0
    refine: bool = False
    # output
    mode_score: Literal["mean", "sum"] = "mean"
    estimator: Literal["mode", "mean"] = "mean"
    mode_bandwidth_m: float = 3.0
    min_mode_fraction: float = 0.01
    radius_quantile: float = 0.68
    radius_floor_m: float = 0.0
    radius_model: Literal["floor", "misfit"] = "misfit"
    radius_prior_factor: float = 1.25
    radius_prior_dof: float = 0.1
    radius_misfit_m: float = 20.0
    radius_counts_gps: bool = True
    radius_per_photo: bool = False
    max_hypotheses: int = 5
    flag_ambiguous: bool = True
    ambiguous_below: float = 0.0
    ambiguous_ratio: float = 0.5
    ambiguous_separation_m: float = 50.0
    ambiguous_cover_min: float = 0.05
    min_mode_support: int = 2
    support_min_match: float = 0.5
    support_as_read: bool = True
    gps_consistency_sigmas: float = 3.0
    gps_consistency_margin_m: float = 50.0
    flag_unexplained: bool = True
    unexplained_min_match: float = 0.9
    unexplained_ratio: float = 0.1
    unexplained_max_places: int = 3
    support_by_name: bool = True
    support_relative_match: float = 0.99
    weak_gps_fallback: bool = True
    far_gps_fallback: bool = False
    flag_alternative: bool = False
    min_observations: int = 2
    min_text_image_fraction: float = 0.5

    def __post_init__(self) -> None:
        def bad(msg: str) -> InputError:
            return InputError(f"sign config: {msg}")

        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise bad(f"{f.name} must be a finite number, got {v!r}")
        if self.match not in MATCH_MODES:
            raise bad(f"match must be one of {MATCH_MODES}, got {self.match!r}")
        if self.mixture not in MIXTURE_MODES:
            raise bad(f"mixture must be one of {MIXTURE_MODES}, got {self.mixture!r}")
        if self.visibility not in VISIBILITY_MODES:
            raise bad(f"visibility must be one of {VISIBILITY_MODES}, got {self.visibility!r}")
        for name in (
            "facing_weight",
            "street_facing_weight",
            "off_point_share",
            "street_off_point_share",
            "span_off_point_share",
            "outline_share",
            "host_outline_share",
            "street_outline_share",
            "outline_nearest_share",
            "street_nearest_share",
            "host_facing_weight",
            "own_facing_weight",
            "span_facing_weight",
            "frontage_share",
            "own_frontage_share",
            "near_frontage_share",
            "plate_span_share",
            "frontage_propose_scale",
        ):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise bad(f"{name} must be in [0, 1]")
        for name in (
            "position_sigma_m",
            "street_position_sigma_m",
            "range_tail_m",
            "street_range_tail_m",
            "span_range_tail_m",
            "outline_range_tail_m",
            "outline_min_range_m",
            "frontage_sigma_m",
            "frontage_reach_m",
            "frontage_street_m",
            "frontage_near_m",
        ):
            if getattr(self, name) < 0:
                raise bad(f"{name} must be >= 0")
        if not 0.0 <= self.frontage_point_prior < 1.0:
            raise bad("frontage_point_prior must be in [0, 1)")
        if self.estimator not in ESTIMATORS:
            raise bad(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        if self.mode_score not in MODE_SCORES:
            raise bad(f"mode_score must be one of {MODE_SCORES}, got {self.mode_score!r}")
        positive = (
            "match_sigma",
            "edit_scale_chars",
            "compass_sigma_deg",
            "sight_cell_m",
            "gps_gate_sigmas",
            "mode_bandwidth_m",
        )
        positive = (*positive, "frontage_scale_m")
        for name in positive:
            if getattr(self, name) <= 0:
                raise bad(f"{name} must be > 0")
        if self.max_word_edits < 0:
            raise bad("max_word_edits must be >= 0")
        for name in ("n_particles", "top_n", "max_candidates", "max_hypotheses"):
            if getattr(self, name) < 1:
                raise bad(f"{name} must be >= 1")
        if self.min_observations < 1:
            raise bad("min_observations must be >= 1")
        if self.unexplained_max_places < 1:
            raise bad("unexplained_max_places must be >= 1")
        if self.range_m is not None and self.range_m <= 0:
            raise bad("range_m must be > 0 (or null for the map's ranges)")
        if self.view_noise_sigmas < 0:
            raise bad("view_noise_sigmas must be >= 0")
        for name in (
            "min_confidence",
            "min_match_prob",
            "radius_quantile",
            "outlier_prob",
            "support_min_match",
            "unexplained_min_match",
            "unexplained_ratio",
            "support_relative_match",
        ):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise bad(f"{name} must be in [0, 1]")
        for name in ("min_mode_fraction", "min_text_image_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise bad(f"{name} must be in [0, 1]")
        if not 0.0 <= self.trim_percentile < 100.0:
            raise bad("trim_percentile must be in [0, 100)")
        if not 0.0 < self.view_limit_deg <= 180.0:
            raise bad("view_limit_deg must be in (0, 180]")
        if not 0.0 <= self.gps_outlier_prob < 1.0:
            raise bad("gps_outlier_prob must be in [0, 1)")
        if self.gps_outlier_sigma_m <= 0:
            raise bad("gps_outlier_sigma_m must be > 0")
        for name in ("ambiguous_below", "ambiguous_ratio", "ambiguous_cover_min"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise bad(f"{name} must be in [0, 1]")
        if not 0.0 <= self.temper_within_deg <= 180.0:
            raise bad("temper_within_deg must be in [0, 180]")
        if self.ambiguous_separation_m < 0:
            raise bad("ambiguous_separation_m must be >= 0")
        if self.radius_floor_m < 0:
            raise bad("radius_floor_m must be >= 0")
        if self.radius_model not in RADIUS_MODELS:
            raise bad(f"radius_model must be one of {RADIUS_MODELS}, got {self.radius_model!r}")
        if self.radius_prior_factor <= 0:
            raise bad("radius_prior_factor must be > 0")
        if self.radius_prior_dof < 0:
            raise bad("radius_prior_dof must be >= 0")
        if self.radius_misfit_m < 0:
            raise bad("radius_misfit_m must be >= 0")
        if self.min_mode_support < 0:
            raise bad("min_mode_support must be >= 0")
        for name in ("gps_consistency_sigmas", "gps_consistency_margin_m"):
            if getattr(self, name) < 0:
                raise bad(f"{name} must be >= 0")
        if self.street_prior_margin_m < 0:
            raise bad("street_prior_margin_m must be >= 0")
        if self.street_prior_scale_m <= 0:
            raise bad("street_prior_scale_m must be > 0")
        if not 0.0 < self.street_prior_floor <= 1.0:
            raise bad("street_prior_floor must be in (0, 1]")
        if self.weighting not in WEIGHTINGS:
            raise bad(f"weighting must be one of {WEIGHTINGS}, got {self.weighting!r}")
        if self.outline_legibility not in (0, 1, 2):
            raise bad("outline_legibility must be 0, 1 or 2")
        if self.partial_penalty < 0:
            raise bad("partial_penalty must be >= 0")

    def gps_limit_m(self, accuracy_m: float) -> float:
        """Distance from a GPS fix of ``accuracy_m`` within which an answer agrees with it
        (``gps_consistency_sigmas * accuracy_m + gps_consistency_margin_m``, metres;
        ``inf`` when the check is off).

        >>> SignConfig().gps_limit_m(20.0)
        110.0
        """
        if self.gps_consistency_sigmas <= 0:
            return math.inf
        return self.gps_consistency_sigmas * accuracy_m + self.gps_consistency_margin_m

    # ----------------------------------------------------------------------- presets
    @classmethod
    def presets(cls) -> dict[str, SignConfig]:
        """Named presets for ``{"preset": NAME}`` (a ``--config`` file): ``"paper"``."""
        return {"paper": cls(**_PAPER)}

    @classmethod
    def paper(cls, **overrides: Any) -> SignConfig:
        """The method of paper 1 exactly: raw Levenshtein on the full name, uniform mixture,
        global top-n without co-occurrence, no GPS, no buildings, no refinement, confidence only
        as the 50 % filter, estimate = the mode with the highest average weight. ``overrides``
        change single settings (checked like :meth:`replace`)."""
        return _config.load(cls, overrides, base=cls(**_PAPER))

    def replace(self, **overrides: Any) -> SignConfig:
        """A copy with some settings changed, checked by :func:`geosense.config.load`
        (unknown keys and wrongly typed values raise ``InputError``).

        >>> SignConfig().replace(n_particles=500, range_m=None).n_particles
        500
        >>> SignConfig().replace(particles=500)
        Traceback (most recent call last):
        ...
        geosense.errors.InputError: sign config: unknown settings: particles
        """
        return _config.load(SignConfig, overrides, base=self)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-ready dict."""
        return _config.to_dict(self)

    # ------------------------------------------------- deprecated loaders (one release)
    def overlay(self, data: dict[str, Any]) -> SignConfig:
        """Deprecated: ``geosense.config.load(SignConfig, data, base=self)``."""
        _deprecated("SignConfig.overlay(data)", "geosense.config.load(SignConfig, data, base=cfg)")
        return _config.load(SignConfig, data, base=self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SignConfig:
        """Deprecated: ``geosense.config.load(SignConfig, data)``."""
        _deprecated("SignConfig.from_dict(data)", "geosense.config.load(SignConfig, data)")
        return _config.load(cls, data)

    @classmethod
    def load(cls, path: str | Path, base: SignConfig | None = None) -> SignConfig:
        """Deprecated: ``geosense.config.load_file(SignConfig, path, base=base)``."""
        _deprecated("SignConfig.load(path)", "geosense.config.load_file(SignConfig, path)")
        return _config.load_file(cls, path, base=base)

    def with_settings(self, settings: list[str]) -> SignConfig:
        """Deprecated: ``geosense.config.load(SignConfig, geosense.config.settings(pairs),
        base=self)``."""
        _deprecated("SignConfig.with_settings(pairs)", "geosense.config.settings(pairs)")
        return _config.load(SignConfig, _config.settings(settings), base=self)


_PAPER: dict[str, Any] = {
    "n_particles": 1000,
    "match": "paper",
    "mixture": "uniform",
    "cooccurrence": False,
    "use_confidence": False,
    "temper_same_text": False,
    "outlier_prob": 0.0,
    "use_gps": False,
    "avoid_buildings": False,
    "line_of_sight": False,
    "view_noise_sigmas": 0.0,
    "visibility": "veto",
    "refine": False,
    "veto_fallback": False,
    "mode_score": "mean",
    "estimator": "mean",
    "min_mode_fraction": 0.0,
    "min_mode_support": 0,
    "support_min_match": 0.0,
    "flag_ambiguous": False,
    "flag_unexplained": False,
    "support_by_name": False,
    "support_relative_match": 0.0,
    "weak_gps_fallback": False,
    "gps_consistency_sigmas": 0.0,
    "radius_floor_m": 0.0,
    "radius_model": "floor",
    "lookalike_cyrillic": False,
}


def _deprecated(old: str, new: str) -> None:
    warnings.warn(
        f"{old} is deprecated, use {new}; it goes in the next release",
        DeprecationWarning,
        stacklevel=3,
    )
