"""`geosense simulate` commands."""

from __future__ import annotations

import typer

app = typer.Typer(help="Simulate street-level datasets on a real OSM map.", no_args_is_help=True)
