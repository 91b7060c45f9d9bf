"""Pinhole camera renderer: a vectorized 2.5-D ray caster over vertical walls.

An *upright* camera (no pitch, no roll) sees every wall as a vertical band per image column,
so rendering is separable: per column, intersect the column's horizontal ray with the candidate
walls (numpy, ``(walls, columns)``), keep the ``LAYERS`` nearest hits (a taller building behind a
low one still shows above it), then per pixel look the wall texture up with ``cv2.remap``
(perspective-correct: texture coordinates are computed per pixel from the hit geometry, mip
levels by distance). Ground pixels are intersected with the ground plane (road mask + wrapping
tiles), the rest is sky. Pitch and roll are a pure camera rotation, i.e. a homography
``K R K0^-1``, applied with ``cv2.warpPerspective`` to an upright canvas rendered a little wider:
the result is an exact pinhole image.

Prisms span ``base_m`` to ``height_m`` (``base_m`` > 0 only for blade sign boards, which hide
nothing below them). Camera frame: x right, y down, z forward. World: x east, y north, z up
(metres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError
from geosense.geo import bearing_deg
from geosense.sim import textures
from geosense.sim.world import World, intersect

LAYERS = 3
"""Wall hits kept per image column."""
GROUND_SCALE = 2
"""The ground is rendered at 1/GROUND_SCALE resolution and upsampled (it is blurry anyway)."""
MAX_RANGE_M = 250.0
POLE_RANGE_M = 60.0
"""Posts farther than this are not drawn (thinner than ~3 px at 1024 px / 65 deg)."""
"""Walls and ground farther than this are not drawn (haze)."""
SKY_TOP = np.array([95, 140, 205], np.float32)
SKY_HORIZON = np.array([200, 215, 230], np.float32)


@dataclass(frozen=True)
class Camera:
    """A pinhole camera at ``(x_m, y_m)`` (local frame), ``height_m`` above the ground.

    ``heading_deg`` compass direction of the optical axis; ``pitch_deg`` up-positive;
    ``roll_deg`` clockwise-positive as seen from behind the camera.
    """

    x_m: float
    y_m: float
    heading_deg: float
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    hfov_deg: float = 65.0
    width: int = 1024
    height: int = 768
    height_m: float = 1.6

    def __post_init__(self) -> None:
        if not (1.0 <= self.hfov_deg <= 150.0):
            raise InputError(f"hfov_deg must be in [1, 150], got {self.hfov_deg}")
        if self.width < 8 or self.height < 8:
            raise InputError(f"image size too small: {self.width}x{self.height}")
        if not all(
            map(
                math.isfinite,
                (
                    self.x_m,
                    self.y_m,
                    self.heading_deg,
                    self.pitch_deg,
                    self.roll_deg,
                    self.height_m,
                ),
            )
        ):
            raise InputError("camera pose must be finite")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels."""
        return self.width / 2 / math.tan(math.radians(self.hfov_deg) / 2)

    def K(self) -> NDArray[np.float64]:
        """3x3 intrinsics (principal point at the image centre)."""
        f = self.focal_px
        return np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1.0]])

    def R0(self) -> NDArray[np.float64]:
        """World -> upright camera rotation (rows: right, down, forward)."""
        h = math.radians(self.heading_deg)
        fwd = [math.sin(h), math.cos(h), 0.0]
        right = [math.cos(h), -math.sin(h), 0.0]
        return np.array([right, [0.0, 0.0, -1.0], fwd])

    def R_rel(self) -> NDArray[np.float64]:
        """Upright camera -> this camera (pitch about x, then roll about z)."""
        p, r = math.radians(-self.pitch_deg), math.radians(self.roll_deg)
        rx = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
        rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
        return rz @ rx

    def project(self, pts: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World points ``(N, 3)`` -> ``(pixels (N, 2), depth (N,))`` (depth <= 0: behind)."""
        c = np.array([self.x_m, self.y_m, self.height_m])
        pc = (self.R_rel() @ self.R0() @ (np.asarray(pts, np.float64) - c).T).T
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (self.K() @ pc.T).T[:, :2] / z[:, None]
        return uv, z


@dataclass(frozen=True)
class VisibleText:
    """A decal seen in a frame (ground truth)."""

    decal: int
    landmark_id: str | None
    text: str
    kind: str
    true_bearing_deg: float
    distance_m: float
    box: tuple[int, int, int, int]
    visible_fraction: float
    letter_px: float


@dataclass
class Frame:
    """A rendered frame: clean RGB image, per-pixel decal ids, visible texts."""

    image: NDArray[np.uint8]
    decal_ids: NDArray[np.int32]
    visible: list[VisibleText] = field(default_factory=list)


@dataclass(frozen=True)
class RenderConfig:
    """Renderer switches.

    ``min_visible_fraction``: share of a decal's projected area that must be unoccluded and in
    the frame for it to count as visible [0.5]; ``min_letter_px``: smallest letter height in
    pixels that counts [4.0]; ``draw_decals``: render signs at all [True].
    """

    min_visible_fraction: float = 0.5
    min_letter_px: float = 4.0
    draw_decals: bool = True


def render(world: World, cam: Camera, config: RenderConfig | None = None) -> Frame:
    """Render ``cam``'s view of ``world``: ``Frame`` with the clean image and ground truth."""
    cfg = config or RenderConfig()
    f = cam.focal_px
    K = cam.K()
    Rrel = cam.R_rel()
    # upright canvas covering the final image (principal point cx0, cy0)
    if abs(cam.pitch_deg) < 1e-9 and abs(cam.roll_deg) < 1e-9:
        w0, h0, cx0, cy0 = cam.width, cam.height, cam.width / 2, cam.height / 2
        H = None
    else:
        corners = np.array(
            [[0, 0, 1], [cam.width, 0, 1], [0, cam.height, 1], [cam.width, cam.height, 1]],
            np.float64,
        )
        # final pixel -> upright ray: Rrel^T K^-1 p
        rays = (Rrel.T @ np.linalg.inv(K) @ corners.T).T
        up = rays[:, :2] / rays[:, 2:3] * f
        xmin, ymin = np.floor(up.min(0)) - 2
        xmax, ymax = np.ceil(up.max(0)) + 2
        w0, h0 = int(xmax - xmin), int(ymax - ymin)
        cx0, cy0 = -xmin, -ymin
        K0 = np.array([[f, 0, cx0], [0, f, cy0], [0, 0, 1.0]])
        H = K @ Rrel @ np.linalg.inv(K0)
    img, ids = _render_upright(world, cam, w0, h0, cx0, cy0, cfg)
    if H is not None:
        img = cv2.warpPerspective(
            img, H, (cam.width, cam.height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        ids = cv2.warpPerspective(
            ids,
            H,
            (cam.width, cam.height),
            flags=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=-1,
        )
    frame = Frame(image=img, decal_ids=ids)
    frame.visible = _visible(world, cam, ids, cfg)
    return frame


def _render_upright(
    world: World, cam: Camera, w0: int, h0: int, cx0: float, cy0: float, cfg: RenderConfig
) -> tuple[NDArray[np.uint8], NDArray[np.int32]]:
    f = cam.focal_px
    ch = cam.height_m
    c = np.array([cam.x_m, cam.y_m])
    hd = math.radians(cam.heading_deg)
    fwd = np.array([math.sin(hd), math.cos(hd)])
    right = np.array([math.cos(hd), -math.sin(hd)])
    xc = np.arange(w0, dtype=np.float64) + 0.5 - cx0  # (W,)
    yr = np.arange(h0, dtype=np.float32) + 0.5 - np.float32(cy0)  # (H,)
    dirs = fwd[None, :] * f + xc[:, None] * right[None, :]
    dnorm = np.hypot(dirs[:, 0], dirs[:, 1])
    dirs /= dnorm[:, None]
    zfac = f / dnorm  # depth = t * zfac

    # ----- candidate walls: near, facing the camera, inside the horizontal frustum
    cand = world.walls_near(c, MAX_RANGE_M)
    if len(cand):
        rel0, rel1 = world.p0[cand] - c, world.p1[cand] - c
        front = np.sum((c - world.p0[cand]) * world.normal[cand], 1) > 0
        tl = max(abs(xc[0]), abs(xc[-1])) / f + 0.02
        a0, b0 = rel0 @ right, rel0 @ fwd
        a1, b1 = rel1 @ right, rel1 @ fwd
        behind = (b0 < 0.05) & (b1 < 0.05)
        left = (a0 + tl * b0 < 0) & (a1 + tl * b1 < 0)
        rgt = (a0 - tl * b0 > 0) & (a1 - tl * b1 > 0)
        keep = front & ~behind & ~left & ~rgt
        # posts are 0.2 m thin: beyond POLE_RANGE_M they are a pixel or two, skip them
        far = np.minimum(np.hypot(*rel0.T), np.hypot(*rel1.T)) > POLE_RANGE_M
        keep &= ~(far & world.pole[world.building[cand]])
        cand = cand[keep]
    img = np.empty((h0, w0, 3), np.uint8)
    n_sky = int(np.searchsorted(yr, np.float32(0.5), side="right"))  # rows above the horizon
    img[:n_sky] = _sky(yr[:n_sky], f)[:, None, :]  # below it, every pixel is wall or ground
    ids = np.full((h0, w0), -1, np.int32)
    layer = np.full((h0, w0), -1, np.int8)
    if len(cand):
        t, s = intersect(c, dirs, world.p0[cand], world.p1[cand], world.normal[cand])
        k = min(LAYERS, len(cand))
        if len(cand) > k:
            part = np.argpartition(t, k - 1, axis=0)[:k]
        else:
            part = np.broadcast_to(np.arange(len(cand))[:, None], (len(cand), w0))
        tk = np.take_along_axis(t, part, 0)
        order = np.argsort(tk, axis=0)
        part = np.take_along_axis(part, order, 0)
        tk = np.take_along_axis(tk, order, 0)
        sk = np.take_along_axis(s, part, 0)
        hit = np.isfinite(tk) & (tk < MAX_RANGE_M)
        wall_k = np.where(hit, cand[part], -1)  # (k, W)
        wk = np.maximum(wall_k, 0)
        depth_k = np.where(hit, tk * zfac[None, :], 1.0)
        hgt = np.where(hit, world.height_m[world.building[wk]], 0.0)
        base = np.where(hit, world.base_m[world.building[wk]], 0.0)
        ytop = np.where(hit, (ch - hgt) * f / depth_k, np.inf).astype(np.float32)
        ybot = np.where(hit, (ch - base) * f / depth_k, -np.inf).astype(np.float32)
        for j in range(k - 1, -1, -1):
            m = (yr[:, None] >= ytop[j][None, :]) & (yr[:, None] <= ybot[j][None, :])
            layer = np.where(m, np.int8(j), layer)
        cols = Columns(
            wall=wall_k,
            bld=np.where(hit, world.building[wk], -1),
            u=np.where(hit, world.u0[wk] + sk * world.length[wk], 0.0).astype(np.float32),
            depth=depth_k.astype(np.float32),
            ytop=ytop,
            ybot=ybot,
            grounded=base <= 0.0,
        )
        _shade_walls(world, img, layer, cols, yr, cy0, ch, f)
        if cfg.draw_decals and len(world.decals):
            _shade_decals(world, cam, img, ids, layer, cols, yr, cy0, cx0)
    _shade_ground(world, cam, img, layer, xc, yr, fwd, right, c)
    return img, ids


@dataclass(frozen=True)
class Columns:
    """Per (layer, column) hits of the upright camera: all ``(k, W)`` arrays."""

    wall: NDArray[np.intp]
    bld: NDArray[np.intp]
    u: NDArray[np.float32]
    depth: NDArray[np.float32]
    ytop: NDArray[np.float32]
    ybot: NDArray[np.float32]
    grounded: NDArray[np.bool_]
    """The prism stands on the ground (a floating blade board hides nothing below it)."""


def _sky(yr: NDArray[np.float32], f: float) -> NDArray[np.uint8]:
    """Sky colour per canvas row ``(H, 3)`` (gradient by elevation)."""
    elev = np.clip(-yr / f, 0, 1.0)[:, None]  # tan(elevation)
    return (SKY_HORIZON + (SKY_TOP - SKY_HORIZON) * np.sqrt(elev)).astype(np.uint8)


def _level(depth: NDArray[np.float32], ppm: float, f: float, n: int) -> NDArray[np.int8]:
    """Mip level so that one texel covers about one pixel or more."""
    px_per_texel = f / (np.maximum(depth, 1e-3) * ppm)
    lv = np.floor(np.log2(np.maximum(1.0 / px_per_texel, 1.0)))
    return np.clip(lv, 0, n - 1).astype(np.int8)


def _bbox(mask: NDArray[np.bool_]) -> tuple[int, int, int, int] | None:
    rows = np.flatnonzero(mask.any(1))
    if not len(rows):
        return None
    cols = np.flatnonzero(mask.any(0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def _put(dst: NDArray[np.uint8], src: NDArray[np.uint8], mask: NDArray[np.bool_]) -> None:
    """``dst[mask] = src[mask]`` in place (``cv2.copyTo``: ~50x faster than numpy masking)."""
    cv2.copyTo(src, np.ascontiguousarray(mask).view(np.uint8), dst)


def _runs(cols: NDArray[np.intp]) -> list[tuple[int, int]]:
    """Split sorted column indices into contiguous ``[start, stop)`` runs."""
    if not len(cols):
        return []
    brk = np.flatnonzero(np.diff(cols) > 1)
    starts = np.r_[cols[0], cols[brk + 1]]
    stops = np.r_[cols[brk], cols[-1]] + 1
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def _shade_walls(
    world: World,
    img: NDArray[np.uint8],
    layer: NDArray[np.int8],
    cols: Columns,
    yr: NDArray[np.float32],
    cy0: float,
    ch: float,
    f: float,
) -> None:
    """Texture every (layer, wall, mip level) group of columns with one ``cv2.remap``."""
    h0 = img.shape[0]
    k = cols.wall.shape[0]
    for j in range(k):
        wj = cols.wall[j]
        for wl in np.unique(wj[wj >= 0]).tolist():
            mips = world.facade_mips(wl)
            ppm = world.facade_ppm(wl)
            height = np.float32(world.height_m[world.building[wl]])
            u0 = np.float32(world.u0[wl])
            cb = np.flatnonzero(wj == wl)
            lv = _level(cols.depth[j, cb], ppm, f, len(mips))
            for L in np.unique(lv).tolist():
                for c0, c1 in _runs(cb[lv == L]):
                    # visible rows of layer j: from its top down to the top of nearer
                    # layers that stand on the ground
                    bot = cols.ybot[j, c0:c1]
                    if j:
                        near = np.where(cols.grounded[:j, c0:c1], cols.ytop[:j, c0:c1], np.inf)
                        bot = np.minimum(bot, near.min(0))
                    r0 = max(0, int(np.floor(cols.ytop[j, c0:c1].min() + cy0)))
                    r1 = min(h0, int(np.ceil(bot.max() + cy0)) + 1)
                    if r1 <= r0:
                        continue
                    sc = np.float32(ppm / 2**L)
                    u = cols.u[j, c0:c1] - u0
                    d = cols.depth[j, c0:c1]
                    mx = np.broadcast_to(u * sc - 0.5, (r1 - r0, c1 - c0)).astype(np.float32)
                    vv = np.float32(ch) - yr[r0:r1, None] * (d / np.float32(f))[None, :]
                    my = ((height - vv) * sc - 0.5).astype(np.float32)
                    out = cv2.remap(
                        mips[L], mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
                    )
                    m = layer[r0:r1, c0:c1] == j
                    _put(img[r0:r1, c0:c1], out, m)


def _shade_decals(
    world: World,
    cam: Camera,
    img: NDArray[np.uint8],
    ids: NDArray[np.int32],
    layer: NDArray[np.int8],
    cols: Columns,
    yr: NDArray[np.float32],
    cy0: float,
    cx0: float,
) -> None:
    dc = world.decals
    seen = np.unique(cols.wall[cols.wall >= 0])
    sel = np.flatnonzero(np.isin(dc.wall, seen))
    f = cam.focal_px
    ch = np.float32(cam.height_m)
    h0 = img.shape[0]
    for d in sel.tolist():
        wl = dc.wall[d]
        for j in range(cols.wall.shape[0]):
            on = (cols.wall[j] == wl) & (cols.u[j] >= dc.u0[d]) & (cols.u[j] <= dc.u1[d])
            cc = np.flatnonzero(on)
            if not len(cc):
                continue
            c0, c1 = int(cc[0]), int(cc[-1]) + 1
            dep = cols.depth[j, c0:c1]
            ys = np.array([ch - dc.v1[d], ch - dc.v0[d]])[:, None] * f / dep[[0, -1]][None, :]
            r0 = max(0, int(np.floor(ys.min() + cy0)) - 1)
            r1 = min(h0, int(np.ceil(ys.max() + cy0)) + 2)
            if r1 <= r0:
                continue
            u = cols.u[j, c0:c1][None, :]
            v = ch - yr[r0:r1, None] * (dep / np.float32(f))[None, :]
            m = (layer[r0:r1, c0:c1] == j) & on[None, c0:c1]
            m &= (v >= dc.v0[d]) & (v <= dc.v1[d])
            if not m.any():
                continue
            mips = world.decal_mips(d)
            L = int(_level(np.float32(np.median(dep)), textures.DECAL_PPM, f, len(mips)))
            sc = np.float32(textures.DECAL_PPM / 2**L)
            mx = np.broadcast_to((u - np.float32(dc.u0[d])) * sc - 0.5, v.shape).astype(np.float32)
            my = ((np.float32(dc.v1[d]) - v) * sc - 0.5).astype(np.float32)
            out = cv2.remap(mips[L], mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            alpha = out[..., 3:4].astype(np.float32) * (m[..., None] / np.float32(255.0))
            region = img[r0:r1, c0:c1]
            region[:] = (region * (1 - alpha) + out[..., :3] * alpha + 0.5).astype(np.uint8)
            ids[r0:r1, c0:c1][m] = d


def _shade_ground(
    world: World,
    cam: Camera,
    img: NDArray[np.uint8],
    layer: NDArray[np.int8],
    xc: NDArray[np.float64],
    yr: NDArray[np.float32],
    fwd: NDArray[np.float64],
    right: NDArray[np.float64],
    c: NDArray[np.float64],
) -> None:
    """Ground plane, rendered at half resolution (``GROUND_SCALE``) and upsampled."""
    f = cam.focal_px
    rows = np.flatnonzero(yr > 0.5)
    if not len(rows):
        return
    r0 = int(rows[0])
    free = layer[r0:] < 0
    colany = np.flatnonzero(free.any(0))
    if not len(colany):
        return
    c0, c1 = int(colany[0]), int(colany[-1]) + 1
    free = free[:, c0:c1]
    g = GROUND_SCALE
    hh, ww = (free.shape[0] + g - 1) // g, (free.shape[1] + g - 1) // g
    y = (yr[r0] - 0.5 + (np.arange(hh, dtype=np.float32) + 0.5) * g)[:, None]
    depth = np.float32(cam.height_m * f) / y  # (R, 1): depends on the row only
    xs = xc[c0] - 0.5 + (np.arange(ww) + 0.5) * g
    xr = (xs / f).astype(np.float32)[None, :]
    gx = np.float32(c[0]) + depth * (np.float32(fwd[0]) + xr * np.float32(right[0]))
    gy = np.float32(c[1]) + depth * (np.float32(fwd[1]) + xr * np.float32(right[1]))
    road_m, x0, y1, res = world.road_raster()
    road = (
        cv2.remap(
            road_m,
            (gx - np.float32(x0)) / np.float32(res),
            (np.float32(y1) - gy) / np.float32(res),
            cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )
        > 127
    )
    roads, sides = world.ground()
    T = textures.GROUND_TILE_PX
    out = np.empty((*gx.shape, 3), np.uint8)
    lv = _level(depth[:, 0], textures.GROUND_PPM, f, len(roads))
    for L in np.unique(lv).tolist():
        rr_ = np.flatnonzero(lv == L)
        a, b = int(rr_[0]), int(rr_[-1]) + 1
        sc = np.float32(textures.GROUND_PPM / 2**L)
        tl = np.float32(T / 2**L)
        mx = np.mod(gx[a:b] * sc, tl)
        my = np.mod(-gy[a:b] * sc, tl)
        rr = cv2.remap(roads[L], mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        ss = cv2.remap(sides[L], mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        out[a:b] = np.where(road[a:b, :, None], rr, ss)
    haze = np.clip(depth / MAX_RANGE_M, 0, 1)
    far = np.flatnonzero(haze[:, 0] > 0.02)
    if len(far):
        a = int(far[0])
        hz = haze[a:, :, None]
        out[a:] = (out[a:] * (1 - hz) + SKY_HORIZON * hz).astype(np.uint8)
    out = cv2.resize(out, (ww * g, hh * g), interpolation=cv2.INTER_LINEAR)
    _put(img[r0:, c0:c1], out[: free.shape[0], : free.shape[1]], free)


def _visible(
    world: World, cam: Camera, ids: NDArray[np.int32], cfg: RenderConfig
) -> list[VisibleText]:
    dc = world.decals
    present = ids[ids >= 0]
    if not present.size:
        return []
    uniq, counts = np.unique(present, return_counts=True)
    c = np.array([cam.x_m, cam.y_m])
    f = cam.focal_px
    out: list[VisibleText] = []
    for d, n in zip(uniq.tolist(), counts.tolist(), strict=True):
        wl = dc.wall[d]
        e = (world.p1[wl] - world.p0[wl]) / world.length[wl]
        a = world.p0[wl] + e * (dc.u0[d] - world.u0[wl])
        b = world.p0[wl] + e * (dc.u1[d] - world.u0[wl])
        pts = np.array([[*a, dc.v0[d]], [*b, dc.v0[d]], [*b, dc.v1[d]], [*a, dc.v1[d]]])
        uv, z = cam.project(pts)
        if np.any(z <= 0.1):
            continue
        x, y = uv[:, 0], uv[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        frac = n / max(area, 1.0)
        dist = float(np.hypot(*(dc.centre_xy[d] - c)))
        letter_px = float(dc.letter_m[d]) * f / max(float(np.mean(z)), 1e-3)
        if frac < cfg.min_visible_fraction or letter_px < cfg.min_letter_px:
            continue
        # search the decal's pixels only inside its projected footprint
        hgt, wid = ids.shape
        c0 = int(np.clip(np.floor(x.min()) - 2, 0, wid))
        c1 = int(np.clip(np.ceil(x.max()) + 3, 0, wid))
        r0 = int(np.clip(np.floor(y.min()) - 2, 0, hgt))
        r1 = int(np.clip(np.ceil(y.max()) + 3, 0, hgt))
        rows, cols = np.nonzero(ids[r0:r1, c0:c1] == d)
        if not len(rows):
            continue
        rows, cols = rows + r0, cols + c0
        out.append(
            VisibleText(
                decal=int(d),
                landmark_id=dc.landmark_ids[d],
                text=dc.texts[d],
                kind=str(dc.kinds[d]),
                true_bearing_deg=float(bearing_deg(c, dc.centre_xy[d])),
                distance_m=dist,
                box=(int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1),
                visible_fraction=float(min(frac, 1.0)),
                letter_px=letter_px,
            )
        )
    return out
