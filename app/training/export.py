"""The records as CSV: one row per attempt, the JSON columns as JSON text."""

from __future__ import annotations

import csv
import json
from typing import TextIO

from sim.training.records import COLUMNS, TrainingStore


def write_csv(store: TrainingStore, out: TextIO, trainee: str | None = None) -> int:
    """Write the attempts (of ``trainee`` when given) to ``out``; how many rows."""
    writer = csv.writer(out)
    writer.writerow(COLUMNS)
    rows = store.attempts(trainee)
    for a in rows:
        values = []
        for name in COLUMNS:
            v = getattr(a, name)
            if isinstance(v, dict):
                v = json.dumps(v, sort_keys=True)
            elif isinstance(v, bool):
                v = int(v)
            values.append("" if v is None else str(v))
        writer.writerow(values)
    return len(rows)
