"""The expert's reference on each drill, as the *Training* tab shows it beside the trainee's.

The reference is what ``python -m sim.experiments drills --seeds N --out DIR`` writes
(``DIR/metrics.json``: per drill, each seed's scores): the console reads such a file when it
starts (``python -m app --drill-reference FILE``; by default the one shipped in
``assets/training/reference.json``, made by that command) and never runs the expert itself,
which takes minutes. A drill's reference is the run of the attempt's seed when the file has
it, else seed 0's (the bench keys ``drill_reference_<name>_s``).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

from sim.training.drills import DrillName

log = logging.getLogger(__name__)

DEFAULT_REFERENCE = Path(__file__).resolve().parents[1] / "assets" / "training" / "reference.json"
"""The shipped reference: ``python -m sim.experiments drills --seeds 1 --out DIR``'s file."""


@dataclass(frozen=True)
class ReferenceRun:
    """The expert's attempt at one drill and seed.

    Attributes:
        drill, seed: Which attempt.
        passed: Whether the expert passed it.
        time_s: Its time [s] (simulated).
        score: Its overall score (0–100).
    """

    drill: DrillName
    seed: int
    passed: bool
    time_s: float
    score: float


class DrillReference:
    """The runs of a reference file (module docstring); empty when there is none."""

    def __init__(self, runs: dict[tuple[DrillName, int], ReferenceRun], source: str) -> None:
        self.runs = runs
        self.source = source

    @classmethod
    def load(cls, path: str | Path = DEFAULT_REFERENCE) -> DrillReference:
        """The runs of ``path``; an unreadable file is logged and gives no reference (the
        console runs without it)."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            runs = {}
            for name in DrillName:
                for run in data.get(name.value, []):
                    r = ReferenceRun(
                        name, int(run["seed"]), bool(run["passed"]), float(run["time_s"]),
                        float(run["score"]),
                    )  # fmt: skip
                    runs[(name, r.seed)] = r
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
            log.warning("no drill reference from %s: %s", path, error)
            return cls({}, str(path))
        return cls(runs, str(path))

    def of(self, drill: DrillName | str, seed: int) -> ReferenceRun | None:
        """The reference of ``drill`` for ``seed``, else its seed 0's, else None."""
        name = DrillName(drill)
        return self.runs.get((name, int(seed))) or self.runs.get((name, 0))
