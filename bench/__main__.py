"""``python -m bench [--json] [--markdown] [--docs [FILE]] [--only GROUP ...]``: the project's
figures, measured here and now.

Each group (physics, hotpaths, control, gate, anatomy, server, ui, camera, exam, recording,
gamepad, teleop, training, arms) reports its keys (``KEYS`` of its module, with what each measures),
or null with the reason in ``<group>_error`` when it failed: one group never takes the others
down.
``--markdown`` prints the performance table (the figures with the machine, its load and the
date); ``--docs`` writes that table into the documentation's performance page,
:data:`PERFORMANCE_PAGE` (the project's one table of figures), between the markers
:data:`BEGIN` and :data:`END`; ``--docs FILE`` into another file's markers.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from bench import (
    anatomy,
    arms,
    camera,
    control,
    exam,
    gamepad,
    gate,
    hotpaths,
    physics,
    recording,
    server,
    teleop,
    training,
    ui,
)

GROUPS: dict[str, ModuleType] = {
    "physics": physics,
    "hotpaths": hotpaths,
    "control": control,
    "gate": gate,
    "anatomy": anatomy,
    "server": server,
    "ui": ui,
    "camera": camera,
    "exam": exam,
    "recording": recording,
    "gamepad": gamepad,
    "teleop": teleop,
    "training": training,
    "arms": arms,
}
BEGIN = "<!-- bench:begin -->"
END = "<!-- bench:end -->"
PERFORMANCE_PAGE = Path(__file__).resolve().parent.parent / "docs" / "performance.md"
"""The page that holds the table (``--docs`` without a file)."""


def run_group(name: str, module: ModuleType) -> dict[str, Any]:
    """The group's figures; on any error its keys are null and ``<name>_error`` says why."""
    try:
        out = module.run()
    except Exception as exc:  # noqa: BLE001 - reported in the output, the next group runs
        return {**dict.fromkeys(module.KEYS), f"{name}_error": f"{type(exc).__name__}: {exc}"}
    return {**dict.fromkeys(module.KEYS), **out}


def machine() -> dict[str, Any]:
    """What the figures were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu": cpu,
        "cores": os.cpu_count(),
    }


def load_average() -> float | None:
    """The 1-minute load average (None where the platform has none)."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def markdown(figures: dict[str, Any]) -> str:
    """The performance table: one row per key, with what it measures, then the conditions."""
    lines = ["| figure | value | what |", "|---|---|---|"]
    for name, module in GROUPS.items():
        if not any(key in figures for key in module.KEYS):
            continue
        for key, what in module.KEYS.items():
            lines.append(f"| `{key}` | {_fmt(figures.get(key))} | {what} |")
        for key in (f"{name}_error", f"{name}_skipped"):
            if figures.get(key):
                lines.append(f"| `{key}` | — | {figures[key]} |")
    lines.append("")
    loads = [x for x in (figures["load_before"], figures["load_after"]) if x is not None]
    busy = bool(loads) and max(loads) > figures["cores"]
    lines.append(
        f"Measured {figures['date']} on {figures['cpu']} ({figures['cores']} cores, "
        f"Python {figures['python']}); 1-minute load average {figures['load_before']} before, "
        f"{figures['load_after']} after"
        + (" (above the core count: other processes competed for the machine)" if busy else "")
        + ". `python -m bench --docs` regenerates this table."
    )
    return "\n".join(lines)


def write_table(path: Path, table: str) -> None:
    """Replace what lies between :data:`BEGIN` and :data:`END` in ``path`` by ``table``."""
    text = path.read_text()
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise SystemExit(f"{path}: no {BEGIN} ... {END} block to write the table into")
    path.write_text(text[: start + len(BEGIN)] + "\n" + table + "\n" + text[end:])


def _fmt(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--markdown", action="store_true", help="print the performance table")
    parser.add_argument(
        "--docs",
        type=Path,
        nargs="?",
        const=PERFORMANCE_PAGE,
        metavar="FILE",
        help="write the table into the performance page's markers (or FILE's)",
    )
    parser.add_argument("--only", nargs="+", choices=sorted(GROUPS), help="run these groups only")
    args = parser.parse_args(argv)
    figures: dict[str, Any] = {
        **machine(),
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "load_before": load_average(),
    }
    for name in args.only or GROUPS:
        figures.update(run_group(name, GROUPS[name]))
    figures["load_after"] = load_average()
    table = markdown(figures)
    if args.docs is not None:
        write_table(args.docs, table)
    if args.json:
        print(json.dumps(figures))
    elif args.markdown:
        print(table)
    else:
        for key, value in figures.items():
            print(f"{key:32s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
