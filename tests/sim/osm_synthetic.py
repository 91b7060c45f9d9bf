"""A small OSM XML extract made by code, for the independent protocol's tests.

Local metres (x east, y north) around ``FRAME``; one east-west street ``Hauptstraße`` (y = 0,
x -100..100), a side street ``Nebenstraße`` (x = 60, y -5..-60), and:

* ``Cafe Java``: a shop node inside the building ``(-50..-30, 8..20)`` (seen through its own
  footprint only),
* ``Bakery Sun``: a shop node inside the building ``(0..20, 8..22)``,
* ``Hidden Bar``: an amenity node behind that building at ``(10, 26)``: every sight line from
  the street crosses the building,
* ``Far Away``: a shop node 60 m north of the street: never within 40 m,
* ``Optik Klar``: a shop node on the open south side at ``(-10, -9)``,
* ``Bank Eck``: an amenity area (not a building) ``(-80..-70, 8..14)``,
* an unnamed shop node at ``(30, -9)``,
* a building across the street at ``(88..96, -4..4)`` (no walker may stand in it).
"""

from __future__ import annotations

from pathlib import Path

from geosense.geo import LocalFrame

FRAME = LocalFrame(48.137, 11.575)
BUILDINGS = {
    "blocker": (0.0, 8.0, 20.0, 22.0),
    "cafe_house": (-50.0, 8.0, -30.0, 20.0),
    "over_street": (88.0, -4.0, 96.0, 4.0),
}
NODES = {
    "Cafe Java": ((-40.0, 12.0), "shop", "coffee"),
    "Bakery Sun": ((10.0, 9.0), "shop", "bakery"),
    "Hidden Bar": ((10.0, 26.0), "amenity", "bar"),
    "Far Away": ((0.0, 60.0), "shop", "books"),
    "Optik Klar": ((-10.0, -9.0), "shop", "optician"),
    "": ((30.0, -9.0), "shop", "kiosk"),
}
BANK = (-80.0, 8.0, -70.0, 14.0)


class _Writer:
    def __init__(self) -> None:
        self.nodes: list[str] = []
        self.ways: list[str] = []
        self.next_id = 1

    def node(self, x: float, y: float, tags: dict[str, str] | None = None) -> int:
        lat, lon = FRAME.to_latlon(x, y)
        nid = self.next_id
        self.next_id += 1
        body = "".join(f'<tag k="{k}" v="{v}"/>' for k, v in (tags or {}).items())
        self.nodes.append(
            f'<node id="{nid}" version="1" lat="{float(lat):.8f}" lon="{float(lon):.8f}">'
            f"{body}</node>"
        )
        return nid

    def way(self, refs: list[int], tags: dict[str, str]) -> int:
        wid = 1000 + len(self.ways)
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        body = "".join(f'<tag k="{k}" v="{v}"/>' for k, v in tags.items())
        self.ways.append(f'<way id="{wid}" version="1">{nds}{body}</way>')
        return wid

    def box(self, x0: float, y0: float, x1: float, y1: float, tags: dict[str, str]) -> int:
        ids = [self.node(x0, y0), self.node(x1, y0), self.node(x1, y1), self.node(x0, y1)]
        return self.way([*ids, ids[0]], tags)

    def line(self, pts: list[tuple[float, float]], tags: dict[str, str]) -> int:
        return self.way([self.node(x, y) for x, y in pts], tags)

    def xml(self) -> str:
        return (
            '<?xml version="1.0" encoding="UTF-8"?>\n'
            '<osm version="0.6" generator="geosense-test">\n'
            + "\n".join(self.nodes + self.ways)
            + "\n</osm>\n"
        )


def write_extract(path: Path) -> Path:
    """Write the extract described in the module docstring to ``path`` (``.osm``)."""
    w = _Writer()
    w.line(
        [(-100.0, 0.0), (0.0, 0.0), (100.0, 0.0)], {"highway": "residential", "name": "Hauptstraße"}
    )
    w.line([(60.0, -5.0), (60.0, -60.0)], {"highway": "residential", "name": "Nebenstraße"})
    for x0, y0, x1, y1 in BUILDINGS.values():
        w.box(x0, y0, x1, y1, {"building": "yes"})
    for name, ((x, y), key, value) in NODES.items():
        tags = {key: value, **({"name": name} if name else {})}
        w.node(x, y, tags)
    w.box(*BANK, {"amenity": "bank", "name": "Bank Eck"})
    path.write_text(w.xml(), encoding="utf-8")
    return path
