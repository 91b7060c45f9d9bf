"""`geosense photos` commands."""

from __future__ import annotations

import typer

app = typer.Typer(
    help="Photo geotagging (AMIGO): index geotagged photos, locate a query photo.",
    no_args_is_help=True,
)
