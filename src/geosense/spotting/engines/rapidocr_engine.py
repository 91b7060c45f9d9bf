"""The RapidOCR engine: PP-OCR detection + recognition through ONNX Runtime.

The PyPI wheel ships the PP-OCR models (nothing is downloaded); your own detection or
recognition model (``SpottingConfig.det_model`` / ``rec_model`` / ``rec_keys``) replaces them.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from geosense.errors import InputError, first_line
from geosense.spotting.boxes import corners
from geosense.spotting.config import SpottingConfig
from geosense.spotting.engines.base import thread_count
from geosense.spotting.types import RawLine

__all__ = ["RapidOcrEngine"]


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
    SETTINGS: ClassVar[tuple[str, ...]] = (
        "det_box_thresh",
        "det_unclip_ratio",
        "det_thresh",
        "use_cls",
        "det_model",
        "rec_model",
        "rec_keys",
        "threads",
    )

    def __init__(self, config: SpottingConfig | None = None) -> None:
        try:
            from rapidocr import RapidOCR
        except ImportError as exc:  # pragma: no cover - it is a dependency
            raise InputError(f"RapidOCR is not installed: {exc}") from None
        config = config if config is not None else SpottingConfig()
        threads = thread_count(config.threads)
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
        self._use_cls = bool(config.use_cls)
        self._box_thresh = float(config.det_box_thresh)
        self._unclip_ratio = float(config.det_unclip_ratio)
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
            use_cls=self._use_cls,
            use_rec=True,
            return_word_box=True,
            return_single_char_box=False,
            text_score=0.0,
            box_thresh=self._box_thresh,
            unclip_ratio=self._unclip_ratio,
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
        quad = corners((0.0, 0.0, float(w), float(h)))
        return RawLine(str(txts[0]), float(out.scores[0]), quad)
