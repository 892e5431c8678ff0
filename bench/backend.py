"""A bench group's own backend: ``python -m server`` on a free loopback port, its output in a
log file that is kept (and named in the error) only when the group failed."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.timing import free_port

ROOT = Path(__file__).resolve().parents[1]


class BenchBackend:
    """``with BenchBackend("teleop") as b:`` starts the backend (``b.port``, ``b.proc``,
    ``b.log_name``); leaving the block stops it and removes its log unless the block raised or
    :attr:`keep_log` was set."""

    def __init__(self, name: str, *args: str) -> None:
        self.port = free_port()
        self.args = [*args, "--port", str(self.port), "--log-level", "WARNING"]
        self._log = tempfile.NamedTemporaryFile(  # noqa: SIM115 - written until the end
            prefix=f"bench-{name}-", suffix=".log", delete=False
        )
        self.log_name = self._log.name
        self.keep_log = False
        self.proc: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> BenchBackend:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server", *self.args],
            cwd=ROOT, stdout=self._log, stderr=self._log, env=env,
        )  # fmt: skip
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.proc is not None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        if exc_type is None and not self.keep_log:
            os.unlink(self.log_name)
