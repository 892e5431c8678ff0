"""Compile (or load from numba's cache) every compiled kernel, by running the real code paths.

The kernels (:mod:`sim.plant.capsule_kernel`, :mod:`sim.anatomy.sdf`,
:mod:`sim.controller.lsq_kernel`, :mod:`sim.magnetics.dipole_kernel`,
:mod:`sim.estimation.ekf_kernel`, :mod:`sim.estimation.estimator_model`) compile on first
call (tens of seconds in all), then load from ``__pycache__`` much faster. A process that
must answer in real time (the backend) calls :func:`warm_up` before it declares itself ready;
``make test`` and ``make run`` call ``python -m sim.warmup`` first so that the processes they
start all find a filled cache. Running the code paths, rather than listing signatures, compiles
exactly the argument types (read-only arrays included) the simulation uses. The stomach's
distance grid is built (and cached next to its mesh) here too.

``python -m sim.warmup`` runs the work in two processes at once (:class:`WarmPart`): the gate's
compiled prediction, the longest compilation (about two thirds of the whole), in one; the
control loop's kernels (the plant, the filter, the solver, the field) in the other, whose
simulations predict with the gate's Python reference so as not to compile it twice.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from enum import StrEnum

import numpy as np

from sim.arm.model import ArmMagnet
from sim.arm.registry import ArmName
from sim.controller.lsq import minimize_on_sphere, solve_step
from sim.errors import InvalidInputError
from sim.estimation.localization import SensorConfig
from sim.gate import JogFrame, JogKind
from sim.params import Params, load_params
from sim.plant.fields import FieldModel, make_field
from sim.scene import Scene
from sim.simulation import Simulation, SimulationConfig

#: Control ticks per warm-up simulation: enough to lift off, fuse and replay measurements.
TICKS = 8


class WarmPart(StrEnum):
    """A share of the warm-up that one process can do while another does the rest."""

    GATE = "gate"
    """The gate's compiled prediction (tank and stomach) and the stomach's distance grid."""
    LOOP = "loop"
    """The control loop: plant, filter with delayed measurements, solver, field kernels."""
    SEVEN_JOINTS = "seven-joints"
    """The gate's compiled prediction for a 7-joint arm (the Panda; the kernels are built per
    number of joints): what a backend on a 7-DOF arm, and the other arms' tests, would compile."""
    ALL = "all"
    """Both, in this process (the backend's start)."""


def _gate(params: Params, arm: ArmMagnet) -> None:
    # The constructor predicts the home pose's hold: the compiled prediction's first call.
    sim = Simulation(params, SimulationConfig(field_model=FieldModel.DISTORTED), arm)
    sim.gate_jog(JogKind.POSITION, JogFrame.WORLD, np.array([0.0, 0.0, 0.001]))
    # The stomach: its distance grid (built and cached next to the mesh on the first run), the
    # plant on it, its workspace in the gate.
    stomach = Simulation(params, SimulationConfig(scene=Scene.STOMACH), arm)
    stomach.step_control()
    stomach.gate_jog(JogKind.POSITION, JogFrame.WORLD, np.array([0.0, 0.0, 0.001]))


def _seven_joints() -> None:
    params = load_params(arm=ArmName.PANDA)
    Simulation(params, SimulationConfig(field_model=FieldModel.DISTORTED), ArmMagnet(params))


def _loop(params: Params, arm: ArmMagnet, compiled_gate: bool) -> None:
    # The closed loop with delayed measurements (EKF replay).
    for model in (FieldModel.DISTORTED, FieldModel.CYLINDER):
        config = SimulationConfig(field_model=model, sensor=SensorConfig(latency_s=0.015))
        sim = Simulation(params, config, arm, compiled_gate=compiled_gate)
        for _ in range(TICKS if model is FieldModel.DISTORTED else 1):
            sim.step_control()
    # The point-dipole wrench on floats (tests and tools call it outside the plant's kernel).
    field = make_field(FieldModel.DIPOLE, params)
    field.force_torque_fast(sim.magnet, *(sim.magnet.position_m + [0.0, 0.0, -0.2]), 0.0, 0.0, 0.1)
    # The solver's other branches (the controller rarely takes them).
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((3, 6)), rng.standard_normal((3, 6))
    b, c = rng.standard_normal(3), rng.standard_normal(3)
    for r in (1e-3, 0.3, 10.0):  # infeasible ball, trust region, unconstrained
        solve_step(A, B, b, c, r)
    solve_step(A, np.vstack([B[:2], B[0]]), b, c, 1.0)  # rank deficient
    minimize_on_sphere([1.0, -1.0], [0.0, 1.0], 0.5)


def warm_up(
    params: Params | None = None, arm: ArmMagnet | None = None, part: WarmPart = WarmPart.ALL
) -> float:
    """Run the code paths of ``part`` (default: every kernel's) once; return the seconds it
    took. ``params`` and ``arm`` (default: the default parameter file's) are only read."""
    try:
        part = WarmPart(part)
    except ValueError as exc:
        valid = f"one of {[p.value for p in WarmPart]}"
        raise InvalidInputError("warm-up part", part, valid) from exc
    start = time.perf_counter()
    params = params or load_params()
    arm = arm or ArmMagnet(params)
    if part is WarmPart.SEVEN_JOINTS:  # an arm of its own: the default arm's parts are not run
        _seven_joints()
        return time.perf_counter() - start
    if part is not WarmPart.LOOP:
        _gate(params, arm)
    if part is not WarmPart.GATE:
        _loop(params, arm, compiled_gate=part is WarmPart.ALL)
    return time.perf_counter() - start


def warm_up_parallel() -> float:
    """:func:`warm_up` of :attr:`WarmPart.GATE`, :attr:`WarmPart.LOOP` and
    :attr:`WarmPart.SEVEN_JOINTS` in processes at once (numba compiles on one core per
    process); the wall seconds. Raises
    :class:`subprocess.CalledProcessError` when either fails."""
    start = time.perf_counter()
    procs = [
        subprocess.Popen([sys.executable, "-m", "sim.warmup", "--part", p.value])
        for p in (WarmPart.GATE, WarmPart.LOOP, WarmPart.SEVEN_JOINTS)
    ]
    codes = [proc.wait() for proc in procs]
    for proc, code in zip(procs, codes, strict=True):
        if code:
            raise subprocess.CalledProcessError(code, proc.args)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sim.warmup", description=__doc__)
    parser.add_argument(
        "--part",
        choices=[p.value for p in WarmPart],
        default=None,
        help="one share in this process (default: every share, each in a process of its own)",
    )
    args = parser.parse_args(argv)
    if args.part is None:
        print(f"compiled kernels ready in {warm_up_parallel():.1f} s")
    else:
        print(f"compiled kernels ({args.part}) ready in {warm_up(part=WarmPart(args.part)):.1f} s")


if __name__ == "__main__":
    main()
