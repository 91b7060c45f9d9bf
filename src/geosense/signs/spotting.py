"""Text spotting: read the words in a street photo, with confidences, boxes and bearings.

Two OCR engines sit behind one :class:`OcrEngine` protocol:

* ``rapidocr`` (default): PP-OCR detection + recognition through ONNX Runtime; the PyPI wheel
  ships the models, nothing is downloaded.
* ``tesseract``: the Debian ``tesseract-ocr`` engine through ``pytesseract`` (English, German
  and, where installed, Russian data).

Around the engine, :func:`spot` makes real photos work: it downscales huge images and upscales
tiny ones before detection, falls back to recognition-only for crop-like images (a photo of one
word) where detection finds nothing or reads worse, keeps whole lines and splits them into
words with their own boxes, normalizes Unicode (NFC, no control or zero-width characters), and
gives every word a compass bearing: photo heading + the angle of the box centre from the
optical axis (:mod:`geosense.signs.camera`). Text along the rims of round signs (plaques,
roundels) is unrolled and read too (:mod:`geosense.signs.rims`).

Pixel boxes are ``(x0, y0, x1, y1)`` in the *original* (upright) image, ``x`` right, ``y`` down.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import re
import time
import unicodedata
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from geosense.config import from_dict
from geosense.errors import InputError, first_line
from geosense.signs.camera import (
    DEFAULT_HFOV_DEG,
    check_heading,
    check_hfov,
    column_bearing_deg,
    heading_from_exif,
    hfov_from_exif,
)
from geosense.signs.images import LoadedImage, from_array, load_image
from geosense.signs.rims import find_round_signs, rim_strips
from geosense.signs.scripts import best_script_reading, check_known, check_langs, line_crop

log = logging.getLogger(__name__)

ENGINES = ("rapidocr", "tesseract")
"""Names accepted by :func:`get_engine` (and ``--engine``)."""

Box = tuple[float, float, float, float]


# --------------------------------------------------------------------------------------------
# public data types


@dataclass(frozen=True)
class Word:
    """One word read in a photo.

    ``box`` is ``(x0, y0, x1, y1)`` pixels in the original image; ``bearing_deg`` the compass
    bearing of the box centre (``None`` when the photo has no heading); ``line`` the index of
    the :class:`Line` it belongs to in :attr:`SpotResult.lines`.
    """

    text: str
    confidence: float
    box: Box
    bearing_deg: float | None = None
    line: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "text": self.text,
            "confidence": round(float(self.confidence), 4),
            "box": [round(float(v), 1) for v in self.box],
            "bearing_deg": None if self.bearing_deg is None else round(self.bearing_deg, 2),
        }


@dataclass(frozen=True)
class Line:
    """One text line as the engine read it (a sign's name is often several words)."""

    text: str
    confidence: float
    box: Box
    bearing_deg: float | None = None
    words: tuple[int, ...] = ()
    """Indices of this line's words in :attr:`SpotResult.words`."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "text": self.text,
            "confidence": round(float(self.confidence), 4),
            "box": [round(float(v), 1) for v in self.box],
            "bearing_deg": None if self.bearing_deg is None else round(self.bearing_deg, 2),
            "words": list(self.words),
        }


@dataclass(frozen=True)
class SpotResult:
    """Everything read in one photo.

    ``mode`` says which path produced the text: ``"detect"`` (detection + recognition),
    ``"recognize"`` (recognition-only on the whole image, for crop-like photos) or ``"none"``.
    """

    image: str
    width: int
    height: int
    engine: str
    words: tuple[Word, ...]
    lines: tuple[Line, ...]
    heading_deg: float | None
    hfov_deg: float
    mode: str
    elapsed_s: float

    @property
    def has_text(self) -> bool:
        return bool(self.words)

    def to_dict(self) -> dict[str, Any]:
        """The ``signs read --json`` object: ``{"image", "words": [...], ...}``."""
        return {
            "image": self.image,
            "status": "ok" if self.words else "no text",
            "engine": self.engine,
            "width": self.width,
            "height": self.height,
            "heading_deg": self.heading_deg,
            "hfov_deg": round(self.hfov_deg, 3),
            "mode": self.mode,
            "words": [w.to_dict() for w in self.words],
            "lines": [ln.to_dict() for ln in self.lines],
        }


@dataclass(frozen=True)
class SpottingConfig:
    """Text-spotting settings; defaults were chosen by measurement (docs/text-spotting.md).

    Attributes
    ----------
    engine:
        ``"rapidocr"`` (default) or ``"tesseract"``.
    min_confidence:
        Words below this confidence are dropped (0.5, the paper's word filter threshold).
    max_upscale:
        Detection never enlarges an image more than this many times.
    det_limit_side_px:
        Detector input size of the main pass: the longer side is resized to this (down for
        big images; up, at most ``max_upscale`` times, for small ones).
    det_extra_sides_px:
        Extra detection passes at these longer-side sizes (only those larger than the main
        pass's image); small text the main pass misses is found there. Lines found in several
        passes are merged, the most confident reading kept.
    use_cls:
        Run RapidOCR's text-direction classifier (turns upside-down lines). Default True;
        street photos are upright, so the fast profile skips it.
    det_box_thresh, det_unclip_ratio, det_thresh:
        RapidOCR DB-detector thresholds (box score, box growth, pixel probability).
    crop_max_side_px:
        An image whose shorter side is at most this is "crop-like" (a photo of one word or
        line): recognition-only also runs and wins when detection finds nothing or reads less
        confidently.
    rec_min_height_px:
        Recognition-only input is upscaled to at least this height.
    tesseract_langs:
        Tesseract languages, in priority order; those not installed are skipped (German first:
        with English first, umlauts come out as plain vowels).
    tesseract_psm:
        Tesseract page segmentation mode for whole photos (3 = automatic; 11, "sparse text",
        found nothing on clean synthetic signs).
    script_langs:
        Tesseract languages (``"kor"``, ``"tha"``, ``"hin"``, ``"rus"``, ...) of scripts the
        RapidOCR model cannot read; low-confidence lines get a second reading in each (see
        :mod:`geosense.signs.scripts`). Default none; the photos -> position pipeline picks
        them from the map's place names.
    script_reread_below:
        Lines read less confidently than this get the script re-reading. Default 0.85.
    script_min_confidence:
        A script reading must be at least this confident (and beat the first). Default 0.75.
    script_min_height_px:
        Line crops are upscaled to at least this height for the re-reading. Default 96.
    rim_text:
        Also read text along the rim of round signs (plaques, roundels; see
        :mod:`geosense.signs.rims`). Default True: a photo without a round sign costs one
        Hough transform (13 ms on a 640x480 frame).
    rim_min_confidence:
        A rim reading is kept only at this confidence or more (default 0.85); it replaces the
        straight lines it overlaps when it reads more (confidence x length).
    rim_max_circles:
        At most this many round signs per photo are unrolled (default 2).
    det_model, rec_model:
        Your own PP-OCR detection / recognition models (ONNX files) for the ``rapidocr``
        engine instead of the ones its wheel ships, for example a larger recognizer or one
        trained for a script (Hangul, Cyrillic, ...). Default ``None``: the shipped PP-OCRv6
        small models.
    rec_keys:
        The character dictionary of ``rec_model`` (one character per line, PaddleOCR's
        format), needed when the model does not carry its own.
    threads:
        ONNX Runtime / Tesseract threads (0 = all cores).
    """

    engine: str = "rapidocr"
    min_confidence: float = 0.5
    max_upscale: float = 4.0
    det_limit_side_px: int = 1280
    det_extra_sides_px: tuple[int, ...] = ()
    use_cls: bool = True
    det_box_thresh: float = 0.5
    det_unclip_ratio: float = 1.6
    det_thresh: float = 0.3
    crop_max_side_px: int = 256
    rec_min_height_px: int = 48
    tesseract_langs: tuple[str, ...] = ("deu", "eng", "rus")
    tesseract_psm: int = 3
    script_langs: tuple[str, ...] = ()
    script_reread_below: float = 0.85
    script_min_confidence: float = 0.75
    script_min_height_px: int = 96
    rim_text: bool = True
    rim_min_confidence: float = 0.85
    rim_max_circles: int = 2
    det_model: str | None = None
    rec_model: str | None = None
    rec_keys: str | None = None
    threads: int = 0

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise InputError(
                f"unknown OCR engine {self.engine!r}; choose one of {', '.join(ENGINES)}"
            )
        for name in ("min_confidence", "rim_min_confidence"):
            if not (0.0 <= getattr(self, name) <= 1.0):
                raise InputError(f"{name} must be in [0, 1]: {getattr(self, name)}")
        for name in ("det_limit_side_px", "crop_max_side_px"):
            if int(getattr(self, name)) < 16:
                raise InputError(f"{name} must be at least 16 pixels: {getattr(self, name)}")
        if any(int(v) < 16 for v in self.det_extra_sides_px):
            raise InputError(f"det_extra_sides_px must be at least 16: {self.det_extra_sides_px}")
        if int(self.rim_max_circles) < 0:
            raise InputError(f"rim_max_circles must be >= 0: {self.rim_max_circles}")
        if self.max_upscale < 1.0:
            raise InputError(f"max_upscale must be >= 1: {self.max_upscale}")
        check_known(self.script_langs)
        for name in ("det_model", "rec_model", "rec_keys"):
            path = getattr(self, name)
            if path is not None:
                if self.engine != "rapidocr":
                    raise InputError(f"{name} applies to the rapidocr engine only")
                if not Path(path).is_file():
                    raise InputError(f"{name.replace('_', ' ')} file not found: {path}")
        if self.rec_keys is not None and self.rec_model is None:
            raise InputError("rec_keys needs rec_model (the shipped model has its own)")

    @classmethod
    def fast(cls, **over: Any) -> SpottingConfig:
        """The fast profile (``--fast``): detection never upscales (a 640x480 frame is read
        at its own size, big photos at 960 px), no direction classifier. About 3x faster on
        640x480 frames than the default, for fewer words (docs/text-spotting.md)."""
        return cls(**{"det_limit_side_px": 960, "max_upscale": 1.0, "use_cls": False, **over})

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SpottingConfig:
        """Build from a dict; unknown keys are errors."""
        return from_dict(cls, d, what="spotting setting(s)")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# --------------------------------------------------------------------------------------------
# engines


@dataclass(frozen=True)
class RawLine:
    """An engine's line: text, confidence, ``(4, 2)`` quad (pixels of the image given to the
    engine) and, where the engine knows them, word pieces ``(text, confidence, (4, 2) quad)``."""

    text: str
    confidence: float
    quad: NDArray[np.float64] = field(repr=False)
    pieces: tuple[tuple[str, float, NDArray[np.float64]], ...] = field(default=(), repr=False)
    outline: NDArray[np.float64] | None = field(default=None, repr=False)
    """``(N, 2)`` polygon of a curved line (rim text, :mod:`geosense.signs.rims`); ``quad``
    is then its bounding box. ``None`` for straight lines."""


class OcrEngine(Protocol):
    """What :func:`spot` needs from an OCR engine. Images are ``(H, W, 3) uint8`` RGB."""

    name: str

    def read_lines(self, rgb: NDArray[np.uint8]) -> list[RawLine]:
        """Detect and recognize all text lines."""
        ...

    def read_crop(self, rgb: NDArray[np.uint8]) -> RawLine | None:
        """Recognize the whole image as one line (no detection); ``None`` if nothing."""
        ...


def _threads(n: int) -> int:
    return n if n > 0 else max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def _no_thread_spinning() -> Iterator[None]:
    """ONNX Runtime sessions created inside get ``session.intra_op.allow_spinning = 0``.

    RapidOCR runs three sessions (detection, direction, recognition), each with its own
    thread pool; by default idle pool threads spin, and on a 2-core machine the detector's
    spinning threads slow the recognizer that runs next (measured: 345 -> 248 ms median per
    640x480 frame at native size). RapidOCR 3.x does not expose the option, so its session-
    options builder is wrapped while the engines are created; if that hook is gone (another
    RapidOCR version) the engines are built unchanged.
    """
    try:
        from rapidocr.inference_engine.onnxruntime import main as ort_main

        cls = ort_main.OrtInferSession
        orig = cls.__dict__["_init_sess_opts"]
    except (ImportError, AttributeError, KeyError):
        yield
        return
    build = orig.__func__ if isinstance(orig, staticmethod) else orig

    def patched(cfg: Any) -> Any:
        opts = build(cfg)
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        return opts

    cls._init_sess_opts = staticmethod(patched)
    try:
        yield
    finally:
        cls._init_sess_opts = orig


def _has_characters(model: str | os.PathLike[str]) -> bool:
    """Whether an ONNX recognition model carries its character list (``character``
    metadata, as PaddleOCR's exports do); an unreadable file is an :class:`InputError`."""
    import onnxruntime as ort

    try:
        sess = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    except Exception as exc:
        msg = first_line(exc)
        raise InputError(f"cannot load the recognition model {model}: {msg}") from None
    return "character" in sess.get_modelmeta().custom_metadata_map


class RapidOcrEngine:
    """RapidOCR (PP-OCR models shipped in the wheel). Two engine instances: one for detection +
    recognition, one for recognition only, with every call's options passed explicitly
    (RapidOCR 3.x remembers call keyword arguments across calls)."""

    name = "rapidocr"

    def __init__(self, config: SpottingConfig = SpottingConfig()) -> None:
        try:
            from rapidocr import RapidOCR
        except ImportError as exc:  # pragma: no cover - it is a dependency
            raise InputError(f"RapidOCR is not installed: {exc}") from None
        threads = _threads(config.threads)
        common = {
            "Global.log_level": "error",
            "Global.text_score": 0.0,  # we filter on confidence ourselves
            "EngineConfig.onnxruntime.intra_op_num_threads": threads,
            "EngineConfig.onnxruntime.inter_op_num_threads": 1,
        }
        if config.det_model:
            common["Det.model_path"] = str(config.det_model)
        if config.rec_model:
            common["Rec.model_path"] = str(config.rec_model)
            if config.rec_keys:
                common["Rec.rec_keys_path"] = str(config.rec_keys)
            elif not _has_characters(config.rec_model):
                raise InputError(
                    f"recognition model {config.rec_model} carries no character dictionary: "
                    "give its keys file (rec_keys, --rec-keys)"
                )
        self._cfg = config
        try:
            with _no_thread_spinning():
                self._det, self._rec = self._engines(RapidOCR, common, config)
        except Exception as exc:  # a user's model file that ONNX Runtime cannot load
            if not (config.det_model or config.rec_model):
                raise
            msg = first_line(exc)
            raise InputError(f"cannot load the OCR model(s): {msg}") from None

    @staticmethod
    def _engines(rapid: Any, common: dict[str, Any], config: SpottingConfig) -> tuple[Any, Any]:
        det = rapid(
            params={
                **common,
                "Global.max_side_len": 100_000,
                "Global.min_side_len": 1,
                "Det.limit_side_len": 100_000,  # spot() sizes the image itself
                "Det.limit_type": "max",
                "Det.box_thresh": float(config.det_box_thresh),
                "Det.unclip_ratio": float(config.det_unclip_ratio),
                "Det.thresh": float(config.det_thresh),
            }
        )
        rec = rapid(params={**common, "Global.use_det": False, "Global.use_cls": False})
        # RapidOCR 3.x creates its sessions on first use; create them now, while
        # _no_thread_spinning applies
        for eng, parts in ((det, ("det", "cls", "rec")), (rec, ("rec",))):
            for part in parts:
                load = getattr(eng, f"_load_{part}_model", None)
                if callable(load):
                    load()
        return det, rec

    def read_lines(self, rgb: NDArray[np.uint8]) -> list[RawLine]:
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        out = self._det(
            bgr,
            use_det=True,
            use_cls=bool(self._cfg.use_cls),
            use_rec=True,
            return_word_box=True,
            return_single_char_box=False,
            text_score=0.0,
            box_thresh=float(self._cfg.det_box_thresh),
            unclip_ratio=float(self._cfg.det_unclip_ratio),
        )
        txts = getattr(out, "txts", None)
        boxes = getattr(out, "boxes", None)
        if not txts or boxes is None:
            return []
        scores = out.scores
        wres = getattr(out, "word_results", None) or ()
        lines = []
        for i, (text, score, quad) in enumerate(zip(txts, scores, boxes, strict=False)):
            pieces: tuple[tuple[str, float, NDArray[np.float64]], ...] = ()
            if len(wres) == len(txts) and wres[i]:
                pieces = tuple(
                    (str(t), float(s), np.asarray(b, dtype=np.float64).reshape(4, 2))
                    for t, s, b in wres[i]
                    if b is not None
                )
            lines.append(
                RawLine(str(text), float(score), np.asarray(quad, np.float64).reshape(4, 2), pieces)
            )
        return lines

    def read_crop(self, rgb: NDArray[np.uint8]) -> RawLine | None:
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        out = self._rec(
            bgr,
            use_det=False,
            use_cls=False,
            use_rec=True,
            return_word_box=False,
            return_single_char_box=False,
            text_score=0.0,
        )
        txts = getattr(out, "txts", None)
        if not txts or not str(txts[0]).strip():
            return None
        h, w = rgb.shape[:2]
        quad = _corners((0.0, 0.0, float(w), float(h)))
        return RawLine(str(txts[0]), float(out.scores[0]), quad)


class TesseractEngine:
    """Tesseract through ``pytesseract``: words with block/paragraph/line ids, grouped to lines."""

    name = "tesseract"

    def __init__(self, config: SpottingConfig = SpottingConfig()) -> None:
        try:
            import pytesseract
        except ImportError as exc:  # pragma: no cover - it is a dependency
            raise InputError(f"pytesseract is not installed: {exc}") from None
        try:
            installed = set(pytesseract.get_languages(config=""))
        except (pytesseract.TesseractNotFoundError, OSError):
            raise InputError(
                "the tesseract program is not installed (Debian: apt install tesseract-ocr "
                "tesseract-ocr-eng tesseract-ocr-deu)"
            ) from None
        langs = [lang for lang in config.tesseract_langs if lang in installed]
        if not langs:
            raise InputError(
                f"none of the Tesseract languages {'+'.join(config.tesseract_langs)} is installed "
                f"(installed: {', '.join(sorted(installed)) or 'none'})"
            )
        self._tess = pytesseract
        self.langs = "+".join(langs)
        self._cfg = config
        os.environ.setdefault("OMP_THREAD_LIMIT", str(_threads(config.threads)))

    def _data(self, rgb: NDArray[np.uint8], psm: int) -> dict[str, list[Any]]:
        from PIL import Image

        return self._tess.image_to_data(
            Image.fromarray(rgb),
            lang=self.langs,
            config=f"--psm {psm}",
            output_type=self._tess.Output.DICT,
        )

    def _lines(self, d: dict[str, list[Any]]) -> list[RawLine]:
        groups: dict[tuple[int, int, int], list[int]] = {}
        for i, text in enumerate(d["text"]):
            conf = float(d["conf"][i])
            if not str(text).strip() or conf < 0:
                continue
            key = (int(d["block_num"][i]), int(d["par_num"][i]), int(d["line_num"][i]))
            groups.setdefault(key, []).append(i)
        lines = []
        for idx in groups.values():
            pieces = []
            for i in idx:
                x, y, w, h = (float(d[k][i]) for k in ("left", "top", "width", "height"))
                quad = _corners((x, y, x + w, y + h))
                pieces.append((str(d["text"][i]).strip(), float(d["conf"][i]) / 100.0, quad))
            quad = _corners(_quad_box(np.concatenate([p[2] for p in pieces])))
            conf = float(np.mean([p[1] for p in pieces]))
            lines.append(RawLine(" ".join(p[0] for p in pieces), conf, quad, tuple(pieces)))
        return lines

    def read_lines(self, rgb: NDArray[np.uint8]) -> list[RawLine]:
        return self._lines(self._data(rgb, int(self._cfg.tesseract_psm)))

    def read_crop(self, rgb: NDArray[np.uint8]) -> RawLine | None:
        lines = self._lines(self._data(rgb, 7))  # 7 = a single text line
        if not lines:
            return None
        h, w = rgb.shape[:2]
        quad = _corners((0.0, 0.0, float(w), float(h)))
        pieces = tuple(p for ln in lines for p in ln.pieces)
        conf = float(np.mean([p[1] for p in pieces]))
        return RawLine(" ".join(ln.text for ln in lines), conf, quad, pieces)


def _engine_key(config: SpottingConfig) -> tuple[Any, ...]:
    if config.engine == "rapidocr":
        return (
            "rapidocr",
            config.det_box_thresh,
            config.det_unclip_ratio,
            config.det_thresh,
            config.det_model,
            config.rec_model,
            config.rec_keys,
            config.threads,
        )
    return ("tesseract", config.tesseract_langs, config.tesseract_psm, config.threads)


@functools.lru_cache(maxsize=8)
def _cached_engine(key: tuple[Any, ...], config: SpottingConfig) -> OcrEngine:
    if key[0] == "rapidocr":
        return RapidOcrEngine(config)
    return TesseractEngine(config)


def get_engine(config: SpottingConfig = SpottingConfig()) -> OcrEngine:
    """The engine ``config.engine`` with ``config``'s settings (cached: models load once)."""
    return _cached_engine(_engine_key(config), config)


# --------------------------------------------------------------------------------------------
# text clean-up and word splitting

_INVISIBLE = re.compile("[\u200b-\u200f\u202a-\u202e\u2060-\u2064\ufeff\u00ad]")


def clean_text(text: str) -> str:
    """Unicode clean-up of OCR output for display: NFC, no control/zero-width characters,
    whitespace collapsed. Letters of every script are kept as read.

    >>> clean_text("Cafe\u0301  Mu\u0308ller\u200b\\n")
    'Café Müller'
    >>> clean_text("Кофе  Хаус")
    'Кофе Хаус'
    """
    text = unicodedata.normalize("NFC", _INVISIBLE.sub("", text))
    text = "".join(" " if unicodedata.category(c)[0] in "CZ" else c for c in text)
    return " ".join(text.split())


def _corners(b: Box) -> NDArray[np.float64]:
    """A box ``(x0, y0, x1, y1)`` as a ``(4, 2)`` quad (clockwise from top left)."""
    return np.array([[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]], np.float64)


def _quad_box(q: NDArray[np.float64]) -> Box:
    x0, y0 = q.min(axis=0)
    x1, y1 = q.max(axis=0)
    return (float(x0), float(y0), float(x1), float(y1))


def _split_words(line: RawLine) -> list[tuple[str, float, Box]]:
    """Split a line into words ``(text, confidence, box)`` (engine pixel coordinates).

    Uses the engine's word pieces when their characters line up with the line text (CJK pieces
    are single characters: consecutive ones of one word are merged); otherwise splits the line
    box along its length in proportion to character counts.
    """
    text = clean_text(line.text)
    tokens = text.split()
    if not tokens:
        return []
    if len(tokens) == 1 and not line.pieces:
        return [(tokens[0], line.confidence, _quad_box(line.quad))]
    pieces = [(clean_text(t), c, q) for t, c, q in line.pieces if clean_text(t)]
    if pieces and "".join(p[0] for p in pieces).replace(" ", "") == "".join(tokens):
        out = []
        k = 0
        for tok in tokens:
            need, got, confs, quads = len(tok), 0, [], []
            while got < need and k < len(pieces):
                t, c, q = pieces[k]
                got += len(t.replace(" ", ""))
                confs.append(c)
                quads.append(q)
                k += 1
            if got != need:
                break
            out.append((tok, float(min(confs)), _quad_box(np.concatenate(quads))))
        else:
            return out
    # proportional split along the quad's top edge (handles tilted lines)
    q = line.quad
    p0, p1, p3 = q[0], q[1], q[3]
    total = sum(len(t) for t in tokens) + (len(tokens) - 1)
    out, pos = [], 0
    for tok in tokens:
        a, b = pos / total, (pos + len(tok)) / total
        corners = np.array([p0 + a * (p1 - p0), p0 + b * (p1 - p0)])
        corners = np.concatenate([corners, corners + (p3 - p0)])
        out.append((tok, line.confidence, _quad_box(corners)))
        pos += len(tok) + 1
    return out


# --------------------------------------------------------------------------------------------
# the spotting pipeline


def _resize(rgb: NDArray[np.uint8], scale: float) -> NDArray[np.uint8]:
    import cv2

    if abs(scale - 1.0) < 1e-6:
        return rgb
    h, w = rgb.shape[:2]
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC
    return cv2.resize(rgb, size, interpolation=interp)


def detection_scale(width: int, height: int, side_px: int, max_upscale: float) -> float:
    """Scale that brings an image's longer side to ``side_px`` (down for huge images, up for
    small ones but at most ``max_upscale`` times).

    >>> detection_scale(4000, 3000, 960, 4.0)
    0.24
    >>> detection_scale(120, 60, 960, 4.0)
    4.0
    >>> detection_scale(640, 480, 960, 4.0)
    1.5
    """
    return float(min(max_upscale, side_px / max(width, height)))


def _box_overlap(a: Box, b: Box) -> float:
    """Intersection area over the smaller box's area."""
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    small = min((a[2] - a[0]) * (a[3] - a[1]), (b[2] - b[0]) * (b[3] - b[1]))
    return float(iw * ih / small) if small > 0 else 0.0


def _line_score(ln: RawLine) -> float:
    """Expected number of correctly read characters: confidence x length."""
    return ln.confidence * len(clean_text(ln.text).replace(" ", ""))


def merge_lines(passes: Sequence[Sequence[RawLine]], *, overlap: float = 0.3) -> list[RawLine]:
    """Merge lines from several detection passes (already in one coordinate frame).

    Where lines of different passes overlap (more than ``overlap`` of the smaller box), the
    readings with the larger confidence x length win (a long confident line beats its
    fragments, a confident reading beats garbage). Output is in reading order.
    """
    cand = sorted((ln for p in passes for ln in p), key=lambda ln: -_line_score(ln))
    kept: list[RawLine] = []
    boxes: list[Box] = []
    for ln in cand:
        b = _quad_box(ln.quad)
        if all(_box_overlap(b, k) <= overlap for k in boxes):
            kept.append(ln)
            boxes.append(b)
    order = sorted(range(len(kept)), key=lambda i: (round(boxes[i][1] / 8.0), boxes[i][0]))
    return [kept[i] for i in order]


def _scaled_line(ln: RawLine, scale: float) -> RawLine:
    """A line's coordinates divided by ``scale`` (engine pixels -> original pixels)."""
    return RawLine(
        ln.text,
        ln.confidence,
        ln.quad / scale,
        tuple((t, c, q / scale) for t, c, q in ln.pieces),
    )


def is_crop_like(width: int, height: int, config: SpottingConfig) -> bool:
    """A photo of one word or line rather than a scene: its shorter side is small."""
    return min(width, height) <= config.crop_max_side_px


def _mean_conf(lines: Sequence[RawLine]) -> float:
    return float(np.mean([ln.confidence for ln in lines])) if lines else 0.0


def spot(
    image: str | os.PathLike[str] | LoadedImage | NDArray[Any],
    *,
    heading_deg: float | None = None,
    hfov_deg: float | None = None,
    config: SpottingConfig = SpottingConfig(),
    engine: OcrEngine | None = None,
) -> SpotResult:
    """Read the words in one photo.

    Parameters
    ----------
    image:
        A file path, a :class:`LoadedImage`, or an ``(H, W, 3)`` RGB array.
    heading_deg:
        Compass heading of the camera's optical axis (degrees). ``None``: taken from EXIF
        ``GPSImgDirection`` when present, else words get no bearing.
    hfov_deg:
        Horizontal field of view. ``None``: from EXIF focal length, else
        :data:`~geosense.signs.camera.DEFAULT_HFOV_DEG`.
    config, engine:
        Settings, and optionally an engine instance (default: :func:`get_engine`).

    Raises
    ------
    InputError
        Unreadable image, bad heading or field of view, missing OCR engine.
    """
    t0 = time.perf_counter()
    if isinstance(image, LoadedImage):
        img = image
    elif isinstance(image, np.ndarray):
        img = from_array(image)
    else:
        img = load_image(image)
    if heading_deg is not None:
        heading = check_heading(heading_deg)
    else:
        heading = heading_from_exif(img.exif)
    if hfov_deg is not None:
        hfov = check_hfov(hfov_deg)
    else:
        hfov = hfov_from_exif(img.exif, img.width, img.height) or DEFAULT_HFOV_DEG
    eng = engine if engine is not None else get_engine(config)

    scale = detection_scale(img.width, img.height, config.det_limit_side_px, config.max_upscale)
    passes = [[_scaled_line(ln, scale) for ln in eng.read_lines(_resize(img.rgb, scale))]]
    for side in config.det_extra_sides_px:
        s2 = detection_scale(img.width, img.height, side, config.max_upscale)
        if s2 > scale * 1.2:
            passes.append([_scaled_line(ln, s2) for ln in eng.read_lines(_resize(img.rgb, s2))])
    passes = [[ln for ln in p if clean_text(ln.text)] for p in passes]
    raw = merge_lines(passes) if len(passes) > 1 else passes[0]
    mode = "detect" if raw else "none"
    if is_crop_like(img.width, img.height, config):
        rscale = max(1.0, config.rec_min_height_px / img.height)
        crop = eng.read_crop(_resize(img.rgb, rscale))
        kept = [ln for ln in raw if ln.confidence >= config.min_confidence]
        if (
            crop is not None
            and clean_text(crop.text)
            and crop.confidence >= config.min_confidence
            and (not kept or crop.confidence > _mean_conf(kept))
        ):
            raw, mode = [_scaled_line(crop, rscale)], "recognize"

    if config.script_langs and raw:
        raw = reread_scripts(img.rgb, raw, config)
    if config.rim_text and config.rim_max_circles > 0:
        rims = read_rims(img.rgb, eng, config)
        if rims:
            raw, mode = add_lines(raw, rims), "detect"

    words: list[Word] = []
    lines: list[Line] = []
    for ln in raw:
        if ln.confidence < config.min_confidence:
            continue
        split = _split_words(ln)
        if not split:
            continue
        li = len(lines)
        idx = []
        for text, conf, box in split:
            ob = _clip_box(box, img.width, img.height)
            idx.append(len(words))
            words.append(Word(text, float(conf), ob, _bearing(ob, img.width, hfov, heading), li))
        lb = _clip_box(_quad_box(ln.quad), img.width, img.height)
        lines.append(
            Line(
                clean_text(ln.text),
                float(ln.confidence),
                lb,
                _bearing(lb, img.width, hfov, heading),
                tuple(idx),
            )
        )
    if not words:
        log.info("no text found in %s", img.path)
    return SpotResult(
        image=img.path,
        width=img.width,
        height=img.height,
        engine=eng.name,
        words=tuple(words),
        lines=tuple(lines),
        heading_deg=heading,
        hfov_deg=float(hfov),
        mode=mode if words else "none",
        elapsed_s=time.perf_counter() - t0,
    )


def reread_scripts(
    rgb: NDArray[np.uint8], raw: Sequence[RawLine], config: SpottingConfig
) -> list[RawLine]:
    """Give every line read less confidently than ``config.script_reread_below`` a second
    reading in ``config.script_langs`` (:func:`geosense.signs.scripts.best_script_reading`);
    the line keeps its detected quad, the reading brings its own word boxes. ``raw`` is in
    the pixels of ``rgb``."""
    langs = check_langs(config.script_langs)
    out = []
    for ln in raw:
        if ln.confidence >= config.script_reread_below:
            out.append(ln)
            continue
        crop, ox, oy, s = line_crop(rgb, _quad_box(ln.quad), config.script_min_height_px)
        best = best_script_reading(
            crop, langs, min_confidence=max(config.script_min_confidence, ln.confidence)
        )
        if best is None:
            out.append(ln)
            continue
        text, conf, pieces = best
        quads = tuple((t, c, _corners(b) / s + (ox, oy)) for t, c, b in pieces)
        log.debug("script re-reading %r (%.2f) -> %r (%.2f)", ln.text, ln.confidence, text, conf)
        out.append(RawLine(text, conf, ln.quad, quads))
    return out


def read_rims(rgb: NDArray[np.uint8], eng: OcrEngine, config: SpottingConfig) -> list[RawLine]:
    """Lines read along the rims of the round signs in ``rgb`` (:mod:`geosense.signs.rims`):
    confident ones (``config.rim_min_confidence``) of two or more characters, with their arc
    outlines and word boxes in the pixels of ``rgb``."""
    out = []
    for circle in find_round_signs(rgb, max_circles=int(config.rim_max_circles)):
        for strip in rim_strips(rgb, circle, min_height_px=config.rec_min_height_px):
            for ln in eng.read_lines(strip.image):
                text = clean_text(ln.text)
                if ln.confidence < config.rim_min_confidence or len(text.replace(" ", "")) < 2:
                    continue
                outline = strip.outline(ln.quad)
                pieces = tuple(
                    (t, c, _corners(_quad_box(strip.outline(q, n=4)))) for t, c, q in ln.pieces
                )
                out.append(
                    RawLine(ln.text, ln.confidence, _corners(_quad_box(outline)), pieces, outline)
                )
                log.debug("rim text (%s arc) %r (%.2f)", strip.which, text, ln.confidence)
    return out


def _polygon(ln: RawLine) -> Any:
    import shapely

    poly = shapely.Polygon(ln.outline if ln.outline is not None else ln.quad)
    return poly if poly.is_valid else poly.buffer(0)


def add_lines(
    raw: Sequence[RawLine], extra: Sequence[RawLine], *, overlap: float = 0.3
) -> list[RawLine]:
    """``raw`` plus the ``extra`` lines (rim text) that no better line covers.

    An extra line that overlaps a line of ``raw`` (more than ``overlap`` of the smaller
    outline's area; curved outlines are compared as polygons) replaces it when it reads more
    (confidence x length) and is dropped otherwise. Extra lines that overlap each other keep
    the better one.
    """
    kept = list(raw)
    polys = [_polygon(ln) for ln in kept]
    for ln in sorted(extra, key=lambda x: -_line_score(x)):
        p = _polygon(ln)
        hits = []
        for i, q in enumerate(polys):
            small = min(p.area, q.area)
            if small > 0 and p.intersection(q).area / small > overlap:
                hits.append(i)
        if any(_line_score(kept[i]) >= _line_score(ln) for i in hits):
            continue
        kept = [k for i, k in enumerate(kept) if i not in hits] + [ln]
        polys = [q for i, q in enumerate(polys) if i not in hits] + [p]
    return kept


def _clip_box(b: Sequence[float], width: int, height: int) -> Box:
    x0 = min(max(b[0], 0.0), width)
    x1 = min(max(b[2], 0.0), width)
    y0 = min(max(b[1], 0.0), height)
    y1 = min(max(b[3], 0.0), height)
    return (float(x0), float(y0), float(x1), float(y1))


def _bearing(box: Box, width: int, hfov: float, heading: float | None) -> float | None:
    if heading is None:
        return None
    u = 0.5 * (box[0] + box[2])
    return float(column_bearing_deg(u, width, hfov, heading))


def spot_many(
    images: Sequence[str | os.PathLike[str]],
    *,
    headings_deg: Sequence[float | None] | None = None,
    hfov_deg: float | None = None,
    config: SpottingConfig = SpottingConfig(),
    progress: bool = True,
) -> list[SpotResult]:
    """:func:`spot` over several photos (all are validated first, so a bad file fails fast)."""
    from tqdm import tqdm

    if headings_deg is not None and len(headings_deg) != len(images):
        raise InputError(
            f"{len(images)} image(s) but {len(headings_deg)} heading(s): give one heading per image"
        )
    loaded = [load_image(p) for p in images]
    heads = list(headings_deg) if headings_deg is not None else [None] * len(loaded)
    eng = get_engine(config)
    it = zip(loaded, heads, strict=True)
    bar = tqdm(
        it, total=len(loaded), desc="reading", unit="img", disable=not progress or len(loaded) < 3
    )
    return [spot(im, heading_deg=h, hfov_deg=hfov_deg, config=config, engine=eng) for im, h in bar]
