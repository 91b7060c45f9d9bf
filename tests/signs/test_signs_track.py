"""`signs track` / `track_signs`: the motion model, resampling, the walk file, tracking that
beats single-pose localization (a synthetic square and a simulated Helsinki walk), the
kidnapped-walker recovery, determinism and the command line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from geosense.cli import main
from geosense.errors import InputError
from geosense.geo import bearing_deg
from geosense.signs.config import SignConfig
from geosense.signs.locate import locate_signs
from geosense.signs.track import (
    MotionModel,
    TrackConfig,
    effective_sample_size,
    motion_model_of,
    predict,
    split_belief,
    systematic_resample,
    track_signs,
)
from geosense.signs.walk_file import Leg, WalkInput, parse_walk
from geosense.sim.sign_observations import three_sign_map

NAMES = ["Cafe Java", "Volksbank Freiburg", "Baeckerei Mueller"]


# ---------------------------------------------------------------------------- motion model
def test_predict_without_noise_undoes_scale_and_bias():
    """Measured = true x (1 + s) and course + b: the particle walks the true leg."""
    m = MotionModel(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    x = np.array([[1.0, 2.0], [0.0, 0.0]])
    s = np.array([0.0, 0.1])
    b = np.array([0.0, 10.0])
    out, b2 = predict(x, s, b, Leg(11.0, 100.0), m, np.random.default_rng(0))
    np.testing.assert_allclose(
        out[0], [1.0 + 11 * np.sin(np.radians(100)), 2 + 11 * np.cos(np.radians(100))]
    )
    np.testing.assert_allclose(out[1], [10.0, 0.0], atol=1e-12)  # 11 / 1.1 m due east
    np.testing.assert_array_equal(b2, b)


def test_predict_noise_matches_the_model():
    """Spread of 20000 particles after one leg: along-track sd = count_sigma x length,
    across-track sd ~ length x course noise (radians), bias drift sd = drift_sigma_deg."""
    m = MotionModel(0.0, 0.05, 0.0, 2.0, 3.0, 0.0)
    p = 20_000
    x, b = predict(
        np.zeros((p, 2)), np.zeros(p), np.zeros(p), Leg(10.0, 0.0), m, np.random.default_rng(1)
    )
    assert np.std(x[:, 1]) == pytest.approx(10.0 * 0.05, rel=0.05)
    across = 10.0 * np.radians(np.hypot(2.0, 3.0))  # drift and white noise both turn the leg
    assert np.std(x[:, 0]) == pytest.approx(across, rel=0.05)
    assert np.std(b) == pytest.approx(2.0, rel=0.05)
    assert abs(np.mean(x[:, 0])) < 0.05 and np.mean(x[:, 1]) == pytest.approx(10.0, abs=0.05)


def test_motion_model_reads_the_walks_sensor_model():
    walk = WalkInput(
        0,
        (),
        {
            "pedometer": {"scale_error": [0.05, 0.2], "count_sigma": 0.04},
            "heading": {"bias_sigma_deg": 7.0, "drift_sigma_deg": 2.0, "noise_sigma_deg": 3.0},
        },
    )
    cfg = TrackConfig(noise_inflation=2.0)
    mm = motion_model_of(walk, cfg)
    assert (mm.scale_sigma, mm.bias_sigma_deg) == (0.2, 7.0)  # priors: not inflated
    assert (mm.count_sigma, mm.drift_sigma_deg, mm.noise_sigma_deg) == (0.08, 4.0, 6.0)
    own = motion_model_of(walk, cfg.replace(sensor_model="config"))
    assert own.scale_sigma == cfg.scale_sigma and own.noise_sigma_deg == 2 * cfg.noise_sigma_deg
    with pytest.raises(InputError, match="count_sigma"):
        motion_model_of(WalkInput(0, (), {"pedometer": {"count_sigma": "x"}}), cfg)


def test_systematic_resampling_keeps_counts_within_one_of_p_times_w():
    rng = np.random.default_rng(3)
    for _ in range(20):
        w = rng.dirichlet(np.full(50, 0.3))
        idx = systematic_resample(w, rng)
        counts = np.bincount(idx, minlength=50)
        assert len(idx) == 50
        assert np.all(np.abs(counts - 50 * w) < 1.0 + 1e-9)
    assert effective_sample_size(np.full(8, 1 / 8)) == pytest.approx(8.0)


def test_config_refuses_unknown_and_bad_settings():
    with pytest.raises(InputError, match="unknown settings: particles"):
        TrackConfig().replace(particles=5)
    with pytest.raises(InputError, match="recovery_share"):
        TrackConfig(recovery_share=1.5)
    with pytest.raises(InputError, match="n_particles"):
        TrackConfig(n_particles=1)


# ------------------------------------------------------------------------------- walk file
def _doc(steps):
    return {"format": "geosense-walk", "version": 1, "walk_id": 3, "steps": steps}


@pytest.mark.parametrize(
    ("steps", "message"),
    [
        ([], "no steps"),
        ([{"observations": []}, {"observations": []}], "step 1: missing odometry"),
        (
            [
                {"observations": []},
                {"observations": [], "odometry": {"distance_m": -2, "heading_deg": 3}},
            ],
            "distance_m must be in [0, 1000]",
        ),
        (
            [
                {"observations": []},
                {"observations": [], "odometry": {"distance_m": 2, "heading_deg": float("nan")}},
            ],
            "heading_deg must be a finite number",
        ),
        ([{"observations": [{"text": "x", "bearing_deg": 400}]}], "step 0: observation 0"),
        ([{"odometry": None}], 'step 0: missing field "observations"'),
    ],
)
def test_walk_parser_refuses_bad_walks(steps, message):
    with pytest.raises(InputError) as err:
        parse_walk(_doc(steps))
    assert message in str(err.value)


def test_walk_parser_refuses_other_formats():
    with pytest.raises(InputError, match="not a walk file"):
        parse_walk({"format": "geosense-signs", "steps": []})
    with pytest.raises(InputError, match='missing field "steps"'):
        parse_walk({"format": "geosense-walk", "version": 1})


# ---------------------------------------------------------------- a walk on a small square
def _square_walk(
    rng: np.random.Generator, *, jump_at: int | None = None
) -> tuple[dict, np.ndarray]:
    """A walker on the three-sign square, 13 stops 3 m apart along y = -5 (x = -18 .. 18),
    reading one sign at odd stops and two at even ones (compass noise 4 deg); the pedometer
    reads 6 % long and the compass 3 deg off. ``jump_at``: the walker is carried 20 m north
    before that stop and the odometry does not know (a kidnapped walker)."""
    m = three_sign_map()
    xs = np.linspace(-18.0, 18.0, 13)
    truth = np.stack([xs, np.full(13, -5.0)], axis=1)
    if jump_at is not None:
        truth[jump_at:, 1] += 20.0
    steps = []
    for k, xy in enumerate(truth):
        which = [k % 3] if k % 2 else [k % 3, (k + 1) % 3]
        obs = [
            {
                "text": NAMES[i],
                "bearing_deg": float((bearing_deg(xy, m.xy[i]) + rng.normal(0, 4)) % 360),
            }
            for i in which
        ]
        leg = None
        if k:
            d = 3.0 if k == jump_at else float(np.hypot(*(truth[k] - truth[k - 1])))
            head = 90.0 if k == jump_at else float(bearing_deg(truth[k - 1], truth[k]))
            leg = {"distance_m": d * 1.06, "heading_deg": (head + 3.0) % 360}
        steps.append({"pose_id": k, "observations": obs, "odometry": leg})
    return _doc(steps), truth


def _errors(m, doc, truth, cfg: TrackConfig, seed: int):
    tr = track_signs(doc, m, cfg, seed)
    track_err = np.array(
        [np.hypot(*(p.xy - t)) if p.ok else np.nan for p, t in zip(tr.poses, truth, strict=True)]
    )
    single_err = []
    for k, step in enumerate(doc["steps"]):
        est = locate_signs(m, step["observations"], rng=np.random.default_rng(k), config=cfg.sign)
        single_err.append(np.hypot(*(est.xy - truth[k])) if est.ok else np.nan)
    return track_err, np.asarray(single_err), tr


def test_tracking_beats_single_pose_on_the_same_poses():
    """One readable sign is not enough for a single pose (``min_observations`` 2); the tracker
    locates every stop, and on the stops both locate it is more accurate on average."""
    m = three_sign_map()
    doc, truth = _square_walk(np.random.default_rng(11))
    track_err, single_err, tr = _errors(m, doc, truth, TrackConfig(n_particles=1500), 5)
    assert np.isfinite(single_err).sum() == 7  # the even stops
    assert np.isfinite(track_err).all()
    both = np.isfinite(single_err) & np.isfinite(track_err)
    assert np.mean(track_err[both]) < 0.7 * np.mean(single_err[both])
    assert np.max(track_err) < 4.0
    assert [p.update for p in tr.filtered][:3] == ["init", "observed", "observed"]


def test_recovery_share_relocates_a_kidnapped_walker():
    """Carried 20 m without odometry: the re-drawn share finds the walker again; without it
    the belief only creeps towards it (motion noise and the tempered likelihood)."""
    m = three_sign_map()
    doc, truth = _square_walk(np.random.default_rng(12), jump_at=6)
    cfg = TrackConfig(n_particles=1500, smooth=False)
    with_rec, _, _ = _errors(m, doc, truth, cfg, 2)
    without, _, _ = _errors(m, doc, truth, cfg.replace(recovery_share=0.0), 2)
    assert np.isfinite(with_rec).all() and np.isfinite(without).all()
    assert np.max(with_rec[-3:]) < 4.0
    # after the jump (stop 6) the re-drawn share halves the error of the stops that follow
    assert np.mean(with_rec[8:]) < 0.6 * np.mean(without[8:])


def test_a_seed_makes_tracking_reproducible():
    m = three_sign_map()
    doc, _ = _square_walk(np.random.default_rng(4))
    cfg = TrackConfig(n_particles=500)
    a = track_signs(doc, m, cfg, 9).to_dict()
    assert a == track_signs(doc, m, cfg, 9).to_dict()
    assert a != track_signs(doc, m, cfg, 10).to_dict()


def test_poses_before_the_first_sign_and_without_any():
    m = three_sign_map()
    doc, truth = _square_walk(np.random.default_rng(5))
    doc["steps"][0]["observations"] = []
    doc["steps"][1]["observations"] = []
    tr = track_signs(doc, m, TrackConfig(n_particles=800, smooth=False), 1)
    assert [p.update for p in tr.poses[:3]] == ["none", "none", "init"]
    assert tr.poses[0].status == "unknown" and tr.poses[0].reason == "no sign read yet"
    smooth = track_signs(doc, m, TrackConfig(n_particles=800), 1)
    assert smooth.poses[0].ok  # walked back from the first readable sign
    assert np.hypot(*(smooth.poses[0].xy - truth[0])) < 5.0
    empty = _doc(
        [
            {"observations": []},
            {"observations": [], "odometry": {"distance_m": 1, "heading_deg": 0}},
        ]
    )
    none = track_signs(empty, m, TrackConfig(n_particles=100), 0)
    assert none.n_located == 0 and {p.reason for p in none.poses} == {"no sign read yet"}
    gj = none.to_geojson()
    assert gj["features"][0]["geometry"] is None


# ------------------------------------------------------------- a simulated Helsinki walk
@pytest.mark.slow
def test_tracking_beats_single_pose_on_a_simulated_helsinki_walk(helsinki_map, tmp_path):
    """Four walks of 12 stops in the simulator's world with map errors, ground-truth texts
    with compass noise, the phone GPS as a prior for both engines (their defaults)."""
    from geosense.signs.walk_file import load_walk
    from geosense.sim.scenarios import SignWalkConfig, simulate_signs
    from geosense.sim.walks import WalkConfig

    cfg = SignWalkConfig(width=640, height=480, walk=WalkConfig(steps=12))
    simulate_signs(helsinki_map, tmp_path / "ds", poses=48, seed=5, config=cfg, progress=False)
    truth = {}
    for line in (tmp_path / "ds" / "poses.jsonl").read_text().splitlines():
        r = json.loads(line)
        truth[r["pose_id"]] = np.array([r["x_m"], r["y_m"]])
    single, tracked = [], []
    for wf in sorted((tmp_path / "ds" / "walks").glob("walk_*.json")):
        walk = load_walk(wf)
        tr = track_signs(walk, helsinki_map, TrackConfig(), 1)
        for step, p in zip(walk.steps, tr.poses, strict=True):
            t = truth[step.pose_id]
            tracked.append(np.hypot(*(p.xy - t)) if p.ok else np.nan)
            if step.observations.readings:
                est = locate_signs(helsinki_map, step.observations, rng=np.random.default_rng(0))
                single.append(np.hypot(*(est.xy - t)) if est.ok else np.nan)
            else:
                single.append(np.nan)
    single, tracked = np.asarray(single), np.asarray(tracked)
    assert np.isfinite(tracked).sum() > np.isfinite(single).sum()
    both = np.isfinite(single) & np.isfinite(tracked)
    assert both.sum() >= 5
    assert np.mean(tracked[both]) < np.mean(single[both])


# ----------------------------------------------------------------------------- command line
@pytest.fixture(scope="module")
def square(tmp_path_factory):
    root = tmp_path_factory.mktemp("track")
    three_sign_map().save(root / "map")
    doc, _ = _square_walk(np.random.default_rng(7))
    (root / "walk.json").write_text(json.dumps(doc), encoding="utf-8")
    return root


def _run(args, capsys):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_json_geojson_and_text(square, capsys):
    base = ["signs", "track", "--map", square / "map", square / "walk.json", "--seed", "3"]
    base += ["--set", "n_particles=500"]
    code, out, _ = _run([*base, "--json"], capsys)
    assert code == 0
    doc = json.loads(out)
    assert doc["walk_id"] == 3 and doc["n_steps"] == 13 and len(doc["poses"]) == 13
    assert doc["n_located"] == sum(p["status"] == "ok" for p in doc["poses"]) >= 10
    assert {"lat", "lon", "radius_m", "status", "update"} <= set(doc["poses"][0])
    code, out, _ = _run([*base, "--geojson"], capsys)
    gj = json.loads(out)
    track, *points = gj["features"]
    assert track["geometry"]["type"] == "LineString"
    assert len(track["geometry"]["coordinates"]) == doc["n_located"]
    assert len(points) == 13 and all(f["geometry"]["type"] == "Point" for f in points)
    code, out, _ = _run(base, capsys)
    assert code == 0 and out.startswith("walk 3: ") and "step 12: " in out


def test_cli_bad_inputs_are_one_line(square, tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_doc([{"observations": []}, {"observations": []}])))
    code, _, err = _run(["signs", "track", "--map", square / "map", bad], capsys)
    assert code == 2 and err.count("\n") == 1 and "missing odometry" in err
    code, _, err = _run(
        ["signs", "track", "--map", tmp_path / "nomap", square / "walk.json"], capsys
    )
    assert code == 2 and "map" in err
    code, _, err = _run(
        ["signs", "track", "--map", square / "map", square / "walk.json", "--set", "nope=1"], capsys
    )
    assert code == 2 and "unknown settings: nope" in err


def test_public_api_is_re_exported():
    import geosense
    import geosense.signs

    assert geosense.track_signs is track_signs
    assert geosense.signs.TrackConfig is TrackConfig
    assert Path(geosense.signs.__file__).name == "__init__.py"
    assert SignConfig is geosense.signs.TrackConfig().sign.__class__


# ------------------------------------------------- wrong starts, two places (issue 14, #2)
def _map(rows: list[tuple[str, tuple[float, float], float]]):
    """A synthetic map of shops ``(name, (x, y) m, facing deg)`` along one street y = 0."""
    from geosense.geo import LocalFrame
    from geosense.maps import LandmarkMap, Streets

    street = Streets(
        ids=np.asarray(["way/1"], dtype=object),
        names=np.asarray(["Marktplatz"], dtype=object),
        highway=np.asarray(["pedestrian"], dtype=object),
        width_m=np.array([20.0]),
        lines=[np.array([[-30.0, 0.0], [330.0, 0.0]])],
    )
    return LandmarkMap.from_arrays(
        frame=LocalFrame(48.0, 7.85),
        ids=[f"node/{i + 1}" for i in range(len(rows))],
        names=[r[0] for r in rows],
        xy=np.array([r[1] for r in rows]),
        facing_deg=np.array([r[2] for r in rows]),
        range_m=np.full(len(rows), 50.0),
        kinds=["shop=x"] * len(rows),
        streets=street,
    )


_SQUARE = [
    ("Cafe Java", (0.0, 20.0), 180.0),
    ("Volksbank Freiburg", (25.0, 0.0), 270.0),
    ("Baeckerei Mueller", (-25.0, 5.0), 90.0),
]


def _walk_reading(m, read, rng: np.random.Generator) -> tuple[dict, np.ndarray]:
    """13 stops 3 m apart along y = -5 (x = -18 .. 18); ``read(k)`` -> the landmark indices
    read at stop ``k`` (compass noise 4 deg) or a list of (text, bearing) strays; the
    pedometer reads 6 % long, the compass 3 deg off."""
    xs = np.linspace(-18.0, 18.0, 13)
    truth = np.stack([xs, np.full(13, -5.0)], axis=1)
    steps = []
    for k, xy in enumerate(truth):
        obs = [
            {"text": r[0], "bearing_deg": r[1]}
            if isinstance(r, tuple)
            else {
                "text": m.names[r],
                "bearing_deg": float((bearing_deg(xy, m.xy[r]) + rng.normal(0, 4)) % 360),
            }
            for r in read(k)
        ]
        leg = None
        if k:
            d = float(np.hypot(*(truth[k] - truth[k - 1])))
            head = float(bearing_deg(truth[k - 1], truth[k]))
            leg = {"distance_m": d * 1.06, "heading_deg": (head + 3.0) % 360}
        steps.append({"pose_id": k, "observations": obs, "odometry": leg})
    return _doc(steps), truth


def _err(track, truth) -> np.ndarray:
    return np.array(
        [
            np.hypot(*(p.xy - t)) if p.xy is not None else np.nan
            for p, t in zip(track, truth, strict=True)
        ]
    )


def test_stray_words_do_not_start_a_track_far_away():
    """ "24" and "COFFEE" (a sale poster, a cup) match an ATM and a coffee bar 300 m away, one
    word of each name. The default start waits for a confident answer on two texts read in
    full; the stops before it are walked back and weighed by what they read. The first
    version's rule (two distinct texts) started 300 m off; its recovery share found the walker
    again two stops later, but the forward answer was "ok" 300 m off meanwhile."""
    far = [("Geldautomat 24 h", (300.0, 20.0), 180.0), ("Coffee Bar", (310.0, 0.0), 270.0)]
    m = _map([*_SQUARE, *far])
    rng = np.random.default_rng(5)

    def read(k: int) -> list:
        if k < 3:
            return [("24", float(rng.uniform(0, 360))), ("COFFEE", float(rng.uniform(0, 360)))]
        return [k % 3] if k % 2 else [k % 3, (k + 1) % 3]

    doc, truth = _walk_reading(m, read, rng)
    cfg = TrackConfig(n_particles=1500, use_gps=False)
    tr = track_signs(doc, m, cfg, 2)
    assert all(p.ok for p in tr.poses)
    assert np.max(_err(tr.poses, truth)) < 3.0
    assert [p.reason for p in tr.filtered[:4]] == ["no confident start yet"] * 4
    assert tr.filtered[4].update == "init"
    old = track_signs(doc, m, cfg.replace(init_rule="texts", smooth=False), 2)
    e = _err(old.poses, truth)
    starts = [k for k, p in enumerate(old.poses) if p.update == "init"]
    assert starts and starts[0] < 3  # on the strays
    assert any(p.ok and d > 250 for p, d in zip(old.poses, e, strict=True))  # "ok", 300 m off
    assert np.max(e[6:]) < 4.0  # found again by the re-drawn share


def _twins(unique: bool):
    rows = [*_SQUARE, *((n, (x + 300.0, y), f) for n, (x, y), f in _SQUARE)]
    return _map([*rows, ("Apotheke am Markt", (0.0, -25.0), 0.0)] if unique else rows)


def test_two_identical_places_are_ambiguous_never_ok():
    """Two copies of the square 300 m apart and a walker reading only their signs: no pose
    can be told apart, so none is "ok": before a start each pose is the single-pose answer,
    "ambiguous"; with the first version's start rule the belief holds both places and every
    pose says "ambiguous" with a radius reaching the other place."""
    m = _twins(unique=True)
    doc, _ = _walk_reading(m, lambda k: [0, 1], np.random.default_rng(3))
    tr = track_signs(doc, m, TrackConfig(n_particles=1500, use_gps=False), 2)
    assert not any(p.ok for p in tr.poses)
    assert {p.status for p in tr.poses} == {"ambiguous"}
    split = track_signs(doc, m, TrackConfig(n_particles=1500, use_gps=False, init_rule="texts"), 2)
    assert {p.status for p in split.poses} == {"ambiguous"}
    assert {p.reason for p in split.poses} == {"two places explain the walk"}
    assert min(p.radius_m for p in split.poses) > 250


def test_one_unique_sign_places_the_whole_walk():
    """The same walk, but from stop 8 on the walker also reads a shop only one copy has: the
    track starts there and the smoother places every stop, the eight ambiguous ones too."""
    m = _twins(unique=True)
    doc, truth = _walk_reading(
        m, lambda k: [0, 1, 6] if k >= 8 else [0, 1], np.random.default_rng(3)
    )
    tr = track_signs(doc, m, TrackConfig(n_particles=1500, use_gps=False), 2)
    assert [p.status for p in tr.filtered[:8]] == ["ambiguous"] * 8
    assert tr.filtered[8].update == "init"
    assert all(p.ok for p in tr.poses)
    assert np.max(_err(tr.poses, truth)) < 3.0


def test_split_belief():
    x = np.array([[0.0, 0.0], [2.0, 0.0], [300.0, 0.0], [302.0, 0.0]])
    cfg = TrackConfig()
    centre = np.array([1.0, 0.0])
    assert split_belief(x, np.array([0.3, 0.3, 0.2, 0.2]), centre, 0.6, cfg)
    assert not split_belief(x, np.array([0.4, 0.4, 0.1, 0.1]), centre, 0.8, cfg)
    off = cfg.replace(sign=cfg.sign.replace(flag_ambiguous=False))
    assert not split_belief(x, np.full(4, 0.25), centre, 0.5, off)
