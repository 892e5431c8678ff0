"""``python -m app``: the browser console, a Zenoh client of ``python -m server``.

Serves a viser page on ``http://HOST:PORT`` (127.0.0.1:8080 by default: loopback only unless
told otherwise) and talks to the backend over Zenoh (``tcp/127.0.0.1:ZENOH_PORT`` by default,
or the endpoints of ``--zenoh-config FILE``). Start it before or after the backend: it shows
"disconnected" until the backend's liveliness token appears, and recovers when the backend
restarts.

``python -m app --gamepad [...]`` runs the gamepad node instead (``python -m app.gamepad``, whose
options follow: ``--mapping``, ``--zenoh-port``, ``--zenoh-config``, ``--client-id``).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

import viser

from app.bus import Bus
from app.console import PLOT_HZ, SLOW_HZ, UI_HZ, Console
from app.drill_reference import DEFAULT_REFERENCE, DrillReference
from server import protocol as proto
from server.zenoh_config import add_client_arguments, client_config, summary
from sim.errors import MagcapError
from sim.params import load_params

log = logging.getLogger("app")

DEFAULT_HTTP_PORT = 8080
DEFAULT_HOST = "127.0.0.1"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m app", description=__doc__.split("\n")[0])
    parser.add_argument(
        "--host", default=DEFAULT_HOST, help="address the web page binds (default %(default)s)"
    )
    parser.add_argument(
        "--port", type=int, default=DEFAULT_HTTP_PORT, help="web page port (default %(default)s)"
    )
    add_client_arguments(parser)
    parser.add_argument(
        "--client-id",
        default=f"console-{os.getpid()}",
        help="this console's id on the bus; browser tabs are <id>.<n> (default console-<pid>)",
    )
    parser.add_argument(
        "--ui-hz", type=float, default=UI_HZ, help="state apply rate (default %(default)s)"
    )
    parser.add_argument(
        "--drill-reference",
        metavar="FILE",
        default=str(DEFAULT_REFERENCE),
        help="the expert's reference on the drills: a metrics.json of python -m sim.experiments "
        "drills (default: the shipped one)",
    )
    parser.add_argument(
        "--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"]
    )
    parser.add_argument(
        "--gamepad",
        action="store_true",
        help="run the gamepad node instead of the web page (python -m app.gamepad --help)",
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--gamepad" in argv:
        # Imported here: the web console never loads SDL.
        from app.gamepad.__main__ import main as gamepad_main

        return gamepad_main([a for a in argv if a != "--gamepad"])
    args = parse_args(argv)
    logging.basicConfig(
        level=args.log_level, format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    try:
        proto.alive_client_key(args.client_id)
        config = client_config(args.zenoh_port, args.zenoh_config)
        params = load_params()
    except MagcapError as exc:
        print(f"python -m app: {exc}", file=sys.stderr)
        return 2
    log.info("zenoh: %s", summary(config))

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())

    bus = Bus(config, args.client_id)
    bus.start()
    server = viser.ViserServer(
        host=args.host, port=args.port, label="magcap console", verbose=False
    )
    try:
        console = Console(
            server, bus, params, ui_hz=args.ui_hz, slow_hz=SLOW_HZ, plot_hz=PLOT_HZ,
            reference=DrillReference.load(args.drill_reference),
        )  # fmt: skip
        console.start()
        log.info("console %s serving http://%s:%d", args.client_id, args.host, server.get_port())
        stop.wait()
        console.stop()
    finally:
        # Close Zenoh explicitly: an open session's threads would keep the process alive.
        server.stop()
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
