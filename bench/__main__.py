"""``python -m bench [--json] [--only GROUP ...]``: measure and print the project's figures."""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys

from bench import control, gate, physics, server, ui

GROUPS = {
    "physics": physics.run,
    "control": control.run,
    "gate": gate.run,
    "server": server.run,
    "ui": ui.run,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--only", nargs="+", choices=sorted(GROUPS), help="run these groups only")
    args = parser.parse_args(argv)
    figures: dict[str, object] = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "load_avg_1min_at_start": os.getloadavg()[0],
    }
    for name in args.only or GROUPS:
        figures.update(GROUPS[name]())
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:32s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
