"""Evaluation of sign localization on a simulated sign dataset (paper 1, Section V).

Every pose is located from its words and compass bearings and compared with the truth and with
the phone GPS fix. Two ways to get the words:

* ``mode="text"``: the dataset's ground-truth texts (the paper's "manual text labeling"
  baseline): per photo, each visible text with bearing ``heading_deg + (true_bearing_deg -
  true_heading_deg)``, i.e. the compass error is kept and the in-image offset is exact;
* ``mode="images"``: the whole pipeline (text spotting on the photos, then the sign engine). The
  ground-truth-text run is done as well, so the figures show both curves like paper Fig. 4.

A pose that raises is recorded with ``status="error"`` and counted as a failure; the evaluation
goes on.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from geosense.config import load
from geosense.errors import InputError
from geosense.eval import metrics
from geosense.eval.datasets import SignsDataset

log = logging.getLogger(__name__)

MODES = ("text", "images")


@dataclass(frozen=True)
class SignsEvalConfig:
    """Settings of a sign evaluation (defaults from paper 1).

    mode : ``"text"`` (ground-truth words) or ``"images"`` (whole pipeline). Default ``"text"``.
    seed : base seed; pose ``k`` uses ``numpy.random.default_rng([seed, pose_id])``. Default 0.
    use_gps : pass the phone GPS fix to the engine as a prior. Default ``False``: the paper
        compares against GPS, it does not fuse it.
    spotting_failure_fraction : a pose is a text-spotting failure when no text is read in at
        least this fraction of its photos (paper: 50%). Default 0.5.
    n_maps : number of sample poses drawn as bird's-eye maps (best, median, worst). Default 3.
    """

    mode: Literal["text", "images"] = "text"
    seed: int = 0
    use_gps: bool = False
    spotting_failure_fraction: float = 0.5
    n_maps: int = 3

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"unknown mode {self.mode!r}; choose one of {', '.join(MODES)}")
        if not 0.0 < self.spotting_failure_fraction <= 1.0:
            raise InputError("spotting_failure_fraction must be in (0, 1]")
        if self.n_maps < 0:
            raise InputError("n_maps must be >= 0")
        if self.seed < 0:
            raise InputError("seed must be >= 0")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SignsEvalConfig:
        """Deprecated spelling of ``geosense.config.load(SignsEvalConfig, d)``."""
        return load(cls, d)


@dataclass(frozen=True)
class PoseRun:
    """What a locator returns for one pose.

    estimate : the engine's ``Estimate.to_dict()`` document (status, lat, lon, associations...).
    words_per_photo : ``(P,)`` number of words read in each photo of the pose.
    words : the words used, ``[{"text", "bearing_deg", "image", "box"?}]`` (for the figures).
    """

    estimate: dict[str, Any]
    words_per_photo: list[int]
    words: list[dict[str, Any]] = field(default_factory=list)


Locator = Callable[[Any, SignsDataset, dict[str, Any], np.random.Generator], PoseRun]
"""``locator(map, dataset, pose, rng) -> PoseRun``."""


# ------------------------------------------------------------------------------ locators
def ground_truth_words(pose: dict[str, Any]) -> list[dict[str, Any]]:
    """The pose's ground-truth words, bearing = compass heading + exact in-image offset.

    >>> pose = {"photos": [{"heading_deg": 95.0, "true_heading_deg": 90.0, "visible": [
    ...     {"text": "Cafe", "true_bearing_deg": 80.0, "landmark_id": "node/1"}]}]}
    >>> ground_truth_words(pose)[0]["bearing_deg"]
    85.0
    """
    out = []
    for j, ph in enumerate(pose["photos"]):
        h, th = float(ph["heading_deg"]), float(ph["true_heading_deg"])
        for v in ph.get("visible", []):
            b = (h + (float(v["true_bearing_deg"]) - th)) % 360.0
            out.append(
                {
                    "text": v["text"],
                    "bearing_deg": b,
                    "image": j,
                    "box": v.get("box"),
                    "landmark_id": v.get("landmark_id"),
                }
            )
    return out


def _unknown(reason: str, detail: str) -> dict[str, Any]:
    return {"status": "unknown", "reason": reason, "detail": detail, "lat": None, "lon": None,
            "radius_m": None, "hypotheses": [], "associations": []}  # fmt: skip


def estimate_doc(est: Any) -> dict[str, Any]:
    """The JSON document of a sign-localization result (its ``to_dict()``)."""
    return dict(est.to_dict())


def _gps_arg(pose: dict[str, Any], use_gps: bool) -> Any:
    return pose.get("gps") if use_gps else None


def text_locator(engine_config: Any = None, *, use_gps: bool = False) -> Locator:
    """Locator that feeds the ground-truth words to :func:`geosense.signs.locate.locate_signs`."""

    def run(lmap: Any, ds: SignsDataset, pose: dict[str, Any], rng: np.random.Generator) -> PoseRun:
        from geosense.signs.locate import locate_signs

        words = ground_truth_words(pose)
        counts = [len(ph.get("visible", [])) for ph in pose["photos"]]
        if not words:  # nothing visible: the engine's "not enough data" answer
            return PoseRun(estimate=_unknown("not enough data", "no text visible"),
                           words_per_photo=counts, words=words)  # fmt: skip
        obs = [{"text": w["text"], "bearing_deg": w["bearing_deg"], "confidence": 1.0,
                "image": w["image"]} for w in words]  # fmt: skip
        kwargs: dict[str, Any] = {"rng": rng, "n_images": len(pose["photos"])}
        if engine_config is not None:
            kwargs["config"] = engine_config
        gps = _gps_arg(pose, use_gps)
        if gps is not None:
            kwargs["gps"] = gps
        est = locate_signs(lmap, obs, **kwargs)
        return PoseRun(estimate=estimate_doc(est), words_per_photo=counts, words=words)

    return run


def images_locator(engine_config: Any = None, *, use_gps: bool = False) -> Locator:
    """Locator running the whole pipeline on the pose's photos
    (:func:`geosense.signs.from_photos.locate_images`)."""

    def run(lmap: Any, ds: SignsDataset, pose: dict[str, Any], rng: np.random.Generator) -> PoseRun:
        fn = _images_pipeline()
        images = [ds.root / ph["image"] for ph in pose["photos"]]
        headings = [float(ph["heading_deg"]) for ph in pose["photos"]]
        kwargs: dict[str, Any] = {"rng": rng}
        hfovs = {ph.get("hfov_deg") for ph in pose["photos"]}
        if len(hfovs) == 1 and None not in hfovs:  # the dataset's camera model, else EXIF
            kwargs["hfov_deg"] = float(hfovs.pop())
        if engine_config is not None:
            kwargs["config"] = engine_config
        gps = _gps_arg(pose, use_gps)
        if gps is not None:
            kwargs["gps"] = gps
        res = fn(lmap, images, headings, **kwargs)
        return _pose_run_from_images_result(res, len(images))

    return run


def _images_pipeline() -> Callable[..., Any]:
    from geosense.signs.from_photos import locate_images

    return locate_images


def _pose_run_from_images_result(res: Any, n_images: int) -> PoseRun:
    """Adapt what ``locate_images`` returns (an ``ImagesEstimate``: ``to_dict()`` with
    ``words_per_image``, and ``words``, the readings sent to the engine)."""
    doc = estimate_doc(res)
    wlist: list[dict[str, Any]] = [dict(w) for w in res.words]
    counts = [0] * n_images
    for d in wlist:
        img = d.get("image")
        if isinstance(img, int) and 0 <= img < n_images:
            counts[img] += 1
    if doc.get("words_per_image") is not None:  # what text spotting read, per photo
        counts = [int(c) for c in doc["words_per_image"]]
    doc.pop("images", None)  # per-photo OCR details: too bulky for results.json
    return PoseRun(estimate=doc, words_per_photo=counts, words=wlist)


# ----------------------------------------------------------------------------- evaluation
def _landmark_ids(est: dict[str, Any]) -> list[str]:
    """Landmark ids the estimate relied on: the top hypothesis' landmarks, else associations."""
    hyps = est.get("hypotheses") or []
    ids: list[str] = []
    if hyps:
        for lm in hyps[0].get("landmarks", []) or []:
            lid = lm.get("landmark_id", lm.get("id")) if isinstance(lm, dict) else lm
            if lid:
                ids.append(str(lid))
    if not ids:
        for a in est.get("associations", []) or []:
            if isinstance(a, dict) and a.get("landmark_id"):
                ids.append(str(a["landmark_id"]))
    return list(dict.fromkeys(ids))


def evaluate_pose(
    lmap: Any,
    ds: SignsDataset,
    pose: dict[str, Any],
    locator: Locator,
    cfg: SignsEvalConfig,
) -> dict[str, Any]:
    """Locate one pose and score it; never raises for a failing locator (status ``"error"``)."""
    rng = np.random.default_rng([cfg.seed, int(pose["pose_id"])])
    visible_ids = sorted(
        {
            v["landmark_id"]
            for ph in pose["photos"]
            for v in ph.get("visible", [])
            if v.get("landmark_id")
        }
    )
    rec: dict[str, Any] = {
        "pose_id": int(pose["pose_id"]),
        "true_lat": float(pose["lat"]),
        "true_lon": float(pose["lon"]),
        "n_photos": len(pose["photos"]),
        "visible_landmarks": visible_ids,
    }
    gps = pose.get("gps")
    if gps:
        rec["gps_lat"], rec["gps_lon"] = float(gps["lat"]), float(gps["lon"])
        rec["gps_error_m"] = float(
            metrics.position_errors_m(gps["lat"], gps["lon"], pose["lat"], pose["lon"])
        )
    else:
        rec["gps_error_m"] = None
    t0 = time.perf_counter()
    try:
        run = locator(lmap, ds, pose, rng)
    except Exception as exc:  # a failing pose is counted, not fatal
        log.warning("pose %s failed: %s: %s", pose["pose_id"], type(exc).__name__, exc)
        rec.update(
            status="error",
            reason=f"{type(exc).__name__}: {exc}",
            lat=None,
            lon=None,
            radius_m=None,
            error_m=None,
            n_words=0,
            words_per_photo=[],
            text_spotting_failure=False,
            association_failure=False,
            used_landmarks=[],
            associations=[],
            words=[],
        )
        rec["seconds"] = time.perf_counter() - t0
        return rec
    est = run.estimate
    status = str(est.get("status", "unknown"))
    lat, lon = est.get("lat"), est.get("lon")
    ok = status in ("ok", "ambiguous") and lat is not None and lon is not None
    err = float(metrics.position_errors_m(lat, lon, pose["lat"], pose["lon"])) if ok else None
    n_photos = max(len(run.words_per_photo), 1)
    empty = sum(1 for c in run.words_per_photo if c == 0)
    spotting_failure = empty / n_photos >= cfg.spotting_failure_fraction
    used = _landmark_ids(est)
    assoc_failure = (not spotting_failure) and not (set(used) & set(visible_ids))
    rec.update(
        status=status,
        reason=est.get("reason"),
        lat=float(lat) if ok else None,
        lon=float(lon) if ok else None,
        radius_m=metrics.json_float(est.get("radius_m")) if ok else None,
        error_m=err,
        n_words=int(sum(run.words_per_photo)),
        words_per_photo=[int(c) for c in run.words_per_photo],
        text_spotting_failure=bool(spotting_failure),
        association_failure=bool(assoc_failure),
        used_landmarks=used,
        associations=list(est.get("associations", []) or []),
        words=[_jsonable_word(w) for w in run.words],
        seconds=time.perf_counter() - t0,
    )
    return rec


def _jsonable_word(w: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in w.items():
        if isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, tuple | np.ndarray):
            v = [float(x) for x in v]
        out[k] = v
    return out


def run_poses(
    lmap: Any,
    ds: SignsDataset,
    locator: Locator,
    cfg: SignsEvalConfig,
    *,
    desc: str,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Evaluate every pose with a tqdm bar on stderr."""
    from tqdm import tqdm

    out = []
    for pose in tqdm(ds.poses, desc=desc, unit="pose", disable=not progress, leave=False):
        out.append(evaluate_pose(lmap, ds, pose, locator, cfg))
    return out


@dataclass(frozen=True)
class _PoseState:
    """What a worker holds for the whole evaluation (made once per Ray actor): the map, the
    dataset and the locators by name."""

    lmap: Any
    ds: SignsDataset
    locators: dict[str, Locator]
    cfg: SignsEvalConfig


def _make_state(
    lmap: Any, ds: SignsDataset, locators: dict[str, Locator], cfg: SignsEvalConfig
) -> _PoseState:
    return _PoseState(lmap, ds, locators, cfg)


def _evaluate_item(state: _PoseState, item: tuple[str, int]) -> dict[str, Any]:
    """``item = (locator name, index of the pose in the dataset)`` -> the pose record."""
    name, k = item
    return evaluate_pose(state.lmap, state.ds, state.ds.poses[k], state.locators[name], state.cfg)


def pose_errors(per_pose: Sequence[dict[str, Any]], key: str = "error_m") -> np.ndarray:
    """``(N,)`` float64 of ``record[key]`` per pose record, NaN where it is missing (not
    located).

    >>> pose_errors([{"error_m": 2.5}, {"error_m": None}]).tolist()
    [2.5, nan]
    """
    return np.asarray(
        [np.nan if p.get(key) is None else float(p[key]) for p in per_pose], dtype=np.float64
    )


def _inside_radius(per_pose: Sequence[dict[str, Any]]) -> float:
    """Share of located poses (error and radius known) whose error is at most ``radius_m``.

    >>> _inside_radius([{"error_m": 2.0, "radius_m": 5.0}, {"error_m": 9.0, "radius_m": 5.0}])
    0.5
    """
    rows = [
        (p["error_m"], p["radius_m"])
        for p in per_pose
        if p.get("error_m") is not None and p.get("radius_m") is not None
    ]
    return float(np.mean([e <= r for e, r in rows])) if rows else float("nan")


def summarize_signs(per_pose: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The headline numbers of one run (keys of ``results.json``, without ``per_pose``).

    Means and medians are over located poses; ``within_*`` and the CDF are over all poses (a
    failed pose counts as a miss); ``failure_rate`` is the fraction not located ("unknown" or an
    error); an "ambiguous" answer is located (``ambiguous_rate`` counts them).
    ``inside_radius_rate``: the share of located poses whose truth lies inside ``radius_m``
    (calibration; ~0.68 is honest); ``confident_far``: "ok" answers more than 50 m off with a
    radius under 50 m.
    """
    n = len(per_pose)
    e = pose_errors(per_pose)
    s = metrics.summarize(e)
    g = metrics.summarize(pose_errors(per_pose, "gps_error_m"))
    frac = lambda k: float(sum(bool(p.get(k)) for p in per_pose) / n) if n else float("nan")  # noqa: E731
    return {
        "n_poses": n,
        "n_located": s.n_finite,
        "n_errors": sum(p["status"] == "error" for p in per_pose),
        "mean_error_m": metrics.json_float(s.mean),
        "median_error_m": metrics.json_float(s.median),
        "std_error_m": metrics.json_float(s.std),
        "within_10m": metrics.json_float(metrics.within_fraction(e, 10.0)),
        "within_25m": metrics.json_float(metrics.within_fraction(e, 25.0)),
        "ambiguous_rate": metrics.json_float(
            float(sum(p.get("status") == "ambiguous" for p in per_pose) / n) if n else float("nan")
        ),
        "inside_radius_rate": metrics.json_float(_inside_radius(per_pose)),
        "confident_far": sum(
            1
            for p in per_pose
            if p.get("status") == "ok"
            and p.get("error_m") is not None
            and p.get("radius_m") is not None
            and p["error_m"] > 50.0
            and p["radius_m"] < 50.0
        ),
        "failure_rate": metrics.json_float(
            float(np.count_nonzero(~np.isfinite(e)) / n) if n else float("nan")
        ),
        "text_spotting_failure_rate": metrics.json_float(frac("text_spotting_failure")),
        "association_failure_rate": metrics.json_float(frac("association_failure")),
        "better_than_gps_fraction": metrics.json_float(
            metrics.fraction_better(e, pose_errors(per_pose, "gps_error_m"))
        ),
        "gps": {
            "mean_error_m": metrics.json_float(g.mean),
            "median_error_m": metrics.json_float(g.median),
            "std_error_m": metrics.json_float(g.std),
        },
    }


@dataclass(frozen=True)
class SignsEvaluation:
    """Result of :func:`evaluate_signs`: ``per_pose`` records of the main run, the
    ground-truth-text baseline records (``baseline``, same as ``per_pose`` in text mode)."""

    config: SignsEvalConfig
    per_pose: list[dict[str, Any]]
    baseline: list[dict[str, Any]]
    parameters: dict[str, Any]

    def results(self) -> dict[str, Any]:
        """The ``results.json`` document (see ``docs/evaluation.md``)."""
        from geosense._version import __version__

        doc = summarize_signs(self.per_pose)
        doc["mode"] = self.config.mode
        if self.config.mode != "text":
            b = summarize_signs(self.baseline)
            doc["ground_truth_text"] = {
                k: b[k]
                for k in (
                    "mean_error_m",
                    "median_error_m",
                    "within_10m",
                    "within_25m",
                    "failure_rate",
                    "association_failure_rate",
                )
            }
            doc["ground_truth_text"]["per_pose_error_m"] = [p.get("error_m") for p in self.baseline]
        doc["per_pose"] = self.per_pose
        doc["parameters"] = self.parameters
        doc["geosense_version"] = __version__
        return doc


def evaluate_signs(
    lmap: Any,
    ds: SignsDataset,
    cfg: SignsEvalConfig = SignsEvalConfig(),
    *,
    engine_config: Any = None,
    locators: dict[str, Locator] | None = None,
    progress: bool = True,
    workers: int | None = 1,
    ray_address: str | None = None,
) -> SignsEvaluation:
    """Evaluate every pose of ``ds`` on ``lmap``.

    ``locators`` overrides the ``"text"`` / ``"images"`` locators (tests, other engines).
    ``workers`` / ``ray_address`` (:func:`geosense.parallel.runtime`): 1 evaluates the poses
    in-process, one after the other; otherwise they are spread over Ray actors that each hold
    the map once (the main run and the ground-truth-text baseline share the actors). Every pose
    draws from its own seed pair ``(seed, pose_id)``, so the records are the same either way
    (except their ``seconds``).
    """
    from geosense.parallel import runtime

    loc = {
        "text": text_locator(engine_config, use_gps=cfg.use_gps),
        "images": images_locator(engine_config, use_gps=cfg.use_gps),
    }
    loc.update(locators or {})
    runs = [cfg.mode] if cfg.mode == "text" else [cfg.mode, "text"]
    with runtime(workers, ray_address) as rt:
        if rt.in_process:
            per_run = [
                run_poses(lmap, ds, loc[r], cfg, desc=f"signs ({r})", progress=progress)
                for r in runs
            ]
        else:
            import functools

            items = [(r, k) for r in runs for k in range(len(ds.poses))]
            make = functools.partial(_make_state, lmap, ds, {r: loc[r] for r in runs}, cfg)
            flat = rt.actor_map(
                make, _evaluate_item, items, desc=f"signs ({'+'.join(runs)})", unit="pose",
                progress=progress,
            )  # fmt: skip
            n = len(ds.poses)
            per_run = [flat[i * n : (i + 1) * n] for i in range(len(runs))]
    main = per_run[0]
    baseline = main if cfg.mode == "text" else per_run[1]
    params = {
        "dataset": str(ds.root),
        "dataset_seed": ds.manifest.get("seed"),
        "dataset_params": ds.manifest.get("params", {}),
        "map_sha256": (getattr(lmap, "meta", {}) or {}).get("source_sha256"),
        "dataset_map_sha256": ds.manifest.get("map_sha256"),
        "eval": asdict(cfg),
        "engine": _config_dict(engine_config),
    }
    return SignsEvaluation(config=cfg, per_pose=main, baseline=baseline, parameters=params)


def _config_dict(c: Any) -> dict[str, Any] | None:
    if c is None:
        try:
            from geosense.signs.config import SignConfig  # type: ignore[import-not-found]

            c = SignConfig()
        except Exception:
            return None
    if hasattr(c, "to_dict"):
        return dict(c.to_dict())
    try:
        return asdict(c)
    except TypeError:
        return {"repr": repr(c)}


def sample_poses(per_pose: Sequence[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """Up to ``k`` located poses for the bird's-eye maps: best, median, worst (then spread)."""
    ok = sorted((p for p in per_pose if p.get("error_m") is not None), key=lambda p: p["error_m"])
    if not ok or k <= 0:
        return []
    idx = np.unique(np.round(np.linspace(0, len(ok) - 1, min(k, len(ok)))).astype(int))
    if len(idx) == 3:
        idx = np.array([0, len(ok) // 2, len(ok) - 1])
    return [ok[i] for i in idx]


def check_map_matches(lmap: Any, ds: SignsDataset) -> str | None:
    """A warning text when the dataset was simulated on a different map than ``lmap``."""
    want = ds.manifest.get("map_sha256")
    have = (getattr(lmap, "meta", {}) or {}).get("source_sha256")
    if want and have and want != have:
        return f"dataset was simulated on map {want[:12]}..., evaluating on {have[:12]}..."
    return None
