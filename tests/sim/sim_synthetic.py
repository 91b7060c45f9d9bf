"""Small hand-made maps for the simulator tests (imported by tests/sim/test_sim_*.py)."""

from __future__ import annotations

import numpy as np

from geosense.geo import LocalFrame
from geosense.maps import Buildings, LandmarkMap, Streets, _obj

FRAME = LocalFrame(48.137, 11.575)
NAMES = ["Cafe Java", "Bakery Sun", "Hotel Post", "Apotheke Mitte", "Kino Royal", "Buchladen",
         "Pizza Roma", "Sport Huber", "Blumen Eck", "Optik Klar"]  # fmt: skip


def box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]], float)


def street_map(n_per_side: int = 5, with_south: bool = True) -> LandmarkMap:
    """An east-west street (y=0, 10 m wide) lined by 20 m buildings, one shop each."""
    rings, ids, names, xy, facing = [], [], [], [], []
    for i in range(n_per_side):
        x0 = -50 + 20 * i
        rings.append(box(x0 + 0.5, 8, x0 + 19.5, 20))
        ids.append(f"node/{100 + i}")
        names.append(NAMES[i % len(NAMES)])
        xy.append([x0 + 10, 9.0])
        facing.append(180.0)
        if with_south:
            rings.append(box(x0 + 0.5, -20, x0 + 19.5, -8))
            ids.append(f"node/{200 + i}")
            names.append(NAMES[(i + 5) % len(NAMES)])
            xy.append([x0 + 10, -9.0])
            facing.append(0.0)
    nb = len(rings)
    b = Buildings(
        _obj([f"way/{i}" for i in range(nb)]),
        rings,
        np.r_[[15.0], np.full(nb - 1, np.nan)],
        np.r_[[np.nan, 4.0], np.full(nb - 2, np.nan)],
    )
    st = Streets(
        _obj(["way/900"]),
        _obj(["Hauptstraße"]),
        _obj(["residential"]),
        np.array([10.0]),
        [np.array([[-60.0, 0.0], [60.0, 0.0]])],
    )
    return LandmarkMap.from_arrays(
        frame=FRAME,
        ids=ids,
        names=names,
        xy=np.array(xy),
        facing_deg=np.array(facing),
        range_m=np.full(len(ids), 40.0),
        streets=st,
        buildings=b,
        meta={"source_sha256": "0" * 64},
    )


def single_building_map(occluder: bool = False) -> LandmarkMap:
    """One building north of the origin (south wall at y=20) with one sign; optionally a low
    occluding block between the origin and the sign."""
    rings = [box(-10, 20, 10, 30)]
    if occluder:
        rings.append(box(-3, 8, 3, 12))
    nb = len(rings)
    b = Buildings(
        _obj([f"way/{i}" for i in range(nb)]), rings, np.full(nb, 12.0), np.full(nb, np.nan)
    )
    st = Streets(
        _obj(["way/900"]),
        _obj(["Teststraße"]),
        _obj(["footway"]),
        np.array([3.0]),
        [np.array([[-30.0, 15.0], [30.0, 15.0]])],
    )
    return LandmarkMap.from_arrays(
        frame=FRAME,
        ids=["node/1"],
        names=["Cafe Java"],
        xy=np.array([[0.0, 21.0]]),
        facing_deg=np.array([180.0]),
        range_m=np.array([40.0]),
        streets=st,
        buildings=b,
        meta={"source_sha256": "1" * 64},
    )


def grid_map(blocks: int = 3, block_m: float = 100.0) -> LandmarkMap:
    """A grid of ``blocks x blocks`` city blocks between streets every ``block_m`` metres
    (junctions share their vertices), four shops per block, one on each side."""
    lo, hi = 0.0, blocks * block_m
    ticks = np.arange(blocks + 1) * block_m
    lines = [np.array([[lo, y]] + [[x, y] for x in ticks[1:-1]] + [[hi, y]]) for y in ticks]
    lines += [np.array([[x, lo]] + [[x, y] for y in ticks[1:-1]] + [[x, hi]]) for x in ticks]
    rings, ids, names, xy, facing = [], [], [], [], []
    k = 0
    for i in range(blocks):
        for j in range(blocks):
            x0, y0 = ticks[i] + 9, ticks[j] + 9
            x1, y1 = ticks[i + 1] - 9, ticks[j + 1] - 9
            rings.append(box(x0, y0, x1, y1))
            mx, my = (x0 + x1) / 2, (y0 + y1) / 2
            for (px, py), f in (((mx, y0 + 1), 180.0), ((mx, y1 - 1), 0.0),
                                ((x0 + 1, my), 270.0), ((x1 - 1, my), 90.0)):  # fmt: skip
                ids.append(f"node/{500 + k}")
                names.append(f"{NAMES[k % len(NAMES)]} {k}")
                xy.append([px, py])
                facing.append(f)
                k += 1
    nb = len(rings)
    b = Buildings(
        _obj([f"way/{i}" for i in range(nb)]), rings, np.full(nb, 14.0), np.full(nb, np.nan)
    )
    st = Streets(
        _obj([f"way/{800 + s}" for s in range(len(lines))]),
        _obj([f"Gasse {s}" for s in range(len(lines))]),
        _obj(["residential"] * len(lines)),
        np.full(len(lines), 8.0),
        lines,
    )
    return LandmarkMap.from_arrays(
        frame=FRAME, ids=ids, names=names, xy=np.array(xy), facing_deg=np.array(facing),
        range_m=np.full(len(ids), 40.0), streets=st, buildings=b,
        meta={"source_sha256": "2" * 64},
    )  # fmt: skip
