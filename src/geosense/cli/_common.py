"""Small helpers shared by the command modules: JSON output and the options every command spells
the same way (``--seed``, ``-o``, ``--config``, ``--set``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, TypeVar

import typer

T = TypeVar("T")

MAX_SEED = 2**63 - 1
"""Largest ``--seed`` accepted (numpy seeds any non-negative integer; this keeps it an int64)."""


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented UTF-8 JSON on stdout.

    Text that UTF-8 cannot carry (a lone surrogate such as ``"\\ud800"``, read from a user's
    file) is written as a JSON ``\\u`` escape instead of failing half-way.
    """
    text = json.dumps(obj, indent=2, ensure_ascii=False)
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        text = json.dumps(obj, indent=2, ensure_ascii=True)
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def seed_option(default: int = 0, help: str = "Random seed (an integer >= 0).") -> Any:
    """The ``--seed`` option: an integer in ``[0, 2**63 - 1]``, checked by the parser (so
    ``--seed -1`` is a one-line usage error before any work starts)."""
    return typer.Option(default, "--seed", min=0, max=MAX_SEED, help=help)


def output_option(help: str) -> Any:
    """The required ``-o/--out`` folder option."""
    return typer.Option(..., "-o", "--out", help=help)


def config_option() -> Any:
    """``--config FILE``: a JSON object of settings (``"preset": NAME`` allowed)."""
    return typer.Option(None, "--config", help="JSON file of settings overriding the defaults.")


def set_option() -> Any:
    """``--set key=value`` (repeatable): one setting, its value parsed as JSON when it can be."""
    return typer.Option(
        None, "--set", help="One setting, key=value (repeatable; the value is JSON or a string)."
    )


def workers_option() -> Any:
    """``--workers N``: 1 runs in-process (no Ray); N > 1 starts a local Ray runtime of N CPUs
    (with ``--ray-address``: at most N tasks at once on that cluster). Checked by the library
    (:func:`geosense.parallel.check_workers`), so a bad value is a one-line user error."""
    return typer.Option(
        None,
        "--workers",
        help="Processes to run on: 1 = in-process (default); N = a local Ray runtime of N CPUs.",
    )


def ray_address_option() -> Any:
    """``--ray-address HOST:PORT``: join a running Ray cluster (default ``$RAY_ADDRESS``)."""
    return typer.Option(
        None,
        "--ray-address",
        help="Join the Ray cluster at HOST:PORT (default: $RAY_ADDRESS; see docs/scale.md).",
    )


def load_config(cls: type[T], config: Path | None, sets: list[str] | None, **options: Any) -> T:
    """A config of ``cls`` from a ``--config`` file, then ``--set`` pairs, then the command's
    own options (``None`` values skipped), all checked by :func:`geosense.config.load`."""
    from geosense import config as C

    cfg = C.load_file(cls, config) if config is not None else C.load(cls, {})
    mapping = {**C.settings(sets or []), **{k: v for k, v in options.items() if v is not None}}
    return C.load(cls, mapping, base=cfg) if mapping else cfg


def _checked(callback: Any, check: Any) -> Any:
    def run(ctx: Any, param: Any, value: Any) -> Any:
        if callback is not None:
            value = callback(ctx, param, value)
        if value is not None and not ctx.resilient_parsing:
            check(param, value)
        return value

    return run


def _check_out(param: Any, value: Any) -> None:
    from geosense.atomic import check_output_location

    check_output_location(Path(value))


def _check_seed(param: Any, value: Any) -> None:
    from geosense.errors import InputError

    if isinstance(value, int) and not 0 <= value <= MAX_SEED:
        raise InputError(f"--seed must be an integer in [0, 2**63 - 1], got {value}")


def guard_options(command: Any) -> Any:
    """Give every ``-o/--out`` and ``--seed`` option of ``command`` (a Click command or group,
    recursively) the checks every command shares, run while the arguments are parsed, before
    any work: an output folder's location (:func:`geosense.atomic.check_output_location`) and
    a seed's range. Returns ``command``."""
    for param in getattr(command, "params", []):
        opts = set(getattr(param, "opts", ())) | set(getattr(param, "secondary_opts", ()))
        if getattr(param, "param_type_name", "") != "option":
            continue
        if "-o" in opts or "--out" in opts:
            param.callback = _checked(param.callback, _check_out)
        elif "--seed" in opts:
            param.callback = _checked(param.callback, _check_seed)
    for sub in getattr(command, "commands", {}).values():
        guard_options(sub)
    return command
