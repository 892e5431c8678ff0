"""Figures of the gate: one prediction, the 12-button preview, and a soak of random motions.

- ``gate_predict_us_p50``: one full prediction (the compiled controller loop: kinematics,
  Jacobians, the step, w) of a 1 mm position jog from the hover [µs];
- ``gate_judge_us_p50``: the whole gate decision on that jog (checks, prediction, rule) [µs];
  ``gate_judge_memo_us_p50`` the same jog again with nothing changed (:mod:`sim.gate_memo`);
- ``gate_preview_ms``: the 12 jog buttons previewed after a change, each predicted (memo off) [ms,
  median];
- ``gate_sequences``, ``gate_motions``, ``gate_accepted``: the soak's size: random sequences of
  jogs and targets (both kinds, both frames, sizes up to the maximum, random pauses) at
  thresholds of 0.7, 0.8 and 0.9 × the hover's predicted w, on the dipole and the distorted
  truth fields, from a settled hover (copied per sequence);
- ``gate_violations``: accepted motions whose predicted w (end or way) is below the threshold
  without raising w over the current target's predicted w (the rule; must be 0);
- ``realized_w_below_0_9_threshold_s``: the longest stretch the realized w stayed below
  0.9 × threshold [s] (the issue's bar: at most 0.5 s), and
  ``realized_w_below_0_9_threshold_fraction``: the fraction of control ticks below it.

The same soak runs on the Panda (7 joints: its own compiled prediction, its own hover), in
``gate_sequences_panda``, ``gate_accepted_panda``, ``gate_violations_panda`` (must be 0) and
``realized_w_below_0_9_threshold_s_panda``.

``MAGCAP_BENCH_GATE_SEQUENCES`` sets the soak's size (default 2000), and
``MAGCAP_BENCH_GATE_PANDA_SEQUENCES`` the Panda's (default 500).
"""

from __future__ import annotations

import copy
import os
import statistics
import time
from dataclasses import replace

import numpy as np

from bench.timing import median_us
from server.commands import CommandHandler
from server.deadman import DeadMan
from server.lease import LeaseManager
from server.preset_factory import PresetFactory
from server.ratelimit import ClientRateLimiter
from server.simlock import SimLock
from sim.arm.registry import ArmName
from sim.gate import GateLimits, JogFrame, JogKind
from sim.gate_memo import JogMemo
from sim.params import Params, load_params
from sim.plant.fields import FieldModel
from sim.simulation import Simulation, SimulationConfig

KEYS = {
    "gate_predict_us_p50": "one holding prediction of a 1 mm jog (compiled controller loop) [µs]",
    "gate_judge_us_p50": "the whole gate decision on that jog (checks, prediction, rule) [µs]",
    "gate_judge_memo_us_p50": "the same jog judged again, unchanged: the memo's answer [µs]",
    "gate_preview_ms": "the 12 jog buttons previewed after a change (each predicted) [ms, median]",
    "gate_sequences": "soak: random jog and target sequences run",
    "gate_motions": "soak: motions asked",
    "gate_accepted": "soak: motions the gate accepted",
    "gate_violations": "soak: accepted motions that break the rule (must be 0)",
    "realized_w_below_0_9_threshold_s": "soak: longest stretch of realized w < 0.9 x threshold [s]",
    "realized_w_below_0_9_threshold_fraction": "soak: fraction of control ticks below it",
    "gate_limits_default_threshold": "the default w threshold",
    "gate_sequences_panda": "soak on the Panda (7 joints): sequences run",
    "gate_accepted_panda": "soak on the Panda: motions the gate accepted",
    "gate_violations_panda": "soak on the Panda: accepted motions that break the rule (must be 0)",
    "realized_w_below_0_9_threshold_s_panda": "soak on the Panda: longest stretch below 0.9 x [s]",
}
SEQUENCES = int(os.environ.get("MAGCAP_BENCH_GATE_SEQUENCES", "2000"))
PANDA_SEQUENCES = int(os.environ.get("MAGCAP_BENCH_GATE_PANDA_SEQUENCES", "500"))
FRACTIONS = (0.7, 0.8, 0.9)
FIELDS = (FieldModel.DIPOLE, FieldModel.DISTORTED)


def _settled(field: FieldModel, seed: int, params: Params | None = None) -> Simulation:
    sim = Simulation(params, config=SimulationConfig(field_model=field, seed=seed))
    for _ in range(25 * 12):
        sim.step_control()
    return sim


def _sequence(sim: Simulation, rng: np.random.Generator, threshold: float) -> dict[str, float]:
    limits = sim.config.gate
    motions = accepted = violations = 0
    below = longest = 0.0
    ticks = ticks_below = 0
    period = sim.config.controller.period_s
    for _ in range(int(rng.integers(2, 6))):
        what = rng.choice(["position", "heading", "target"])
        if what == "target":
            raw = rng.uniform(-1, 1, 3)
            heading = sim.target_heading + 0.5 * raw
            d = sim.gate_target(
                sim.target_position_m + 0.02 * raw, heading / np.linalg.norm(heading)
            )
        else:
            kind = JogKind(what)
            size = limits.max_position_step_m if kind is JogKind.POSITION else (
                limits.max_heading_step_rad
            )  # fmt: skip
            raw = rng.uniform(-1, 1, 3)
            raw /= max(1.0, float(np.linalg.norm(raw)))
            frame = JogFrame(rng.choice(["world", "capsule"]))
            d = sim.gate_jog(kind, frame, raw * size)
        motions += 1
        if d.accepted:
            accepted += 1
            if not (d.w_gate >= threshold or d.w_predicted > d.w_hold):
                violations += 1
        for _ in range(int(rng.integers(0, 40)) + 1):
            sim.step_control()
            ticks += 1
            if sim.snapshot().w < 0.9 * threshold:
                below += period
                ticks_below += 1
                longest = max(longest, below)
            else:
                below = 0.0
    return {
        "motions": motions,
        "accepted": accepted,
        "violations": violations,
        "longest_s": longest,
        "ticks": ticks,
        "ticks_below": ticks_below,
    }


def soak(base: dict[FieldModel, Simulation], sequences: int, seed: int) -> dict[str, float]:
    """Random sequences from the settled hovers ``base`` (one per field), cycling through the
    fields and the thresholds; the totals, and the longest stretch below 0.9 × threshold."""
    rng = np.random.default_rng(seed)
    totals = {"motions": 0, "accepted": 0, "violations": 0, "ticks": 0, "ticks_below": 0}
    longest = 0.0
    for i in range(sequences):
        field = FIELDS[i % len(FIELDS)]
        fraction = FRACTIONS[(i // len(FIELDS)) % len(FRACTIONS)]
        s = copy.deepcopy(base[field])
        threshold = fraction * s.w_home
        s.reconfigure(gate=replace(s.config.gate, w_threshold=threshold))
        out = _sequence(s, rng, threshold)
        for key in totals:
            totals[key] += out[key]
        longest = max(longest, out["longest_s"])
    return {**totals, "longest_s": longest}


def run() -> dict[str, float]:
    base = {field: _settled(field, seed=11) for field in FIELDS}
    sim = copy.deepcopy(base[FieldModel.DISTORTED])
    basis = sim.gate_basis()
    target = sim.target_position_m + np.array([0.001, 0.0, 0.0])
    predict_us = median_us(
        lambda: sim.predictor.predict(
            sim.config.gate, basis.q_rad, basis.capsule_m, target, sim.target_heading
        ),
        batch=20,
        batches=30,
    )
    jog = (JogKind.POSITION, JogFrame.WORLD, np.array([0.001, 0.0, 0.0]))
    memo_us = median_us(lambda: sim.judge_jog(*jog), batch=20, batches=30)  # the same jog: hits
    memo, sim.jog_memo = sim.jog_memo, JogMemo(entries=0)  # every judgement predicts
    judge_us = median_us(lambda: sim.judge_jog(*jog), batch=20, batches=30)
    handler = CommandHandler(
        sim, SimLock(), LeaseManager(), DeadMan(), ClientRateLimiter(), PresetFactory(sim.params)
    )
    preview_ms = []
    for _ in range(30):
        start = time.perf_counter()
        handler.gate_preview()
        preview_ms.append((time.perf_counter() - start) * 1e3)
    sim.jog_memo = memo

    totals = soak(base, SEQUENCES, seed=2026)
    longest = totals["longest_s"]
    panda_params = load_params(arm=ArmName.PANDA)
    panda = soak(
        {field: _settled(field, seed=11, params=panda_params) for field in FIELDS},
        PANDA_SEQUENCES,
        seed=2027,
    )
    return {
        "gate_predict_us_p50": predict_us,
        "gate_judge_us_p50": judge_us,
        "gate_judge_memo_us_p50": memo_us,
        "gate_preview_ms": statistics.median(preview_ms),
        "gate_sequences": SEQUENCES,
        "gate_motions": totals["motions"],
        "gate_accepted": totals["accepted"],
        "gate_violations": totals["violations"],
        "realized_w_below_0_9_threshold_s": longest,
        "realized_w_below_0_9_threshold_fraction": totals["ticks_below"] / max(1, totals["ticks"]),
        "gate_limits_default_threshold": GateLimits().w_threshold,
        "gate_sequences_panda": PANDA_SEQUENCES,
        "gate_accepted_panda": panda["accepted"],
        "gate_violations_panda": panda["violations"],
        "realized_w_below_0_9_threshold_s_panda": panda["longest_s"],
    }
