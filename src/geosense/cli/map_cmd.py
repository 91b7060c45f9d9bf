"""`geosense map` commands."""

from __future__ import annotations

import typer

app = typer.Typer(help="Build and inspect OpenStreetMap landmark maps.", no_args_is_help=True)
