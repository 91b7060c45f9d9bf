"""Helpers of the server tests: a known-good observation set, the command line's JSON, and
``LiveServer``, which runs ``geosense serve`` as a child process on a free port of 127.0.0.1 and
stops it with SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
from cli_harness import run_inprocess

# the trio of Helsinki street names that localizes (a pose near Arkadiankatu)
HELSINKI_OBS = [
    {"text": "Arkadiankatu", "bearing_deg": 213.3},
    {"text": "Mannerheimintie", "bearing_deg": 164.8},
    {"text": "Mannerheimintie", "bearing_deg": 314.3, "confidence": 0.9},
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def cli_json(args: list[str]) -> Any:
    """Run ``geosense ARGS`` in this process and parse its JSON output (exit 0 asserted)."""
    res = run_inprocess(args)
    assert res.code == 0, res.stderr
    return json.loads(res.stdout)


@dataclass
class LiveServer:
    """``geosense serve`` in a child process; ``url`` once it answers ``/healthz``."""

    args: list[str]
    log: Path
    port: int = field(default_factory=free_port)
    proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout_s: float = 180.0) -> LiveServer:
        cmd = [sys.executable, "-m", "geosense.cli", "serve", *self.args, "--port", str(self.port)]
        self._log = open(self.log, "wb")
        self.proc = subprocess.Popen(
            cmd,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise AssertionError(f"server exited {self.proc.returncode}:\n{self.output()}")
            try:
                if httpx.get(self.url + "/healthz", timeout=2.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        self.kill()
        raise AssertionError(f"server did not answer within {timeout_s} s:\n{self.output()}")

    def stop(self, timeout_s: float = 60.0) -> int:
        """SIGTERM, then wait; returns the exit code."""
        assert self.proc is not None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise
        self._log.close()
        return code

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        if hasattr(self, "_log"):
            self._log.close()

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""
