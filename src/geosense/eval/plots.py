"""Paper-style figures, drawn with matplotlib's Agg backend (no display, no web tiles).

* :func:`plot_cdf`: cumulative error plot (paper 1, Fig. 4: geosense vs GPS vs ground-truth text);
* :func:`plot_histogram`: error histogram (paper 1, Figs. 5-6);
* :func:`plot_sign_pose`: bird's-eye map of one pose from the map's own streets and buildings,
  truth, estimate, lines to the observed landmarks, photo thumbnails with the read words boxed
  (paper 1, Figs. 1-3);
* :func:`plot_photo_errors`: error distributions of the geo-context (AMIGO, Fig. 4);
* :func:`plot_photo_view`: bird's-eye view of one query: circle at the user, heading arrow, pin
  at the scene, the reference photos (AMIGO, Fig. 3).

Every function writes one PNG atomically and returns its path. Figures are built with
``matplotlib.figure.Figure`` directly (no pyplot global state), so they are thread safe.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geosense.atomic import write_bytes
from geosense.eval import metrics

COLORS = {
    "geosense": "#d62728",  # red, as the paper's full pipeline
    "ground-truth text": "#1f77b4",  # blue, the paper's manual labelling baseline
    "GPS": "#7f7f7f",
    "truth": "#2ca02c",
    "estimate": "#1f3fb4",
}
DPI = 100


def _figure(w: float, h: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | Path) -> Path:
    import warnings

    buf = io.BytesIO()
    with warnings.catch_warnings():  # sign names in scripts the bundled fonts lack (CJK)
        warnings.filterwarnings("ignore", message="Glyph .* missing from font")
        fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return write_bytes(path, buf.getvalue())


def _color(label: str, i: int) -> str:
    for k, c in COLORS.items():
        if label.lower().startswith(k.lower()):
            return c
    return f"C{i}"


# ------------------------------------------------------------------------- distributions
def plot_cdf(
    curves: Mapping[str, Sequence[float] | NDArray[np.float64]],
    path: str | Path,
    *,
    title: str = "Cumulative error",
    xmax_m: float | None = None,
) -> Path:
    """Cumulative error plot: x distance to truth (m), y % of poses with error <= x.

    ``curves`` maps a label to its ``(N,)`` errors in metres, ``NaN`` for a failed pose (the
    curve then tops out below 100%).
    """
    fig = _figure(6.4, 4.2)
    ax = fig.add_subplot()
    finite = [np.asarray(v, float)[np.isfinite(np.asarray(v, float))] for v in curves.values()]
    top = max((float(f.max()) for f in finite if f.size), default=1.0)
    xmax = xmax_m or max(top * 1.05, 1.0)
    for i, (label, errs) in enumerate(curves.items()):
        x, y = metrics.cdf(errs)
        xs = np.concatenate([[0.0], x, [xmax]])
        ys = np.concatenate([[0.0], y, [y[-1] if y.size else 0.0]]) * 100
        mean = metrics.summarize(errs).mean
        lab = f"{label} (mean {mean:.1f} m)" if np.isfinite(mean) else f"{label} (no result)"
        ax.step(xs, ys, where="post", color=_color(label, i), lw=2, label=lab)
    ax.set_xlim(0, xmax)
    ax.set_ylim(0, 101)
    ax.set_xlabel("distance from ground-truth position [m]")
    ax.set_ylabel("% of poses with error <= x")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(title)
    return _save(fig, path)


def plot_histogram(
    curves: Mapping[str, Sequence[float] | NDArray[np.float64]],
    path: str | Path,
    *,
    title: str = "Error histogram",
    bin_m: float = 5.0,
    unit: str = "m",
) -> Path:
    """Side-by-side histogram of errors per label (% of each label's located entries)."""
    fig = _figure(6.4, 4.2)
    ax = fig.add_subplot()
    arrs = [np.asarray(v, float) for v in curves.values()]
    fin = [a[np.isfinite(a)] for a in arrs]
    top = max((float(f.max()) for f in fin if f.size), default=bin_m)
    edges = np.arange(0.0, top + bin_m, bin_m)
    if edges.size < 2:
        edges = np.array([0.0, bin_m])
    k = max(len(arrs), 1)
    width = bin_m / (k + 1)
    for i, (label, f) in enumerate(zip(curves, fin, strict=True)):
        h, _ = np.histogram(f, bins=edges)
        pct = 100 * h / max(f.size, 1)
        mean = float(f.mean()) if f.size else float("nan")
        ax.bar(
            edges[:-1] + (i + 0.5) * width,
            pct,
            width=width,
            align="edge",
            color=_color(label, i),
            label=f"{label} (mean {mean:.1f} {unit}, n={f.size})",
        )
    ax.set_xlabel(f"error [{unit}]")
    ax.set_ylabel("% of located entries")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(loc="upper right")
    ax.set_title(title)
    return _save(fig, path)


def plot_photo_errors(per_query: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """AMIGO Fig. 4: distributions of user, scene, distance and viewing-angle errors, GPS beside."""
    panels = [
        ("user location", "user_error_m", "m", 5.0),
        ("scene location", "scene_error_m", "m", 5.0),
        ("user-scene distance", "distance_error_m", "m", 2.0),
        ("viewing angle", "heading_error_deg", "deg", 5.0),
    ]
    fig = _figure(10, 7)
    located = [r for r in per_query if r.get("user_error_m") is not None]
    gps = np.asarray([r["gps_error_m"] for r in located if r.get("gps_error_m") is not None], float)
    for i, (title, key, unit, bw) in enumerate(panels):
        ax = fig.add_subplot(2, 2, i + 1)
        e = np.asarray([r[key] for r in located if r.get(key) is not None], float)
        series = [("geosense", e)] + ([("GPS sensor", gps)] if key == "user_error_m" else [])
        top = max([float(s.max()) for _, s in series if s.size] + [bw])
        edges = np.arange(0.0, top + bw, bw)
        for j, (lab, s) in enumerate(series):
            if s.size:
                ax.hist(
                    s,
                    bins=edges,
                    color=_color(lab, j),
                    alpha=0.75 if j == 0 else 0.45,
                    weights=np.full(s.size, 100.0 / s.size),
                    label=f"{lab}: mean {s.mean():.1f} {unit}",
                )
        ax.set_title(f"{title} error")
        ax.set_xlabel(f"error [{unit}]")
        ax.set_ylabel("% of located queries")
        ax.grid(alpha=0.3)
        if e.size:
            ax.legend(loc="upper right", fontsize=8)
        else:
            ax.text(0.5, 0.5, "no located query", ha="center", transform=ax.transAxes)
    fig.suptitle(f"Error distribution of the estimated geo-context ({len(located)} located)")
    return _save(fig, path)


# ----------------------------------------------------------------------------- map drawing
def draw_map(ax: Any, lmap: Any, center: NDArray[np.float64], half_m: float) -> None:
    """Buildings (grey) and streets (white on light background) of ``lmap`` around ``center``
    (local metres), clipped to a square of half-size ``half_m``."""
    from matplotlib.collections import PolyCollection

    lo, hi = center - half_m, center + half_m

    def inside(a: NDArray[np.float64]) -> bool:
        return bool(
            a.size
            and a[:, 0].max() >= lo[0]
            and a[:, 0].min() <= hi[0]
            and a[:, 1].max() >= lo[1]
            and a[:, 1].min() <= hi[1]
        )

    ax.set_facecolor("#f2efe9")
    rings = [r for r in lmap.buildings.rings if inside(r)]
    if rings:
        ax.add_collection(PolyCollection(rings, facecolor="#d9d0c9", edgecolor="#b8aca2", lw=0.5))
    lines, widths = [], []
    for line, w in zip(lmap.streets.lines, lmap.streets.width_m, strict=False):
        if inside(line):
            lines.append(line)
            widths.append(float(w) if np.isfinite(w) else 6.0)
    if lines:
        # streets as their true width: buffer the centre lines in metres
        import shapely

        segs = np.asarray([shapely.LineString(x) for x in lines if len(x) >= 2], dtype=object)
        w = np.asarray([w for x, w in zip(lines, widths, strict=True) if len(x) >= 2])
        geoms = shapely.buffer(segs, w / 2, cap_style="flat")
        polys = []
        for g in geoms:
            for part in getattr(g, "geoms", [g]):
                if not part.is_empty:
                    polys.append(np.asarray(part.exterior.coords))
        ax.add_collection(PolyCollection(polys, facecolor="#ffffff", edgecolor="none",
                                         lw=0.4, zorder=1))  # fmt: skip
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")


def _thumbnail(
    path: Path, boxes: Sequence[tuple[Sequence[float], str]], max_w: int = 360
) -> tuple[NDArray[np.uint8], float] | None:
    from PIL import Image

    try:
        with Image.open(path) as im:
            im = im.convert("RGB")
            s = min(1.0, max_w / im.width)
            im = im.resize((max(1, round(im.width * s)), max(1, round(im.height * s))))
            return np.asarray(im), s
    except (OSError, ValueError):
        return None


def _show_thumbs(
    fig: Any, gs: Any, items: Sequence[tuple[Path, list[tuple[Any, str]], str]]
) -> None:
    from matplotlib.patches import Rectangle

    for k, (p, boxes, caption) in enumerate(items):
        ax = fig.add_subplot(gs[k])
        ax.set_axis_off()
        th = _thumbnail(p, boxes)
        if th is None:
            ax.text(
                0.5, 0.5, f"missing\n{p.name}", ha="center", va="center", transform=ax.transAxes
            )
            continue
        img, s = th
        ax.imshow(img)
        for box, text in boxes:
            if box is None or len(box) != 4:
                continue
            x0, y0, x1, y1 = (float(v) * s for v in box)
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="red", lw=1.5))
            ax.text(x0, y0 - 2, text, color="red", fontsize=6, va="bottom", clip_on=True)
        ax.set_title(caption, fontsize=8)


def plot_sign_pose(
    lmap: Any,
    pose: Mapping[str, Any],
    rec: Mapping[str, Any],
    dataset_root: Path,
    path: str | Path,
    *,
    max_photos: int = 4,
) -> Path:
    """Bird's-eye map of one pose (paper 1, Figs. 1-3) with its photos below.

    Green star: ground truth; blue star: estimate (with its radius); grey x: GPS; red lines from
    the estimate to the landmarks it associated; dotted green lines from the truth to the
    landmarks truly visible. Photo thumbnails show the read words boxed in red.
    """
    frame = lmap.frame
    truth = np.array(frame.to_xy(rec["true_lat"], rec["true_lon"]), float)
    pts = [truth]
    est = None
    if rec.get("lat") is not None:
        est = np.array(frame.to_xy(rec["lat"], rec["lon"]), float)
        pts.append(est)
    gps = None
    if rec.get("gps_lat") is not None:
        gps = np.array(frame.to_xy(rec["gps_lat"], rec["gps_lon"]), float)
    id_to_i = {str(i): k for k, i in enumerate(lmap.ids)}
    used = [id_to_i[i] for i in rec.get("used_landmarks", []) if i in id_to_i]
    vis = [id_to_i[i] for i in rec.get("visible_landmarks", []) if i in id_to_i]
    for k in used + vis:
        pts.append(lmap.xy[k])
    if gps is not None and np.hypot(*(gps - truth)) < 150:
        pts.append(gps)
    allp = np.vstack(pts)
    center = (allp.min(0) + allp.max(0)) / 2
    half = max(float(np.max(allp.max(0) - allp.min(0))) / 2 + 25.0, 50.0)

    photos = list(pose.get("photos", []))[:max_photos]
    fig = _figure(10, 10.5 if photos else 8)
    gs = fig.add_gridspec(
        2 if photos else 1, max(len(photos), 1), height_ratios=[3.2, 1] if photos else [1]
    )
    ax = fig.add_subplot(gs[0, :])
    draw_map(ax, lmap, center, half)
    for k in vis:
        ax.plot(*np.stack([truth, lmap.xy[k]]).T, ":", color=COLORS["truth"], lw=1.2, zorder=3)
    if est is not None:
        for k in used:
            ax.plot(*np.stack([est, lmap.xy[k]]).T, "-", color="#d62728", lw=1.2, zorder=3)
    groups: dict[tuple[int, int], list[int]] = {}  # one label per 4 m cell (POIs of one house)
    for k in sorted(set(used + vis)):
        ax.plot(*lmap.xy[k], "o", ms=5, color="#444", zorder=4)
        cell = (int(lmap.xy[k][0] // 4.0), int(lmap.xy[k][1] // 4.0))
        groups.setdefault(cell, []).append(k)
    for ks in groups.values():
        label = str(lmap.names[ks[0]])[:24] + (f" (+{len(ks) - 1})" if len(ks) > 1 else "")
        ax.annotate(label, lmap.xy[ks[0]], fontsize=7, xytext=(3, 3),
                    textcoords="offset points", zorder=5)  # fmt: skip
    ax.plot(*truth, "*", ms=18, color=COLORS["truth"], mec="k", zorder=6, label="ground truth")
    if est is not None:
        ax.plot(
            *est,
            "*",
            ms=18,
            color=COLORS["estimate"],
            mec="k",
            zorder=6,
            label=f"estimate (error {rec['error_m']:.1f} m)",
        )
        r = rec.get("radius_m")
        if r:
            from matplotlib.patches import Circle

            ax.add_patch(
                Circle(est, float(r), fill=False, ec=COLORS["estimate"], ls="--", zorder=5)
            )
    if gps is not None:
        ax.plot(
            *gps,
            "X",
            ms=10,
            color=COLORS["GPS"],
            mec="k",
            zorder=6,
            label=f"phone GPS (error {rec['gps_error_m']:.1f} m)",
        )
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"pose {rec['pose_id']}: {rec['status']}")
    if photos:
        words = rec.get("words") or []
        items = []
        for j, ph in enumerate(photos):
            boxes = [(w.get("box"), w.get("text", "")) for w in words if w.get("image") == j]
            items.append(
                (
                    dataset_root / ph.get("image", ""),
                    boxes,
                    f"heading {float(ph['heading_deg']):.0f} deg",
                )
            )
        _show_thumbs(fig, gs[1, :].subgridspec(1, len(photos)), items)
    return _save(fig, path)


def plot_photo_view(
    rec: Mapping[str, Any],
    dataset_root: Path,
    path: str | Path,
    *,
    lmap: Any = None,
    collection: Mapping[str, Mapping[str, Any]] | None = None,
    max_refs: int = 4,
) -> Path:
    """AMIGO Fig. 3: circle at the estimated user, arrow for the viewing angle, pin at the scene,
    the truth in green, the reference photos used (positions and thumbnails below)."""
    from matplotlib.patches import Circle, FancyArrow

    from geosense.geo import LocalFrame, unit_vector

    frame = lmap.frame if lmap is not None else LocalFrame(rec["true_lat"], rec["true_lon"])
    truth = np.array(frame.to_xy(rec["true_lat"], rec["true_lon"]), float)
    user = np.array(frame.to_xy(rec["lat"], rec["lon"]), float)
    scene = None
    if rec.get("scene") and rec["scene"].get("lat") is not None:
        scene = np.array(frame.to_xy(rec["scene"]["lat"], rec["scene"]["lon"]), float)
    tscene = None
    ts = rec.get("true_scene")
    if ts and ts.get("lat") is not None:
        tscene = np.array(frame.to_xy(ts["lat"], ts["lon"]), float)
    refs = [r["name"] for r in rec.get("references") or []]
    ref_xy = []
    for r in rec.get("references") or []:
        c = r if r.get("lat") is not None else (collection or {}).get(r["name"])
        if c and c.get("lat") is not None:
            ref_xy.append(np.array(frame.to_xy(c["lat"], c["lon"]), float))
    gps = None
    if rec.get("gps"):
        gps = np.array(frame.to_xy(rec["gps"]["lat"], rec["gps"]["lon"]), float)
    near_gps = [gps] if gps is not None and np.hypot(*(gps - truth)) < 150 else []
    pts = [p for p in (truth, user, scene, tscene) if p is not None] + ref_xy + near_gps
    allp = np.vstack(pts)
    center = (allp.min(0) + allp.max(0)) / 2
    half = max(float(np.max(allp.max(0) - allp.min(0))) / 2 + 20.0, 40.0)

    shown = refs[:max_refs]
    n_thumb = 1 + len(shown)
    fig = _figure(10, 10.5)
    gs = fig.add_gridspec(2, n_thumb, height_ratios=[3.2, 1])
    ax = fig.add_subplot(gs[0, :])
    if lmap is not None:
        draw_map(ax, lmap, center, half)
    else:
        ax.set_xlim(center[0] - half, center[0] + half)
        ax.set_ylim(center[1] - half, center[1] + half)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
    if ref_xy:
        r = np.vstack(ref_xy)
        ax.plot(r[:, 0], r[:, 1], "s", ms=5, color="#8c564b", label="reference photos", zorder=3)
    L = 0.25 * half
    if rec.get("heading_deg") is not None:
        d = unit_vector(rec["heading_deg"]) * L
        ax.add_patch(FancyArrow(*user, *d, width=0.01 * half, color="#d62728", zorder=5))
    td = unit_vector(rec["true_heading_deg"]) * L
    ax.add_patch(
        FancyArrow(*truth, *td, width=0.006 * half, color=COLORS["truth"], zorder=4, alpha=0.7)
    )
    ax.add_patch(Circle(user, 0.03 * half, fill=False, ec="#d62728", lw=2.5, zorder=6))
    ax.plot(
        [],
        [],
        "o",
        mfc="none",
        mec="#d62728",
        mew=2,
        label=f"user (error {rec['user_error_m']:.1f} m)",
    )
    ax.plot(*truth, "o", ms=8, color=COLORS["truth"], mec="k", zorder=6, label="true user")
    if scene is not None:
        ax.plot(*scene, "v", ms=14, color="#ff7f0e", mec="k", zorder=7, label="scene (pin)")
        ax.plot([scene[0], scene[0]], [scene[1], scene[1] + 0.04 * half], "-", color="k", zorder=6)
    if tscene is not None:
        ax.plot(*tscene, "v", ms=10, color=COLORS["truth"], mec="k", zorder=6, label="true scene")
    if rec.get("gps"):
        g = np.array(frame.to_xy(rec["gps"]["lat"], rec["gps"]["lon"]), float)
        ax.plot(
            *g,
            "X",
            ms=10,
            color=COLORS["GPS"],
            mec="k",
            zorder=6,
            label=f"phone GPS (error {rec['gps_error_m']:.1f} m)",
        )
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"{rec['name']}: heading error {_fmt(rec.get('heading_error_deg'))} deg")
    items = [(dataset_root / rec["name"], [], "query")]
    items += [(_ref_path(dataset_root, n), [], "reference") for n in shown]
    _show_thumbs(fig, gs[1, :].subgridspec(1, n_thumb), items)
    return _save(fig, path)


def _fmt(v: Any) -> str:
    return "-" if v is None else f"{float(v):.1f}"


def _ref_path(root: Path, name: str) -> Path:
    for p in (root / name, root / "collection" / name):
        if p.is_file():
            return p
    return root / "collection" / Path(name).name
