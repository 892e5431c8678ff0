"""``python -m sim.anatomy stomach --out DIR --seed N [--scale S] [shape options]``.

Writes the phantom (``stomach.ply``, ``stomach_labels.npy``, ``stomach.json``) into DIR and
prints its measured figures as JSON. Seed 0 with no options is the shipped default
(``assets/stomach/``); other seeds draw variants (:meth:`sim.anatomy.shape.StomachShape.variant`).
``--no-place`` keeps the stomach's local frame (home point at the origin) instead of the world
placement under the arm.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sim.anatomy.generate import generate_stomach
from sim.anatomy.placement import stomach_anchor_m
from sim.anatomy.shape import StomachShape
from sim.errors import InvalidInputError

_FLOAT_OPTIONS = (
    "scale",
    "j_curvature",
    "body_length_m",
    "antrum_length_m",
    "fundus_radius_m",
    "body_radius_m",
    "antrum_radius_m",
    "depth_ratio",
    "rugae_depth_m",
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.anatomy", description=__doc__)
    sub = parser.add_subparsers(dest="what", required=True)
    stomach = sub.add_parser("stomach", help="the water-distended stomach phantom")
    stomach.add_argument("--out", required=True, type=Path)
    stomach.add_argument("--seed", type=int, default=0)
    for name in _FLOAT_OPTIONS:
        lo, hi = StomachShape.RANGES[name]
        stomach.add_argument(f"--{name.replace('_', '-')}", type=float, help=f"[{lo}, {hi}]")
    stomach.add_argument("--rugae-count", type=int)
    stomach.add_argument("--no-place", action="store_true", help="keep the local frame")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    overrides = {name: getattr(args, name) for name in (*_FLOAT_OPTIONS, "rugae_count")}
    try:
        shape = StomachShape.variant(args.seed, **overrides)
        mesh = generate_stomach(shape, None if args.no_place else stomach_anchor_m())
    except InvalidInputError as exc:
        parser.error(str(exc))
    paths = mesh.save(args.out)
    print(json.dumps({"files": {k: str(v) for k, v in paths.items()}, **mesh.stats}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
