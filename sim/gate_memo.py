"""A memo of jog judgements: a jog the gate preview has judged is answered without predicting.

The gate preview (:meth:`server.commands.CommandHandler.gate_preview`) judges each jog button
every 0.25 s; the operator then clicks one of them. A judgement is a pure function of its
inputs: the basis (the current target's predicted configuration now, or the real arm's after a
rebase), the target, the jog, the watchdog's flag and the settings (the controller's and the
gate's, immutable dataclasses that are replaced, never mutated, on a change). The memo keys a
judgement by all of them, exactly (array bytes, settings by identity), so a hit returns the very
decision the prediction would, and the acknowledgement skips the prediction (≈ 0.2–0.8 ms).
Only the reported realized w (``w_now``, display only) is refreshed on a hit.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import replace
from typing import Any

import numpy as np

from sim.gate import GateBasis, GateDecision

MEMO_ENTRIES = 24
"""Judgements kept: the 12 preview buttons at two step sizes (oldest dropped first)."""


def _bytes(x: np.ndarray) -> bytes:
    return np.ascontiguousarray(x, dtype=float).tobytes()


class JogMemo:
    """Judgements of jogs by their complete inputs (module docstring)."""

    def __init__(self, entries: int = MEMO_ENTRIES) -> None:
        self._entries = entries
        self._memo: OrderedDict[tuple, tuple[tuple[Any, ...], GateDecision]] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(
        settings: tuple[Any, ...],
        basis: GateBasis,
        target_m: np.ndarray,
        heading: np.ndarray,
        kind: str,
        frame: str,
        delta: np.ndarray,
        violation: bool,
    ) -> tuple:
        """The judgement's inputs as a hashable key (``settings`` compared by identity)."""
        return (
            tuple(id(s) for s in settings),
            _bytes(basis.q_rad),
            _bytes(basis.capsule_m),
            float(basis.w_hold),
            _bytes(target_m),
            _bytes(heading),
            str(kind),
            str(frame),
            _bytes(delta),
            bool(violation),
        )

    def get(
        self, key: tuple, settings: tuple[Any, ...], w_now: float | None
    ) -> GateDecision | None:
        """The memoized judgement of ``key`` with ``w_now`` refreshed, or None."""
        found = self._memo.get(key)
        if found is None or any(a is not b for a, b in zip(found[0], settings, strict=True)):
            self.misses += 1
            return None
        self.hits += 1
        return replace(found[1], w_now=w_now)

    def put(self, key: tuple, settings: tuple[Any, ...], decision: GateDecision) -> None:
        """Remember ``decision`` (the settings are kept alive, so their ids stay theirs)."""
        self._memo[key] = (settings, decision)
        self._memo.move_to_end(key)
        while len(self._memo) > self._entries:
            self._memo.popitem(last=False)
