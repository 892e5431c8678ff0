"""Zenoh session configs of the backend and the console.

The default keeps all traffic on loopback: peer mode, multicast scouting and gossip off, the
backend listening on ``tcp/127.0.0.1:PORT`` and each console connecting there (and listening
nowhere). A console started before the backend keeps retrying the connection.

``--zenoh-config FILE`` (JSON5, Zenoh's own format) replaces the default: mode, endpoints,
TLS, authentication and access control all come from the file. Two safety rules still apply:

- multicast scouting is always disabled (it leaves the machine), even if the file enables it;
- what the file leaves unset gets the loopback-safe default: peer mode, gossip off, and no
  listening endpoint (Zenoh's own default listens on every interface).
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import zenoh

from sim.errors import OutOfRangeError, ParameterFileError

DEFAULT_PORT = 7447
"""TCP port the backend listens on and consoles connect to."""
LOOPBACK = "127.0.0.1"

FORCED: dict[str, Any] = {"scouting/multicast/enabled": False}
"""Settings applied to every config, whatever a file says."""
SAFE_DEFAULTS: dict[str, Any] = {
    "mode": "peer",
    "scouting/gossip/enabled": False,
    "listen/endpoints": [],
    # A console started before the backend dials it again every ≤ 0.5 s (Zenoh's default backs
    # off to 4 s): it then sees the backend's start (magcap/alive/starting), not a late connect.
    "connect/retry": {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5},
}
"""Settings applied to a config from a file where the file leaves them unset."""
_RUST_LOCATION = re.compile(r" at \S+\.rs:\d+\.?")


def backend_config(port: int = DEFAULT_PORT, file: str | Path | None = None) -> zenoh.Config:
    """The backend's config: listen on ``tcp/127.0.0.1:port``, or ``file`` (``port`` then unused).

    Raises:
        OutOfRangeError: ``port`` is not in 1..65535.
        ParameterFileError: ``file`` is missing or not a valid Zenoh config.
    """
    if file is not None:
        return _from_file(file)
    return _build(listen=[endpoint(port)], connect=[])


def client_config(port: int = DEFAULT_PORT, file: str | Path | None = None) -> zenoh.Config:
    """A console's config: connect to ``tcp/127.0.0.1:port``, or ``file`` (``port`` then unused).

    Raises:
        OutOfRangeError: ``port`` is not in 1..65535.
        ParameterFileError: ``file`` is missing or not a valid Zenoh config.
    """
    if file is not None:
        return _from_file(file)
    return _build(listen=[], connect=[endpoint(port)])


def add_client_arguments(parser: argparse.ArgumentParser) -> None:
    """``--zenoh-port`` and ``--zenoh-config``: how a client (a console, the gamepad node) finds
    the backend; :func:`client_config` takes the two."""
    parser.add_argument(
        "--zenoh-port",
        type=int,
        default=DEFAULT_PORT,
        help="the backend's Zenoh port on 127.0.0.1 (default %(default)s)",
    )
    parser.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="a JSON5 Zenoh config replacing the default endpoints (then --zenoh-port is unused)",
    )


def endpoint(port: int = DEFAULT_PORT) -> str:
    """The loopback TCP endpoint ``tcp/127.0.0.1:port``; raises OutOfRangeError for a bad port."""
    if type(port) is not int or not 1 <= port <= 65535:
        raise OutOfRangeError("port", port, "an integer TCP port in 1..65535")
    return f"tcp/{LOOPBACK}:{port}"


def summary(config: zenoh.Config) -> str:
    """One line describing a config (mode, endpoints, scouting), for start-up logs."""
    keys = ("mode", "listen/endpoints", "connect/endpoints", "scouting/multicast/enabled")
    return ", ".join(f"{key}={config.get_json(key)}" for key in keys)


def _build(*, listen: list[str], connect: list[str]) -> zenoh.Config:
    config = zenoh.Config()
    settings = {**SAFE_DEFAULTS, "listen/endpoints": listen, "connect/endpoints": connect, **FORCED}
    for key, value in settings.items():
        config.insert_json5(key, json.dumps(value))
    return config


def _from_file(file: str | Path) -> zenoh.Config:
    path = Path(file)
    if not path.is_file():
        raise ParameterFileError(str(path), "no such Zenoh config file")
    try:
        config = zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh raises ZError or ValueError, with the parser's message
        problem = _RUST_LOCATION.sub("", str(exc)).strip()
        raise ParameterFileError(str(path), f"not a valid Zenoh JSON5 config: {problem}") from None
    builtin = zenoh.Config()
    for key, value in SAFE_DEFAULTS.items():
        # Unset keys read back as null, or (endpoints) as Zenoh's per-mode default.
        if config.get_json(key) in ("null", builtin.get_json(key)):
            config.insert_json5(key, json.dumps(value))
    for key, value in FORCED.items():
        config.insert_json5(key, json.dumps(value))
    return config


__all__ = [
    "DEFAULT_PORT",
    "FORCED",
    "SAFE_DEFAULTS",
    "backend_config",
    "client_config",
    "endpoint",
    "summary",
]
