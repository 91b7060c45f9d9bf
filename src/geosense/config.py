"""Building frozen configuration dataclasses from user dictionaries (JSON files, ``--config``).

Every stage keeps its settings in a frozen dataclass with documented defaults; this is the one
place that turns a user's dict into one, so every stage rejects unknown keys the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any, TypeVar

from geosense.errors import InputError

T = TypeVar("T")


def from_dict(cls: type[T], d: Mapping[str, Any], *, what: str, lists_to_tuples: bool = True) -> T:
    """``cls(**d)``, after checking that every key of ``d`` is a field of ``cls``.

    JSON lists become tuples (frozen configs hold tuples) unless ``lists_to_tuples`` is false.

    Raises
    ------
    InputError
        ``"unknown <what>: a, b"`` for unknown keys; ``d`` not a mapping.

    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class C:
    ...     n: int = 1
    ...     sizes: tuple[int, ...] = ()
    >>> from_dict(C, {"sizes": [1, 2]}, what="C settings")
    C(n=1, sizes=(1, 2))
    >>> from_dict(C, {"m": 2, "k": 3}, what="C settings")
    Traceback (most recent call last):
    ...
    geosense.errors.InputError: unknown C settings: k, m
    """
    if not isinstance(d, Mapping):
        raise InputError(f"{what.split()[0]} configuration must be a JSON object")
    unknown = sorted(set(d) - {f.name for f in fields(cls)})  # type: ignore[arg-type]
    if unknown:
        raise InputError(f"unknown {what}: {', '.join(unknown)}")
    if lists_to_tuples:
        d = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
    return cls(**d)
