"""Procedural textures: building facades, sign boards, ground.

All textures are images fixed to a 3-D surface (texel = a patch of wall or ground), generated
from a seed, so the same facade looks the same from every viewpoint and different buildings
differ. Facade textures have ``FACADE_PPM`` texels per metre; sign boards ``DECAL_PPM``.
Mip levels (``cv2.pyrDown``) are used by the renderer against aliasing.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

FACADE_PPM = 16.0
"""Facade texels per metre (6.25 cm texels)."""
DECAL_PPM = 100.0
"""Sign-board texels per metre (a 0.2 m letter is 20 texels tall)."""
GROUND_PPM = 16.0
"""Ground texels per metre."""
GROUND_TILE_PX = 1024
"""Side of the (wrapping) ground tile: 64 m at 16 px/m."""
MAX_TEX_W = 30000
"""Texture width cap (``cv2.remap`` addresses sources with 16-bit integers)."""

WALL_COLOURS = np.array(
    [
        [226, 214, 190],
        [240, 236, 226],
        [214, 176, 112],
        [190, 190, 186],
        [222, 190, 178],
        [186, 204, 214],
        [170, 96, 72],
        [200, 200, 170],
        [232, 220, 160],
        [150, 140, 130],
        [206, 160, 130],
        [246, 230, 206],
        [180, 170, 150],
        [120, 120, 126],
    ],
    dtype=np.float32,
)


def _noise(rng: np.random.Generator, h: int, w: int, cell_px: float) -> NDArray[np.float32]:
    """Smooth value noise in [-1, 1] of shape (h, w) with feature size ``cell_px`` texels."""
    gh, gw = max(2, int(h / cell_px) + 2), max(2, int(w / cell_px) + 2)
    g = rng.uniform(-1, 1, (gh, gw)).astype(np.float32)
    big = cv2.resize(
        g, (int((gw - 1) * cell_px) + 1, int((gh - 1) * cell_px) + 1), None, 0, 0, cv2.INTER_CUBIC
    )
    return (
        np.ascontiguousarray(big[:h, :w])
        if big.shape[0] >= h and big.shape[1] >= w
        else (cv2.resize(g, (w, h), interpolation=cv2.INTER_CUBIC))
    )


@dataclass(frozen=True)
class FacadeStyle:
    """Per-building look (drawn from the building's seed)."""

    wall_rgb: tuple[float, float, float]
    ground_floor_m: float
    floor_m: float
    window_w_m: float
    window_h_m: float
    window_spacing_m: float
    sill_m: float
    shop_window_w_m: float
    shop_spacing_m: float
    glass_rgb: tuple[float, float, float]
    frame_rgb: tuple[float, float, float]
    roughness: float

    @classmethod
    def draw(cls, rng: np.random.Generator) -> FacadeStyle:
        wall = WALL_COLOURS[rng.integers(len(WALL_COLOURS))] * rng.uniform(0.85, 1.1, 3)
        glass = np.array([60, 72, 84]) * rng.uniform(0.6, 1.3) + rng.uniform(-10, 10, 3)
        frame = [255, 255, 250] if rng.random() < 0.6 else list(rng.uniform(40, 120, 3))
        return cls(
            wall_rgb=tuple(np.clip(wall, 30, 250).tolist()),
            ground_floor_m=float(rng.uniform(3.6, 4.6)),
            floor_m=float(rng.uniform(2.9, 3.6)),
            window_w_m=float(rng.uniform(0.9, 1.5)),
            window_h_m=float(rng.uniform(1.3, 1.9)),
            window_spacing_m=float(rng.uniform(2.4, 3.8)),
            sill_m=float(rng.uniform(0.7, 1.0)),
            shop_window_w_m=float(rng.uniform(1.8, 3.5)),
            shop_spacing_m=float(rng.uniform(3.0, 5.0)),
            glass_rgb=tuple(np.clip(glass, 10, 200).tolist()),
            frame_rgb=tuple(float(c) for c in frame),
            roughness=float(rng.uniform(0.04, 0.12)),
        )


def _grid(
    local: NDArray[np.float32], seg_len: NDArray[np.float32], spacing: float, width: float
) -> tuple[NDArray[np.bool_], NDArray[np.int32]]:
    """Columns inside a window of a row of windows centred on each segment.

    ``local`` (W,) metres from the segment start, ``seg_len`` (W,) its length. Returns the
    in-window mask (W,) and the window index along the segment (W,).
    """
    n = np.floor((seg_len - 0.6) / spacing).astype(np.int32)
    off = (seg_len - n * spacing) / 2
    q = (local - off) / spacing
    idx = np.floor(q).astype(np.int32)
    fr = q - idx
    half = width / spacing / 2
    inside = (idx >= 0) & (idx < n) & (np.abs(fr - 0.5) < half)
    return inside, idx


def facade_texture(
    seed: int,
    seg_len_m: NDArray[np.float64],
    height_m: float,
    ppm: float = FACADE_PPM,
    part: int = 0,
) -> NDArray[np.uint8]:
    """An unrolled facade: ``(H, W, 3)`` uint8 RGB, row 0 at the roof line.

    ``seg_len_m`` (K,) are wall lengths side by side; column ``u * ppm`` is the point ``u``
    metres along them, row ``(height_m - v) * ppm`` the height ``v``. The building's style
    (colours, floor and window layout) comes from ``seed``; the details (noise, curtains,
    posters) from ``(seed, part)``, so each wall of a building can be textured separately.
    """
    st = FacadeStyle.draw(np.random.default_rng(seed))
    rng = np.random.default_rng([seed, part])
    perim = float(np.sum(seg_len_m))
    w = max(2, int(np.ceil(perim * ppm)) + 2)
    h = max(2, int(np.ceil(height_m * ppm)) + 2)
    u = (np.arange(w, dtype=np.float32) + 0.5) / ppm
    v = height_m - (np.arange(h, dtype=np.float32) + 0.5) / ppm  # (H,) metres above ground
    cum = np.concatenate([[0.0], np.cumsum(seg_len_m)]).astype(np.float32)
    seg = np.clip(np.searchsorted(cum, u, side="right") - 1, 0, len(seg_len_m) - 1)
    local = u - cum[seg]
    slen = np.asarray(seg_len_m, np.float32)[seg]

    # single-channel shading S and material map M; RGB = palette[M] * S at the end
    S = (
        1.0
        + 0.10 * _noise(rng, h, w, 3.0 * ppm)
        + st.roughness * _noise(rng, h, w, 0.5 * ppm)
        + st.roughness * rng.uniform(-1, 1, (h, w)).astype(np.float32)
    )
    S *= np.clip(1.0 - 0.25 * np.exp(-v / 1.2), 0.6, 1.0)[:, None]
    M = np.zeros((h, w), np.uint8)  # 0 wall 1 frame 2 glass 3 curtain 4 door

    table = rng.uniform(0, 1, (4, 4096)).astype(np.float32)
    gf = st.ground_floor_m
    # upper floors: window grid per wall segment
    in_col, col_idx = _grid(local, slen, st.window_spacing_m, st.window_w_m)
    in_col_i, _ = _grid(local, slen, st.window_spacing_m, st.window_w_m - 0.16)
    fl = np.floor((v - gf) / st.floor_m).astype(np.int32)
    fv = (v - gf) - fl * st.floor_m
    in_row = (fl >= 0) & (fv > st.sill_m) & (fv < st.sill_m + st.window_h_m) & (v < height_m - 0.8)
    in_row_i = in_row & (fv > st.sill_m + 0.08) & (fv < st.sill_m + st.window_h_m - 0.08)
    rows = np.flatnonzero(in_row)
    if len(rows):
        sub = M[rows]
        sub[:, in_col] = 1
        ri = in_row_i[rows]
        key = (seg * 131 + col_idx * 17)[None, :] + fl[rows, None] * 7919
        key %= 4096
        glass = ri[:, None] & in_col_i[None, :]
        curtain = glass & (table[1][key] < 0.35) & ((np.arange(len(rows)) % 5) < 3)[:, None]
        sub[glass] = 2
        sub[curtain] = 3
        M[rows] = sub
        bright = 0.6 + 0.9 * table[0][key]
        S[rows] = np.where(glass, bright, S[rows])
    # ground floor: shop windows and doors
    s_col, s_idx = _grid(local, slen, st.shop_spacing_m, st.shop_window_w_m)
    s_col_i, _ = _grid(local, slen, st.shop_spacing_m, st.shop_window_w_m - 0.2)
    shop_key = (seg * 37 + s_idx) % 4096
    is_door = table[3, shop_key] < 0.3
    top = np.where(is_door, 2.3, gf - 1.2)
    bottom = np.where(is_door, 0.0, 0.5)
    gr = np.flatnonzero(v < gf)
    if len(gr):
        vv = v[gr, None]
        shop = s_col[None, :] & (vv < top[None, :]) & (vv > bottom[None, :])
        inner = shop & s_col_i[None, :] & (vv < top[None, :] - 0.1)
        sub = M[gr]
        sub[shop] = 1
        sub[inner & ~is_door[None, :]] = 2
        sub[inner & is_door[None, :]] = 4
        M[gr] = sub
        b2 = np.broadcast_to((0.6 + 0.9 * table[0, shop_key])[None, :], inner.shape)
        S[gr] = np.where(inner, b2, S[gr])
    # glass reflections: a diagonal gradient
    glassy = M >= 2
    grad = (0.75 + 0.5 * ((v[:, None] * 0.7 + u[None, :] * 0.3) % 1.0)).astype(np.float32)
    np.multiply(S, grad, out=S, where=glassy)
    # cornices between floors and at the roof line; darker wall corners
    band = ((fv < 0.18) & (fl >= 0)) | (v > height_m - 0.5)
    S[band] *= np.float32(0.78)
    edge = (local < 0.25) | (slen - local < 0.25)
    S[:, edge] *= np.float32(0.88)
    pal = np.array(
        [st.wall_rgb, st.frame_rgb, st.glass_rgb, (200, 190, 170), (90, 60, 40)], np.float32
    )
    img = pal[M] * S[..., None]
    _posters(rng, img, perim, ppm, gf)
    return np.clip(img, 0, 255).astype(np.uint8)


def pole_texture(
    seed: int,
    seg_len_m: NDArray[np.float64],
    height_m: float,
    ppm: float = FACADE_PPM,
    part: int = 0,
) -> NDArray[np.uint8]:
    """A painted metal post: dark grey-green with a little grain (same layout as
    :func:`facade_texture`)."""
    rng = np.random.default_rng([seed, part])
    w = max(2, int(np.ceil(float(np.sum(seg_len_m)) * ppm)) + 2)
    h = max(2, int(np.ceil(height_m * ppm)) + 2)
    base = np.array([62, 70, 66], np.float32) * rng.uniform(0.8, 1.2)
    shade = 1 + 0.08 * rng.uniform(-1, 1, (h, w)).astype(np.float32)
    return np.clip(base * shade[..., None], 0, 255).astype(np.uint8)


def _posters(
    rng: np.random.Generator, img: NDArray[np.float32], perim: float, ppm: float, gf: float
) -> None:
    """A few posters, stains and graffiti tags on the ground floor: distinctive local features."""
    h, w = img.shape[:2]
    for _ in range(int(rng.poisson(perim / 15.0))):
        pw, ph = rng.uniform(0.4, 1.6), rng.uniform(0.4, 1.2)
        x0 = int(rng.uniform(0, max(perim - pw, 0.1)) * ppm)
        y1 = h - int(rng.uniform(0.3, max(gf - ph - 0.3, 0.4)) * ppm)
        y0 = max(0, y1 - int(ph * ppm))
        x1 = min(w, x0 + int(pw * ppm))
        if x1 <= x0 or y1 <= y0:
            continue
        patch = rng.uniform(0, 255, (max(2, (y1 - y0) // 4), max(2, (x1 - x0) // 4), 3))
        patch = cv2.resize(
            patch.astype(np.float32), (x1 - x0, y1 - y0), interpolation=cv2.INTER_NEAREST
        )
        alpha = rng.uniform(0.35, 0.9)
        img[y0:y1, x0:x1] = (1 - alpha) * img[y0:y1, x0:x1] + alpha * patch


def mipmaps(img: NDArray[np.uint8], levels: int = 4) -> list[NDArray[np.uint8]]:
    """``[img, pyrDown(img), ...]`` (``levels`` images, stopping at 8 px)."""
    out = [img]
    while len(out) < levels and min(out[-1].shape[:2]) >= 16:
        out.append(cv2.pyrDown(out[-1]))
    return out


# ------------------------------------------------------------------------------ sign boards
@lru_cache(maxsize=64)
def _font(path: Path, size_px: int):  # type: ignore[no-untyped-def]
    from PIL import ImageFont

    return ImageFont.truetype(str(path), size_px)


@lru_cache(maxsize=64)
def cap_ratio(path: Path) -> float:
    """Cap height of ``H`` as a fraction of the font size."""
    f = _font(path, 200)
    _x0, y0, _x1, y1 = f.getbbox("H")
    return max((y1 - y0) / 200.0, 0.3)


def text_width_m(path: Path, text: str, letter_m: float) -> float:
    """Width in metres of ``text`` set in the font at ``path`` with cap height ``letter_m``."""
    size = 200
    return float(_font(path, size).getlength(text)) / (cap_ratio(path) * size) * letter_m


def decal_texture(
    text: str,
    font: Path,
    letter_m: float,
    width_m: float,
    height_m: float,
    board_rgb: tuple[int, int, int] | None,
    text_rgb: tuple[int, int, int],
    seed: int,
    ppm: float = DECAL_PPM,
) -> NDArray[np.uint8]:
    """A sign board: ``(H, W, 4)`` uint8 RGBA, ``width_m`` x ``height_m`` at ``ppm`` texels/m.

    ``board_rgb=None`` paints letters straight on the wall (transparent background). The text
    is centred, scaled horizontally to fit, with a little wear noise.
    """
    from PIL import Image, ImageDraw

    rng = np.random.default_rng(seed)
    w = max(4, round(width_m * ppm))
    h = max(4, round(height_m * ppm))
    size = max(6, round(letter_m * ppm / cap_ratio(font)))
    f = _font(font, size)
    tw = max(1, int(np.ceil(f.getlength(text))) + 4)
    _x0, _y0, _x1, y1 = f.getbbox(text)
    th = max(1, y1 + 4)
    layer = Image.new("L", (tw, th), 0)
    ImageDraw.Draw(layer).text((2, 0), text, font=f, fill=255)
    mask = np.asarray(layer, np.float32) / 255.0
    _cx0, cy0, _cx1, cy1 = f.getbbox("H")
    # scale to fit the board width (inner margin), keep cap height
    inner_w = max(4, w - round(0.6 * letter_m * ppm))
    sx = min(1.0, inner_w / tw)
    mask = cv2.resize(mask, (max(1, round(tw * sx)), th), interpolation=cv2.INTER_AREA)
    out = np.zeros((h, w, 4), np.float32)
    if board_rgb is not None:
        out[..., :3] = np.asarray(board_rgb, np.float32)
        out[..., :3] *= 1 + 0.05 * rng.uniform(-1, 1, (h, w, 1)).astype(np.float32)
        out[..., 3] = 255
        bw = max(1, round(0.03 * ppm))
        out[:bw, :, :3] *= 0.7
        out[-bw:, :, :3] *= 0.7
        out[:, :bw, :3] *= 0.7
        out[:, -bw:, :3] *= 0.7
    # place: vertical centre of the caps at the board centre
    ox = (w - mask.shape[1]) // 2
    oy = round(h / 2 - (cy0 + cy1) / 2)
    ys, xs = max(0, oy), max(0, ox)
    ye, xe = min(h, oy + mask.shape[0]), min(w, ox + mask.shape[1])
    m = mask[ys - oy : ye - oy, xs - ox : xe - ox]
    wear = 1 - 0.15 * rng.uniform(0, 1, m.shape).astype(np.float32) * (rng.random() < 0.5)
    m = m * wear
    region = out[ys:ye, xs:xe]
    region[..., :3] = region[..., :3] * (1 - m[..., None]) + np.asarray(text_rgb) * m[..., None]
    region[..., 3] = np.maximum(region[..., 3], 255 * m)
    return np.clip(out, 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------------- ground
def ground_tiles(seed: int) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Wrapping ground tiles ``(road, sidewalk)``, each ``(T, T, 3)`` uint8, ``GROUND_PPM``."""
    rng = np.random.default_rng(seed)
    t = GROUND_TILE_PX

    def wrap_noise(cell: int) -> NDArray[np.float32]:
        n = t // cell
        g = rng.uniform(-1, 1, (n, n)).astype(np.float32)
        g = np.concatenate([g, g[:1]], 0)
        g = np.concatenate([g, g[:, :1]], 1)
        return cv2.resize(g, (t + cell, t + cell), interpolation=cv2.INTER_LINEAR)[:t, :t]

    grain = rng.uniform(-1, 1, (t, t)).astype(np.float32)
    road = 92 * (1 + 0.12 * wrap_noise(64) + 0.08 * wrap_noise(8) + 0.10 * grain)
    road_img = np.repeat(road[..., None], 3, 2) * np.array([1.0, 1.0, 1.04], np.float32)
    # paving slabs 0.5 m with joints, lighter
    yy, xx = np.mgrid[0:t, 0:t]
    slab = int(GROUND_PPM * 0.5)
    joint = ((xx % slab) < 1) | ((yy % slab) < 1)
    side = 150 * (1 + 0.08 * wrap_noise(32) + 0.10 * grain) * np.where(joint, 0.75, 1.0)
    side_img = np.repeat(side[..., None], 3, 2) * np.array([1.02, 1.0, 0.95], np.float32)
    return (
        np.clip(road_img, 0, 255).astype(np.uint8),
        np.clip(side_img, 0, 255).astype(np.uint8),
    )
