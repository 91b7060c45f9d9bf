"""`geosense eval` commands."""

from __future__ import annotations

import typer

app = typer.Typer(
    help="Evaluate both pipelines and write paper-style reports.", no_args_is_help=True
)
