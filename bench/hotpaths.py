"""Per-call costs on the processes' hot paths outside the physics core: encoding a state
sample (the backend, 200 per second), tracing the field lines (the console, each update),
loading the stomach's cached distance grid (every backend start in the stomach)."""

from __future__ import annotations

import time

import numpy as np

from bench.timing import median_us
from server import protocol as proto
from sim.magnetics.field_lines import FieldLineSettings, trace_segments

KEYS = {
    "state_encode_us_p50": "encoding one magcap/state sample to JSON [µs]",
    "field_lines_update_ms_p50": "tracing the console's field lines once (fixed shape) [ms]",
    "stomach_sdf_cache_load_s": "loading the stomach's distance grid from its cache [s]",
}


def run() -> dict[str, float]:
    from server.state import build_state
    from sim.anatomy import default_stomach
    from sim.anatomy.assets import SDF_CACHE, STOMACH_DIR, stomach_sdf
    from sim.simulation import Simulation

    sim = Simulation()
    sim.step_control()
    state = build_state(sim, sim.snapshot(), seq=1, sim_speed=1.0, lease="console", exam=None)
    settings = FieldLineSettings()
    p_a, m_a = np.array([0.45, 0.0, 0.05]), np.array([0.0, 0.0, -26.2])
    p_c = np.array([0.45, 0.0, -0.2])
    lines_ms = median_us(lambda: trace_segments(p_c, p_a, m_a, settings), batch=2, batches=15)
    mesh = default_stomach()
    stomach_sdf(mesh, STOMACH_DIR / SDF_CACHE)  # built once if missing
    start = time.perf_counter()
    stomach_sdf(mesh, STOMACH_DIR / SDF_CACHE)
    return {
        "state_encode_us_p50": median_us(lambda: proto.encode(state)),
        "field_lines_update_ms_p50": lines_ms / 1e3,
        "stomach_sdf_cache_load_s": time.perf_counter() - start,
    }
