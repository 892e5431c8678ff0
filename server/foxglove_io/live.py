"""``--foxglove-port PORT``: the live Foxglove WebSocket server, on its own Foxglove context.

It binds loopback (127.0.0.1) unless told another address (``--foxglove-host``): the view
carries the whole session, commands included. The channels are the recording's
(:class:`server.foxglove_io.channels.ChannelSet`); what is sent once in a file (the organ's
mesh, the bodies, the camera's calibration) is sent again to each client that subscribes.
"""

from __future__ import annotations

import errno
import logging
import socket
from collections.abc import Callable

import foxglove
from foxglove.websocket import ServerListener

from sim.errors import MagcapError

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
SERVER_NAME = "magcap"


class FoxgloveServerError(MagcapError):
    """The live Foxglove server cannot listen where it was told.

    Attributes:
        host, port: The address asked for.
        problem: Why not (the port is taken, the address is not this machine's...).
    """

    def __init__(self, host: str, port: int, problem: str) -> None:
        self.host = host
        self.port = port
        self.problem = problem
        super().__init__(f"Foxglove server on {host}:{port}: {problem}")


class _Listener(ServerListener):
    def __init__(self, owner: LiveServer) -> None:
        self._owner = owner

    def on_subscribe(self, client, channel) -> None:
        try:
            self._owner.on_subscribe(channel.topic)
        except Exception:
            log.warning("answering a subscription to %s failed", channel.topic, exc_info=True)


class LiveServer:
    """The WebSocket server; :attr:`on_subscribe` ``(topic)`` is called as a client subscribes
    (in the server's thread).

    Raises:
        FoxgloveServerError: The port is taken or out of range, or the host cannot be bound.
    """

    def __init__(
        self,
        port: int,
        host: str = DEFAULT_HOST,
        on_subscribe: Callable[[str], None] = lambda _topic: None,
    ) -> None:
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise FoxgloveServerError(host, port, "a port must be in [0, 65535]")
        _check_free(host, port)
        self.context = foxglove.Context()
        self.on_subscribe: Callable[[str], None] = lambda _topic: None
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME,
                host=host,
                port=port,
                context=self.context,
                server_listener=_Listener(self),
            )
        except Exception as exc:  # foxglove.FoxgloveError: the bind failed
            raise FoxgloveServerError(host, port, str(exc)) from None
        self.host = host
        self.port = self._server.port
        log.info("Foxglove live view: ws://%s:%d", host, self.port)

    def poll(self, now_s: float) -> None:
        """Nothing to do periodically (the server sends as messages are logged)."""

    def close(self) -> None:
        self._server.stop()


def _check_free(host: str, port: int) -> None:
    """Bind the address once ourselves, for a clear error before the SDK's."""
    if port == 0:
        return
    try:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind((host, port))
    except OSError as exc:
        why = "the port is in use" if exc.errno == errno.EADDRINUSE else str(exc)
        raise FoxgloveServerError(host, port, why) from None
