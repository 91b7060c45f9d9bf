"""`geosense signs` commands."""

from __future__ import annotations

import typer

app = typer.Typer(
    help="Sign localization: read signs, locate from words and bearings.", no_args_is_help=True
)
