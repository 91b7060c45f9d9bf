"""Loading the simulator's settings and checking its counts and seeds.

Every simulator config is a frozen dataclass read with :func:`geosense.config.load` (keys
checked, values converted and type-checked from the fields' hints, NaN and infinity refused).
One addition here: a nested config given as an object *changes* the field's current value
instead of starting from the nested class's defaults, so ``{"gps": {"p_outlier": 0.2,
"p_multipath": 0.4}}`` in a photo-collection config edits the crowd-sourced GPS model that
field holds, not the phone model that :class:`~geosense.sim.gps_error.GpsErrorModel`
defaults to. ``"preset": NAME`` at any level starts that level from a named preset.

Dotted keys (``--set world.map_error.enabled=false``) address nested fields.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from geosense import config as _config
from geosense.atomic import check_output_dir
from geosense.errors import InputError

T = TypeVar("T")

MAX_POSES = 100_000
"""Largest ``--poses`` of ``simulate signs`` / ``simulate protocol`` (a walk renders ~3
photos per pose at ~0.3 s each: 100 000 poses are about a day of CPU)."""
MAX_PHOTOS = 100_000
"""Largest ``--photos`` of ``simulate photos`` (about 8 hours of CPU at ~0.3 s per photo)."""
MAX_QUERIES = 10_000
"""Largest ``--queries`` of ``simulate photos``."""
MAX_SEED = 2**63 - 1
"""Seeds are integers in ``[0, MAX_SEED]``."""


def check_count(name: str, n: Any, maximum: int) -> int:
    """``n`` as an int when it is an integer in ``[1, maximum]``, else :class:`InputError`.

    >>> check_count("--poses", 3, MAX_POSES)
    3
    >>> check_count("--photos", 1_000_000_000, MAX_PHOTOS)
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: --photos must be at most 100000, got 1000000000
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise InputError(f"{name} must be an integer >= 1, got {n}")
    if n > maximum:
        raise InputError(f"{name} must be at most {maximum}, got {n}")
    return int(n)


def check_seed(seed: Any) -> int:
    """``seed`` as an int when it is an integer in ``[0, MAX_SEED]``, else :class:`InputError`.

    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: --seed must be an integer in [0, 9223372036854775807], got -1
    """
    if (
        isinstance(seed, bool)
        or not isinstance(seed, int | np.integer)
        or not 0 <= seed <= MAX_SEED
    ):
        raise InputError(f"--seed must be an integer in [0, {MAX_SEED}], got {seed}")
    return int(seed)


def _nested_fields(cls: type) -> dict[str, type]:
    hints = typing.get_type_hints(cls)
    return {
        f.name: hints[f.name]
        for f in dataclasses.fields(cls)
        if isinstance(hints.get(f.name), type) and dataclasses.is_dataclass(hints[f.name])
    }


def load_config(
    cls: type[T],
    mapping: Mapping[str, Any] | None,
    *,
    base: T | None = None,
    what: str | None = None,
) -> T:
    """:func:`geosense.config.load`, with nested configs edited in place (module docstring).

    >>> from geosense.sim.scenarios import PhotoCollectionConfig
    >>> cfg = load_config(PhotoCollectionConfig, {"gps": {"core_sigma_m": 4.0}})
    >>> cfg.gps.core_sigma_m, cfg.gps.outlier_range_m  # the rest of the crowd model is kept
    (4.0, (80.0, 250.0))
    >>> load_config(PhotoCollectionConfig, {"gps": {"p_core": float("nan")}})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: PhotoCollectionConfig: gps: p_core must be a finite number, got nan
    """
    label = what or getattr(cls, "CONFIG_NAME", cls.__name__)
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, Mapping):
        raise InputError(f"{label}: settings must be a JSON object, got {type(mapping).__name__}")
    data = dict(mapping)
    start: Any = base
    if "preset" in data:
        start = _config.load(cls, {"preset": data.pop("preset")}, what=label)
    current = start if start is not None else cls()
    for key, sub in _nested_fields(cls).items():
        if isinstance(data.get(key), Mapping):
            data[key] = load_config(
                sub, data[key], base=getattr(current, key), what=f"{label}: {key}"
            )
    return _config.load(cls, data, base=start, what=label)


def read_settings_file(path: str | Path) -> dict[str, Any]:
    """The JSON object of a settings file (``--config``), or :class:`InputError`."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"config file not found: {path}") from None
    except IsADirectoryError:
        raise InputError(f"config file is a folder: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        reason = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
        raise InputError(f"cannot read config {path}: {reason.splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise InputError(f"config {path} must be a JSON object, got {type(data).__name__}")
    return data


def load_config_file(cls: type[T], path: str | Path, *, base: T | None = None) -> T:
    """:func:`load_config` from a JSON file (an object of settings)."""
    return load_config(cls, read_settings_file(path), base=base)


def check_output(out: str | Path) -> Path:
    """Fail early (before a world is built or an extract read) on an output folder the
    dataset writer would refuse: a missing parent, a file, a folder that is not empty, the
    working directory or a parent of it."""
    return check_output_dir(out, overwrite=False)


def nest_dotted(pairs: Sequence[str]) -> dict[str, Any]:
    """The ``--set`` strings as a nested mapping: ``a.b=1`` -> ``{"a": {"b": 1}}``.

    >>> nest_dotted(["world.map_error.enabled=false", "compass_sigma_deg=5"])
    {'world': {'map_error': {'enabled': False}}, 'compass_sigma_deg': 5}
    >>> nest_dotted(["a=1", "a.b=2"])
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: --set a.b: a is not a group of settings
    """
    out: dict[str, Any] = {}
    for key, value in _config.settings(pairs).items():
        parts = key.split(".")
        if any(not p for p in parts):
            raise InputError(f"--set: bad key {key!r}")
        node = out
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise InputError(f"--set {key}: {p} is not a group of settings")
            node = nxt
        if isinstance(node.get(parts[-1]), dict):
            raise InputError(f"--set {key}: {parts[-1]} is a group of settings")
        node[parts[-1]] = value
    return out


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over`` laid on ``base``, nested objects merged key by key.

    >>> merge({"world": {"p_no_sign": 0.1}, "width": 3}, {"world": {"p_brand": 0.0}})
    {'world': {'p_no_sign': 0.1, 'p_brand': 0.0}, 'width': 3}
    """
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out
