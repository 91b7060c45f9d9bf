"""Every tunable of the sign localization engine, in one frozen dataclass.

:class:`SignConfig` holds the documented defaults; :meth:`SignConfig.paper` is the preset that
reproduces paper 1 (sections III-B and IV) step by step, with none of our refinements. Both are
overridable key by key (``SignConfig().replace(n_particles=500)``, a JSON file, or the CLI's
``--set key=value``); unknown keys are errors.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from geosense.errors import InputError

MATCH_MODES = ("tokens", "paper")
MIXTURE_MODES = ("probability", "uniform")
MODE_SCORES = ("mean", "sum")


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
    cooccurrence:
        Before cutting to ``top_n``, keep only candidates that have a candidate of another
        observation within reading range of both (the observer stands within range of every
        sign it read), so chains with hundreds of branches keep the right branch. Not in the paper.
    max_candidates:
        Cap on candidates per observation before the co-occurrence check (by score).

    Particle filter (paper section III-B, eq. 3-5)
    ----------------------------------------------
    n_particles:
        Importance samples per pose.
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
    use_gps:
        Multiply the weights by the optional GPS prior ``N(x; gps, accuracy)`` and drop
        candidates farther than ``range + gps_gate_sigmas * accuracy`` from it. Not in the paper.
    gps_gate_sigmas:
        See ``use_gps``.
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
    min_mode_fraction:
        Modes holding fewer than this fraction of the particles are not candidates for the
        estimate (an average over two particles is noise).
    radius_quantile:
        ``radius_m`` is this weighted quantile of the distances of the mode's particles from
        the estimate (0.68, like a phone's GPS accuracy circle).
    max_hypotheses:
        Ranked hypotheses reported.
    min_observations:
        Fewer surviving observations than this -> ``"unknown"``, reason ``"not enough data"``.
    min_text_image_fraction:
        With ``n_images`` known: text found (a word surviving clean-up) in fewer than this
        fraction of the images -> ``"unknown"``, reason ``"not enough data"``.
    """

    # words
    min_confidence: float = 0.5
    min_word_chars: int = 2
    max_char_run: int = 2
    spell_correct: bool = True
    # association
    match: str = "tokens"
    match_sigma: float = 1.0
    edit_scale_chars: float = 6.0
    partial_penalty: float = 0.5
    max_word_edits: int = 3
    min_match_prob: float = 0.05
    top_n: int = 20
    view_limit_deg: float = 90.0
    view_noise_sigmas: float = 2.0
    cooccurrence: bool = True
    max_candidates: int = 20_000
    # particle filter
    n_particles: int = 1000
    compass_sigma_deg: float = 10.0
    range_m: float | None = None
    mixture: str = "probability"
    outlier_prob: float = 0.05
    trim_percentile: float = 1.0
    use_confidence: bool = True
    use_gps: bool = True
    gps_gate_sigmas: float = 3.0
    avoid_buildings: bool = True
    line_of_sight: bool = False
    sight_cell_m: float = 1.0
    refine: bool = False
    # output
    mode_score: str = "mean"
    min_mode_fraction: float = 0.01
    radius_quantile: float = 0.68
    max_hypotheses: int = 5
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
        if self.mode_score not in MODE_SCORES:
            raise bad(f"mode_score must be one of {MODE_SCORES}, got {self.mode_score!r}")
        positive = (
            "match_sigma",
            "edit_scale_chars",
            "compass_sigma_deg",
            "sight_cell_m",
            "gps_gate_sigmas",
        )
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
        if self.range_m is not None and self.range_m <= 0:
            raise bad("range_m must be > 0 (or null for the map's ranges)")
        if self.view_noise_sigmas < 0:
            raise bad("view_noise_sigmas must be >= 0")
        for name in ("min_confidence", "min_match_prob", "radius_quantile", "outlier_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise bad(f"{name} must be in [0, 1]")
        for name in ("min_mode_fraction", "min_text_image_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise bad(f"{name} must be in [0, 1]")
        if not 0.0 <= self.trim_percentile < 100.0:
            raise bad("trim_percentile must be in [0, 100)")
        if not 0.0 < self.view_limit_deg <= 180.0:
            raise bad("view_limit_deg must be in (0, 180]")
        if self.partial_penalty < 0:
            raise bad("partial_penalty must be >= 0")

    # ----------------------------------------------------------------------- presets / I/O
    @classmethod
    def paper(cls, **overrides: Any) -> SignConfig:
        """The method of paper 1 exactly: raw Levenshtein on the full name, uniform mixture,
        global top-n without co-occurrence, no GPS, no buildings, no refinement, confidence only
        as the 50 % filter, estimate = the mode with the highest average weight."""
        base = cls(
            match="paper",
            mixture="uniform",
            cooccurrence=False,
            use_confidence=False,
            outlier_prob=0.0,
            use_gps=False,
            avoid_buildings=False,
            line_of_sight=False,
            view_noise_sigmas=0.0,
            refine=False,
            mode_score="mean",
            min_mode_fraction=0.0,
        )
        return base.replace(**overrides) if overrides else base

    def replace(self, **overrides: Any) -> SignConfig:
        """A copy with some fields changed; unknown keys and wrongly typed values raise
        ``InputError``."""
        known = {f.name: f for f in fields(self)}
        coerced = {}
        for key, value in overrides.items():
            if key not in known:
                raise InputError(f"sign config: unknown key {key!r}")
            coerced[key] = _coerce(key, value, known[key].default)
        return dataclasses.replace(self, **coerced)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def overlay(self, data: dict[str, Any]) -> SignConfig:
        """Apply a config document: ``"preset": "paper" | "default"`` (optional) picks the
        starting point instead of ``self``, the other keys override it."""
        if not isinstance(data, dict):
            raise InputError("sign config must be a JSON object")
        preset = data.get("preset")
        if preset not in (None, "default", "paper"):
            raise InputError(f"sign config: unknown preset {preset!r} (default, paper)")
        start = SignConfig.paper() if preset == "paper" else SignConfig() if preset else self
        return start.replace(**{k: v for k, v in data.items() if k != "preset"})

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SignConfig:
        """Build from a mapping (see :meth:`overlay`).

        >>> SignConfig.from_dict({"n_particles": 500}).n_particles
        500
        >>> SignConfig.from_dict({"preset": "paper"}).match
        'paper'
        >>> SignConfig.from_dict({"particles": 500})
        Traceback (most recent call last):
        ...
        geosense.errors.InputError: sign config: unknown key 'particles'
        """
        return cls().overlay(data)

    @classmethod
    def load(cls, path: str | Path, base: SignConfig | None = None) -> SignConfig:
        """Read a JSON config file (keys as in this class; ``"preset": "paper"`` allowed) on
        top of ``base`` (default: the defaults)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(f"config file not found: {path}") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"cannot read config {path}: {exc}") from None
        return (base or cls()).overlay(data)

    def with_settings(self, settings: list[str]) -> SignConfig:
        """Apply ``key=value`` strings (the CLI's ``--set``); values are parsed as JSON when
        they can be (``n_particles=500``, ``range_m=null``, ``match="paper"``, ``match=paper``).
        """
        over: dict[str, Any] = {}
        for s in settings:
            key, sep, raw = s.partition("=")
            if not sep or not key.strip():
                raise InputError(f"--set expects key=value, got {s!r}")
            try:
                value = json.loads(raw)
            except json.JSONDecodeError:
                value = raw
            over[key.strip()] = value
        return self.replace(**over) if over else self


def _coerce(key: str, value: Any, default: Any) -> Any:
    """Type-check a config value against the default's type (ints accepted for floats)."""
    if key == "range_m":
        if value is None:
            return None
        default = 1.0
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise InputError(f"sign config: {key} must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"sign config: {key} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"sign config: {key} must be a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise InputError(f"sign config: {key} must be a string, got {value!r}")
        return value
    return value  # pragma: no cover
