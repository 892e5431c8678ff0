"""``python -m app.training export --csv [--db FILE] [--out FILE]`` and
``python -m app.training report --trainee ID --out DIR [--db FILE]`` (see the package).

Exit status: 0, or 2 for bad arguments or an unreadable records file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sim.errors import MagcapError
from sim.training.records import TrainingStore, default_db_path


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m app.training", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True)
    db_help = f"the records file (default {default_db_path()})"
    export = sub.add_parser("export", help="the attempts as CSV")
    export.add_argument("--csv", action="store_true", required=True, help="CSV (the format)")
    export.add_argument("--db", metavar="FILE", help=db_help)
    export.add_argument("--out", metavar="FILE", help="write here (default: stdout)")
    export.add_argument("--trainee", metavar="ID", help="only this trainee's attempts")
    report = sub.add_parser("report", help="an HTML report with learning curves")
    report.add_argument("--trainee", metavar="ID", required=True)
    report.add_argument("--out", metavar="DIR", required=True)
    report.add_argument("--db", metavar="FILE", help=db_help)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    path = Path(args.db) if args.db else default_db_path()
    if not path.is_file():
        print(f"no records file at {path}", file=sys.stderr)
        return 2
    try:
        with TrainingStore(path) as store:
            if args.command == "export":
                from app.training.export import write_csv

                if args.out:
                    with open(args.out, "w", newline="", encoding="utf-8") as out:
                        n = write_csv(store, out, args.trainee)
                else:
                    n = write_csv(store, sys.stdout, args.trainee)
                print(f"{n} attempts", file=sys.stderr)
            else:
                from app.training.report import write_report

                page = write_report(store, args.trainee, Path(args.out))
                print(page)
    except MagcapError as error:
        print(error, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
