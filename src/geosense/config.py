"""One loader for every frozen configuration dataclass (JSON files, ``--config``, ``--set``).

Every stage keeps its settings in a frozen dataclass with documented defaults. This module is
the one place that turns a user's mapping into one: keys are checked against the fields, values
are converted and checked against the fields' type hints (``int``, ``float``, ``bool``, ``str``,
``Literal[...]``, ``X | None``, ``tuple[...]``, ``list[...]``, ``dict[str, ...]``, ``Path`` and
nested config dataclasses), non-finite numbers are refused, and named presets live on the class
itself (a ``presets()`` classmethod returning ``{name: instance}``), selected by a ``"preset"``
key. Errors are :class:`~geosense.errors.InputError` with one line that names the setting.

    load(cls, mapping)             -> a new instance (defaults, or the named preset, + mapping)
    load(cls, mapping, base=obj)   -> ``obj`` with the mapping's keys changed
    load_file(cls, path)           -> the same, from a JSON file
    settings(["k=v", ...])         -> the mapping of the CLI's ``--set`` strings (JSON values)
    to_dict(obj)                   -> a JSON-ready dict (tuples as lists, nested configs as dicts)
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar, Union

from geosense.errors import InputError

T = TypeVar("T")


def _label(cls: type) -> str:
    return getattr(cls, "CONFIG_NAME", cls.__name__)


def _presets(cls: type) -> dict[str, Any]:
    """The named presets of a config class: ``"default"`` (``None``: the class defaults) plus
    whatever its ``presets()`` classmethod returns."""
    named: dict[str, Any] = {"default": None}
    if hasattr(cls, "presets"):
        named.update(cls.presets())
    return named


def load(
    cls: type[T],
    mapping: Mapping[str, Any] | None,
    *,
    base: T | None = None,
    what: str | None = None,
) -> T:
    """Build a ``cls`` from ``mapping``: keys checked, values converted from the type hints.

    Parameters
    ----------
    cls : a (frozen) dataclass type.
    mapping : field name -> value (JSON-like); ``"preset": NAME`` starts from a named preset
        of ``cls`` (its ``presets()`` classmethod, plus ``"default"``) instead of ``base``.
        ``None`` is an empty mapping.
    base : the instance whose values are kept for the keys ``mapping`` does not set
        (default: the class defaults).
    what : how the error messages name the config (default ``cls.CONFIG_NAME`` or the class
        name).

    Raises
    ------
    InputError
        Unknown keys, a value of the wrong type, a non-finite number, an unknown preset, a
        mapping that is not an object, or the class's own check (``__post_init__``) failing.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class C:
    ...     n: int = 1
    ...     sizes: tuple[float, ...] = ()
    ...     mode: Literal["a", "b"] = "a"
    ...     limit_m: float | None = None
    >>> load(C, {"sizes": [1, 2.5], "limit_m": 3})
    C(n=1, sizes=(1.0, 2.5), mode='a', limit_m=3.0)
    >>> load(C, {"m": 2, "k": 3})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: C: unknown settings: k, m
    >>> load(C, {"n": "20"})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: C: n must be an integer, got '20'
    >>> load(C, {"mode": "c"})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: C: mode must be one of 'a', 'b', got 'c'
    >>> load(C, {"limit_m": float("nan")})
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: C: limit_m must be a finite number, got nan
    >>> load(C, {"n": 5}, base=C(n=2, mode="b"))
    C(n=5, sizes=(), mode='b', limit_m=None)
    """
    label = what or _label(cls)
    if mapping is None:
        mapping = {}
    if not isinstance(mapping, Mapping):
        raise InputError(f"{label}: settings must be a JSON object, got {_short(mapping)}")
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")  # a programming error, not a user's
    data = dict(mapping)
    start: Any = base
    if "preset" in data and "preset" not in _field_names(cls):
        name = data.pop("preset")
        named = _presets(cls)
        if not isinstance(name, str) or name not in named:
            raise InputError(
                f"{label}: unknown preset {_short(name)} (one of {', '.join(sorted(named))})"
            )
        start = named[name]
    unknown = sorted(set(data) - _field_names(cls), key=str)
    if unknown:
        raise InputError(f"{label}: unknown settings: {', '.join(map(str, unknown))}")
    hints = typing.get_type_hints(cls)
    values = {
        key: _convert(value, hints.get(key, Any), f"{label}: {key}", key)
        for key, value in data.items()
    }
    try:
        if start is None:
            return cls(**values)
        return dataclasses.replace(start, **values)
    except InputError:
        raise
    except (TypeError, ValueError) as exc:
        raise InputError(f"{label}: {exc}") from None


def load_file(cls: type[T], path: str | Path, *, base: T | None = None) -> T:
    """:func:`load` from a JSON file (an object of settings, ``"preset"`` allowed)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"config file not found: {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise InputError(f"cannot read config {path}: {_reason(exc)}") from None
    return load(cls, data, base=base)


def settings(pairs: Sequence[str]) -> dict[str, Any]:
    """The mapping of ``key=value`` strings (the CLI's ``--set``); a value is parsed as JSON
    when it can be, else kept as a string.

    >>> settings(["n_particles=500", "range_m=null", "match=paper", 'name="x=y"'])
    {'n_particles': 500, 'range_m': None, 'match': 'paper', 'name': 'x=y'}
    >>> settings(["oops"])
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: --set expects key=value, got 'oops'
    """
    out: dict[str, Any] = {}
    for s in pairs:
        key, sep, raw = s.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--set expects key=value, got {s!r}")
        try:
            value = json.loads(raw)
        except (json.JSONDecodeError, RecursionError):
            value = raw
        out[key.strip()] = value
    return out


def to_dict(obj: Any) -> dict[str, Any]:
    """A config as a JSON-ready dict (nested configs as dicts, tuples as lists, paths as str).

    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class C:
    ...     sizes: tuple[int, ...] = (1, 2)
    >>> to_dict(C())
    {'sizes': [1, 2]}
    """
    return _jsonable(dataclasses.asdict(obj))


def from_dict(cls: type[T], d: Mapping[str, Any], *, what: str, lists_to_tuples: bool = True) -> T:
    """Deprecated spelling of :func:`load` (kept for one release): the same checks, with the
    old message for unknown keys (``"unknown <what>: a, b"``); ``lists_to_tuples`` is ignored
    (the type hints decide)."""
    del lists_to_tuples
    if isinstance(d, Mapping):
        unknown = sorted(set(d) - _field_names(cls), key=str)
        if unknown:
            raise InputError(f"unknown {what}: {', '.join(map(str, unknown))}")
    return load(cls, d, what=what.split()[0])


# ----------------------------------------------------------------------------- conversion
def _field_names(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls) if f.init}


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _reason(exc: BaseException) -> str:
    if isinstance(exc, RecursionError):
        return "nested too deeply"
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _convert(value: Any, hint: Any, where: str, key: str) -> Any:
    """``value`` converted to ``hint``; ``InputError("<where> must be ...")`` otherwise."""
    if hint is Any or hint is object:
        return value
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        errors = []
        for option in options:
            try:
                return _convert(value, option, where, key)
            except InputError as exc:
                errors.append(str(exc))
        if len(options) == 1:
            raise InputError(errors[0])
        raise InputError(f"{where} has the wrong type, got {_short(value)}")
    if origin is Literal:
        if value in args and all(type(value) is type(a) for a in args if a == value):
            return value
        choices = ", ".join(repr(a) for a in args)
        raise InputError(f"{where} must be one of {choices}, got {_short(value)}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise InputError(f"{where} must be true or false, got {_short(value)}")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise InputError(f"{where} must be an integer, got {_short(value)}")
    if hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            try:
                number = float(value)
            except OverflowError:
                raise InputError(f"{where} is out of range") from None
            if not math.isfinite(number):
                raise InputError(f"{where} must be a finite number, got {_short(number)}")
            return number
        raise InputError(f"{where} must be a number, got {_short(value)}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise InputError(f"{where} must be a string, got {_short(value)}")
    if hint is Path:
        if isinstance(value, str | Path):
            return Path(value)
        raise InputError(f"{where} must be a path (a string), got {_short(value)}")
    if origin in (tuple, list, Sequence):
        if isinstance(value, str | bytes) or not isinstance(value, list | tuple):
            raise InputError(f"{where} must be a list, got {_short(value)}")
        if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise InputError(f"{where} must have {len(args)} items, got {len(value)}")
            pairs = zip(value, args, strict=True)
            items = [_convert(v, a, f"{where}[{i}]", key) for i, (v, a) in enumerate(pairs)]
        else:
            item_hint = args[0] if args else Any
            items = [_convert(v, item_hint, f"{where}[{i}]", key) for i, v in enumerate(value)]
        return list(items) if origin is list else tuple(items)
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise InputError(f"{where} must be an object, got {_short(value)}")
        val_hint = args[1] if len(args) == 2 else Any
        return {str(k): _convert(v, val_hint, f"{where}.{k}", key) for k, v in value.items()}
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if isinstance(value, hint):
            return value
        if isinstance(value, Mapping):
            return load(hint, value, what=where)
        raise InputError(f"{where} must be an object, got {_short(value)}")
    if isinstance(hint, type):
        if isinstance(value, hint):
            return value
        raise InputError(f"{where} must be a {hint.__name__}, got {_short(value)}")
    return value


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value
