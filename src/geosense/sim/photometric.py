"""Photometric realism: exposure, colour temperature, vignetting, motion blur, sensor noise,
JPEG compression. Every effect is drawn from an explicit ``numpy.random.Generator``."""

from __future__ import annotations

import io
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class PhotometricConfig:
    """Camera effects (defaults documented in docs/simulator.md).

    ``exposure_stops_sigma`` Gaussian exposure error in stops [0.25]; ``temperature_k`` colour
    temperature range, 6500 K neutral [(4200, 8000)]; ``vignette`` corner darkening [0.25];
    ``p_motion_blur`` chance of linear motion blur [0.1] of ``blur_px`` pixels [(4, 12)];
    ``noise_sigma`` sensor noise std in 8-bit levels [(1.5, 5.0)]; ``jpeg_quality`` [(72, 92)].
    """

    exposure_stops_sigma: float = 0.25
    temperature_k: tuple[float, float] = (4200.0, 8000.0)
    vignette: float = 0.25
    p_motion_blur: float = 0.1
    blur_px: tuple[float, float] = (4.0, 12.0)
    noise_sigma: tuple[float, float] = (1.5, 5.0)
    jpeg_quality: tuple[int, int] = (72, 92)

    def __post_init__(self) -> None:
        from geosense.errors import InputError

        for name, lo_ok in (("temperature_k", 1000.0), ("blur_px", 0.0), ("noise_sigma", 0.0)):
            lo, hi = getattr(self, name)
            if not lo_ok <= lo <= hi:
                raise InputError(f"photometric {name} must be a range {lo_ok:g} <= lo <= hi")
        q0, q1 = self.jpeg_quality
        if not 1 <= q0 <= q1 <= 100:
            raise InputError(
                f"photometric jpeg_quality must be 1 <= lo <= hi <= 100, got {(q0, q1)}"
            )
        if self.exposure_stops_sigma < 0 or not 0 <= self.vignette <= 1:
            raise InputError("photometric exposure_stops_sigma must be >= 0 and vignette in [0, 1]")
        if not 0 <= self.p_motion_blur <= 1:
            raise InputError(
                f"photometric p_motion_blur must be in [0, 1], got {self.p_motion_blur}"
            )


def white_balance(temperature_k: float) -> NDArray[np.float32]:
    """RGB gains of an uncorrected colour temperature (warm < 6500 K < cool).

    >>> white_balance(6500.0).tolist()
    [1.0, 1.0, 1.0]
    """
    k = (6500.0 - temperature_k) / 6500.0
    return np.array([1.0 + 0.6 * k, 1.0 + 0.1 * k, 1.0 - 0.6 * k], np.float32)


def apply(
    img: NDArray[np.uint8], rng: np.random.Generator, cfg: PhotometricConfig | None = None
) -> tuple[NDArray[np.uint8], dict[str, float]]:
    """Apply camera effects to an RGB image ``(H, W, 3)`` uint8; returns the image and the drawn
    parameters (for the dataset's ground truth)."""
    cfg = cfg or PhotometricConfig()
    h, w = img.shape[:2]
    gain = float(2.0 ** rng.normal(0.0, cfg.exposure_stops_sigma))
    temp = float(rng.uniform(*cfg.temperature_k))
    blur = rng.random() < cfg.p_motion_blur
    blur_len = float(rng.uniform(*cfg.blur_px)) if blur else 0.0
    blur_ang = float(rng.uniform(0, 180))
    sigma = float(rng.uniform(*cfg.noise_sigma))
    quality = int(rng.integers(cfg.jpeg_quality[0], cfg.jpeg_quality[1] + 1))
    out = img
    if blur:
        n = max(3, round(blur_len) | 1)
        k = np.zeros((n, n), np.float32)
        k[n // 2, :] = 1.0
        rot = cv2.getRotationMatrix2D((n / 2 - 0.5, n / 2 - 0.5), blur_ang, 1.0)
        k = cv2.warpAffine(k, rot, (n, n))
        out = cv2.filter2D(out, -1, k / max(float(k.sum()), 1e-6))
    yy = (np.arange(h, dtype=np.float32) - h / 2) / (h / 2)
    xx = (np.arange(w, dtype=np.float32) - w / 2) / (w / 2)
    vig = 1.0 - cfg.vignette * 0.5 * (yy[:, None] ** 2 + xx[None, :] ** 2)
    gains = white_balance(temp) * gain
    f = out.astype(np.float32) * gains[None, None, :]
    f *= vig[..., None]
    noise = rng.standard_normal((h, w), dtype=np.float32) * sigma
    f += noise[..., None]
    out = np.clip(f, 0, 255).astype(np.uint8)
    params = {
        "exposure_gain": round(gain, 4),
        "temperature_k": round(temp, 1),
        "motion_blur_px": round(blur_len, 2),
        "noise_sigma": round(sigma, 3),
        "jpeg_quality": quality,
    }
    return out, params


def encode_jpeg(img: NDArray[np.uint8], quality: int, exif: bytes | None = None) -> bytes:
    """RGB uint8 -> JPEG bytes (PIL, deterministic), with an optional EXIF block."""
    from PIL import Image

    buf = io.BytesIO()
    kw = {"exif": exif} if exif else {}
    Image.fromarray(img).save(buf, format="JPEG", quality=int(quality), **kw)
    return buf.getvalue()
