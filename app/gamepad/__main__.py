"""``python -m app.gamepad``: drive the capsule from a game controller (SDL), like a console tab.

Takes the lease as ``--client-id`` (declaring its liveliness token), then, while the enabling
button is held, sends capsule-frame twists (``magcap/cmd/twist``) from the sticks and triggers at
the mapping's rate; the E-STOP button sends ``magcap/cmd/estop``. Talks to the backend over Zenoh
on ``tcp/127.0.0.1:ZENOH_PORT`` (multicast scouting off), or the endpoints of
``--zenoh-config FILE``. The mapping (``--mapping FILE``, TOML) defaults to
``assets/gamepad.toml``. Without a game controller it waits for one and says so.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading

from app.bus import Bus
from app.gamepad.device import GamepadDevice
from app.gamepad.mapping import DEFAULT_MAPPING_FILE, load_mapping
from app.gamepad.node import POLL_HZ, GamepadNode
from server import protocol as proto
from server.zenoh_config import add_client_arguments, client_config, summary
from sim.errors import MagcapError


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m app.gamepad", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--mapping",
        metavar="FILE",
        default=str(DEFAULT_MAPPING_FILE),
        help="the mapping file, TOML (default: assets/gamepad.toml, which documents every key)",
    )
    add_client_arguments(parser)
    parser.add_argument(
        "--client-id",
        default=f"gamepad-{os.getpid()}",
        help="this node's id on the bus, the lease holder's (default gamepad-<pid>)",
    )
    parser.add_argument(
        "--log-level", default="WARNING", choices=["DEBUG", "INFO", "WARNING", "ERROR"]
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(
        level=args.log_level, format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    try:
        proto.alive_client_key(args.client_id)
        mapping = load_mapping(args.mapping)
        config = client_config(args.zenoh_port, args.zenoh_config)
        device = GamepadDevice()
    except MagcapError as exc:
        print(f"python -m app.gamepad: {exc}", file=sys.stderr)
        return 2
    print(f"python -m app.gamepad: zenoh {summary(config)}", file=sys.stderr)

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    bus = Bus(config, args.client_id, media=False)
    bus.start()
    try:
        GamepadNode(bus, device, mapping).run(stop, POLL_HZ)
    finally:
        # Close Zenoh explicitly (an open session keeps the process alive); the bus sends the
        # node's last zero twist and lease release first.
        bus.close()
        device.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
