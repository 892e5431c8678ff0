"""03 — The gate: jogs that would lose force control are refused, with the reason.

Tilting the capsule's heading from "down" toward horizontal +y drives the UR5 toward a wrist
configuration where the force metric w collapses; the gate refuses the jog that would cross the
threshold and accepts the jog back.

    python examples/03_gate.py
"""

import math

import numpy as np

from sim.arm.model import ArmMagnet
from sim.gate import GateLimits, JogFrame, JogKind, gate_jog
from sim.params import load_params
from sim.scenario.presets import hover_configuration

params = load_params()
arm = ArmMagnet(params)
q = hover_configuration(arm, params)
centre = np.asarray(params.scene.tank_center_m)
heading = np.array([0.0, 0.0, -1.0])
limits = GateLimits(w_threshold=2.0)
tilt = np.array([math.radians(10.0), 0.0, 0.0])  # rotate 10° about world +x

for k in range(10):
    d = gate_jog(
        arm, params, limits, q, centre, centre, heading, JogKind.HEADING, JogFrame.WORLD, tilt
    )
    w_pred = "—" if d.w_predicted is None else f"{d.w_predicted:.2f}"
    print(f"jog {k + 1}: {'accepted' if d.accepted else 'REFUSED'}  w now {d.w_now:.2f} → {w_pred}")
    if not d.accepted:
        print("   reason:", d.reason)
        break
    q, heading = d.q_predicted_rad, d.target_heading

back = gate_jog(
    arm, params, limits, q, centre, centre, heading, JogKind.HEADING, JogFrame.WORLD, -tilt
)
verdict = "accepted" if back.accepted else "refused"
print(f"jog back: {verdict} (w {back.w_now:.2f} → {back.w_predicted:.2f})")
