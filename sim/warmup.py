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
"""

from __future__ import annotations

import time

import numpy as np

from sim.arm.model import ArmMagnet
from sim.controller.lsq import minimize_on_sphere, solve_step
from sim.estimation.localization import SensorConfig
from sim.gate import JogFrame, JogKind
from sim.params import Params, load_params
from sim.plant.fields import FieldModel, make_field
from sim.scene import Scene
from sim.simulation import Simulation, SimulationConfig

#: Control ticks per warm-up simulation: enough to lift off, fuse and replay measurements.
TICKS = 8


def warm_up(params: Params | None = None, arm: ArmMagnet | None = None) -> float:
    """Run each kernel's code paths once; return the seconds it took.

    ``params`` and ``arm`` (default: the default parameter file's) are only read.
    """
    start = time.perf_counter()
    params = params or load_params()
    arm = arm or ArmMagnet(params)
    # The closed loop with delayed measurements (EKF replay), then a jog through the gate.
    for model in (FieldModel.DISTORTED, FieldModel.CYLINDER):
        config = SimulationConfig(field_model=model, sensor=SensorConfig(latency_s=0.015))
        sim = Simulation(params, config, arm)
        for _ in range(TICKS if model is FieldModel.DISTORTED else 1):
            sim.step_control()
    sim.gate_jog(JogKind.POSITION, JogFrame.WORLD, np.array([0.0, 0.0, 0.001]))
    # The stomach: its distance grid (built and cached next to the mesh on the first run), the
    # plant on it, its workspace in the gate.
    stomach = Simulation(params, SimulationConfig(scene=Scene.STOMACH), arm)
    stomach.step_control()
    stomach.gate_jog(JogKind.POSITION, JogFrame.WORLD, np.array([0.0, 0.0, 0.001]))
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
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"compiled kernels ready in {warm_up():.1f} s")
