"""Running the ``geosense`` command line in tests, and the checks every bad-input case shares.

``run_cli`` runs the real console entry point in a child process (so a native crash, a
traceback from a C library or a stray progress bar on fd 2 is seen as a user would see it);
``run_inprocess`` calls ``geosense.cli.main`` in this process for the cheap cases.
``assert_user_error`` is the contract of issue-free bad input: exit code 2, exactly one line on
stderr starting ``geosense: error:``, no traceback. ``snapshot`` records a folder's bytes so a
test can assert a pre-existing output (or an unrelated folder) is untouched afterwards.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ERROR_PREFIX = "geosense: error: "


@dataclass(frozen=True)
class CliResult:
    code: int
    stdout: str
    stderr: str

    @property
    def stderr_lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]


def run_cli(
    args: list[str],
    *,
    cwd: str | os.PathLike[str] | None = None,
    stdin: str | None = None,
    env: dict[str, str] | None = None,
    timeout: float = 300.0,
) -> CliResult:
    """``python -m geosense.cli ARGS`` in a child process; returns its exit code and output."""
    full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    proc = subprocess.run(
        [sys.executable, "-m", "geosense.cli", *map(str, args)],
        cwd=cwd,
        input=stdin,
        capture_output=True,
        text=True,
        env=full_env,
        timeout=timeout,
        check=False,
    )
    return CliResult(proc.returncode, proc.stdout, proc.stderr)


def run_inprocess(args: list[str], *, cwd: str | os.PathLike[str] | None = None) -> CliResult:
    """``geosense.cli.main(ARGS)`` in this process (stdout/stderr captured at the Python level
    only: use :func:`run_cli` where a native library may write to the file descriptors)."""
    from geosense.cli import main

    out, err = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        contextlib.chdir(cwd or os.getcwd()),
    ):
        code = main([str(a) for a in args])
    return CliResult(code, out.getvalue(), err.getvalue())


def assert_user_error(result: CliResult, *, contains: str | None = None) -> str:
    """Exit code 2, one stderr line ``geosense: error: ...``, no traceback; returns the message
    (without the prefix)."""
    lines = result.stderr_lines
    assert "Traceback" not in result.stderr, result.stderr
    assert result.code == 2, f"exit {result.code}, stderr:\n{result.stderr}"
    assert len(lines) == 1, f"expected one stderr line, got {len(lines)}:\n{result.stderr}"
    assert lines[0].startswith(ERROR_PREFIX), lines[0]
    message = lines[0][len(ERROR_PREFIX) :]
    if contains is not None:
        assert contains.lower() in message.lower(), f"{contains!r} not in {message!r}"
    return message


def snapshot(path: str | os.PathLike[str]) -> dict[str, str]:
    """Relative path -> SHA-256 of every file under ``path`` (folders as ``"<dir>"``), or
    ``{}`` when ``path`` does not exist; compare two snapshots to prove nothing changed."""
    root = Path(path)
    if not root.exists():
        return {}
    if root.is_file():
        return {".": hashlib.sha256(root.read_bytes()).hexdigest()}
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = "<dir>" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out
